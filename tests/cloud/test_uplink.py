"""The edge's store-and-forward uplink against a real gateway that is down, then up, then restarted."""

from __future__ import annotations

import json
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import pytest
from cloudkit import EDGE_KEY_A, SITE_A, Collector, make_list

from msight_cli.ports import free_ports
from msight_edge_perception.uplink import DiskQueue, QueueClosed, Uplink, UplinkSettings, wait_drained
from msight_shared import keys
from msight_shared.contracts import VehicleList
from tests.support import wait_for


def uplink_for(port: int, spool, **extra) -> Uplink:
    settings = UplinkSettings(url=f"http://127.0.0.1:{port}", api_key=EDGE_KEY_A, spool_dir=spool,
                              retry_initial_s=0.1, retry_max_s=0.5, **extra)  # fmt: skip
    up = Uplink(settings, site=SITE_A)
    up.start()
    return up


def subscribe(session) -> Collector:
    seen = Collector()
    session.declare_subscriber(keys.cloud_vehicles(SITE_A), seen)
    time.sleep(0.5)
    return seen


def seqs(seen: Collector) -> list[int]:
    with seen.lock:
        return [VehicleList.from_wire(p).seq for p in seen.payloads]


def test_queues_while_gateway_is_down_then_delivers_in_order(gateway_factory, zenoh_client, tmp_path):
    (port,) = free_ports(1)
    seen = subscribe(zenoh_client)
    up = uplink_for(port, tmp_path / "edge-spool", batch_max_lists=16)
    try:
        for s in range(60):
            up.submit(make_list(SITE_A, s))
        time.sleep(0.5)
        assert not up.stats.connected and up.stats.send_failures > 0
        assert up.queue.pending_bytes() > 60 * 10_000  # on disk, nothing lost
        gateway_factory(port=port)
        for s in range(60, 80):
            up.submit(make_list(SITE_A, s))
        assert wait_drained(up, 20)
        assert wait_for(lambda: len(seqs(seen)) == 80)
        assert seqs(seen) == list(range(80))  # in order, each once
        assert up.stats.accepted == 80 and up.stats.dropped_overflow == 0
    finally:
        up.close()


def test_edge_restart_resumes_from_the_disk_queue(gateway_factory, zenoh_client, tmp_path):
    (port,) = free_ports(1)
    spool = tmp_path / "edge-spool"
    first = uplink_for(port, spool)
    for s in range(25):
        first.submit(make_list(SITE_A, s))
    first.close()  # the edge process stops with everything unsent
    seen = subscribe(zenoh_client)
    gw = gateway_factory(port=port)
    second = uplink_for(port, spool)
    try:
        second.submit(make_list(SITE_A, 25))
        assert wait_drained(second, 20)
        assert wait_for(lambda: len(seqs(seen)) == 26)
        assert seqs(seen) == list(range(26))
        # The gateway restarts mid-stream: lists queue, then flow again; still each once, in order.
        gw.stop()
        for s in range(26, 40):
            second.submit(make_list(SITE_A, s))
        time.sleep(0.5)
        gateway_factory(port=port, spool=tmp_path / "spool")
        assert wait_drained(second, 20)
        assert wait_for(lambda: len(seqs(seen)) == 40)
        assert seqs(seen) == list(range(40))
    finally:
        second.close()


def test_the_queue_is_bounded_and_drops_the_oldest(gateway_factory, zenoh_client, tmp_path):
    (port,) = free_ports(1)
    one = len(make_list(SITE_A, 0).to_wire()) + 1
    up = uplink_for(port, tmp_path / "edge-spool", max_queue_bytes=max(64 * 1024, 30 * one), segment_max_lists=10)
    try:
        for s in range(100):
            up.submit(make_list(SITE_A, s))
        assert up.queue.pending_bytes() <= max(64 * 1024, 30 * one)
        dropped = up.stats.dropped_overflow
        assert dropped > 0 and dropped % 10 == 0  # whole segments, oldest first
        seen = subscribe(zenoh_client)
        gateway_factory(port=port)
        assert wait_drained(up, 20)
        assert wait_for(lambda: len(seqs(seen)) == 100 - dropped)
        assert seqs(seen) == list(range(dropped, 100))  # the newest survive, in order
    finally:
        up.close()


def test_a_list_the_gateway_refuses_is_dropped_alone(gateway, zenoh_client, tmp_path):
    seen = subscribe(zenoh_client)
    up = uplink_for(gateway.port, tmp_path / "edge-spool")
    try:
        up.submit(make_list(SITE_A, 1))
        up.submit_raw(make_list(SITE_A, 2).to_wire().replace(b'"lat_deg":42.3', b'"lat_deg":420.3'))
        up.submit(make_list(SITE_A, 3))
        assert wait_drained(up, 20)
        assert wait_for(lambda: len(seqs(seen)) == 2)
        assert seqs(seen) == [1, 3] and up.stats.dropped_invalid == 1
    finally:
        up.close()


def test_wrong_key_keeps_everything_queued(gateway, tmp_path):
    settings = UplinkSettings(
        url=gateway.url, api_key="not-the-key", spool_dir=tmp_path / "q", retry_initial_s=0.1, retry_max_s=0.2
    )
    up = Uplink(settings, site=SITE_A)
    up.start()
    try:
        up.submit(make_list(SITE_A, 1))
        time.sleep(1.0)
        assert not up.drained() and up.stats.send_failures >= 1 and up.stats.accepted == 0
    finally:
        up.close()


