"""Prometheus metrics of one gateway instance, on their own registry (tests build many apps)."""

from __future__ import annotations

from prometheus_client import CollectorRegistry, Counter, Gauge, Histogram


class Metrics:
    def __init__(self) -> None:
        r = self.registry = CollectorRegistry()
        self.lists = Counter("msight_gateway_lists_total", "Vehicle lists by outcome", ["site", "outcome"], registry=r)
        self.rejected = Counter(
            "msight_gateway_rejected_total", "Refused requests or messages by reason", ["reason"], registry=r
        )
        self.ingest_latency = Histogram(
            "msight_gateway_ingest_to_fanout_seconds",
            "From the request being read to the list being on zenoh",
            buckets=(0.0005, 0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.25, 1.0),
            registry=r,
        )
        self.fanout_errors = Counter("msight_gateway_fanout_errors_total", "zenoh puts that failed", registry=r)
        self.spool_segments = Gauge("msight_gateway_spool_segments", "Segments not yet in storage", registry=r)
        self.spool_bytes = Gauge("msight_gateway_spool_bytes", "Bytes not yet in storage", registry=r)
        self.spool_errors = Counter("msight_gateway_spool_errors_total", "Spool maintenance failures", registry=r)
        self.storage_up = Gauge("msight_gateway_storage_up", "1 when the last upload succeeded", registry=r)
        self.s3_uploads = Counter("msight_gateway_s3_uploads_total", "Segment uploads", ["result"], registry=r)
        self.s3_uploaded_bytes = Counter("msight_gateway_s3_uploaded_bytes_total", "Bytes uploaded", registry=r)
        self.stream_clients = Gauge("msight_gateway_stream_clients", "Connected stream clients", ["kind"], registry=r)
        self.stream_dropped = Counter(
            "msight_gateway_stream_dropped_total", "Lists dropped for slow stream clients", registry=r
        )
        self.ingest_connections = Gauge("msight_gateway_ingest_ws_connections", "Open ingest WebSockets", registry=r)
        self.storage_up.set(1)
