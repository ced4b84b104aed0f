"""The gateway against a real zenoh router, real SeaweedFS and real uvicorn: ingest, refusals, fan-out."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
from cloudkit import EDGE_KEY_A, EDGE_KEY_B, READER_KEY, SITE_A, SITE_B, Collector, make_list, ndjson
from websockets.exceptions import ConnectionClosedError, InvalidStatus
from websockets.sync.client import connect as ws_connect

from msight_shared import keys
from msight_shared.contracts import VehicleList
from tests.support import wait_for

NDJSON = {"Content-Type": "application/x-ndjson"}


def post(gw, site: str, body: bytes, key: str | None, content_type: str = "application/x-ndjson") -> httpx.Response:
    headers = {"Content-Type": content_type}
    if key is not None:
        headers["X-API-Key"] = key
    return httpx.post(f"{gw.url}/v1/sites/{site}/vehicle-lists", content=body, headers=headers, timeout=10)


def metric(gw, name: str, **labels: str) -> float:
    """The value of one sample of ``/metrics`` (labels in any order); 0 when absent."""
    text = httpx.get(f"{gw.url}/metrics", timeout=5).text
    want = {f'{k}="{v}"' for k, v in labels.items()}
    for line in text.splitlines():
        head, _, value = line.rpartition(" ")
        metric_name, _, label_text = head.partition("{")
        if metric_name == name and set(filter(None, label_text.rstrip("}").split(","))) == want:
            return float(value)
    return 0.0


GOOD = ndjson([make_list(SITE_A, 1)])
BAD_CASES = [
    # (id, key, path site, body, content type, status, rejected reason)
    ("no key", None, SITE_A, GOOD, "application/x-ndjson", 401, "unauthorized"),
    ("wrong key", "not-a-key", SITE_A, GOOD, "application/x-ndjson", 401, "unauthorized"),
    ("reader key ingests", READER_KEY, SITE_A, GOOD, "application/x-ndjson", 403, "forbidden"),
    ("site A key for site B", EDGE_KEY_A, SITE_B, ndjson([make_list(SITE_B, 1)]), "application/x-ndjson", 403, "wrong_site"),
    ("oversized", EDGE_KEY_A, SITE_A, b"x" * (70 * 1024), "application/x-ndjson", 413, "too_large"),
    ("too many lists", EDGE_KEY_A, SITE_A, ndjson([make_list(SITE_A, i, n_objects=0) for i in range(6)]), "application/x-ndjson", 413, "too_many_lists"),
    ("not json", EDGE_KEY_A, SITE_A, b"{not json", "application/x-ndjson", 422, "malformed"),
    ("schema violation", EDGE_KEY_A, SITE_A, GOOD.replace(b'"lat_deg":42.3', b'"lat_deg":142.3'), "application/x-ndjson", 422, "malformed"),
    ("extra field", EDGE_KEY_A, SITE_A, GOOD.replace(b'{"schema_version"', b'{"evil":1,"schema_version"'), "application/x-ndjson", 422, "malformed"),
    ("body site differs from path", EDGE_KEY_B, SITE_B, GOOD, "application/x-ndjson", 422, "site_mismatch"),
    ("empty json batch", EDGE_KEY_A, SITE_A, b'{"lists": []}', "application/json", 422, "malformed"),
    # Strict JSON: a quoted or fractional number for an int was coerced, and the line forwarded as sent.
    ("seq as a string", EDGE_KEY_A, SITE_A, GOOD.replace(b'"seq":1,', b'"seq":"1.0",'), "application/x-ndjson", 422, "malformed"),
    ("seq as a float", EDGE_KEY_A, SITE_A, GOOD.replace(b'"seq":1,', b'"seq":1.0,'), "application/x-ndjson", 422, "malformed"),
    ("future clock", EDGE_KEY_A, SITE_A, ndjson([make_list(SITE_A, 1, t_ns=time.time_ns() + 3600 * 10**9)]), "application/x-ndjson", 422, "clock_skew"),
]  # fmt: skip


@pytest.mark.parametrize("workers", [0, 2])  # validated inline, and in a pool of two processes
def test_bad_input_is_refused_counted_and_harmless(gateway_factory, zenoh_client, workers):
    gw = gateway_factory(max_body_bytes=64 * 1024, max_batch_lists=5, validation_workers=workers)
    seen = Collector()
    sub = zenoh_client.declare_subscriber(keys.cloud_vehicles_all(), seen)
    time.sleep(0.5)
    for case_id, key, site, body, ctype, status, reason in BAD_CASES:
        before = metric(gw, "msight_gateway_rejected_total", reason=reason)
        r = post(gw, site, body, key, ctype)
        assert r.status_code == status, (case_id, r.text)
        assert "detail" in r.json(), case_id
        # Only the clock's 422 says the list itself is fine (an uplink keeps it and retries).
        assert r.headers.get("X-MSight-Reason") == ("clock_skew" if reason == "clock_skew" else None), case_id
        assert metric(gw, "msight_gateway_rejected_total", reason=reason) == before + 1, case_id
    assert httpx.get(f"{gw.url}/healthz").status_code == 200
    time.sleep(0.3)
    assert seen.count() == 0  # nothing refused reached the fan-out
    ok = post(gw, SITE_A, GOOD, EDGE_KEY_A)  # and the gateway still works
    assert ok.status_code == 200 and ok.json()["accepted"] == 1
    assert wait_for(lambda: seen.count() == 1)
    sub.undeclare()


def test_batch_is_fanned_out_once_and_resend_is_idempotent(gateway, zenoh_client):
    seen = Collector()
    sub = zenoh_client.declare_subscriber(keys.cloud_vehicles(SITE_A), seen)
    time.sleep(0.5)  # let the declaration reach the router
    lists = [make_list(SITE_A, seq) for seq in range(100, 110)]
    first = post(gateway, SITE_A, ndjson(lists), EDGE_KEY_A)
    assert first.status_code == 200, first.text
    assert first.json()["accepted"] == 10 and first.json()["duplicate"] == 0
    # A resend after a "network failure", overlapping the first batch by half, as JSON this time.
    again = lists[5:] + [make_list(SITE_A, 110)]
    body = json.dumps({"lists": [json.loads(vl.to_wire()) for vl in again]}).encode()
    second = post(gateway, SITE_A, body, EDGE_KEY_A, "application/json")
    assert second.status_code == 200, second.text
    assert (second.json()["accepted"], second.json()["duplicate"]) == (1, 5)
    assert [r["status"] for r in second.json()["results"]] == ["duplicate"] * 5 + ["accepted"]
    assert wait_for(lambda: seen.count() == 11), seen.count()
    time.sleep(0.3)
    got = [VehicleList.from_wire(p) for p in seen.payloads]
    assert [vl.seq for vl in got] == list(range(100, 111))
    assert got[0] == lists[0]  # the fan-out carries the list unchanged
    assert set(seen.keys) == {keys.cloud_vehicles(SITE_A)}
    # Same seq, another capture time: the edge restarted and reused its numbers. Stored, not refused.
    reused = make_list(SITE_A, 100, t_ns=time.time_ns() + 10**9)
    again = post(gateway, SITE_A, ndjson([reused]), EDGE_KEY_A)
    assert (again.json()["accepted"], again.json()["duplicate"]) == (1, 0)
    assert wait_for(lambda: seen.count() == 12)
    assert VehicleList.from_wire(seen.payloads[-1]) == reused
    assert post(gateway, SITE_A, ndjson([reused]), EDGE_KEY_A).json()["duplicate"] == 1  # and its resend is a duplicate
    assert metric(gateway, "msight_gateway_lists_total", site=SITE_A, outcome="seq_reused") == 1.0
    sub.undeclare()


def test_websocket_ingest_acks_in_order_and_survives_bad_messages(gateway, zenoh_client):
    seen = Collector()
    sub = zenoh_client.declare_subscriber(keys.cloud_vehicles(SITE_A), seen)
    time.sleep(0.5)
    with ws_connect(f"ws://127.0.0.1:{gateway.port}/v1/ingest", additional_headers={"X-API-Key": EDGE_KEY_A}) as ws:
        acks = []
        sent = {seq: make_list(SITE_A, seq) for seq in (1, 2, 3)}
        for seq in (1, 2, 2, 3):
            ws.send(sent[seq].to_wire().decode())
            acks.append(json.loads(ws.recv(timeout=5)))
        assert [(a["seq"], a["status"]) for a in acks] == [
            (1, "accepted"),
            (2, "accepted"),
            (2, "duplicate"),
            (3, "accepted"),
        ]
        ws.send("{broken")
        bad = json.loads(ws.recv(timeout=5))
        assert bad["status"] == "error" and bad["code"] == 422
        ws.send(make_list(SITE_B, 9).to_wire())  # another site's list on site A's key
        other = json.loads(ws.recv(timeout=5))
        assert other["status"] == "error" and other["code"] == 403
        ws.send(make_list(SITE_A, 8, t_ns=time.time_ns() + 3600 * 10**9).to_wire())  # the edge clock an hour ahead
        skewed = json.loads(ws.recv(timeout=5))
        assert skewed["code"] == 422 and skewed["reason"] == "clock_skew" and "reason" not in bad
        ws.send(make_list(SITE_A, 4).to_wire())  # still open and working
        assert json.loads(ws.recv(timeout=5))["status"] == "accepted"
    assert wait_for(lambda: seen.count() == 4)
    assert [VehicleList.from_wire(p).seq for p in seen.payloads] == [1, 2, 3, 4]
    sub.undeclare()


@pytest.mark.parametrize(("key", "status"), [(None, 401), ("nope", 401), (READER_KEY, 403)])
def test_websocket_ingest_refuses_bad_keys_at_handshake(gateway, key, status):
    headers = {} if key is None else {"X-API-Key": key}
    with pytest.raises(InvalidStatus) as info:
        ws_connect(f"ws://127.0.0.1:{gateway.port}/v1/ingest", additional_headers=headers, open_timeout=5)
    assert info.value.response.status_code == status
    assert httpx.get(f"{gateway.url}/healthz").status_code == 200


def test_websocket_oversized_message_closes_1009_only_that_socket(gateway_factory):
    gw = gateway_factory(max_ws_message_bytes=16 * 1024)
    url = f"ws://127.0.0.1:{gw.port}/v1/ingest"
    with ws_connect(url, additional_headers={"X-API-Key": EDGE_KEY_A}) as good, \
         ws_connect(url, additional_headers={"X-API-Key": EDGE_KEY_A}, max_size=None) as bad:  # fmt: skip
        bad.send(make_list(SITE_A, 1, n_objects=100).to_wire())  # ~40 KiB
        with pytest.raises(ConnectionClosedError):
            bad.recv(timeout=5)
        assert bad.close_code == 1009
        good.send(make_list(SITE_A, 2).to_wire())
        assert json.loads(good.recv(timeout=5))["status"] == "accepted"


def test_openapi_docs_health_and_metrics(gateway):
    spec = httpx.get(f"{gateway.url}/openapi.json").json()
    assert {"/v1/sites/{site}/vehicle-lists", "/v1/stream", "/healthz", "/metrics"} <= set(spec["paths"])
    body = spec["paths"]["/v1/sites/{site}/vehicle-lists"]["post"]["requestBody"]["content"]
    assert set(body) == {"application/x-ndjson", "application/json"}
    assert "VehicleList" in spec["components"]["schemas"] and "IngestBatch" in spec["components"]["schemas"]
    assert httpx.get(f"{gateway.url}/docs").status_code == 200
    cfg = gateway.service.workdir / "cloud-gateway.yaml"  # the Docker HEALTHCHECK command
    import subprocess
    import sys
    from pathlib import Path

    health = subprocess.run(
        [str(Path(sys.executable).parent / "msight-cloud-gateway"), "--config", str(cfg), "--healthcheck"], timeout=30
    )
    assert health.returncode == 0
    assert httpx.get(f"{gateway.url}/healthz").json() == {"ready": True, "storage_up": True}
    post(gateway, SITE_A, ndjson([make_list(SITE_A, 7)]), EDGE_KEY_A)
    assert metric(gateway, "msight_gateway_lists_total", outcome="accepted", site=SITE_A) == 1.0


def test_websocket_a_failed_store_is_an_error_ack_and_the_socket_goes_on(gateway, zenoh_client, tmp_path):
    """The spool cannot open a segment (its folder gone, as on a full disk): the list is acked as a
    500 error, like the HTTP route's 500, and its resend on the same socket is stored once. (The
    ack writer died on the exception: no ack ever came, and the reader hung on its full queue.)"""
    import shutil

    seen = Collector()
    sub = zenoh_client.declare_subscriber(keys.cloud_vehicles(SITE_A), seen)
    time.sleep(0.5)
    open_dir = tmp_path / "spool" / "open"
    shutil.rmtree(open_dir)
    with ws_connect(f"ws://127.0.0.1:{gateway.port}/v1/ingest", additional_headers={"X-API-Key": EDGE_KEY_A}) as ws:
        vl = make_list(SITE_A, 1)
        ws.send(vl.to_wire())
        failed = json.loads(ws.recv(timeout=5))
        assert (failed["seq"], failed["status"], failed["code"]) == (1, "error", 500)
        assert post(gateway, SITE_A, ndjson([vl]), EDGE_KEY_A).status_code == 500  # the same on HTTP
        open_dir.mkdir()  # space again: the resend is stored
        ws.send(vl.to_wire())
        assert json.loads(ws.recv(timeout=5)) == {"seq": 1, "status": "accepted"}
        ws.send(vl.to_wire())
        assert json.loads(ws.recv(timeout=5)) == {"seq": 1, "status": "duplicate"}
    assert wait_for(lambda: seen.count() == 1)
    time.sleep(0.3)
    assert seen.count() == 1
    sub.undeclare()


def validation_workers_of(gw) -> list[int]:
    """The PIDs of the gateway's validation worker processes (its children)."""
    pid = gw.service.proc.pid
    return [int(c) for task in Path(f"/proc/{pid}/task").iterdir() for c in (task / "children").read_text().split()]


