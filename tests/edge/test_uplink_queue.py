"""The uplink's disk queue and sender against a small in-test gateway: segment rotation, restarts,
a torn write on a full disk, a corrupt cursor, and a gateway that refuses the edge's clock."""

from __future__ import annotations

import errno
import json
import os
import threading
import time
from collections.abc import Iterator
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import pytest

from msight_edge_perception.uplink import DiskQueue, Uplink, UplinkSettings, wait_drained

SITE = "site-a"


def item(i: int) -> bytes:
    return b'{"n":%d}' % i


def drain(q: DiskQueue, max_lines: int = 100) -> list[bytes]:
    got: list[bytes] = []
    while batch := q.peek(max_lines=max_lines, max_bytes=10**6):
        got.extend(batch)
        q.commit(batch)
    return got


def open_queue(root: Path, segment_max_lines: int = 3) -> DiskQueue:
    return DiskQueue(root, max_bytes=10**6, segment_max_lines=segment_max_lines)


# --- segment rotation ---------------------------------------------------------------------------
@pytest.mark.parametrize("restart", [False, True])
def test_a_caught_up_reader_follows_the_queue_into_a_new_segment(tmp_path, restart):
    q = open_queue(tmp_path)
    for i in range(3):
        q.put(item(i))
    assert drain(q) == [item(0), item(1), item(2)]  # read to the end of the full tail
    q.put(item(3))  # starts the next segment
    if restart:
        q.close()
        q = open_queue(tmp_path)
    assert drain(q) == [item(3)]
    assert q.pending_bytes() == 0
    assert len(list(tmp_path.glob("q-*.jsonl"))) == 1  # the read segment is gone
    q.close()


def test_a_live_stream_crosses_many_segments_and_restarts_in_order(tmp_path):
    q = open_queue(tmp_path)
    got: list[bytes] = []
    for i in range(40):
        q.put(item(i))
        got.extend(drain(q))  # the sender keeps up: one list at a time
        if i % 7 == 6:
            q.close()
            q = open_queue(tmp_path)
    assert got == [item(i) for i in range(40)]
    q.close()


# --- the sender against a small gateway -----------------------------------------------------------
class FakeGateway:
    """Answers the first ``refusals`` POSTs with (status, headers), then 200, storing each list's n."""

    def __init__(self, refusals: list[tuple[int, dict[str, str]]] | None = None) -> None:
        self.received: list[int] = []
        self.requests = 0
        self.refusals = list(refusals or [])
        self.lock = threading.Lock()
        gw = self

        class Handler(BaseHTTPRequestHandler):
            protocol_version = "HTTP/1.1"

            def do_POST(self) -> None:  # noqa: N802 - http.server's name
                lines = self.rfile.read(int(self.headers["Content-Length"])).splitlines()
                with gw.lock:
                    gw.requests += 1
                    status, headers = gw.refusals.pop(0) if gw.refusals else (200, {})
                    if status == 200:
                        gw.received += [json.loads(x)["n"] for x in lines]
                out = json.dumps({"accepted": len(lines), "duplicate": 0} if status == 200 else {"detail": "no"})
                self.send_response(status)
                for k, v in headers.items():
                    self.send_header(k, v)
                self.send_header("Content-Length", str(len(out)))
                self.end_headers()
                self.wfile.write(out.encode())

            def log_message(self, *args) -> None:  # quiet
                pass

        self.server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.server.daemon_threads = True
        threading.Thread(target=self.server.serve_forever, daemon=True).start()

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.server.server_port}"

    def close(self) -> None:
        self.server.shutdown()
        self.server.server_close()


@pytest.fixture
def fake_gateway() -> Iterator[FakeGateway]:
    gw = FakeGateway()
    try:
        yield gw
    finally:
        gw.close()


def start_uplink(url: str, spool: Path, **extra) -> Uplink:
    settings = UplinkSettings(url=url, api_key="k", spool_dir=spool, retry_initial_s=0.05, retry_max_s=0.2, **extra)
    up = Uplink(settings, site=SITE)
    up.start()
    return up


def test_live_lists_arrive_in_order_across_segments_and_a_restart(fake_gateway, tmp_path):
    spool = tmp_path / "edge-spool"
    up = start_uplink(fake_gateway.url, spool, segment_max_lists=5)
    try:
        for i in range(12):
            up.submit_raw(item(i))
            assert wait_drained(up, 3), f"stalled after list {i}"
    finally:
        up.close()
    up = start_uplink(fake_gateway.url, spool, segment_max_lists=5)
    try:
        for i in range(12, 18):
            up.submit_raw(item(i))
            assert wait_drained(up, 3), f"stalled after list {i}"
    finally:
        up.close()
    assert fake_gateway.received == list(range(18))


