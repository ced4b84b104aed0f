"""The third-party stream API (SSE and WebSocket) with reader keys, fed from the zenoh fan-out."""

from __future__ import annotations

import json
import socket
import threading
import time

import httpx
import pytest
from cloudkit import EDGE_KEY_A, READER_KEY, SITE_A, SITE_B, make_list, ndjson
from websockets.exceptions import ConnectionClosed, InvalidStatus
from websockets.sync.client import connect as ws_connect

from msight_shared.contracts import VehicleList
from tests.support import wait_for


def post(gw, site, key, lists):
    r = httpx.post(f"{gw.url}/v1/sites/{site}/vehicle-lists", content=ndjson(lists),
                   headers={"X-API-Key": key, "Content-Type": "application/x-ndjson"}, timeout=10)  # fmt: skip
    assert r.status_code == 200, r.text


def test_sse_stream_delivers_the_sites_lists(gateway):
    got: list[VehicleList] = []
    events: list[str] = []

    def read() -> None:
        with httpx.stream("GET", f"{gateway.url}/v1/stream", params={"site": SITE_A},
                          headers={"X-API-Key": READER_KEY}, timeout=10) as r:  # fmt: skip
            assert r.status_code == 200 and r.headers["content-type"].startswith("text/event-stream")
            for line in r.iter_lines():
                if line.startswith("event:"):
                    events.append(line.split(":", 1)[1].strip())
                if line.startswith("data:"):
                    got.append(VehicleList.from_wire(line[5:].strip()))
                    if len(got) == 3:
                        return

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    time.sleep(0.5)
    lists = [make_list(SITE_A, s) for s in range(3)]
    post(gateway, SITE_A, EDGE_KEY_A, lists)
    reader.join(timeout=10)
    assert got == lists
    assert events == ["vehicle_list"] * 3


def test_websocket_stream_only_the_requested_site(gateway):
    with ws_connect(f"ws://127.0.0.1:{gateway.port}/v1/stream?site={SITE_A}",
                    additional_headers={"X-API-Key": READER_KEY}) as ws:  # fmt: skip
        time.sleep(0.3)
        post(gateway, SITE_B, "edge-key-site-b-0123456789", [make_list(SITE_B, 1)])
        post(gateway, SITE_A, EDGE_KEY_A, [make_list(SITE_A, 5)])
        first = VehicleList.from_wire(ws.recv(timeout=5))
        assert (first.site_id, first.seq) == (SITE_A, 5)


@pytest.mark.parametrize(("key", "status"), [(None, 401), ("wrong", 401), (EDGE_KEY_A, 403)])
def test_stream_needs_a_reader_key(gateway, key, status):
    headers = {} if key is None else {"X-API-Key": key}
    r = httpx.get(f"{gateway.url}/v1/stream", params={"site": SITE_A}, headers=headers, timeout=5)
    assert r.status_code == status
    with pytest.raises(InvalidStatus) as info:
        ws_connect(f"ws://127.0.0.1:{gateway.port}/v1/stream?site={SITE_A}", additional_headers=headers)
    assert info.value.response.status_code == status


def test_stream_rejects_a_bad_site_id(gateway):
    r = httpx.get(f"{gateway.url}/v1/stream", params={"site": "../etc"}, headers={"X-API-Key": READER_KEY})
    assert r.status_code == 422 and json.loads(r.text)["detail"]


def _stream_clients(gateway) -> float:
    text = httpx.get(f"{gateway.url}/metrics", timeout=5).text
    return sum(float(ln.split()[-1]) for ln in text.splitlines() if ln.startswith("msight_gateway_stream_clients{"))


def test_the_reserved_site_id_is_a_422_and_registers_no_client(gateway):
    """``cloud`` matches the id pattern but names no site (msight/cloud/... is the cloud's own
    tree). It was a 200 with a cut-off body (SSE) or an error after accept (WebSocket), and each
    such request left a stream client registered."""
    before = _stream_clients(gateway)
    for _ in range(3):
        r = httpx.get(f"{gateway.url}/v1/stream", params={"site": "cloud"}, headers={"X-API-Key": READER_KEY}, timeout=5)
        assert r.status_code == 422 and "reserved" in r.json()["detail"]
        with pytest.raises(InvalidStatus) as info:
            ws_connect(f"ws://127.0.0.1:{gateway.port}/v1/stream?site=cloud", additional_headers={"X-API-Key": READER_KEY})
        assert info.value.response.status_code == 422
    assert _stream_clients(gateway) == before


def test_hub_refuses_a_site_without_a_fan_out_key_before_registering():
    import asyncio

    from msight_cloud_gateway.fanout import StreamHub

    loop = asyncio.new_event_loop()
    try:
        hub = StreamHub(None, loop, queue_max=4)  # the session is not reached
        with pytest.raises(ValueError, match="reserved"):
            hub.register("cloud")
        assert hub._clients == {} and hub._subscribers == {}
    finally:
        loop.close()


def _stream_metric(gateway, name: str) -> float:
    text = httpx.get(f"{gateway.url}/metrics", timeout=5).text
    return sum(float(ln.split()[-1]) for ln in text.splitlines() if ln.startswith(name))