@contextlib.contextmanager
def paused(pid: int) -> Iterator[None]:
    """The process is stopped (SIGSTOP) inside the block and continued (SIGCONT) at its end."""
    os.kill(pid, signal.SIGSTOP)
    try:
        yield
    finally:
        os.kill(pid, signal.SIGCONT)


def test_websocket_oversized_message_closes_only_after_the_acks_before_it(gateway_factory):
    """Lists received before an oversized message are stored: their acks go out before the 1009
    close (the close went out at once, ahead of the acks of lists still being validated). The
    message is just over the limit: far over it (uvicorn's ws_max_size, 1 KiB more), the
    WebSocket layer closes the socket itself before the route sees the message."""
    limit = 16 * 1024
    gw = gateway_factory(max_ws_message_bytes=limit, validation_workers=1)
    (worker,) = validation_workers_of(gw)
    url = f"ws://127.0.0.1:{gw.port}/v1/ingest"
    with ws_connect(url, additional_headers={"X-API-Key": EDGE_KEY_A}, max_size=None) as ws:
        with paused(worker):  # list 1 is still being validated when the oversized message comes
            ws.send(make_list(SITE_A, 1).to_wire())
            ws.send(make_list(SITE_A, 2, n_objects=0).to_wire().ljust(limit + 512))
            time.sleep(0.5)
        assert json.loads(ws.recv(timeout=5)) == {"seq": 1, "status": "accepted"}
        with pytest.raises(ConnectionClosedError):
            ws.recv(timeout=5)
        assert ws.close_code == 1009


