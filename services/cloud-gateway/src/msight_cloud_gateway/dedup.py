"""Idempotency: a bounded per-site window of the lists already stored, by (seq, capture time).

The idempotency key is (site, seq); a resend carries the same capture time, so a list is a
``duplicate`` when both match. The same seq with another capture time is not a resend: the edge
reused the number (its counter restarted), and the list is stored like any new one (counted as
``seq_reused``) rather than refused, so an edge restart never costs data.

The window survives restarts: the spool keeps, for every segment, an index of its
(seq, capture_time_ns) pairs (see ``spool.py``), and ``SeqWindow`` is rebuilt from them at start.
"""

from __future__ import annotations

from collections import OrderedDict
from enum import StrEnum

MAX_TIMES_PER_SEQ = 4  # capture times remembered per reused seq


class Verdict(StrEnum):
    NEW = "accepted"
    DUPLICATE = "duplicate"


class SeqWindow:
    """The last ``capacity`` distinct seqs per site, each with the capture time(s) stored under it.

    Call ``check`` before storing and ``add`` after; both are O(1). Raising ``capacity`` widens
    the idempotency window (resends older than it are stored again) at ~100 B per entry.
    """

    def __init__(self, capacity: int) -> None:
        if capacity < 1:
            raise ValueError("capacity must be >= 1")
        self.capacity = capacity
        self._sites: dict[str, OrderedDict[int, tuple[int, ...]]] = {}

    def check(self, site: str, seq: int, capture_time_ns: int) -> tuple[Verdict, bool]:
        """(verdict, reused): ``reused`` when the seq is known with another capture time."""
        times = self._sites.get(site, {}).get(seq)
        if times is None:
            return Verdict.NEW, False
        if capture_time_ns in times:
            return Verdict.DUPLICATE, False
        return Verdict.NEW, True

    def add(self, site: str, seq: int, capture_time_ns: int) -> None:
        seen = self._sites.setdefault(site, OrderedDict())
        times = seen.get(seq, ())
        if capture_time_ns not in times:
            seen[seq] = (*times, capture_time_ns)[-MAX_TIMES_PER_SEQ:]
        seen.move_to_end(seq)
        if len(seen) > self.capacity:
            seen.popitem(last=False)

    def size(self, site: str) -> int:
        return len(self._sites.get(site, ()))

    def reset(self) -> None:
        self._sites.clear()
