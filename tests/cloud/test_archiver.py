"""The archiver against a real router, gateway and SeaweedFS: Parquet layout, restart without loss."""

from __future__ import annotations

import io
import time

import httpx
import pyarrow.parquet as pq
import pytest
from cloudkit import EDGE_KEY_A, EDGE_KEY_B, SITE_A, SITE_B, Service, list_objects, make_list, ndjson

from msight_shared import keys
from msight_shared.presence import is_alive
from tests.support import wait_for

HOUR_NS = 3600 * 10**9
BUCKET = "msight-trajectories"


def post(gw, site, key, lists):
    r = httpx.post(f"{gw.url}/v1/sites/{site}/vehicle-lists", content=ndjson(lists),
                   headers={"X-API-Key": key, "Content-Type": "application/x-ndjson"}, timeout=10)  # fmt: skip
    assert r.status_code == 200, r.text
    return r.json()


@pytest.fixture
def archiver_factory(tmp_path, zenoh_router, weed, zenoh_client):
    started: list[Service] = []
    prefix = f"t{time.time_ns()}"  # this test's own prefix in the shared bucket

    def make(**extra) -> Service:
        cfg = {
            "zenoh": {"mode": "client", "connect": [zenoh_router]},
            "s3": {**weed.s3_settings("archiver", BUCKET), "prefix": prefix},
            "spool_dir": str(tmp_path / "archiver-spool"),
            "flush_interval_s": 0.5,
            **extra,
        }
        svc = Service("archiver", cfg, tmp_path)
        svc.start(ready_file_check=lambda: is_alive(zenoh_client, scope="cloud", service="archiver", timeout_s=0.5))
        started.append(svc)
        return svc

    make.prefix = prefix  # type: ignore[attr-defined]
    try:
        yield make
    finally:
        for svc in started:
            svc.stop()


def read_points(weed, prefix: str):
    client = weed.client("trajectory-api")  # the read-only identity can read what the archiver wrote
    tables = {}
    for key in list_objects(client, BUCKET, prefix + "/"):
        body = client.get_object(Bucket=BUCKET, Key=key)["Body"].read()
        tables[key] = pq.read_table(io.BytesIO(body))
    return tables