def test_websocket_closed_mid_pipeline_is_counted_closed_even_when_its_acks_time_out(gateway_factory):
    """The client leaves while its list is still being validated, longer than the 5 s the handler
    waits for its acks: the connection gauge still goes back to 0 (the timeout escaped the
    handler, skipping the decrement) and the gateway goes on."""
    gw = gateway_factory(validation_workers=1)
    (worker,) = validation_workers_of(gw)
    with paused(worker):
        with ws_connect(f"ws://127.0.0.1:{gw.port}/v1/ingest", additional_headers={"X-API-Key": EDGE_KEY_A}) as ws:
            ws.send(make_list(SITE_A, 1).to_wire())
            assert wait_for(lambda: metric(gw, "msight_gateway_ingest_ws_connections") == 1.0)
        assert wait_for(lambda: metric(gw, "msight_gateway_ingest_ws_connections") == 0.0, timeout_s=15.0)
    # Not acked, so not stored: the edge resends it, and it is accepted as new.
    assert post(gw, SITE_A, ndjson([make_list(SITE_A, 1)]), EDGE_KEY_A).json()["accepted"] == 1


def test_batch_media_type_is_case_insensitive_and_a_compressed_body_is_415(gateway):
    """Media types are case-insensitive (RFC 9110): ``Application/X-NDJSON`` was read as a JSON
    batch and refused as malformed (422), which tells an uplink to drop good lists; so was a
    gzip body, which is now a 415 that stores nothing and says what to change."""
    import gzip

    body = ndjson([make_list(SITE_A, 1), make_list(SITE_A, 2)])
    r = post(gateway, SITE_A, body, EDGE_KEY_A, "Application/X-NDJSON; charset=UTF-8")
    assert r.status_code == 200 and r.json()["accepted"] == 2, r.text
    before = metric(gateway, "msight_gateway_rejected_total", reason="unsupported_encoding")
    zipped = httpx.post(f"{gateway.url}/v1/sites/{SITE_A}/vehicle-lists", content=gzip.compress(body), timeout=10,
                        headers={"X-API-Key": EDGE_KEY_A, "Content-Type": NDJSON["Content-Type"],
                                 "Content-Encoding": "gzip"})  # fmt: skip
    assert zipped.status_code == 415 and "uncompressed" in zipped.json()["detail"], zipped.text
    assert metric(gateway, "msight_gateway_rejected_total", reason="unsupported_encoding") == before + 1


