"""The isolated storage link: the gateway alone uploads spooled segments to its raw bucket.

Two threads, so that a storage outage never stalls closing segments or the event loop:
``spool-maint`` closes finished minutes and fsyncs open segments; ``s3-uploader`` PUTs ready
segments in name order and deletes each only after S3 answered 200. A segment whose PUT fails waits
its own capped exponential backoff while the others go on; when two segments in a row fail, storage
itself is taken as down and the loop waits, so an outage costs two PUTs per backoff, not one per
segment. The spool grows on disk meanwhile and drains in full when storage returns; a segment that
never uploads stays spooled (and retried), it never blocks the rest. Object keys come from segment
names, so a retried PUT overwrites itself.
"""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from msight_cloud_gateway.metrics import Metrics
from msight_cloud_gateway.settings import S3Settings, Settings
from msight_cloud_gateway.spool import SegmentName, Spool

log = logging.getLogger(__name__)

# Two different segments failing in a row: storage is down, not one segment bad.
DOWN_AFTER_FAILURES = 2


@dataclass
class _Retry:
    backoff_s: float
    not_before_mono: float
    attempts: int = 1


def make_s3_client(s3: S3Settings) -> Any:
    """A boto3 client with the gateway's own credentials; short timeouts, our own retry loop."""
    import boto3
    from botocore.config import Config

    return boto3.client(
        "s3",
        endpoint_url=s3.endpoint,
        aws_access_key_id=s3.access_key.get_secret_value(),
        aws_secret_access_key=s3.secret_key.get_secret_value(),
        region_name=s3.region,
        config=Config(
            s3={"addressing_style": "path"},
            connect_timeout=s3.connect_timeout_s,
            read_timeout=s3.read_timeout_s,
            retries={"max_attempts": 1, "mode": "standard"},
        ),
    )


class StorageLink:
    """Owns the maintenance and upload threads; ``start`` / ``stop`` from the app lifespan."""

    def __init__(self, *, settings: Settings, spool: Spool, metrics: Metrics, client: Any) -> None:
        self._settings = settings
        self._spool = spool
        self._metrics = metrics
        self._client = client
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self.up = True

    def start(self) -> None:
        for target, name in ((self._maintain, "spool-maint"), (self._upload_loop, "s3-uploader")):
            thread = threading.Thread(target=target, name=name, daemon=True)
            thread.start()
            self._threads.append(thread)

    def stop(self, *, flush_s: float) -> None:
        """Close every open segment and try, for at most ``flush_s``, to upload what is ready."""
        self._stop.set()
        self._spool.ready_event.set()
        for thread in self._threads:
            thread.join(timeout=1.0)
        self._spool.close_all()
        deadline = time.monotonic() + flush_s
        # An upload still in flight, or storage known down: leave everything spooled for next time.
        busy = any(t.is_alive() for t in self._threads) or not self.up
        failures = 0
        for path in [] if busy else self._spool.ready_segments():
            if time.monotonic() >= deadline or failures >= DOWN_AFTER_FAILURES:
                break
            failures = 0 if self._upload_one(path) else failures + 1
        pending, size = self._spool.pending()
        if pending:
            log.warning("storage: %d segments (%d B) stay spooled for the next start", pending, size)

    # --- threads ----------------------------------------------------------------------------
    def _maintain(self) -> None:
        s = self._settings
        last_fsync = time.monotonic()
        last_prune = 0.0
        while not self._stop.wait(0.25):
            try:
                self._spool.close_due(now_ns=time.time_ns(), grace_s=s.segment_grace_s, idle_s=s.segment_idle_s)
                now = time.monotonic()
                if now - last_fsync >= s.fsync_interval_s:
                    self._spool.fsync_open()
                    last_fsync = now
                if now - last_prune >= 60.0:
                    self._spool.prune_done(max_age_s=s.dedup_retention_s)
                    last_prune = now
                segments, size = self._spool.pending()
                self._metrics.spool_segments.set(segments)
                self._metrics.spool_bytes.set(size)
            except OSError as exc:  # disk full or gone: keep trying, say so
                self._metrics.spool_errors.inc()
                log.error("spool maintenance failed: %s", exc)

    def _upload_loop(self) -> None:
        retries: dict[Path, _Retry] = {}
        while not self._stop.is_set():
            self._upload_pass(retries)
            now = time.monotonic()
            wait_s = min((r.not_before_mono - now for r in retries.values()), default=1.0)
            wait_s = min(max(wait_s, 0.0), 1.0) if self.up else max(wait_s, 0.0)
            if self.up:  # a closed segment wakes it; while storage is down only the backoff does
                self._spool.ready_event.wait(timeout=wait_s)
                self._spool.ready_event.clear()
            elif self._stop.wait(wait_s):
                return

    def _upload_pass(self, retries: dict[Path, _Retry]) -> None:
        """Try each ready segment that is not waiting out its backoff, in name order."""
        ready = self._spool.ready_segments()
        for gone in retries.keys() - set(ready):
            del retries[gone]
        failures = 0
        for path in ready:
            if self._stop.is_set() or failures >= DOWN_AFTER_FAILURES:
                return
            retry = retries.get(path)
            if retry is not None and retry.not_before_mono > time.monotonic():
                continue
            if self._upload_one(path):
                failures = 0
                retries.pop(path, None)
                continue
            failures += 1
            if retry is None:
                b = self._settings.upload_retry_initial_s
                retries[path] = _Retry(b, time.monotonic() + b)
            else:
                retry.backoff_s = min(retry.backoff_s * 2.0, self._settings.upload_retry_max_s)
                retry.not_before_mono = time.monotonic() + retry.backoff_s
                retry.attempts += 1
                if retry.attempts % 10 == 0:  # one bad segment must not go unnoticed, nor flood the log
                    log.error("storage: %s still not uploaded after %d tries; kept spooled", path.name, retry.attempts)

    def _upload_one(self, path: Path) -> bool:
        """PUT one segment; True once it is in storage and removed from the spool."""
        from botocore.exceptions import BotoCoreError, ClientError

        key = SegmentName.parse(path.stem).object_key(self._settings.s3.prefix)  # ready_segments: named ones
        try:
            body = path.read_bytes()
            self._client.put_object(
                Bucket=self._settings.s3.bucket, Key=key, Body=body, ContentType="application/x-ndjson"
            )
        except (BotoCoreError, ClientError, OSError) as exc:
            self._metrics.s3_uploads.labels(result="error").inc()
            if self.up:
                log.error("storage: upload of %s failed (%s); spooling and retrying", key, exc)
            self.up = False
            self._metrics.storage_up.set(0)
            return False
        try:
            self._spool.mark_uploaded(path)
        except OSError as exc:  # stored, but still in the spool: the retry re-PUTs the same key
            self._metrics.spool_errors.inc()
            log.error("storage: %s uploaded but not removed from the spool: %s", key, exc)
            return False
        self._metrics.s3_uploads.labels(result="ok").inc()
        self._metrics.s3_uploaded_bytes.inc(len(body))
        if not self.up:
            log.info("storage: back up; draining the spool")
        self.up = True
        self._metrics.storage_up.set(1)
        return True