def hour_start(k: int) -> int:
    return (time.time_ns() // HOUR_NS - k) * HOUR_NS


def test_parquet_per_site_and_hour_sorted_by_track(gateway, archiver_factory, weed):
    archiver_factory()
    h2, h1 = hour_start(2), hour_start(1)
    a = [make_list(SITE_A, s, n_objects=5, t_ns=h2 + s * 4 * 10**8) for s in range(20)]
    a += [make_list(SITE_A, s, n_objects=5, t_ns=h1 + s * 4 * 10**8) for s in range(20, 30)]
    b = [make_list(SITE_B, s, n_objects=3, t_ns=h1 + s * 4 * 10**8, track0=100) for s in range(10)]
    post(gateway, SITE_A, EDGE_KEY_A, a)
    post(gateway, SITE_B, EDGE_KEY_B, b)
    prefix = archiver_factory.prefix

    def complete() -> bool:
        tables = read_points(weed, prefix)
        return len(tables) == 3 and sum(t.num_rows for t in tables.values()) == 30 * 5 + 10 * 3

    assert wait_for(complete)
    tables = read_points(weed, prefix)
    date2 = time.strftime("%Y-%m-%d/hour=%H", time.gmtime(h2 / 1e9))
    key_a2 = next(k for k in tables if f"site={SITE_A}/date={date2.replace('/hour', '/hour')}" in k)
    t = tables[key_a2]
    assert t.num_rows == 20 * 5
    tracks = t.column("track_id").to_pylist()
    times = t.column("t_ns").to_pylist()
    assert list(zip(tracks, times, strict=True)) == sorted(zip(tracks, times, strict=True))  # per-track, in time
    assert set(tracks) == set(range(5))
    assert {"lat_deg", "lon_deg", "x_m", "y_m", "object_class", "seq"} <= set(t.column_names)
    assert any(f"site={SITE_B}/" in k for k in tables)


def test_restart_loses_nothing_published_while_down(gateway, archiver_factory, weed):
    svc = archiver_factory()
    t0 = hour_start(1)
    lists = [make_list(SITE_A, s, n_objects=4, t_ns=t0 + s * 10**8) for s in range(400)]
    post(gateway, SITE_A, EDGE_KEY_A, lists[:100])
    time.sleep(1.0)
    t0 = time.monotonic()
    assert svc.stop() == 0  # the archiver is down (SIGTERM: clean, within 5 s) ...
    assert time.monotonic() - t0 < 5.0
    for i in range(100, 300, 25):  # ... while 200 lists are published over ~4 s (more than 60 s at 2.5 Hz)
        post(gateway, SITE_A, EDGE_KEY_A, lists[i : i + 25])
        time.sleep(0.5)
    archiver_factory()  # ... and comes back
    post(gateway, SITE_A, EDGE_KEY_A, lists[300:])
    prefix = archiver_factory.prefix

    def all_there() -> bool:
        tables = read_points(weed, prefix)
        return sum(t.num_rows for t in tables.values()) >= 400 * 4

    assert wait_for(all_there, timeout_s=40)
    time.sleep(1.5)  # a further flush must not double anything
    tables = read_points(weed, prefix)
    assert len(tables) == 1
    (table,) = tables.values()
    pairs = list(zip(table.column("seq").to_pylist(), table.column("track_id").to_pylist(), strict=True))
    assert len(pairs) == len(set(pairs)) == 400 * 4  # every point once
    assert {s for s, _ in pairs} == set(range(400))


def test_invalid_samples_on_the_fanout_are_dropped(gateway, archiver_factory, weed, zenoh_client):
    svc = archiver_factory()
    zenoh_client.put(keys.cloud_vehicles(SITE_A), b"{garbage")
    zenoh_client.put(keys.cloud_vehicles(SITE_A), b'{"schema_version":1}')
    post(gateway, SITE_A, EDGE_KEY_A, [make_list(SITE_A, 1, n_objects=2, t_ns=hour_start(1))])
    assert wait_for(lambda: sum(t.num_rows for t in read_points(weed, archiver_factory.prefix).values()) == 2)
    assert svc.proc is not None and svc.proc.poll() is None
    assert "dropped an invalid list" in svc.log_path.read_text()


def test_sixty_seconds_down_at_the_real_rate(gateway, archiver_factory, weed):
    """The issue's case literally: the archiver is down 60 s while a site publishes at 2.5 Hz."""
    svc = archiver_factory()
    t0 = hour_start(1)
    post(gateway, SITE_A, EDGE_KEY_A, [make_list(SITE_A, 0, n_objects=2, t_ns=t0)])
    svc.stop()
    seq, started = 1, time.monotonic()
    while time.monotonic() - started < 60.0:
        post(gateway, SITE_A, EDGE_KEY_A, [make_list(SITE_A, seq, n_objects=2, t_ns=t0 + seq * 4 * 10**8)])
        seq += 1
        time.sleep(0.4)
    archiver_factory()
    prefix = archiver_factory.prefix
    assert wait_for(lambda: sum(t.num_rows for t in read_points(weed, prefix).values()) >= seq * 2, timeout_s=40)
    (table,) = read_points(weed, prefix).values()
    assert sorted(set(table.column("seq").to_pylist())) == list(range(seq)) and table.num_rows == seq * 2


def test_an_edge_restart_that_reuses_seqs_loses_nothing(gateway, archiver_factory, weed):
    archiver_factory()
    t0 = hour_start(1)
    before = [make_list(SITE_A, s, n_objects=2, t_ns=t0 + s * 10**8) for s in range(5)]
    after = [make_list(SITE_A, s, n_objects=2, t_ns=t0 + 60 * 10**9 + s * 10**8) for s in range(5)]  # counter restarted
    assert post(gateway, SITE_A, EDGE_KEY_A, before)["accepted"] == 5
    assert post(gateway, SITE_A, EDGE_KEY_A, after)["accepted"] == 5
    assert post(gateway, SITE_A, EDGE_KEY_A, after)["duplicate"] == 5  # a real resend is still caught
    prefix = archiver_factory.prefix
    assert wait_for(lambda: sum(t.num_rows for t in read_points(weed, prefix).values()) == 20)
    time.sleep(1.5)
    (table,) = read_points(weed, prefix).values()
    assert table.num_rows == 20 and len(set(table.column("t_ns").to_pylist())) == 10