def test_a_client_that_never_finishes_its_headers_is_cut_off(gateway_factory):
    """Slowloris: uvicorn has no timeout for a request's headers, so a client that sends part of
    a request line (no key needed) held its connection, a file descriptor, for ever."""
    import socket

    gw = gateway_factory(header_timeout_s=1.0)
    with socket.create_connection(("127.0.0.1", gw.port), timeout=10) as fresh, \
         socket.create_connection(("127.0.0.1", gw.port), timeout=10) as reused:  # fmt: skip
        fresh.sendall(b"POST /v1/sites/site-a/vehicle-lists HTTP/1.1\r\nHost: x\r\n")
        reused.sendall(b"GET /healthz HTTP/1.1\r\nHost: x\r\n\r\n")
        answer = b""
        while not answer.endswith(b"}"):  # the whole response: headers and body may come apart
            answer += reused.recv(4096)
        assert answer.startswith(b"HTTP/1.1 200")
        reused.sendall(b"GET /hea")  # a keep-alive connection stalling in its next request
        t0 = time.monotonic()
        assert fresh.recv(4096) == b""
        assert reused.recv(4096) == b""
        assert time.monotonic() - t0 < 5.0
    assert httpx.get(f"{gw.url}/healthz").status_code == 200


def test_a_batch_body_that_stalls_is_refused_408(gateway_factory):
    """An edge that sent its headers and then stalled mid-body held its request for ever."""
    import socket

    gw = gateway_factory(body_timeout_s=1.0)
    head = (f"POST /v1/sites/{SITE_A}/vehicle-lists HTTP/1.1\r\nHost: x\r\nX-API-Key: {EDGE_KEY_A}\r\n"
            f"Content-Type: application/x-ndjson\r\nContent-Length: {len(GOOD)}\r\n\r\n").encode()  # fmt: skip
    with socket.create_connection(("127.0.0.1", gw.port), timeout=10) as sock:
        sock.sendall(head + GOOD[:10])
        t0 = time.monotonic()
        assert sock.recv(4096).startswith(b"HTTP/1.1 408")
        assert time.monotonic() - t0 < 5.0
    assert metric(gw, "msight_gateway_rejected_total", reason="body_timeout") == 1.0


def test_a_request_whose_headers_are_in_outlives_the_header_timeout(gateway_factory):
    """The header timer stops once the headers are complete (uvicorn's ``on_headers_complete``):
    a body that trickles in for longer than ``header_timeout_s`` is still taken. Had a uvicorn
    release renamed that hook, every request (and every open stream) would be cut after it."""
    import socket

    gw = gateway_factory(header_timeout_s=1.0)
    head = (f"POST /v1/sites/{SITE_A}/vehicle-lists HTTP/1.1\r\nHost: x\r\nX-API-Key: {EDGE_KEY_A}\r\n"
            f"Content-Type: application/x-ndjson\r\nContent-Length: {len(GOOD)}\r\n\r\n").encode()  # fmt: skip
    with socket.create_connection(("127.0.0.1", gw.port), timeout=10) as sock:
        sock.sendall(head)
        for k in range(5):  # the body over 2.5 s, 2.5 header timeouts
            time.sleep(0.5)
            sock.sendall(GOOD[k * len(GOOD) // 5 : (k + 1) * len(GOOD) // 5])
        answer = sock.recv(65536)
    assert answer.startswith(b"HTTP/1.1 200"), answer[:200]
