"""Vehicle lists -> per-track trajectory points, and the Parquet layout of the trajectories bucket.

One row per (track, time) point. Each file holds one site-hour, sorted by (track_id, t_ns), so a
track's trajectory is contiguous, and row groups of ``row_group_rows`` carry min/max statistics
on ``t_ns`` and ``track_id`` that let a reader skip what a query does not need. Keys are
hive-style partitions::

    <prefix>/site=<site>/date=YYYY-MM-DD/hour=HH/part-<writer>-<n>.parquet

Columns (units in names): track_id, t_ns (capture time, ns UTC), seq, object_class,
class_confidence, lat_deg, lon_deg, x_m, y_m (site ENU), heading_deg, speed_mps, length_m,
width_m, var_e_m2, cov_en_m2, var_n_m2. Predictions are not archived (they are derived data).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from datetime import UTC, datetime

import pyarrow as pa
import pyarrow.parquet as pq

from msight_shared.contracts import VehicleList

HOUR_NS = 3_600_000_000_000

SCHEMA = pa.schema(
    [
        ("track_id", pa.int64()),
        ("t_ns", pa.int64()),
        ("seq", pa.int64()),
        ("object_class", pa.string()),
        ("class_confidence", pa.float32()),
        ("lat_deg", pa.float64()),
        ("lon_deg", pa.float64()),
        ("x_m", pa.float64()),
        ("y_m", pa.float64()),
        ("heading_deg", pa.float32()),
        ("speed_mps", pa.float32()),
        ("length_m", pa.float32()),
        ("width_m", pa.float32()),
        ("var_e_m2", pa.float32()),
        ("cov_en_m2", pa.float32()),
        ("var_n_m2", pa.float32()),
    ]
)
_COLUMNS = SCHEMA.names


def hour_of(time_ns: int) -> int:
    """Hours since the Unix epoch (UTC)."""
    return time_ns // HOUR_NS


def hour_label(hour: int) -> str:
    return datetime.fromtimestamp(hour * 3600, tz=UTC).strftime("%Y%m%dT%H")


def partition_prefix(prefix: str, site: str, hour: int) -> str:
    d = datetime.fromtimestamp(hour * 3600, tz=UTC)
    head = f"{prefix}/" if prefix else ""
    return f"{head}site={site}/date={d:%Y-%m-%d}/hour={d:%H}/"


@dataclass
class PointBuffer:
    """Points of one site-hour, appended list by list; ``table()`` assembles them sorted by track.

    Rows are gathered in Python lists and turned into Arrow record batches every ``chunk_rows``
    rows, so memory stays columnar and a flush only concatenates.
    """

    chunk_rows: int = 8192
    _batches: list[pa.RecordBatch] = field(default_factory=list)
    _cols: dict[str, list[object]] = field(default_factory=lambda: {c: [] for c in _COLUMNS})
    rows: int = 0

    def add(self, vl: VehicleList) -> int:
        c = self._cols
        t, seq = vl.capture_time_ns, vl.seq
        for o in vl.objects:
            c["track_id"].append(o.track_id)
            c["t_ns"].append(t)
            c["seq"].append(seq)
            c["object_class"].append(o.object_class.value)
            c["class_confidence"].append(o.class_confidence)
            c["lat_deg"].append(o.lat_deg)
            c["lon_deg"].append(o.lon_deg)
            c["x_m"].append(o.x_m)
            c["y_m"].append(o.y_m)
            c["heading_deg"].append(o.heading_deg)
            c["speed_mps"].append(o.speed_mps)
            c["length_m"].append(o.length_m)
            c["width_m"].append(o.width_m)
            c["var_e_m2"].append(o.cov_enu_m2[0])
            c["cov_en_m2"].append(o.cov_enu_m2[1])
            c["var_n_m2"].append(o.cov_enu_m2[2])
        self.rows += len(vl.objects)
        if len(c["t_ns"]) >= self.chunk_rows:
            self._seal()
        return len(vl.objects)

    def _seal(self) -> None:
        if self._cols["t_ns"]:
            self._batches.append(pa.RecordBatch.from_pydict(self._cols, schema=SCHEMA))
            self._cols = {c: [] for c in _COLUMNS}

    def table(self) -> pa.Table:
        self._seal()
        table = pa.Table.from_batches(self._batches, schema=SCHEMA)
        return table.sort_by([("track_id", "ascending"), ("t_ns", "ascending")])


def to_parquet_bytes(table: pa.Table, *, row_group_rows: int) -> bytes:
    """Parquet (zstd, statistics on) of a sorted site-hour table."""
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink, row_group_size=row_group_rows, compression="zstd", write_statistics=True)
    return sink.getvalue().to_pybytes()
