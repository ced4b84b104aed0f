"""Store-and-forward uplink from an edge device to the cloud gateway.

``Uplink.submit(vehicle_list)`` never blocks on the network: it appends the list to a bounded
on-disk queue and returns. One sender thread posts the queue head, oldest first, as NDJSON
batches to ``POST /v1/sites/<site>/vehicle-lists`` and advances the queue only after the gateway
answered 200, so lists reach the cloud in order, and a list whose ack was lost is resent (the
gateway is idempotent on (site, seq) with the capture time: a resend is stored once).

While the gateway is unreachable the queue grows on disk up to ``max_queue_bytes``; past that
the OLDEST segment is dropped (counted in ``stats.dropped_overflow``): live traffic is worth more
than a backlog. A restart of the edge process resumes from the persisted cursor.

Responses: 200 advance; 401/403 keep everything and retry slowly (a key problem an operator must
fix); 413 halve the batch, and drop a single list that is still too large; 422 with
``X-MSight-Reason: clock_skew`` (the edge's clock runs ahead) keep everything and retry slowly,
like 401/403; any other 422 isolate the bad list by sending one at a time, and drop it;
409/5xx/connection errors retry with capped exponential backoff. A corrupt cursor (unreadable, or an offset not at a list of its segment) resends
from the oldest segment kept. Standard library only (http.client), so the edge needs no HTTP client.
"""

from __future__ import annotations

import http.client
import json
import logging
import os
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated
from urllib.parse import urlsplit

from pydantic import BaseModel, ConfigDict, Field, SecretStr

from msight_shared.appends import append_whole
from msight_shared.contracts import VehicleList, is_identifier

log = logging.getLogger(__name__)


class UplinkSettings(BaseModel):
    """The ``gateway:`` block of edge-perception.yaml (``url``, ``api_key``, ``spool_dir`` by msight up)."""

    model_config = ConfigDict(extra="forbid")
    url: str = Field(pattern=r"^https?://[^/]+")
    api_key: SecretStr
    spool_dir: Path
    # Bound of the on-disk queue. At 2.5 Hz and ~12 KB per list, 512 MiB is about 5 hours of outage.
    max_queue_bytes: Annotated[int, Field(ge=64 * 1024)] = 512 * 2**20
    segment_max_lists: Annotated[int, Field(ge=1)] = 1000  # the unit dropped on overflow
    # Catch-up batches: bigger batches drain a backlog faster but each retry resends more.
    batch_max_lists: Annotated[int, Field(ge=1, le=10_000)] = 200
    batch_max_bytes: Annotated[int, Field(ge=1024)] = 4 * 2**20
    timeout_s: Annotated[float, Field(gt=0.0, le=120.0)] = 10.0
    retry_initial_s: Annotated[float, Field(gt=0.0)] = 0.5
    retry_max_s: Annotated[float, Field(gt=0.0)] = 30.0


@dataclass
class UplinkStats:
    submitted: int = 0
    accepted: int = 0
    duplicate: int = 0
    dropped_overflow: int = 0
    dropped_invalid: int = 0
    dropped_too_large: int = 0
    send_failures: int = 0
    connected: bool = False