def send_through(gw: FakeGateway, spool: Path, n: int) -> Uplink:
    """Lists 0..n-1 through a fresh uplink until its queue is empty; the closed uplink (for its stats)."""
    up = start_uplink(gw.url, spool)
    try:
        for i in range(n):
            up.submit_raw(item(i))
        assert wait_drained(up, 10)
    finally:
        up.close()
        gw.close()
    return up


def test_a_clock_skew_refusal_keeps_every_list_and_retries(tmp_path, caplog):
    skew = (422, {"X-MSight-Reason": "clock_skew"})
    gw = FakeGateway(refusals=[skew] * 3)
    up = send_through(gw, tmp_path / "edge-spool", 5)
    assert gw.received == list(range(5))  # nothing dropped, in order
    assert up.stats.dropped_invalid == 0 and up.stats.send_failures == 3
    assert any("clock" in r.getMessage() and r.levelname == "ERROR" for r in caplog.records)


def test_a_422_for_a_bad_list_still_drops_that_list_alone(tmp_path):
    gw = FakeGateway(refusals=[(422, {"X-MSight-Reason": "invalid"})] * 2)  # the batch, then list 0 alone
    up = send_through(gw, tmp_path / "edge-spool", 3)
    assert up.stats.dropped_invalid == 1
    assert gw.received[-2:] == [1, 2]


# --- disk full ------------------------------------------------------------------------------------
def test_a_failed_write_is_cut_back_and_the_next_put_is_whole(tmp_path, monkeypatch):
    q = open_queue(tmp_path, segment_max_lines=1000)
    q.put(item(0))
    real_write = os.write
    calls = 0

    def full_disk(fd: int, data) -> int:  # noqa: ANN001 - os.write's signature
        nonlocal calls
        calls += 1
        if calls == 1:
            return real_write(fd, bytes(data[:3]))  # a partial write, then the disk is full
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "write", full_disk)
    with pytest.raises(OSError):
        q.put(item(1))
    monkeypatch.setattr(os, "write", real_write)
    q.put(item(2))
    segment = next(tmp_path.glob("q-*.jsonl"))
    assert segment.read_bytes() == item(0) + b"\n" + item(2) + b"\n"
    assert q.pending_bytes() == segment.stat().st_size
    assert drain(q) == [item(0), item(2)]
    q.close()


# --- a corrupt cursor -----------------------------------------------------------------------------
@pytest.mark.parametrize("offset", [-5, 3, 10**6], ids=["negative", "mid-line", "past-the-end"])
def test_a_corrupt_cursor_offset_resends_from_the_oldest_segment(tmp_path, offset):
    q = open_queue(tmp_path, segment_max_lines=1000)
    for i in range(3):
        q.put(item(i))
    q.commit(q.peek(max_lines=2, max_bytes=10**6))
    q.close()
    (tmp_path / "cursor.json").write_text(json.dumps({"segment": 0, "offset": offset}))
    q = open_queue(tmp_path, segment_max_lines=1000)
    assert drain(q) == [item(0), item(1), item(2)]  # whole lines, none lost
    q.close()


def test_a_sender_error_outside_the_network_is_counted_and_the_sender_goes_on(fake_gateway, tmp_path):
    """A key with a character HTTP headers cannot carry raised UnicodeEncodeError in the sender
    thread, which ended it silently: lists piled up on disk, no failure was ever counted."""
    spool = tmp_path / "edge-spool"
    settings = UplinkSettings(url=fake_gateway.url, api_key="edge-key-ключ-0123456789", spool_dir=spool,
                              retry_initial_s=0.05, retry_max_s=0.1)  # fmt: skip
    up = Uplink(settings, site=SITE)
    up.start()
    try:
        up.submit_raw(item(0))
        deadline = time.monotonic() + 5
        while up.stats.send_failures < 2 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert up._thread.is_alive(), "the sender thread died"
        assert up.stats.send_failures >= 2, "each failed try is counted"
    finally:
        up.close()
    assert drain(open_queue(spool)) == [item(0)], "the unsent list stays queued for the next start"
