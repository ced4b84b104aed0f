"""The trajectory API (real uvicorn) over Parquet the archiver's writer put in a real SeaweedFS."""

from __future__ import annotations

import base64
import json
import time

import httpx
import pyarrow as pa
import pyarrow.compute as pc
import pytest
from cloudkit import SITE_A, Service, synth_hour_table

from msight_archiver.trajectories import partition_prefix, to_parquet_bytes
from msight_cli.ports import free_ports
from msight_trajectory_api.engine import Query, TrajectoryStore
from msight_trajectory_api.settings import S3Settings

HOUR_NS = 3600 * 10**9
BUCKET = "msight-trajectories"
# Two full hours of data, 10 concurrent tracks of 60 s at 2.5 Hz, ending at the top of the last hour.
H0 = (time.time_ns() // HOUR_NS - 3) * HOUR_NS
RATE, CONCURRENT = 2.5, 10


@pytest.fixture(scope="module")
def dataset(weed):
    prefix = f"api{time.time_ns()}"
    writer = weed.client("archiver")
    tables = []
    for h in range(2):
        table = synth_hour_table(hour_start_ns=H0 + h * HOUR_NS, rate_hz=RATE, concurrent=CONCURRENT)
        key = partition_prefix(prefix, SITE_A, (H0 + h * HOUR_NS) // HOUR_NS) + "part-archiver-0.parquet"
        writer.put_object(Bucket=BUCKET, Key=key, Body=to_parquet_bytes(table, row_group_rows=4096))
        tables.append(table)
    # An unreadable object in an hour outside every window below: a query that opened it would fail.
    poison = partition_prefix(prefix, SITE_A, H0 // HOUR_NS + 2) + "part-broken.parquet"
    writer.put_object(Bucket=BUCKET, Key=poison, Body=b"this is not parquet")
    return prefix, tables


@pytest.fixture(scope="module")
def api(dataset, weed, tmp_path_factory):
    prefix, _ = dataset
    (port,) = free_ports(1)
    cfg = {"http": {"host": "127.0.0.1", "port": port},
           "s3": {**weed.s3_settings("trajectory-api", BUCKET), "prefix": prefix}}  # fmt: skip
    svc = Service("trajectory-api", cfg, tmp_path_factory.mktemp("trajapi"))
    svc.start(health_url=f"http://127.0.0.1:{port}/healthz")
    try:
        yield f"http://127.0.0.1:{port}"
    finally:
        svc.stop()


def iso(ns: int) -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%S", time.gmtime(ns // 10**9)) + f".{ns % 10**9 // 1000:06d}Z"


def expected(tables, start_ns, end_ns, classes=None):
    import pyarrow as pa
    import pyarrow.compute as pc

    t = pa.concat_tables(tables)
    mask = pc.and_(pc.greater_equal(t["t_ns"], start_ns), pc.less(t["t_ns"], end_ns))
    if classes:
        mask = pc.and_(mask, pc.is_in(t["object_class"], pa.array(classes)))
    sel = t.filter(mask)
    return sel.num_rows, set(sel.column("track_id").to_pylist())


def test_window_query_pages_through_every_track_once(api, dataset):
    _, tables = dataset
    start, end = H0 + HOUR_NS - 5 * 60 * 10**9, H0 + HOUR_NS + 5 * 60 * 10**9  # 10 min across two hours
    want_rows, want_tracks = expected(tables, start, end)
    got_tracks, got_rows, cursor, pages = [], 0, None, 0
    while True:
        params = {"site": SITE_A, "start": iso(start), "end": iso(end), "limit": 50}
        if cursor:
            params["cursor"] = cursor
        r = httpx.get(f"{api}/v1/trajectories", params=params, timeout=20)
        assert r.status_code == 200, r.text
        page = r.json()
        pages += 1
        for tr in page["trajectories"]:
            got_tracks.append(tr["track_id"])
            got_rows += tr["n_points"]
            times = tr["points"]["t_ns"]
            assert times == sorted(times) and start <= times[0] and times[-1] < end
            assert len(tr["points"]["lat_deg"]) == len(times)
        cursor = page["next_cursor"]
        if cursor is None:
            break
    assert pages > 1
    assert len(got_tracks) == len(set(got_tracks)) and set(got_tracks) == want_tracks
    assert got_rows == want_rows


def test_class_and_bbox_filters(api, dataset):
    _, tables = dataset
    start, end = H0 + 10 * 60 * 10**9, H0 + 20 * 60 * 10**9
    want_rows, want_tracks = expected(tables, start, end, classes=["car"])
    r = httpx.get(f"{api}/v1/trajectories", params={"site": SITE_A, "start": iso(start), "end": iso(end),
                                                    "class": "car", "limit": 1000}, timeout=20)  # fmt: skip
    page = r.json()
    assert {t["track_id"] for t in page["trajectories"]} == want_tracks
    assert all(t["object_class"] == "car" for t in page["trajectories"])
    assert sum(t["n_points"] for t in page["trajectories"]) == want_rows
    # A box around the east half of the road (x > 0 m, i.e. lon > -83.7): every point inside it.
    box = "-83.7,42.0,-83.0,43.0"
    r = httpx.get(f"{api}/v1/trajectories", params={"site": SITE_A, "start": iso(start), "end": iso(end),
                                                    "bbox": box, "limit": 1000}, timeout=20)  # fmt: skip
    lons = [lon for t in r.json()["trajectories"] for lon in t["points"]["lon_deg"]]
    assert lons and min(lons) >= -83.7


def test_geojson_output(api):
    start, end = H0 + 60 * 10**9, H0 + 2 * 60 * 10**9
    params = {"site": SITE_A, "start": iso(start), "end": iso(end)}
    by_accept = httpx.get(
        f"{api}/v1/trajectories", params=params, headers={"Accept": "application/geo+json"}, timeout=20
    )
    by_param = httpx.get(f"{api}/v1/trajectories", params={**params, "format": "geojson"}, timeout=20)
    assert by_accept.headers["content-type"] == "application/geo+json"
    fc = by_accept.json()
    assert fc == by_param.json() and fc["type"] == "FeatureCollection" and fc["features"]
    f = fc["features"][0]
    assert f["geometry"]["type"] == "LineString" and len(f["geometry"]["coordinates"][0]) == 2
    lon, lat = f["geometry"]["coordinates"][0]
    assert -84 < lon < -83 and 42 < lat < 43  # GeoJSON order: lon, lat


def test_track_endpoint(api, dataset):
    _, tables = dataset
    tid = tables[0].column("track_id")[tables[0].num_rows // 2].as_py()
    rows = tables[0].filter(tables[0]["track_id"].to_numpy() == tid).num_rows
    rows += tables[1].filter(tables[1]["track_id"].to_numpy() == tid).num_rows
    r = httpx.get(f"{api}/v1/tracks/{SITE_A}/{tid}", timeout=20)  # default window: the last 24 h
    assert r.status_code == 200, r.text
    assert r.json()["track_id"] == tid and r.json()["n_points"] == rows
    assert httpx.get(f"{api}/v1/tracks/{SITE_A}/{tid}", params={"format": "geojson"}).json()["type"] == "Feature"
    assert httpx.get(f"{api}/v1/tracks/{SITE_A}/4000000000", timeout=20).status_code == 404


BAD = [
    ({"start": "2030-01-01T00:10:00Z", "end": "2030-01-01T00:00:00Z"}, "end must be after start"),
    ({"start": "2030-01-01T00:00:00Z", "end": "2030-01-03T00:00:00Z"}, "exceeds the maximum"),
    ({"bbox": "1,2,3"}, "bbox"),
    ({"bbox": "10,2,3,4"}, "bbox"),
    ({"bbox": "a,b,c,d"}, "bbox"),
    ({"class": "spaceship"}, "class"),
    ({"cursor": "garbage!!"}, "cursor"),
    ({"limit": 100000}, "limit"),
    ({"site": "../../etc"}, "site"),
    ({"start": "yesterday"}, "start"),
    # An offset that moves the window out of the years datetime can name (was a 500).
    ({"start": "0001-01-01T00:00:00+01:00", "end": "0001-01-01T00:30:00+01:00"}, "years 1 to 9999"),
    ({"start": "9999-12-31T23:00:00-01:00", "end": "9999-12-31T23:30:00-01:00"}, "years 1 to 9999"),
    # A cursor whose track id is infinite once parsed (was a 500: int(inf)).
    ({"cursor": "eyJhIjoxZTk5OSwicSI6IngifQ"}, "cursor"),
]


@pytest.mark.parametrize(("override", "needle"), BAD)
def test_bad_queries_get_422(api, override, needle):
    params = {"site": SITE_A, "start": "2030-01-01T00:00:00Z", "end": "2030-01-01T00:10:00Z", **override}
    r = httpx.get(f"{api}/v1/trajectories", params=params, timeout=10)
    assert r.status_code == 422, r.text
    assert needle in r.text
    assert httpx.get(f"{api}/healthz").status_code == 200


def test_cursor_of_another_query_is_refused(api):
    start = H0 + 60 * 10**9
    base = {"site": SITE_A, "start": iso(start), "end": iso(start + 60 * 10**9), "limit": 1}
    cursor = httpx.get(f"{api}/v1/trajectories", params=base).json()["next_cursor"]
    assert cursor
    other = {**base, "end": iso(start + 120 * 10**9), "cursor": cursor}
    r = httpx.get(f"{api}/v1/trajectories", params=other)
    assert r.status_code == 422 and "another query" in r.text


@pytest.mark.parametrize("after", [2**64, -1])
def test_a_cursor_edited_to_a_track_id_out_of_range_is_a_422(api, after):
    """The cursor's fingerprint binds the query, not the track id: a client that edited "a" to a
    number beyond int64 got a 500 (the scan filter overflowed) for a window with data."""
    start = H0 + 60 * 10**9
    base = {"site": SITE_A, "start": iso(start), "end": iso(start + 60 * 10**9), "limit": 1}
    cursor = httpx.get(f"{api}/v1/trajectories", params=base, timeout=20).json()["next_cursor"]
    doc = json.loads(base64.urlsafe_b64decode(cursor + "=" * (-len(cursor) % 4)))
    edited = base64.urlsafe_b64encode(json.dumps({**doc, "a": after}).encode()).decode().rstrip("=")
    r = httpx.get(f"{api}/v1/trajectories", params={**base, "cursor": edited}, timeout=20)
    assert r.status_code == 422 and "cursor" in r.text, r.text


def test_partition_pruning_never_opens_other_hours(dataset, weed, api):
    prefix, _ = dataset
    store = _store(weed, prefix, ttl_s=0.0)
    q = Query(site=SITE_A, start_ns=H0 + 10 * 60 * 10**9, end_ns=H0 + 20 * 60 * 10**9)
    files = store.files_for(q)
    assert len(files) == 1 and "/hour=" in files[0][0]

    # Only a window over the hour of the unreadable object opens it (skipped and counted, not fatal).
    def skipped() -> float:
        text = httpx.get(f"{api}/metrics").text
        return float(
            next(ln.split()[-1] for ln in text.splitlines() if ln.startswith("msight_trajapi_objects_skipped_total"))
        )

    before = skipped()
    ok = httpx.get(f"{api}/v1/trajectories", params={"site": SITE_A, "start": iso(H0), "end": iso(H0 + 2 * HOUR_NS - 1)},
                   timeout=30)  # fmt: skip
    assert ok.status_code == 200, ok.text
    assert skipped() == before  # the two hours beside it: never opened
    broken_hour = H0 + 2 * HOUR_NS
    r = httpx.get(
        f"{api}/v1/trajectories",
        params={"site": SITE_A, "start": iso(broken_hour), "end": iso(broken_hour + 60 * 10**9)},
    )
    assert r.status_code == 200 and r.json()["trajectories"] == []
    assert skipped() == before + 1


def _damaged(table: pa.Table, *, where: str) -> bytes:
    """The object of ``table`` with bytes flipped in its footer's metadata or in its first data page."""
    good = to_parquet_bytes(table, row_group_rows=4096)
    meta_len = int.from_bytes(good[-8:-4], "little")
    at = len(good) - 8 - meta_len + 10 if where == "footer" else 100
    return good[:at] + bytes(b ^ 0xFF for b in good[at : at + 20]) + good[at + 20 :]


def test_an_object_with_a_damaged_footer_is_skipped_not_a_503(api, dataset, weed):
    """A footer whose metadata does not deserialize raises OSError, not ArrowInvalid: it was taken
    for a storage outage, and every query of that site-hour was a 503 while /healthz said ready."""
    prefix, _ = dataset
    hour_ns = H0 - 30 * HOUR_NS  # outside the tracks endpoint's default 24 h
    table = synth_hour_table(hour_start_ns=hour_ns, rate_hz=RATE, concurrent=CONCURRENT)
    writer = weed.client("archiver")
    head = partition_prefix(prefix, SITE_A, hour_ns // HOUR_NS)
    writer.put_object(Bucket=BUCKET, Key=head + "part-a-0.parquet", Body=to_parquet_bytes(table, row_group_rows=4096))
    writer.put_object(Bucket=BUCKET, Key=head + "part-b-0.parquet", Body=_damaged(table, where="footer"))
    start, end = hour_ns + 60 * 10**9, hour_ns + 120 * 10**9
    r = httpx.get(f"{api}/v1/trajectories", params={"site": SITE_A, "start": iso(start), "end": iso(end)}, timeout=30)
    assert r.status_code == 200, r.text
    assert sum(t["n_points"] for t in r.json()["trajectories"]) == expected([table], start, end)[0]


def test_an_object_with_damaged_data_is_a_502_not_storage_unavailable(api, dataset, weed):
    """Data pages that do not decode failed the scan twice and were answered 503 'storage
    unavailable' (for good: the object stays damaged) although the storage answered."""
    prefix, _ = dataset
    hour_ns = H0 - 31 * HOUR_NS
    table = synth_hour_table(hour_start_ns=hour_ns, rate_hz=RATE, concurrent=CONCURRENT)
    key = partition_prefix(prefix, SITE_A, hour_ns // HOUR_NS) + "part-a-0.parquet"
    weed.client("archiver").put_object(Bucket=BUCKET, Key=key, Body=_damaged(table, where="data"))
    params = {"site": SITE_A, "start": iso(hour_ns), "end": iso(hour_ns + 60 * 10**9)}
    r = httpx.get(f"{api}/v1/trajectories", params=params, timeout=30)
    assert r.status_code == 502 and "could not be read" in r.text, r.text
    assert httpx.get(f"{api}/healthz").status_code == 200


def test_track_default_window_before_year_1_is_a_422(api):
    r = httpx.get(f"{api}/v1/tracks/{SITE_A}/3", params={"end": "0001-01-01T12:00:00"}, timeout=10)
    assert r.status_code == 422, r.text


def _store(weed, prefix: str, ttl_s: float) -> TrajectoryStore:
    creds = weed.creds("trajectory-api")
    return TrajectoryStore(S3Settings(endpoint=weed.endpoint, access_key=creds.access_key, secret_key=creds.secret_key,
                                      bucket=BUCKET, prefix=prefix), listing_ttl_s=ttl_s)  # fmt: skip


def test_an_hour_rewritten_under_its_key_is_read_fresh_within_the_listing_ttl(weed):
    """The archiver rewrites an open hour under the same key every flush. A listing (and footer)
    cached from before the rewrite described the old object: the scan failed until the cache
    expired (a 503 for up to listing_ttl_s). Now the store retries once with a fresh listing."""
    prefix = f"rewrite{time.time_ns()}"
    writer = weed.client("archiver")
    hour = H0 // HOUR_NS
    key = partition_prefix(prefix, SITE_A, hour) + "part-archiver-0.parquet"
    full = synth_hour_table(hour_start_ns=H0, rate_hz=RATE, concurrent=CONCURRENT)
    first = full.slice(0, full.num_rows // 3)
    writer.put_object(Bucket=BUCKET, Key=key, Body=to_parquet_bytes(first, row_group_rows=4096))
    store = _store(weed, prefix, ttl_s=600.0)
    q = Query(site=SITE_A, start_ns=H0, end_ns=H0 + HOUR_NS)
    table, _ = store.points(q)
    assert table.num_rows == first.num_rows
    writer.put_object(Bucket=BUCKET, Key=key, Body=to_parquet_bytes(full, row_group_rows=4096))
    table, skipped = store.points(q)  # the cached listing still names the old object
    assert skipped == 0
    assert table.num_rows in (first.num_rows, full.num_rows)  # the old version or the new, never an error
    store._forget(q)
    assert store.points(q)[0].num_rows == full.num_rows


def test_a_page_cursor_is_part_of_the_scan_filter(dataset, weed):
    prefix, tables = dataset
    store = _store(weed, prefix, ttl_s=0.0)
    start, end = H0 + 10 * 60 * 10**9, H0 + 20 * 60 * 10**9
    everything, _ = store.points(Query(site=SITE_A, start_ns=start, end_ns=end))
    ids = sorted(set(everything.column("track_id").to_pylist()))
    after = ids[len(ids) // 2]
    rest, _ = store.points(Query(site=SITE_A, start_ns=start, end_ns=end, after_track=after))
    assert set(rest.column("track_id").to_pylist()) == {i for i in ids if i > after}
    assert rest.num_rows == sum(1 for i in everything.column("track_id").to_pylist() if i > after)


def test_a_long_window_page_reads_only_its_tracks_and_the_next_one(dataset, weed):
    prefix, _ = dataset
    store = _store(weed, prefix, ttl_s=0.0)
    start, end = H0 - HOUR_NS, H0 + 2 * HOUR_NS  # longer than the two-pass threshold; not the broken hour
    everything, _ = store.points(Query(site=SITE_A, start_ns=start, end_ns=end))
    ids = sorted(set(everything.column("track_id").to_pylist()))
    page, _ = store.points(Query(site=SITE_A, start_ns=start, end_ns=end, after_track=ids[2], max_tracks=3))
    assert sorted(set(page.column("track_id").to_pylist())) == ids[3:7]  # three, and one that says "more"
    whole = everything.filter(pc.is_in(everything["track_id"], pa.array(ids[3:7])))
    assert page.num_rows == whole.num_rows
