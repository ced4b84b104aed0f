"""Site-hours being archived: a durable journal per hour plus its points in memory.

Layout under ``spool_dir``::

    open/<site>.<YYYYMMDDTHH>.<part>.jsonl   lists of an hour still in memory (canonical JSON lines)
    done/<site>.<YYYYMMDDTHH>.<part>.jsonl   journal of an hour written out and evicted
    done/<...>.idx                           its (seq, capture_time_ns) pairs, for idempotency

A list is in the journal before it is counted as archived, so a restart rebuilds every open hour
from its journal and rewrites its object (same key, same content plus what is new): nothing is
lost and nothing doubled. A list that comes late for an evicted hour reopens that hour's journal
(kept ``journal_retention_h``); past that it starts a new part, never overwriting an old one.
"""

from __future__ import annotations

import logging
import os
import time
from array import array
from dataclasses import dataclass, field
from pathlib import Path

from pydantic import ValidationError

from msight_archiver.trajectories import HOUR_NS, PointBuffer, hour_label, hour_of, partition_prefix
from msight_shared.appends import append_whole
from msight_shared.contracts import VehicleList

log = logging.getLogger(__name__)


@dataclass
class Hour:
    site: str
    hour: int
    part: str
    journal: Path
    fd: int
    buffer: PointBuffer = field(default_factory=PointBuffer)
    index: array = field(default_factory=lambda: array("q"))
    dirty: bool = True
    writing: bool = False  # its snapshot is on its way to storage: not to be evicted yet

    def object_key(self, prefix: str) -> str:
        return f"{partition_prefix(prefix, self.site, self.hour)}{self.part}.parquet"


def _stem(site: str, hour: int, part: str) -> str:
    return f"{site}.{hour_label(hour)}.{part}"


def _parse_stem(stem: str) -> tuple[str, int, str]:
    site, label, part = stem.split(".")
    from datetime import UTC, datetime

    hour = int(datetime.strptime(label, "%Y%m%dT%H").replace(tzinfo=UTC).timestamp()) // 3600
    return site, hour, part


def _ours(path: Path) -> bool:
    """A journal or index this store wrote; anything else there (a copy, a note) is left alone."""
    try:
        _parse_stem(path.stem)
    except ValueError:
        log.warning("%s: not an archiver journal, ignored", path)
        return False
    return path.is_file()


def _read_index(idx: Path) -> array:
    """(seq, capture_ns) pairs of a closed hour; from its journal when the index is torn or empty
    (written by an older version without fsync, or damaged)."""
    raw = idx.read_bytes()
    journal = idx.with_suffix(".jsonl")
    data = array("q")
    if (not raw or len(raw) % 16) and journal.exists():
        log.warning("index %s is damaged: rebuilt from its journal", idx.name)
        for line in journal.read_bytes().split(b"\n"):
            try:
                vl = VehicleList.from_wire(line)
            except ValidationError:
                continue
            data.extend((vl.seq, vl.capture_time_ns))
        return data
    data.frombytes(raw[: len(raw) - len(raw) % 16])
    return data


