"""The query engine: pyarrow datasets over the archived Parquet, with partition and row-group pruning.

The archiver writes ``<prefix>/site=<site>/date=YYYY-MM-DD/hour=HH/*.parquet``, each file one
site-hour sorted by (track_id, t_ns). A query never lists the bucket: it names the hour
partitions its time window covers (a 10-minute window touches one or two), lists only those
prefixes, and hands the files to a dataset scan whose filter (time, bbox, class, track) is
pushed down to Parquet row-group statistics. Listings are cached ``listing_ttl_s``, footers
per (path, size, mtime); an unreadable object is skipped (logged, counted), not fatal.

The archiver rewrites an hour's object under the same key while that hour is open, so a cached
listing (and the footer cached for it) can describe the object before the rewrite: a scan that
fails is retried once with fresh listings and footers of the query's hours.
"""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass
from datetime import UTC, datetime

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.dataset as ds
import pyarrow.fs as pafs

from msight_trajectory_api.settings import S3Settings

log = logging.getLogger(__name__)
HOUR_NS = 3_600_000_000_000
FOOTER_CACHE_MAX = 2048
# Windows longer than this read a page in two passes (see ``_scan``). Shorter ones hold few
# points, and the extra pass cost more than it saved: 10-minute windows, limit 1000, server CPU
# 82-106 -> 110-114 ms per query (bench/bench_trajectory_query.py, alternated).
TWO_PASS_MIN_WINDOW_NS = 2 * HOUR_NS
LISTING_CACHE_MAX = 1024  # hour folders; a query names at most max_window_s / 3600 + 1 of them
POINT_COLUMNS = ["t_ns", "lat_deg", "lon_deg", "x_m", "y_m", "heading_deg", "speed_mps"]
READ_COLUMNS = ["track_id", "object_class", *POINT_COLUMNS]


class StorageUnavailable(RuntimeError):
    """The trajectories bucket could not be read (down, or credentials refused)."""


class ObjectUnreadable(RuntimeError):
    """The bucket answers, but an object of the query's hours does not decode (damaged data pages)."""


@dataclass(frozen=True)
class BBox:
    """WGS84 box in GeoJSON order: min_lon, min_lat, max_lon, max_lat (degrees)."""

    min_lon_deg: float
    min_lat_deg: float
    max_lon_deg: float
    max_lat_deg: float

    @classmethod
    def parse(cls, text: str) -> BBox:
        parts = text.split(",")
        if len(parts) != 4:
            raise ValueError("bbox must be min_lon,min_lat,max_lon,max_lat")
        try:
            v = [float(p) for p in parts]
        except ValueError:
            raise ValueError("bbox values must be numbers") from None
        if not all(np.isfinite(v)):
            raise ValueError("bbox values must be finite")
        box = cls(*v)
        if not (-180 <= box.min_lon_deg < box.max_lon_deg <= 180 and -90 <= box.min_lat_deg < box.max_lat_deg <= 90):
            raise ValueError("bbox needs -180 <= min_lon < max_lon <= 180 and -90 <= min_lat < max_lat <= 90")
        return box


@dataclass(frozen=True)
class Query:
    site: str
    start_ns: int
    end_ns: int  # exclusive
    bbox: BBox | None = None
    classes: tuple[str, ...] = ()
    track_id: int | None = None
    after_track: int | None = None  # a page cursor: only tracks with a greater id
    # A page's worth: read only the ``max_tracks`` lowest track ids (and one more, which tells
    # the pager there is a next page), not every point of the window.
    max_tracks: int | None = None

    def expression(self) -> ds.Expression:
        f = (pc.field("t_ns") >= self.start_ns) & (pc.field("t_ns") < self.end_ns)
        if self.bbox is not None:
            b = self.bbox
            f &= (pc.field("lon_deg") >= b.min_lon_deg) & (pc.field("lon_deg") <= b.max_lon_deg)
            f &= (pc.field("lat_deg") >= b.min_lat_deg) & (pc.field("lat_deg") <= b.max_lat_deg)
        if self.classes:
            f &= pc.field("object_class").isin(list(self.classes))
        if self.track_id is not None:
            f &= pc.field("track_id") == self.track_id
        if self.after_track is not None:
            f &= pc.field("track_id") > self.after_track
        return f


