"""The durable local spool behind the storage link: every accepted list is on disk before it is acked.

Layout under ``root``::

    open/<stem>.jsonl        segment being appended (one line = one VehicleList, canonical JSON)
    ready/<stem>.jsonl       closed segment waiting for upload
    ready/<stem>.idx         its index: little-endian int64 pairs (seq, capture_time_ns)
    done/<stem>.idx          index of an uploaded segment, kept ``dedup_retention_s`` for idempotency

``stem`` is ``<site>.<YYYYMMDDTHHMM>.<boot>.<part>``: one segment per site and capture minute
(more parts if lists for that minute come late, after a restart, or past ``max_segment_bytes``).
The object key is derived from the stem, so re-uploading a segment after an ambiguous failure
overwrites the same object with the same bytes: nothing is doubled. ``boot`` is unique per
gateway start, so parts of two runs never overwrite each other.

Writes use unbuffered ``os.write`` (a gateway crash loses nothing it acked); ``fsync`` runs every
``fsync_interval_s`` and at close, which bounds what a power loss can take.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import re
import threading
import time
from array import array
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

from msight_shared.appends import TornAppend, append_whole

log = logging.getLogger(__name__)

MINUTE_NS = 60_000_000_000
_STEM = re.compile(r"([A-Za-z0-9_-]+)\.(\d{8}T\d{4})\.([A-Za-z0-9_-]+)\.(\d+)")


def minute_of(time_ns: int) -> int:
    """Minutes since the Unix epoch (UTC) of a timestamp in ns."""
    return time_ns // MINUTE_NS


def minute_label(minute: int) -> str:
    return datetime.fromtimestamp(minute * 60, tz=UTC).strftime("%Y%m%dT%H%M")


@dataclass(frozen=True)
class SegmentName:
    site: str
    minute_label: str  # YYYYMMDDTHHMM, UTC
    boot: str
    part: int

    @property
    def stem(self) -> str:
        return f"{self.site}.{self.minute_label}.{self.boot}.{self.part:05d}"

    @classmethod
    def parse(cls, stem: str) -> SegmentName:
        """The name of a segment stem; ``ValueError`` for any other file name."""
        match = _STEM.fullmatch(stem)
        if match is None:
            raise ValueError(f"{stem!r} is not a segment name (<site>.<YYYYMMDDTHHMM>.<boot>.<part>)")
        site, minute, boot, part = match.groups()
        return cls(site, minute, boot, int(part))

    def object_key(self, prefix: str) -> str:
        """``<prefix>/site=<site>/date=YYYY-MM-DD/hour=HH/<stem>.jsonl`` (hive-style partitions)."""
        m = self.minute_label
        head = f"{prefix}/" if prefix else ""
        return f"{head}site={self.site}/date={m[0:4]}-{m[4:6]}-{m[6:8]}/hour={m[9:11]}/{self.stem}.jsonl"


@dataclass
class _OpenSegment:
    name: SegmentName
    minute: int
    path: Path
    fd: int
    size_bytes: int = 0
    lines: int = 0
    last_write_mono: float = field(default_factory=time.monotonic)
    index: array = field(default_factory=lambda: array("q"))


def _write_index(path: Path, index: array) -> None:
    tmp = path.with_suffix(".idx.tmp")
    with open(tmp, "wb") as fh:
        index.tofile(fh)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def read_index(path: Path) -> list[tuple[int, int]]:
    """(seq, capture_time_ns) pairs of one segment index; ``ValueError`` if it is not whole pairs."""
    raw = path.read_bytes()
    if len(raw) % 16:
        raise ValueError(f"{path.name}: {len(raw)} B is not a whole number of (seq, capture_time_ns) pairs")
    data = array("q")
    data.frombytes(raw)
    return list(zip(data[0::2], data[1::2], strict=True))


def _index_from_lines(path: Path) -> array:
    """Rebuild an index by reading a segment; a torn last line (crash mid-write) is cut off."""
    raw = path.read_bytes()
    end = raw.rfind(b"\n") + 1
    if end != len(raw):
        log.warning("spool: cutting a torn last line (%d bytes) from %s", len(raw) - end, path.name)
        with open(path, "r+b") as fh:
            fh.truncate(end)
    index = array("q")
    for line in raw[:end].splitlines():
        try:
            doc = json.loads(line)
            index.extend((int(doc["seq"]), int(doc["capture_time_ns"])))
        except (ValueError, KeyError, TypeError) as exc:
            log.error("spool: unreadable line in %s (%s); kept in the object, not indexed", path.name, exc)
    return index


class Spool:
    """Segments on disk. ``append`` is called from the event loop; the rest from worker threads."""

    def __init__(self, root: Path, *, boot: str, max_segment_bytes: int, max_open: int) -> None:
        self.root = root
        self.boot = boot
        self.max_segment_bytes = max_segment_bytes
        self.max_open = max_open
        self.open_dir, self.ready_dir, self.done_dir = root / "open", root / "ready", root / "done"
        for d in (self.open_dir, self.ready_dir, self.done_dir):
            d.mkdir(parents=True, exist_ok=True)
        self._lock = threading.Lock()
        self._open: dict[tuple[str, int], _OpenSegment] = {}
        # Segments taken out of ``_open`` and being closed outside the lock (fsync, index, rename):
        # id -> bytes. ``pending`` counts them, else it read 0 while one was on its way to ready/.
        self._closing: dict[int, int] = {}
        self._parts: dict[tuple[str, int], int] = {}
        self.ready_event = threading.Event()
        self._strays: set[Path] = set()  # files in ready/ that are no segment, logged once each

    # --- start-up -------------------------------------------------------------------------
    def recover(self) -> list[tuple[str, int, int]]:
        """Close segments left open by a previous run; return every indexed (site, seq, capture_ns).

        Entries come oldest first (uploaded segments by mtime, then pending ones), so that feeding
        them to a bounded window keeps the newest. A pending segment's corrupt index is rebuilt
        from its lines. An uploaded one's corrupt index is skipped (logged): its lists are in
        storage, but a resend of one of them within ``dedup_retention_s`` is stored a second time.
        Files whose name is no segment name are left alone (logged); ``*.idx.tmp`` left by a crash
        in the middle of writing an index are removed.
        """
        for folder in (self.ready_dir, self.done_dir):
            for tmp in folder.glob("*.idx.tmp"):
                tmp.unlink()
                log.info("spool: removed %s, left by a crash while writing it", tmp.name)
        for path in sorted(self._segments(self.open_dir, "*.jsonl")):
            index = _index_from_lines(path)
            _write_index(self.ready_dir / f"{path.stem}.idx", index)
            os.replace(path, self.ready_dir / path.name)
            log.info("spool: recovered open segment %s (%d lists)", path.name, len(index) // 2)
        for path in self.ready_segments():
            idx = self.ready_dir / f"{path.stem}.idx"
            done = self.done_dir / f"{path.stem}.idx"
            if done.exists() and not idx.exists():  # uploaded, crashed before deleting: re-upload
                os.replace(done, idx)
            elif not idx.exists():
                _write_index(idx, _index_from_lines(path))
        for stray in self._segments(self.ready_dir, "*.idx"):
            if not (self.ready_dir / f"{stray.stem}.jsonl").exists():
                os.replace(stray, self.done_dir / stray.name)
        entries: list[tuple[str, int, int]] = []
        for folder in (self.done_dir, self.ready_dir):
            for idx in sorted(self._segments(folder, "*.idx"), key=lambda p: p.stat().st_mtime):
                site = SegmentName.parse(idx.stem).site
                entries.extend((site, seq, cap) for seq, cap in self._recover_index(idx))
        if self.ready_segments():
            self.ready_event.set()
        return entries

    def _recover_index(self, idx: Path) -> list[tuple[int, int]]:
        try:
            pairs = read_index(idx)
        except ValueError as exc:
            segment = self.ready_dir / f"{idx.stem}.jsonl"
            if idx.parent != self.ready_dir:
                log.error("spool: corrupt index skipped (%s); resends of its lists are stored again", exc)
                return []
            log.error("spool: corrupt index (%s); rebuilding it from %s", exc, segment.name)
            _write_index(idx, _index_from_lines(segment))
            pairs = read_index(idx)
        if not pairs and idx.parent == self.ready_dir:  # 0 B: a crash before its data reached the disk
            index = _index_from_lines(self.ready_dir / f"{idx.stem}.jsonl")
            if index:
                log.error("spool: empty index of %s.jsonl; rebuilt from its lines", idx.stem)
                _write_index(idx, index)
                pairs = read_index(idx)
        return pairs

    def _segments(self, folder: Path, pattern: str) -> list[Path]:
        """The files of ``folder`` that match ``pattern`` and are named like a segment."""
        found = []
        for path in folder.glob(pattern):
            try:
                SegmentName.parse(path.stem)
            except ValueError:
                if path not in self._strays:
                    self._strays.add(path)
                    log.warning("spool: %s is not a segment; left alone, not uploaded", path)
                continue
            found.append(path)
        return found

    # --- hot path ---------------------------------------------------------------------------
    def append(self, site: str, capture_time_ns: int, seq: int, payload: bytes) -> None:
        """Append one canonical list; returns once the bytes are in the OS (crash-safe)."""
        minute = minute_of(capture_time_ns)
        line = payload + b"\n"
        finished: list[_OpenSegment] = []
        try:
            with self._lock:
                seg = self._open.get((site, minute))
                if seg is None:
                    if len(self._open) >= self.max_open:
                        oldest = min(self._open.values(), key=lambda s: s.last_write_mono)
                        finished.append(self._take((oldest.name.site, oldest.minute)))
                    seg = self._new_segment(site, minute)
                self._write_line(seg, line)
                seg.size_bytes += len(line)
                seg.lines += 1
                seg.index.append(seq)
                seg.index.append(capture_time_ns)
                seg.last_write_mono = time.monotonic()
                if seg.size_bytes >= self.max_segment_bytes:
                    finished.append(self._take((site, minute)))
        finally:  # a segment evicted before a failed write is still closed, not leaked
            for done in finished:
                self._close_taken(done)

    def _write_line(self, seg: _OpenSegment, line: bytes) -> None:
        """Write the whole line or nothing: the resend of a failed list must not stick to its torn bytes."""
        try:
            append_whole(seg.fd, line, seg.size_bytes)
        except TornAppend as exc:  # the segment ends torn: retire it, later lists go to a new part
            log.error("spool: %s: %s", seg.name.stem, exc)
            self._open.pop((seg.name.site, seg.minute))
            if seg.lines:
                self._finish(seg)
            else:
                os.close(seg.fd)
            raise
        except OSError:
            if not seg.lines:  # nothing of it is stored: no empty object later
                self._open.pop((seg.name.site, seg.minute))
                os.close(seg.fd)
                seg.path.unlink()
            raise

    def _new_segment(self, site: str, minute: int) -> _OpenSegment:
        part = self._parts.get((site, minute), 0)
        self._parts[(site, minute)] = part + 1
        name = SegmentName(site, minute_label(minute), self.boot, part)
        path = self.open_dir / f"{name.stem}.jsonl"
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o640)
        seg = _OpenSegment(name=name, minute=minute, path=path, fd=fd)
        self._open[(site, minute)] = seg
        return seg

    # --- maintenance thread -----------------------------------------------------------------
    def close_due(self, *, now_ns: int, grace_s: float, idle_s: float) -> int:
        """Close segments whose minute ended ``grace_s`` ago and that were idle ``idle_s``."""
        mono = time.monotonic()
        with self._lock:
            due = [
                key
                for key, s in self._open.items()
                if now_ns >= (s.minute + 1) * MINUTE_NS + int(grace_s * 1e9) and mono - s.last_write_mono >= idle_s
            ]
            segs = [self._take(k) for k in due]
        for seg in segs:
            self._close_taken(seg)
        return len(segs)

    def close_all(self) -> int:
        with self._lock:
            segs = [self._take(k) for k in list(self._open)]
        for seg in segs:
            self._close_taken(seg)
        return len(segs)

    def fsync_open(self) -> None:
        with self._lock:
            fds = [os.dup(s.fd) for s in self._open.values()]
        for fd in fds:
            try:
                os.fsync(fd)
            finally:
                os.close(fd)

    def _take(self, key: tuple[str, int]) -> _OpenSegment:
        """Under ``_lock``: take an open segment out to be closed by ``_close_taken`` (outside it)."""
        seg = self._open.pop(key)
        self._closing[id(seg)] = seg.size_bytes
        return seg

    def _close_taken(self, seg: _OpenSegment) -> None:
        try:
            self._finish(seg)
        finally:
            with self._lock:
                self._closing.pop(id(seg), None)

    def _finish(self, seg: _OpenSegment) -> None:
        os.fsync(seg.fd)
        os.close(seg.fd)
        _write_index(self.ready_dir / f"{seg.name.stem}.idx", seg.index)
        os.replace(seg.path, self.ready_dir / seg.path.name)
        log.debug("spool: closed %s (%d lists, %d B)", seg.name.stem, seg.lines, seg.size_bytes)
        self.ready_event.set()

    # --- uploader thread --------------------------------------------------------------------
    def ready_segments(self) -> list[Path]:
        return sorted(self._segments(self.ready_dir, "*.jsonl"))

    def mark_uploaded(self, path: Path) -> None:
        """The segment is in storage: keep its index for idempotency, drop the data."""
        os.replace(self.ready_dir / f"{path.stem}.idx", self.done_dir / f"{path.stem}.idx")
        path.unlink()

    def prune_done(self, *, max_age_s: float) -> int:
        cutoff = time.time() - max_age_s
        removed = 0
        for idx in self.done_dir.glob("*.idx"):
            if idx.stat().st_mtime < cutoff:
                idx.unlink(missing_ok=True)
                removed += 1
        return removed

    def pending(self) -> tuple[int, int]:
        """(segments, bytes) not yet in storage, open ones included."""
        # Open and closing ones first, then ready/: a segment that moves on in between is counted
        # twice for a moment, never missed (a 0 here while it moved told waiters all was stored).
        with self._lock:
            count = len(self._open) + len(self._closing)
            size = sum(s.size_bytes for s in self._open.values()) + sum(self._closing.values())
        for p in self.ready_segments():
            count += 1
            with contextlib.suppress(FileNotFoundError):  # uploaded meanwhile
                size += p.stat().st_size
        return count, size