class HourStore:
    """Called from the archiver's one worker thread only."""

    def __init__(self, root: Path, *, writer: str) -> None:
        self.writer = writer
        self.open_dir, self.done_dir = root / "open", root / "done"
        for d in (self.open_dir, self.done_dir):
            d.mkdir(parents=True, exist_ok=True)
        self._hours: dict[tuple[str, int], Hour] = {}

    # --- start-up -------------------------------------------------------------------------
    def recover(self) -> list[tuple[str, int, int]]:
        """Reload open hours from their journals; return every known (site, seq, capture_ns)."""
        entries: list[tuple[str, int, int]] = []
        indexes = [p for p in self.done_dir.glob("*.idx") if _ours(p)]
        for idx in sorted(indexes, key=lambda p: p.stat().st_mtime):
            site = _parse_stem(idx.stem)[0]
            data = _read_index(idx)
            entries.extend((site, s, c) for s, c in zip(data[0::2], data[1::2], strict=True))
        for path in sorted(p for p in self.open_dir.glob("*.jsonl") if _ours(p)):
            site, hour, part = _parse_stem(path.stem)
            h = self._load(site, hour, part, path)
            entries.extend((site, s, c) for s, c in zip(h.index[0::2], h.index[1::2], strict=True))
            log.info("recovered %s: %d points", path.name, h.buffer.rows)
        return entries

    def _load(self, site: str, hour: int, part: str, path: Path) -> Hour:
        raw = path.read_bytes()
        end = raw.rfind(b"\n") + 1
        if end != len(raw):  # torn last line from a crash mid-write
            with open(path, "r+b") as fh:
                fh.truncate(end)
        fd = os.open(path, os.O_WRONLY | os.O_APPEND)
        h = Hour(site, hour, part, path, fd)
        for line in raw[:end].split(b"\n"):  # not splitlines(): it also splits at a bare CR inside a line
            if not line:
                continue
            try:
                vl = VehicleList.from_wire(line)
            except ValidationError as exc:
                log.error("journal %s: unreadable line skipped (%s)", path.name, exc.errors()[0]["msg"])
                continue
            h.buffer.add(vl)
            h.index.extend((vl.seq, vl.capture_time_ns))
        self._hours[(site, hour)] = h
        return h

    # --- worker -----------------------------------------------------------------------------
    def add(self, vl: VehicleList, payload: bytes) -> None:
        """Journal one (new, validated) list and add its points to its hour."""
        h = self._hour(vl.site_id, hour_of(vl.capture_time_ns))
        append_whole(h.fd, payload + b"\n", os.fstat(h.fd).st_size)  # a failed one leaves no half line
        h.buffer.add(vl)
        h.index.extend((vl.seq, vl.capture_time_ns))
        h.dirty = True

    def _hour(self, site: str, hour: int) -> Hour:
        h = self._hours.get((site, hour))
        if h is not None:
            return h
        done = sorted(p for p in self.done_dir.glob(f"{site}.{hour_label(hour)}.*.jsonl") if _ours(p))
        if done:  # late data for an evicted hour: reopen it and rewrite its object
            path = done[-1]
            os.replace(path, self.open_dir / path.name)
            path.with_suffix(".idx").unlink(missing_ok=True)
            _, _, part = _parse_stem(path.stem)
            log.info("reopening %s for late lists", path.name)
            return self._load(site, hour, part, self.open_dir / path.name)
        # A new hour (or one whose journal was pruned): a part name of its own, so an object that
        # is there already is never overwritten, without asking storage, which the journal worker
        # must not wait on (a storage that hangs held it 90 s per new site-hour, the lock too).
        part = f"part-{self.writer}-{time.time_ns() // 1_000_000}"
        path = self.open_dir / f"{_stem(site, hour, part)}.jsonl"
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o640)
        h = Hour(site, hour, part, path, fd)
        self._hours[(site, hour)] = h
        return h

    def dirty(self) -> list[Hour]:
        return [h for h in self._hours.values() if h.dirty]

    def fsync(self) -> None:
        for h in self._hours.values():
            os.fsync(h.fd)

    def evict_closed(self, *, now_ns: int, grace_s: float) -> int:
        """Hours written out and over for ``grace_s``: free their memory, keep their journal in done/."""
        over = [
            key
            for key, h in self._hours.items()
            if not h.dirty and not h.writing and now_ns >= (h.hour + 1) * HOUR_NS + int(grace_s * 1e9)
        ]
        for key in over:
            h = self._hours[key]
            os.fsync(h.fd)
            # The index is whole on disk before its journal moves to done/: a torn or empty one
            # (disk full, power cut) would stop the next start or let a replayed list in twice.
            idx = self.done_dir / f"{h.journal.stem}.idx"
            tmp = idx.with_name(idx.name + ".tmp")
            with open(tmp, "wb") as fh:
                h.index.tofile(fh)
                fh.flush()
                os.fsync(fh.fileno())
            os.replace(tmp, idx)
            os.replace(h.journal, self.done_dir / h.journal.name)
            del self._hours[key]  # only now: a failure above leaves the hour open, retried next flush
            os.close(h.fd)
        return len(over)

    def prune(self, *, retention_s: float) -> int:
        cutoff = time.time() - retention_s
        removed = 0
        for path in self.done_dir.iterdir():
            try:
                if path.is_file() and path.stat().st_mtime < cutoff:
                    path.unlink(missing_ok=True)
                    removed += 1
            except OSError as exc:  # one that cannot go must not stop the others (nor the worker)
                log.warning("cannot prune %s: %s", path.name, exc)
        return removed

    def close(self) -> None:
        for h in self._hours.values():
            os.fsync(h.fd)
            os.close(h.fd)
        self._hours.clear()
