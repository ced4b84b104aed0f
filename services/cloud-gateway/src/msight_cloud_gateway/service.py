"""What the gateway does with an accepted list, free of HTTP: dedup, spool, fan-out, count.

Order matters: the list is on disk (spool) before it is on zenoh, and both before the edge gets
its ack, so an ack means "stored and published". A crash between the spool write and the zenoh
put leaves a list stored but not fanned out (a window of microseconds); its resend is then a
duplicate and is not republished.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

from pydantic import BaseModel, Field

from msight_cloud_gateway.dedup import SeqWindow, Verdict
from msight_cloud_gateway.fanout import Fanout
from msight_cloud_gateway.metrics import Metrics
from msight_cloud_gateway.spool import Spool

log = logging.getLogger(__name__)


class ListKey(Protocol):
    """What the gateway needs of a validated list (a VehicleList, or the validator's ListMeta)."""

    @property
    def site_id(self) -> str: ...
    @property
    def seq(self) -> int: ...
    @property
    def capture_time_ns(self) -> int: ...


class ListResult(BaseModel):
    seq: int
    status: Verdict


class IngestResult(BaseModel):
    """Per-list outcome of a batch, in request order (``duplicate``: stored before, not again)."""

    accepted: int = 0
    duplicate: int = 0
    results: list[ListResult] = Field(default_factory=list)


class ClockSkewError(ValueError):
    """A list stamped too far in the future to be believed (a broken edge clock)."""


@dataclass
class Gateway:
    spool: Spool
    dedup: SeqWindow
    fanout: Fanout
    metrics: Metrics
    max_future_skew_s: float

    def check_clock(self, items: Sequence[tuple[ListKey, bytes]], *, now_ns: int) -> None:
        limit_ns = now_ns + int(self.max_future_skew_s * 1e9)
        for vl, _ in items:
            if vl.capture_time_ns > limit_ns:
                raise ClockSkewError(
                    f"seq {vl.seq}: capture_time_ns is {(vl.capture_time_ns - now_ns) / 1e9:.0f} s in the future "
                    f"(more than {self.max_future_skew_s:.0f} s): check the edge clock"
                )

    def accept(self, items: Sequence[tuple[ListKey, bytes]], *, received_ns: int) -> IngestResult:
        """Store and publish each new list; callers have checked the site and the clock.

        ``items`` pairs each validated list with its wire bytes (one line of JSON, as validated),
        which are what is spooled and published: no second serialisation on the hot path.
        """
        result = IngestResult()
        reused = 0
        for vl, payload in items:
            verdict, seq_reused = self.dedup.check(vl.site_id, vl.seq, vl.capture_time_ns)
            if verdict is Verdict.NEW:
                self.spool.append(vl.site_id, vl.capture_time_ns, vl.seq, payload)
                self.dedup.add(vl.site_id, vl.seq, vl.capture_time_ns)
                try:
                    self.fanout.publish(vl.site_id, payload)
                except Exception as exc:  # zenoh.ZError: stored already; count it, do not fail the edge  # noqa: BLE001
                    self.metrics.fanout_errors.inc()
                    log.error("fan-out of %s/%d failed: %s", vl.site_id, vl.seq, exc)
                result.accepted += 1
                reused += seq_reused
            else:
                result.duplicate += 1
            result.results.append(ListResult(seq=vl.seq, status=verdict))
        site = items[0][0].site_id if items else ""
        if result.accepted:
            self.metrics.lists.labels(site, "accepted").inc(result.accepted)
            self.metrics.ingest_latency.observe((time.time_ns() - received_ns) / 1e9)
        if result.duplicate:
            self.metrics.lists.labels(site, "duplicate").inc(result.duplicate)
        if reused:
            self.metrics.lists.labels(site, "seq_reused").inc(reused)
            log.warning("site %s reused %d sequence numbers with new capture times (edge restarted?)", site, reused)
        return result