class DiskQueue:
    """A FIFO of byte lines in segment files ``q-<n>.jsonl`` with a persisted read cursor.

    Thread-safe: one producer (``put``) and one consumer (``peek`` + ``commit``).
    """

    def __init__(self, root: Path, *, max_bytes: int, segment_max_lines: int) -> None:
        self.root = root
        self.max_bytes = max_bytes
        self.segment_max_lines = segment_max_lines
        root.mkdir(parents=True, exist_ok=True)
        self._lock = threading.Lock()
        self._cursor_path = root / "cursor.json"
        self._segments = sorted(int(p.stem[2:]) for p in root.glob("q-*.jsonl"))
        self._sizes = {n: self._path(n).stat().st_size for n in self._segments}
        self._head, self._offset = self._load_cursor()
        self._peeked: tuple[int, int] | None = None
        if not self._segments:
            self._segments = [self._head]
            self._sizes[self._head] = 0
        self._repair_tail()
        self._check_cursor()
        self._skip_read_segments()  # stopped at the end of a segment that is no longer the tail
        self._tail_lines = self._count_lines(self._segments[-1])
        self._fd = os.open(self._path(self._segments[-1]), os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o640)

    def _path(self, n: int) -> Path:
        return self.root / f"q-{n:012d}.jsonl"

    def _load_cursor(self) -> tuple[int, int]:
        try:
            doc = json.loads(self._cursor_path.read_text())
            head, offset = int(doc["segment"]), int(doc["offset"])
        except (OSError, ValueError, KeyError, TypeError) as exc:  # unreadable: like a bad offset (_check_cursor)
            if self._cursor_path.exists():
                log.error("uplink: unreadable queue cursor (%s); resending from the oldest", exc)
            head, offset = (self._segments[0] if self._segments else 0), 0
        if self._segments and head not in self._sizes:  # its segment is gone: start at the oldest left
            head, offset = self._segments[0], 0
        for n in [n for n in self._segments if n < head]:  # consumed but not yet deleted
            self._path(n).unlink(missing_ok=True)
            self._segments.remove(n)
            del self._sizes[n]
        return head, offset

    def _check_cursor(self) -> None:
        """A cursor offset outside its segment or not at a line start (a corrupt cursor.json)
        restarts from the oldest segment: resending is harmless (the gateway is idempotent),
        skipping or tearing a list is not."""
        size = self._sizes[self._head]
        ok = 0 <= self._offset <= size
        if ok and self._offset > 0:
            with open(self._path(self._head), "rb") as fh:
                fh.seek(self._offset - 1)
                ok = fh.read(1) == b"\n"
        if not ok:
            log.error("uplink: queue cursor offset %d not at a list in segment %d (%d B); resending from the oldest",
                      self._offset, self._head, size)  # fmt: skip
            self._head, self._offset = self._segments[0], 0

    def _repair_tail(self) -> None:
        """Cut a torn last line (the producer crashed mid-write)."""
        tail = self._path(self._segments[-1])
        if not tail.exists():
            tail.touch()
            return
        raw = tail.read_bytes()
        end = raw.rfind(b"\n") + 1
        if end != len(raw):
            with open(tail, "r+b") as fh:
                fh.truncate(end)
            self._sizes[self._segments[-1]] = end

    def _count_lines(self, n: int) -> int:
        try:
            return self._path(n).read_bytes().count(b"\n")
        except FileNotFoundError:
            return 0

    def _save_cursor(self) -> None:
        tmp = self._cursor_path.with_suffix(".tmp")
        tmp.write_text(json.dumps({"segment": self._head, "offset": self._offset}))
        os.replace(tmp, self._cursor_path)

    def put(self, line: bytes) -> int:
        """Append one line; returns how many older lines were dropped to stay within the bound.

        On a failed write (disk full) the segment is cut back to its size before the write and
        the ``OSError`` raised: the list is not queued, the queue stays as it was."""
        if b"\n" in line:
            raise ValueError("a queued item must be a single line")
        data = line + b"\n"
        with self._lock:
            self._check_open()
            if self._tail_lines >= self.segment_max_lines:
                n = self._segments[-1] + 1
                # Open first: if that fails, the old descriptor stays valid and nothing changed.
                fd = os.open(self._path(n), os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o640)
                os.close(self._fd)
                self._fd = fd
                self._segments.append(n)
                self._sizes[n] = 0
                self._tail_lines = 0
            size = self._sizes[self._segments[-1]]
            append_whole(self._fd, data, size)  # a torn line would be glued to the next list
            self._sizes[self._segments[-1]] = size + len(data)
            self._tail_lines += 1
            return self._enforce_bound()

    def _enforce_bound(self) -> int:
        dropped = 0
        while sum(self._sizes.values()) > self.max_bytes and len(self._segments) > 1:
            n = self._segments.pop(0)
            raw = self._path(n).read_bytes()
            start = self._offset if n == self._head else 0
            dropped += raw[start:].count(b"\n")
            self._path(n).unlink(missing_ok=True)
            del self._sizes[n]
            if n == self._head:
                self._head, self._offset = self._segments[0], 0
                self._save_cursor()
        return dropped

    def peek(self, *, max_lines: int, max_bytes: int) -> list[bytes]:
        """Up to ``max_lines`` lines from the head (at least one if any), without consuming them."""
        with self._lock:
            self._check_open()
            if self._skip_read_segments():
                self._save_cursor()
            if self._head not in self._sizes or self._offset >= self._sizes[self._head]:
                return []
            self._peeked = (self._head, self._offset)
            with open(self._path(self._head), "rb") as fh:
                fh.seek(self._offset)
                chunk = fh.read(min(max_bytes, self._sizes[self._head] - self._offset))
        lines: list[bytes] = []
        start = 0
        while len(lines) < max_lines:
            end = chunk.find(b"\n", start)
            if end < 0:
                break
            lines.append(chunk[start:end])
            start = end + 1
        if not lines and chunk:  # one line longer than max_bytes: hand it out alone
            with self._lock, open(self._path(self._head), "rb") as fh:
                fh.seek(self._offset)
                lines = [fh.readline().rstrip(b"\n")]
        return lines

    def commit(self, lines: list[bytes]) -> None:
        """Consume ``lines`` (as returned by ``peek``); deletes a fully read segment."""
        with self._lock:
            self._check_open()
            if self._peeked != (self._head, self._offset):
                return  # the segment was dropped for space meanwhile: those lines are gone anyway
            self._peeked = None
            self._offset += sum(len(x) + 1 for x in lines)
            self._skip_read_segments()
            self._save_cursor()

    def _skip_read_segments(self) -> bool:
        """Delete fully read segments before the tail and move the head on; True if it moved.

        The tail stays the head even when read to its end, as ``put`` may still append to it;
        once ``put`` starts a new tail, the next ``peek`` moves on from here."""
        moved = False
        while self._head != self._segments[-1] and self._offset >= self._sizes.get(self._head, 0):
            self._path(self._head).unlink(missing_ok=True)
            self._sizes.pop(self._head, None)
            self._segments.pop(0)
            self._head, self._offset = self._segments[0], 0
            moved = True
        return moved

    def pending_bytes(self) -> int:
        with self._lock:
            return sum(self._sizes.values()) - self._offset

    @property
    def closed(self) -> bool:
        return self._fd < 0

    def _check_open(self) -> None:
        # After close the descriptor number may belong to another file: never write through it.
        if self._fd < 0:
            raise QueueClosed("the uplink queue is closed")

    def close(self) -> None:
        """Flush and close; idempotent. Later ``put`` calls raise ``QueueClosed``."""
        with self._lock:
            if self._fd < 0:
                return
            os.fsync(self._fd)
            os.close(self._fd)
            self._fd = -1
            self._save_cursor()