def hour_prefixes(prefix: str, site: str, start_ns: int, end_ns: int) -> list[str]:
    """The partition folders (relative to the bucket) a time window touches, oldest first."""
    head = f"{prefix}/" if prefix else ""
    out = []
    for hour in range(start_ns // HOUR_NS, (end_ns - 1) // HOUR_NS + 1):
        d = datetime.fromtimestamp(hour * 3600, tz=UTC)
        out.append(f"{head}site={site}/date={d:%Y-%m-%d}/hour={d:%H}")
    return out


class TrajectoryStore:
    """Thread-safe: FastAPI runs the (sync) query routes in its thread pool."""

    def __init__(self, s3: S3Settings, *, listing_ttl_s: float) -> None:
        scheme, _, host = s3.endpoint.partition("://")
        self.bucket, self.prefix = s3.bucket, s3.prefix
        self.fs = pafs.S3FileSystem(
            access_key=s3.access_key.get_secret_value(),
            secret_key=s3.secret_key.get_secret_value(),
            region=s3.region,
            endpoint_override=host.rstrip("/"),
            scheme=scheme,
            connect_timeout=s3.connect_timeout_s,
            request_timeout=s3.request_timeout_s,
            retry_strategy=pafs.AwsStandardS3RetryStrategy(max_attempts=2),
        )
        self._ttl_s = listing_ttl_s
        self._listings: dict[str, tuple[float, list[tuple[str, int, int]]]] = {}
        self._footer_cache: dict[tuple[str, int, int], ds.ParquetFileFragment] = {}
        self._format = ds.ParquetFileFormat()
        self._lock = threading.Lock()

    def _list(self, folder: str) -> list[tuple[str, int, int]]:
        now = time.monotonic()
        with self._lock:
            cached = self._listings.get(folder)
        if cached is not None and now - cached[0] < self._ttl_s:
            return cached[1]
        try:
            infos = self.fs.get_file_info(pafs.FileSelector(f"{self.bucket}/{folder}", allow_not_found=True))
        except OSError as exc:
            raise StorageUnavailable(str(exc)) from exc
        files = sorted(
            (i.path, i.size or 0, i.mtime_ns or 0)
            for i in infos
            if i.type == pafs.FileType.File and i.path.endswith(".parquet")
        )
        with self._lock:
            self._listings.pop(folder, None)
            while len(self._listings) >= LISTING_CACHE_MAX:  # oldest first (insertion order)
                self._listings.pop(next(iter(self._listings)))
            self._listings[folder] = (now, files)
        return files

    def _forget(self, query: Query) -> None:
        """Drop the cached listings of the query's hours and the footers they named."""
        folders = hour_prefixes(self.prefix, query.site, query.start_ns, query.end_ns)
        with self._lock:
            for folder in folders:
                for entry in self._listings.pop(folder, (0.0, []))[1]:
                    self._footer_cache.pop(entry, None)

    def files_for(self, query: Query) -> list[tuple[str, int, int]]:
        """(path, size, mtime_ns) of the objects in the hour partitions the query's window covers."""
        files: list[tuple[str, int, int]] = []
        for folder in hour_prefixes(self.prefix, query.site, query.start_ns, query.end_ns):
            files.extend(self._list(folder))
        return files

    def points(self, query: Query) -> tuple[pa.Table, int]:
        """Matching points sorted by (track_id, t_ns), and how many unreadable objects were skipped."""
        try:
            return self._scan(query)
        except (OSError, pa.ArrowException) as exc:  # maybe read through a stale listing: once more, fresh
            log.info("scan of %s failed (%s); retrying with fresh listings", query.site, exc)
            self._forget(query)
        try:
            return self._scan(query)
        except (OSError, pa.ArrowException) as exc:
            self.check()  # the bucket down: StorageUnavailable; it answers: the object is the fault
            raise ObjectUnreadable(str(exc)) from exc

    def _scan(self, query: Query) -> tuple[pa.Table, int]:
        fragments, skipped = self._fragments(self.files_for(query))
        if not fragments:
            return _empty(), skipped
        dataset = ds.FileSystemDataset(fragments, schema=fragments[0].physical_schema,
                                       format=self._format, filesystem=self.fs)  # fmt: skip
        where = query.expression()
        if query.max_tracks is not None and query.end_ns - query.start_ns > TWO_PASS_MIN_WINDOW_NS:
            # Two passes: the ids first (one column), then the points of the page's tracks only.
            # Objects are sorted by track id, so the second pass skips most row groups; a 24 h
            # window at limit=1 read and sorted all 6.5 M points (1.2 GB) before.
            ids = np.unique(dataset.to_table(columns=["track_id"], filter=where, use_threads=True)
                            .column("track_id").to_numpy())  # fmt: skip
            if len(ids) > query.max_tracks + 1:
                where &= pc.field("track_id") <= int(ids[query.max_tracks])
        table = dataset.to_table(columns=READ_COLUMNS, filter=where, use_threads=True)
        return table.sort_by([("track_id", "ascending"), ("t_ns", "ascending")]), skipped

    def _fragments(self, files: list[tuple[str, int, int]]) -> tuple[list[ds.ParquetFileFragment], int]:
        """Fragments with their footers read once and cached per (path, size, mtime)."""
        out, skipped = [], 0
        for entry in files:
            with self._lock:
                frag = self._footer_cache.get(entry)
            if frag is None:
                frag = self._format.make_fragment(entry[0], filesystem=self.fs)
                try:
                    frag.ensure_complete_metadata()
                except pa.ArrowInvalid as exc:
                    log.error("skipping unreadable object %s: %s", entry[0], exc)
                    skipped += 1
                    continue
                except OSError as exc:
                    # A damaged footer is an OSError too ("Couldn't deserialize thrift"), as is an
                    # object gone since the listing: skipped like the above if the storage answers.
                    self._probe(entry[0], exc)
                    log.error("skipping unreadable object %s: %s", entry[0], exc)
                    skipped += 1
                    continue
                with self._lock:
                    if len(self._footer_cache) >= FOOTER_CACHE_MAX:
                        self._footer_cache.pop(next(iter(self._footer_cache)))
                    self._footer_cache[entry] = frag
            out.append(frag)
        return out, skipped

    def _probe(self, path: str, exc: OSError) -> None:
        """Raise StorageUnavailable (for ``exc``) unless the storage answers about ``path``."""
        try:
            self.fs.get_file_info(path)
        except OSError:
            raise StorageUnavailable(str(exc)) from exc

    def check(self) -> None:
        """Raise StorageUnavailable unless the bucket can be listed."""
        try:
            self.fs.get_file_info(pafs.FileSelector(f"{self.bucket}/{self.prefix}", allow_not_found=True))
        except OSError as exc:
            raise StorageUnavailable(str(exc)) from exc


def _empty() -> pa.Table:
    return pa.table(
        {
            "track_id": pa.array([], pa.int64()),
            "object_class": pa.array([], pa.string()),
            **{c: pa.array([], pa.int64() if c == "t_ns" else pa.float64()) for c in POINT_COLUMNS},
        }
    )


@dataclass
class Page:
    """Tracks of one page: rows ``offsets[i]:offsets[i+1]`` of ``table`` are track ``track_ids[i]``.

    ``text[c][i]`` is track i's values of column ``c`` as comma-joined JSON numbers, formatted and
    joined by Arrow in C++ (no Python float per point), which is what keeps a 45,000-point page
    within the latency budget.
    """

    track_ids: list[int]
    classes: list[str]
    start_ns: list[int]
    end_ns: list[int]
    counts: list[int]
    text: dict[str, list[str]]
    coords_text: list[str]  # "[lon,lat],[lon,lat],..." per track, for GeoJSON

    def __len__(self) -> int:
        return len(self.track_ids)


# Output precision: 1e-7 deg is ~1 cm, as are 0.01 m. Shorter numbers make the JSON about 40 %
# smaller and faster to encode; the stored Parquet keeps full precision.
DECIMALS = {"lat_deg": 7, "lon_deg": 7, "x_m": 2, "y_m": 2, "heading_deg": 1, "speed_mps": 2}


def _number_text(column: pa.ChunkedArray, name: str) -> pa.Array:
    """JSON number text of each value (rounded to the output precision), "null" for nulls."""
    digits = DECIMALS.get(name)
    if digits is not None:
        column = pc.round(column.cast(pa.float64()), digits)
    if name == "heading_deg":  # 359.96 rounds to 360.0 (so does a float32 359.99999): that is north, 0
        column = pc.if_else(pc.greater_equal(column, 360.0), pc.subtract(column, 360.0), column)
    return pc.fill_null(pc.cast(column, pa.string()), "null").combine_chunks()


def _joined(values: pa.Array, offsets: pa.Array) -> list[str]:
    return pc.binary_join(pa.ListArray.from_arrays(offsets, values), ",").to_pylist()


def paginate(table: pa.Table, *, after_track: int | None, limit: int) -> tuple[Page, int | None]:
    """The first ``limit`` tracks after ``after_track`` of a table sorted by (track_id, t_ns), and
    the cursor value for the next page (None on the last page)."""
    ids = table.column("track_id").to_numpy()
    if after_track is not None:
        first = int(np.searchsorted(ids, after_track, side="right"))
        table, ids = table.slice(first), ids[first:]
    starts = np.flatnonzero(np.r_[True, ids[1:] != ids[:-1]]) if len(ids) else np.zeros(0, np.int64)
    more = len(starts) > limit
    end_row = int(starts[limit]) if more else len(ids)
    starts = starts[:limit]
    page = table.slice(0, end_row)
    offsets_np = np.r_[starts, end_row].astype(np.int32)
    offsets = pa.array(offsets_np, pa.int32())
    text = (
        {c: _joined(_number_text(page.column(c), c), offsets) for c in POINT_COLUMNS}
        if len(starts)
        else {c: [] for c in POINT_COLUMNS}
    )
    coords: list[str] = []
    if len(starts):
        pair = pc.binary_join_element_wise(pa.scalar("["), _number_text(page.column("lon_deg"), "lon_deg"), pa.scalar(","),
                                           _number_text(page.column("lat_deg"), "lat_deg"), pa.scalar("]"), "")  # fmt: skip
        coords = _joined(pair, offsets)
    t_ns = page.column("t_ns").to_numpy()
    track_ids = [int(ids[i]) for i in starts]
    result = Page(
        track_ids=track_ids,
        classes=_majorities(page.column("object_class"), offsets_np),
        start_ns=[int(t_ns[i]) for i in starts],
        end_ns=[int(t_ns[j - 1]) for j in offsets_np[1:]],
        counts=[int(n) for n in np.diff(offsets_np)],
        text=text,
        coords_text=coords,
    )
    return result, (track_ids[-1] if more else None)


def _majorities(column: pa.ChunkedArray, offsets: np.ndarray) -> list[str]:
    """The most frequent class of each track (a track's class can flip while it is far away)."""
    if len(offsets) < 2:
        return []
    encoded = pc.dictionary_encode(column).combine_chunks()
    codes = encoded.indices.to_numpy(zero_copy_only=False)
    names = encoded.dictionary.to_pylist()
    out = []
    for a, b in zip(offsets[:-1], offsets[1:], strict=True):
        out.append(names[int(np.bincount(codes[a:b]).argmax())])
    return out
