"""Idempotency on (site, seq): a bounded per-site window of the sequence numbers already stored.

The window survives restarts because the spool keeps, for every segment, an index of the
(seq, capture_time_ns) pairs it holds (see ``spool.py``); ``SeqWindow`` is rebuilt from those
indexes at start-up. A resend whose seq is still in the window is answered ``duplicate`` and
stored nothing; the same seq with a different capture time is a ``conflict`` (the edge reused a
sequence number, e.g. after losing its counter) and is refused rather than silently merged.
"""

from __future__ import annotations

from collections import OrderedDict
from enum import StrEnum


class Verdict(StrEnum):
    NEW = "accepted"
    DUPLICATE = "duplicate"
    CONFLICT = "conflict"


class SeqWindow:
    """The last ``capacity`` distinct seqs per site, each with its capture time.

    Call ``check`` before storing and ``add`` after; both are O(1). Raising ``capacity`` widens
    the idempotency window (resends older than it are stored again) at ~100 B per entry.
    """

    def __init__(self, capacity: int) -> None:
        if capacity < 1:
            raise ValueError("capacity must be >= 1")
        self.capacity = capacity
        self._sites: dict[str, OrderedDict[int, int]] = {}

    def check(self, site: str, seq: int, capture_time_ns: int) -> Verdict:
        seen = self._sites.get(site)
        if seen is None:
            return Verdict.NEW
        known = seen.get(seq)
        if known is None:
            return Verdict.NEW
        return Verdict.DUPLICATE if known == capture_time_ns else Verdict.CONFLICT

    def add(self, site: str, seq: int, capture_time_ns: int) -> None:
        seen = self._sites.setdefault(site, OrderedDict())
        if seq in seen:
            seen.move_to_end(seq)
        seen[seq] = capture_time_ns
        if len(seen) > self.capacity:
            seen.popitem(last=False)

    def size(self, site: str) -> int:
        return len(self._sites.get(site, ()))

    def reset(self) -> None:
        self._sites.clear()