class QueueClosed(OSError):
    """The queue was closed (the uplink is shutting down)."""


class Uplink:
    """Sends one site's lists to the gateway with store-and-forward. ``start`` once, ``close`` at exit."""

    def __init__(self, settings: UplinkSettings, *, site: str) -> None:
        if not is_identifier(site):
            raise ValueError(f"invalid site id {site!r}")
        self.settings = settings
        self.site = site
        self.stats = UplinkStats()
        self.queue = DiskQueue(settings.spool_dir, max_bytes=settings.max_queue_bytes,
                               segment_max_lines=settings.segment_max_lists)  # fmt: skip
        parts = urlsplit(settings.url)
        self._https = parts.scheme == "https"
        self._host = parts.hostname or "127.0.0.1"
        self._port = parts.port or (443 if self._https else 80)
        self._path = f"{parts.path.rstrip('/')}/v1/sites/{site}/vehicle-lists"
        self._conn: http.client.HTTPConnection | None = None
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="uplink", daemon=True)
        self._batch_cap = settings.batch_max_lists
        # close() and the sender thread: whichever finishes last releases the queue and the
        # connection, so a sender still inside a slow POST never finds them closed under it.
        self._release_lock = threading.Lock()
        self._closing = False
        self._sender_done = False
        self._released = False

    # --- producer side ----------------------------------------------------------------------
    def start(self) -> None:
        self._thread.start()

    def submit(self, vehicle_list: VehicleList) -> None:
        """Queue one list of this site (disk append only; never waits for the network)."""
        if vehicle_list.site_id != self.site:
            raise ValueError(f"list of site {vehicle_list.site_id!r} on the uplink of {self.site!r}")
        self.submit_raw(vehicle_list.to_wire())

    def submit_raw(self, line: bytes) -> None:
        """Queue pre-serialised wire bytes (one VehicleList JSON, no newline)."""
        self.stats.submitted += 1
        dropped = self.queue.put(line)
        if dropped:
            self.stats.dropped_overflow += dropped
            log.warning("uplink: queue over %d B, dropped the %d oldest lists", self.settings.max_queue_bytes, dropped)
        self._wake.set()

    def close(self, timeout_s: float = 3.0) -> None:
        """Stop the sender (what is unsent stays queued on disk for the next start).

        Waits up to ``timeout_s`` for the sender; one still blocked in a POST (at most the HTTP
        ``timeout_s``) closes the queue itself when it returns."""
        self._stop.set()
        self._wake.set()
        if self._thread.is_alive():
            self._thread.join(timeout=timeout_s)
        with self._release_lock:
            self._closing = True
            if self._thread.ident is not None and not self._sender_done:
                log.warning("uplink: sender still busy after %.1f s; it closes the queue when it returns", timeout_s)
                return
        self._release()

    def _release(self) -> None:
        with self._release_lock:
            if self._released:
                return
            self._released = True
        self.queue.close()
        self._reset_connection()

    def drained(self) -> bool:
        return self.queue.pending_bytes() == 0

    # --- sender thread ----------------------------------------------------------------------
    def _run(self) -> None:
        try:
            self._loop()
        finally:
            with self._release_lock:
                self._sender_done = True
                release = self._closing
            if release:
                self._release()

    def _loop(self) -> None:
        backoff = self.settings.retry_initial_s
        while not self._stop.is_set():
            try:
                batch = self.queue.peek(max_lines=self._batch_cap, max_bytes=self.settings.batch_max_bytes)
            except OSError as exc:  # the queue's disk: keep trying, never die silently
                log.error("uplink: cannot read the queue: %s", exc)
                self._stop.wait(self.settings.retry_max_s)
                continue
            if not batch:
                self._wake.wait(timeout=0.5)
                self._wake.clear()
                continue
            try:
                delay = self._send(batch)
            except OSError as exc:  # committing a dropped list failed: it is retried, harmlessly
                log.error("uplink: cannot advance the queue: %s", exc)
                delay = self.settings.retry_initial_s
            except Exception:  # anything else (a key headers cannot carry): counted, retried slowly, never fatal
                log.exception("uplink: sending failed")
                self._reset_connection()
                self.stats.send_failures += 1
                delay = self.settings.retry_max_s
            if delay is None:
                backoff = self.settings.retry_initial_s
                continue
            if delay == 0.0:  # fewer lists at once (413, 422): now, the gateway is not failing
                continue
            backoff = max(delay, min(backoff * 2.0, self.settings.retry_max_s))
            self._stop.wait(backoff)

    def _send(self, batch: list[bytes]) -> float | None:
        """POST one batch; None when the queue advanced, else a suggested wait before retrying."""
        try:
            status, reason, body = self._post(b"\n".join(batch) + b"\n")
        except (OSError, http.client.HTTPException) as exc:
            self._reset_connection()
            self.stats.send_failures += 1
            if self.stats.connected:
                log.warning("uplink: gateway unreachable (%s); queueing on disk", exc)
            self.stats.connected = False
            return self.settings.retry_initial_s
        self.stats.connected = True
        if status == 200:
            self._count(body)
            try:
                self.queue.commit(batch)
            except OSError as exc:  # acked but not consumed: the resend is a duplicate, harmless
                log.error("uplink: cannot advance the queue: %s", exc)
                return self.settings.retry_initial_s
            self._batch_cap = min(self.settings.batch_max_lists, self._batch_cap * 2)
            return None
        if status == 422 and reason == "clock_skew":
            # Our clock runs ahead, not the lists are bad: they pass once the clock is fixed.
            self.stats.send_failures += 1
            log.error("uplink: gateway refused the capture times as in the future: check the edge clock (NTP)")
            return self.settings.retry_max_s
        if status == 413 and len(batch) > 1:
            self._batch_cap = max(1, len(batch) // 2)
            return 0.0
        if status in (413, 422) and len(batch) == 1:
            if status == 413:
                self.stats.dropped_too_large += 1
            else:
                self.stats.dropped_invalid += 1
            log.error("uplink: gateway refused a list with %d (%s); dropped", status, body[:200])
            self.queue.commit(batch)
            return None
        if status == 422:  # one bad list spoils the batch: find it by sending one at a time
            self._batch_cap = 1
            return 0.0
        self.stats.send_failures += 1
        if status in (401, 403):
            log.error("uplink: gateway refused the key for site %s (%d): check gateway.api_key", self.site, status)
            return self.settings.retry_max_s
        log.warning("uplink: gateway answered %d; retrying", status)
        return self.settings.retry_initial_s

    def _count(self, body: bytes) -> None:
        try:
            doc = json.loads(body)
            self.stats.accepted += int(doc.get("accepted", 0))
            self.stats.duplicate += int(doc.get("duplicate", 0))
        except (ValueError, TypeError, AttributeError):
            log.warning("uplink: unreadable 200 answer from the gateway")

    def _post(self, body: bytes) -> tuple[int, str, bytes]:
        """(status, the gateway's ``X-MSight-Reason`` or "", body)."""
        if self._conn is None:
            cls = http.client.HTTPSConnection if self._https else http.client.HTTPConnection
            self._conn = cls(self._host, self._port, timeout=self.settings.timeout_s)
        headers = {
            "Content-Type": "application/x-ndjson",
            "X-API-Key": self.settings.api_key.get_secret_value(),
            "Content-Length": str(len(body)),
        }
        self._conn.request("POST", self._path, body=body, headers=headers)
        response = self._conn.getresponse()
        data = response.read()
        reason = response.getheader("X-MSight-Reason", "")
        if response.will_close:
            self._reset_connection()
        return response.status, reason, data

    def _reset_connection(self) -> None:
        if self._conn is not None:
            self._conn.close()
            self._conn = None


def wait_drained(uplink: Uplink, timeout_s: float) -> bool:
    """Block until the queue is empty or ``timeout_s`` passed (for shutdown and tests)."""
    deadline = time.monotonic() + timeout_s
    while not uplink.drained():
        if time.monotonic() >= deadline:
            return False
        time.sleep(0.05)
    return True
