"""The archiver: one advanced subscriber on the fan-out, a journal worker, a writer, Parquet to S3.

The journal worker never waits on storage: a storage that hangs (not just one that refuses)
stalls only the writer thread, while every list received keeps going into the journal on disk.

Recovery (choice: zenoh advanced pub/sub, plus the journal). The gateway's advanced publishers
cache ``fanout_cache_samples`` lists per site (1000 = 400 s at 2.5 Hz); this subscriber asks for
that history when it starts (and when a publisher appears later) and subscribes to heartbeats to
recover gaps while running. What comes back twice (already in a journal) is dropped on
(site, seq, capture time). So a restart loses nothing published meanwhile as long as the gateway's cache
covers the downtime: 60 s at 2.5 Hz is 150 lists per site.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from collections import OrderedDict
from dataclasses import dataclass
from typing import Any

from pydantic import ValidationError

from msight_archiver.settings import Settings
from msight_archiver.store import HourStore
from msight_archiver.trajectories import to_parquet_bytes
from msight_shared import keys
from msight_shared.contracts import VehicleList

log = logging.getLogger(__name__)


@dataclass
class Stats:
    received: int = 0
    archived: int = 0
    duplicate: int = 0
    invalid: int = 0
    overflow: int = 0
    objects_written: int = 0
    write_failures: int = 0
    journal_failures: int = 0


class SeenWindow:
    """Lists already archived, by (seq, capture time), the last ``capacity`` per site.

    The capture time is part of the key because an edge that restarts reuses sequence numbers;
    a real resend (history replay, recovery) repeats both.
    """

    def __init__(self, capacity: int) -> None:
        self.capacity = capacity
        self._sites: dict[str, OrderedDict[tuple[int, int], None]] = {}

    def seen(self, site: str, seq: int, capture_time_ns: int) -> bool:
        return (seq, capture_time_ns) in self._sites.get(site, ())

    def add(self, site: str, seq: int, capture_time_ns: int) -> None:
        window = self._sites.setdefault(site, OrderedDict())
        window[(seq, capture_time_ns)] = None
        if len(window) > self.capacity:
            window.popitem(last=False)


def make_s3_client(settings: Settings) -> Any:
    import boto3
    from botocore.config import Config

    s3 = settings.s3
    return boto3.client(
        "s3",
        endpoint_url=s3.endpoint,
        aws_access_key_id=s3.access_key.get_secret_value(),
        aws_secret_access_key=s3.secret_key.get_secret_value(),
        region_name=s3.region,
        config=Config(s3={"addressing_style": "path"}, connect_timeout=2, read_timeout=30, retries={"max_attempts": 2}),
    )


class Archiver:
    def __init__(self, settings: Settings, *, s3: Any) -> None:
        self.settings = settings
        self.stats = Stats()
        self._s3 = s3
        self._queue: queue.Queue[bytes] = queue.Queue(maxsize=settings.queue_max)
        self._stop = threading.Event()
        self._seen = SeenWindow(settings.dedup_window_lists)
        self.store = HourStore(settings.spool_dir, writer=settings.writer_id)
        for site, seq, capture_ns in self.store.recover():
            self._seen.add(site, seq, capture_ns)
        # Guards the store: the worker adds to hours while the writer snapshots and evicts them.
        self._lock = threading.Lock()
        self._worker = threading.Thread(target=self._run, name="archiver-journal", daemon=True)
        self._writer = threading.Thread(target=self._write_loop, name="archiver-writer", daemon=True)
        self._subscriber: Any = None

    # --- zenoh side -------------------------------------------------------------------------
    def subscribe(self, session: Any) -> None:
        import zenoh.ext as zext

        self._worker.start()
        self._writer.start()
        self._subscriber = zext.declare_advanced_subscriber(
            session,
            keys.cloud_vehicles_all(),
            self._on_sample,
            history=zext.HistoryConfig(detect_late_publishers=True, max_samples=self.settings.history_max_samples),
            recovery=zext.RecoveryConfig(heartbeat=True),
        )

    def _on_sample(self, sample: Any) -> None:
        """zenoh thread: hand the bytes over; parsing happens on the worker."""
        try:
            self._queue.put_nowait(sample.payload.to_bytes())
        except queue.Full:
            self.stats.overflow += 1

    # --- worker -----------------------------------------------------------------------------
    def _run(self) -> None:
        """Journal worker: parse, deduplicate, journal; ends once stopped and drained."""
        last_report = last_prune = 0.0
        while True:
            try:
                payload = self._queue.get(timeout=0.1)
            except queue.Empty:
                if self._stop.is_set():
                    break
                payload = None
            if payload is not None:
                try:
                    with self._lock:
                        self._handle(payload)
                except OSError as exc:  # the journal's disk: count it, keep the service up
                    self.stats.journal_failures += 1
                    log.error("journal write failed, list not archived: %s", exc)
            now = time.monotonic()
            if now - last_prune >= 600.0:
                try:
                    with self._lock:
                        self.store.prune(retention_s=self.settings.journal_retention_h * 3600.0)
                except OSError as exc:  # the worker must outlive its housekeeping
                    log.error("pruning the journal failed: %s", exc)
                last_prune = now
            if now - last_report >= 60.0:
                log.info("archiver stats: %s", self.stats)
                last_report = now

    def _write_loop(self) -> None:
        """Writer: every ``flush_interval_s`` write out the hours that changed; once more at the end."""
        while not self._stop.wait(self.settings.flush_interval_s):
            self._flush_logged()
        self._worker.join()  # the lists still queued at the stop go into the last write-out
        self._flush_logged()

    def _flush_logged(self) -> None:
        try:
            self.flush()
        except OSError as exc:  # fsync or moving a journal failed: retried next time
            log.error("flush failed: %s", exc)

    def _handle(self, payload: bytes) -> None:
        self.stats.received += 1
        try:
            vl = VehicleList.from_wire(payload)
        except ValidationError as exc:
            self.stats.invalid += 1
            log.warning("dropped an invalid list from the fan-out: %s", exc.errors()[0]["msg"])
            return
        if self._seen.seen(vl.site_id, vl.seq, vl.capture_time_ns):
            self.stats.duplicate += 1
            return
        self.store.add(vl, payload if b"\n" not in payload else vl.to_wire())
        self._seen.add(vl.site_id, vl.seq, vl.capture_time_ns)
        self.stats.archived += 1

    def flush(self) -> None:
        """Rewrite every hour that changed; an hour that fails stays dirty and is retried."""
        from botocore.exceptions import BotoCoreError, ClientError

        with self._lock:  # a snapshot of each changed hour; storage is then talked to unlocked
            self.store.fsync()
            todo = [(h, h.object_key(self.settings.s3.prefix), h.buffer.table()) for h in self.store.dirty()]
            for h, _, _ in todo:
                h.dirty, h.writing = False, True
        for h, key, table in todo:
            try:
                body = to_parquet_bytes(table, row_group_rows=self.settings.row_group_rows)
                self._s3.put_object(Bucket=self.settings.s3.bucket, Key=key, Body=body,
                                    ContentType="application/vnd.apache.parquet")  # fmt: skip
            except (BotoCoreError, ClientError) as exc:
                self.stats.write_failures += 1
                log.error("writing %s failed (%s); will retry", key, exc)
                with self._lock:
                    h.dirty = True
                continue
            finally:
                h.writing = False
            self.stats.objects_written += 1
            log.debug("wrote %s (%d points)", key, table.num_rows)
        with self._lock:
            self.store.evict_closed(now_ns=time.time_ns(), grace_s=self.settings.hour_grace_s)

    def close(self, timeout_s: float = 4.0) -> None:
        """Stop receiving, journal what was received, write it out (for at most ``timeout_s``)."""
        if self._subscriber is not None:
            try:
                self._subscriber.undeclare()
            except Exception as exc:  # noqa: BLE001 - zenoh's ZError
                log.debug("undeclare: %s", exc)
        self._stop.set()
        deadline = time.monotonic() + timeout_s
        for thread in (self._worker, self._writer):
            if thread.is_alive():
                thread.join(timeout=max(0.0, deadline - time.monotonic()))
        if self._worker.is_alive() or self._writer.is_alive():  # storage hangs: leave it, the journal has it
            log.warning("storage did not answer within %.0f s; the journal keeps what was not written", timeout_s)
            with self._lock:
                self.store.fsync()
            return
        self.store.close()