def test_disk_queue_cuts_a_torn_line_and_keeps_its_cursor(tmp_path):
    q = DiskQueue(tmp_path, max_bytes=10**6, segment_max_lines=3)
    for i in range(5):
        q.put(b'{"n":%d}' % i)
    batch = q.peek(max_lines=2, max_bytes=10**6)
    q.commit(batch)
    q.close()
    tail = sorted(tmp_path.glob("q-*.jsonl"))[-1]
    with open(tail, "ab") as fh:
        fh.write(b'{"n":5, "torn')  # a crash mid-write
    q2 = DiskQueue(tmp_path, max_bytes=10**6, segment_max_lines=3)
    got = []
    while batch := q2.peek(max_lines=10, max_bytes=10**6):
        got.extend(batch)
        q2.commit(batch)
    assert got == [b'{"n":2}', b'{"n":3}', b'{"n":4}']
    q2.close()


@pytest.mark.parametrize("line", [b"a\nb", b"x\n"])
def test_disk_queue_refuses_multi_line_items(tmp_path, line):
    q = DiskQueue(tmp_path, max_bytes=10**6, segment_max_lines=3)
    with pytest.raises(ValueError):
        q.put(line)
    q.close()


class _JsonGateway(BaseHTTPRequestHandler):
    """A stand-in gateway's handler: ``reply`` answers JSON; no request log on stderr."""

    def reply(self, status: int, body: bytes) -> None:
        self.send_response(status)
        self.send_header("Content-Type", "application/json")
        self.send_header("Content-Length", str(len(body)))
        self.end_headers()
        self.wfile.write(body)

    def log_message(self, *args) -> None:  # quiet
        pass


def test_close_during_a_hanging_post_leaves_the_queue_to_the_sender(tmp_path):
    """close() returns after its timeout while a POST hangs; the queue is not closed under the
    sender, which consumes what the gateway then acknowledges and closes the queue on its way out."""
    received: list[bytes] = []
    arrived, answer = threading.Event(), threading.Event()

    class SlowGateway(_JsonGateway):
        def do_POST(self) -> None:  # noqa: N802 - http.server's name
            body = self.rfile.read(int(self.headers["Content-Length"]))
            received.append(body)
            arrived.set()
            answer.wait(10)
            out = json.dumps({"accepted": body.count(b"\n"), "duplicate": 0, "results": []}).encode()
            self.reply(200, out)

    server = ThreadingHTTPServer(("127.0.0.1", 0), SlowGateway)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    spool = tmp_path / "edge-spool"
    try:
        up = uplink_for(server.server_port, spool, timeout_s=10.0)
        for s in range(5):
            up.submit(make_list(SITE_A, s, n_objects=1))
        assert arrived.wait(5)
        t0 = time.monotonic()
        up.close(timeout_s=0.3)
        assert time.monotonic() - t0 < 2.0
        assert not up.queue.closed  # still the sender's: it is inside the POST
        answer.set()
        assert wait_for(lambda: up.queue.closed, 5.0)
        with pytest.raises(QueueClosed):
            up.queue.put(b"{}")
        up.close()  # idempotent
        acked = received[0].count(b"\n")
        assert 1 <= acked <= 5
        rest = DiskQueue(spool, max_bytes=10**8, segment_max_lines=1000)
        lines = rest.peek(max_lines=100, max_bytes=10**8)
        rest.close()
        assert [VehicleList.from_wire(x).seq for x in lines] == list(range(acked, 5))  # nothing lost, none twice
    finally:
        answer.set()
        server.shutdown()
        server.server_close()


def test_a_smaller_batch_after_413_is_sent_at_once_not_after_a_backoff(tmp_path):
    """A 413 for a batch means "send fewer", not "the gateway is down": the halved batch goes out
    at once. (It waited the doubled retry backoff, so each halving stalled the uplink longer,
    here 10 s, up to ``retry_max_s``.)"""
    sizes: list[int] = []

    class SmallGateway(_JsonGateway):
        def do_POST(self) -> None:  # noqa: N802 - http.server's name
            body = self.rfile.read(int(self.headers["Content-Length"]))
            n = body.count(b"\n")
            sizes.append(n)
            status, out = (413, b'{"detail":"too many"}') if n > 1 else (200, json.dumps(
                {"accepted": n, "duplicate": 0, "results": []}).encode())  # fmt: skip
            self.reply(status, out)

    server = ThreadingHTTPServer(("127.0.0.1", 0), SmallGateway)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    settings = UplinkSettings(url=f"http://127.0.0.1:{server.server_port}", api_key=EDGE_KEY_A,
                              spool_dir=tmp_path / "q", retry_initial_s=5.0, retry_max_s=10.0)  # fmt: skip
    up = Uplink(settings, site=SITE_A)
    try:
        for s in range(4):
            up.submit(make_list(SITE_A, s, n_objects=1))
        up.start()
        assert wait_drained(up, 4.0), f"batch sizes sent: {sizes}"
        assert up.stats.accepted == 4 and up.stats.dropped_too_large == 0
        assert sizes[:3] == [4, 2, 1]
    finally:
        up.close()
        server.shutdown()
        server.server_close()