def _stalled_sse(gateway) -> socket.socket:
    """An SSE client that never reads: a tiny receive buffer, so the gateway's writes back up."""
    sock = socket.create_connection(("127.0.0.1", gateway.port))
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    request = f"GET /v1/stream?site={SITE_A} HTTP/1.1\r\nHost: 127.0.0.1\r\nX-API-Key: {READER_KEY}\r\n\r\n"
    sock.sendall(request.encode())
    return sock


def test_a_stalled_sse_client_that_disconnects_is_unregistered(gateway_factory):
    """A client that stopped reading and then went away stayed registered for good: the gauge
    said 1, the ghost's queue (up to stream_queue_max lists) was held and every new list of the
    site counted as dropped, because the event generator was parked at its ``yield`` when the
    response was cancelled and its ``finally`` never ran."""
    gw = gateway_factory(stream_queue_max=20)
    sock = _stalled_sse(gw)
    assert wait_for(lambda: _stream_metric(gw, "msight_gateway_stream_clients{") == 1)
    seq = 0
    while _stream_metric(gw, "msight_gateway_stream_dropped_total") < 200:  # its socket is full: it is stalled
        assert seq < 2000
        post(gw, SITE_A, EDGE_KEY_A, [make_list(SITE_A, seq + k, n_objects=100) for k in range(50)])
        seq += 50
    sock.close()
    assert wait_for(lambda: _stream_metric(gw, "msight_gateway_stream_clients{") == 0), "client still registered"
    dropped = _stream_metric(gw, "msight_gateway_stream_dropped_total")
    post(gw, SITE_A, EDGE_KEY_A, [make_list(SITE_A, seq + k) for k in range(10)])
    time.sleep(0.5)
    assert _stream_metric(gw, "msight_gateway_stream_dropped_total") == dropped


@pytest.mark.parametrize(("query", "key", "status"), [
    ("site=../etc", READER_KEY, 422), ("", READER_KEY, 422), ("site=../etc", "wrong", 401), ("", EDGE_KEY_A, 403),
])  # fmt: skip
def test_websocket_site_errors_are_the_same_as_sse(gateway, query, key, status):
    """A malformed or missing ``site`` on the WebSocket was FastAPI's validation close before the
    key was looked at: an HTTP 403 with an empty body, as if the reader key were wrong."""
    r = httpx.get(f"{gateway.url}/v1/stream?{query}", headers={"X-API-Key": key}, timeout=5)
    assert r.status_code == status
    with pytest.raises(InvalidStatus) as info:
        ws_connect(f"ws://127.0.0.1:{gateway.port}/v1/stream?{query}", additional_headers={"X-API-Key": key})
    assert info.value.response.status_code == status
    if status == 422:
        assert "site" in json.loads(info.value.response.body)["detail"]


def test_a_stream_of_two_sites_is_refused_not_cut_to_the_last(gateway):
    """``?site=a&site=b`` streamed site b only, and the client could not tell that site a was
    missing from its stream."""
    query = f"site={SITE_A}&site={SITE_B}"
    r = httpx.get(f"{gateway.url}/v1/stream?{query}", headers={"X-API-Key": READER_KEY}, timeout=5)
    assert r.status_code == 422 and "one site" in r.json()["detail"]
    with pytest.raises(InvalidStatus) as info:
        ws_connect(f"ws://127.0.0.1:{gateway.port}/v1/stream?{query}", additional_headers={"X-API-Key": READER_KEY})
    assert info.value.response.status_code == 422


def test_shutdown_ends_open_streams_cleanly(gateway):
    """With a stream open, a SIGTERM waited out uvicorn's graceful timeout, then cancelled the
    stream: a cut-off SSE response for the client and an ERROR with a traceback in the log."""
    ended: list[str] = []

    def read() -> None:
        try:
            with httpx.stream("GET", f"{gateway.url}/v1/stream", params={"site": SITE_A},
                              headers={"X-API-Key": READER_KEY}, timeout=10) as r:  # fmt: skip
                for _ in r.iter_lines():
                    pass
            ended.append("clean")
        except httpx.HTTPError as exc:
            ended.append(repr(exc))

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    with ws_connect(f"ws://127.0.0.1:{gateway.port}/v1/stream?site={SITE_A}",
                    additional_headers={"X-API-Key": READER_KEY}) as ws:  # fmt: skip
        assert wait_for(lambda: _stream_metric(gateway, "msight_gateway_stream_clients{") == 2)
        gateway.stop()
        with pytest.raises(ConnectionClosed):
            ws.recv(timeout=5)
    reader.join(timeout=10)
    assert ended == ["clean"]
    log = gateway.service.log_path.read_text()
    assert "gateway stopped" in log and "graceful shutdown exceeded" not in log and "Traceback" not in log


def test_hub_registers_nothing_when_zenoh_refuses_the_subscriber(zenoh_router):
    """A failed declare (the session gone, at shutdown) left the client registered: a ghost that
    every later list of the site was offered to, and counted as dropped once its queue was full."""
    import asyncio

    import zenoh

    from msight_cloud_gateway.fanout import StreamHub
    from msight_shared.zenoh_config import ZenohSettings, open_session

    session = open_session(ZenohSettings(mode="client", connect=[zenoh_router]))
    session.close()
    loop = asyncio.new_event_loop()
    try:
        hub = StreamHub(session, loop, queue_max=4)
        with pytest.raises(zenoh.ZError):
            hub.register(SITE_A)
        assert hub._clients == {} and hub._subscribers == {}
    finally:
        loop.close()
