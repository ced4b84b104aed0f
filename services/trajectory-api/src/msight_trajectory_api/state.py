"""What the routes need, built in the lifespan and hung on ``app.state.api``."""

from __future__ import annotations

from dataclasses import dataclass

from prometheus_client import CollectorRegistry, Counter, Histogram

from msight_trajectory_api.engine import TrajectoryStore
from msight_trajectory_api.settings import Settings


class Metrics:
    def __init__(self) -> None:
        r = self.registry = CollectorRegistry()
        self.queries = Counter(
            "msight_trajapi_queries_total", "Queries by route and outcome", ["route", "outcome"], registry=r
        )
        self.latency = Histogram("msight_trajapi_query_seconds", "Query time in the engine", ["route"],
                                 buckets=(0.01, 0.025, 0.05, 0.1, 0.2, 0.5, 1.0, 2.5), registry=r)  # fmt: skip
        self.skipped = Counter("msight_trajapi_objects_skipped_total", "Unreadable Parquet objects skipped", registry=r)


@dataclass
class ApiState:
    settings: Settings
    store: TrajectoryStore
    metrics: Metrics
