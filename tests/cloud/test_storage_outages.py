"""Storage outages for the archiver and the trajectory API: retried later, answered 503, never fatal."""

from __future__ import annotations

import io
import signal
import socket
import time
from urllib.parse import urlsplit

import httpx
import pyarrow.parquet as pq
import pytest
from cloudkit import EDGE_KEY_A, SITE_A, SITE_B, HangingLink, Service, Weed, list_objects, make_list, ndjson

from msight_archiver.service import Archiver, make_s3_client
from msight_archiver.settings import Settings
from msight_cli.ports import free_ports
from msight_shared import keys
from msight_shared.presence import is_alive
from tests.support import wait_for

HOUR_NS = 3600 * 10**9
BUCKET = "msight-trajectories"


@pytest.fixture
def own_weed(tmp_path):
    server = Weed(tmp_path / "weed-own")
    server.start()
    try:
        yield server
    finally:
        server.stop()


def rows(weed: Weed, prefix: str) -> int:
    client = weed.client("admin")
    total = 0
    for key in list_objects(client, BUCKET, prefix + "/"):
        total += pq.read_table(io.BytesIO(client.get_object(Bucket=BUCKET, Key=key)["Body"].read())).num_rows
    return total


def test_archiver_keeps_points_while_storage_is_down(gateway_factory, own_weed, zenoh_router, zenoh_client, tmp_path):
    gw = gateway_factory(weed_server=own_weed)
    cfg = {"zenoh": {"mode": "client", "connect": [zenoh_router]}, "s3": {**own_weed.s3_settings("archiver", BUCKET), "prefix": "out"},
           "spool_dir": str(tmp_path / "arch"), "flush_interval_s": 0.5}  # fmt: skip
    svc = Service("archiver", cfg, tmp_path)
    svc.start(ready_file_check=lambda: is_alive(zenoh_client, scope="cloud", service="archiver", timeout_s=0.5))
    try:
        t = (time.time_ns() // HOUR_NS - 1) * HOUR_NS
        own_weed.stop()
        lists = [make_list(SITE_A, s, n_objects=3, t_ns=t + s * 10**8) for s in range(50)]
        r = httpx.post(f"{gw.url}/v1/sites/{SITE_A}/vehicle-lists", content=ndjson(lists),
                       headers={"X-API-Key": EDGE_KEY_A, "Content-Type": "application/x-ndjson"}, timeout=10)  # fmt: skip
        assert r.status_code == 200
        time.sleep(3.0)  # several failed flushes
        assert svc.proc is not None and svc.proc.poll() is None
        own_weed.start()
        assert wait_for(lambda: rows(own_weed, "out") == 150)
    finally:
        svc.stop()
    assert "will retry" in svc.log_path.read_text()


def _journaled(spool) -> int:
    return sum(len(p.read_bytes().splitlines()) for p in (spool / "open").glob("*.jsonl"))


def test_archiver_stops_in_time_and_keeps_points_when_storage_hangs(gateway_factory, own_weed, zenoh_router,
                                                                    zenoh_client, tmp_path):  # fmt: skip
    """A storage that stops answering (as when `kill -9` of `msight up` takes it down mid-request)
    must neither stall the journal nor the stop; what was not written is written by the next start."""
    gw = gateway_factory(weed_server=own_weed)
    end = urlsplit(own_weed.endpoint)
    link = HangingLink((end.hostname, end.port))
    spool = tmp_path / "arch"
    s3 = {**own_weed.s3_settings("archiver", BUCKET), "prefix": "hang"}
    cfg = {"zenoh": {"mode": "client", "connect": [zenoh_router]}, "s3": {**s3, "endpoint": link.url},
           "spool_dir": str(spool), "flush_interval_s": 0.3, "shutdown_timeout_s": 3}  # fmt: skip
    svc = Service("archiver", cfg, tmp_path)
    svc.start(ready_file_check=lambda: is_alive(zenoh_client, scope="cloud", service="archiver", timeout_s=0.5))
    t = (time.time_ns() // HOUR_NS - 1) * HOUR_NS

    def post(seqs: range) -> None:
        lists = [make_list(SITE_A, s, n_objects=2, t_ns=t + s * 10**8) for s in seqs]
        r = httpx.post(f"{gw.url}/v1/sites/{SITE_A}/vehicle-lists", content=ndjson(lists),
                       headers={"X-API-Key": EDGE_KEY_A, "Content-Type": "application/x-ndjson"}, timeout=10)  # fmt: skip
        assert r.status_code == 200

    try:
        post(range(20))
        assert wait_for(lambda: rows(own_weed, "hang") == 40)
        link.hang.set()
        time.sleep(1.0)  # a write-out is now stuck inside storage
        post(range(20, 50))
        assert wait_for(lambda: _journaled(spool) == 50, timeout_s=10), "the journal stalled behind storage"
        assert svc.proc is not None
        started = time.monotonic()
        svc.proc.send_signal(signal.SIGTERM)
        svc.proc.wait(timeout=20)
        assert time.monotonic() - started < 3 + 2.0, "the stop waited on a storage that hangs"
        assert "the journal keeps" in svc.log_path.read_text()
    finally:
        svc.stop()
        link.close()
    restarted = Service("archiver", {**cfg, "s3": s3}, tmp_path)
    restarted.start(ready_file_check=lambda: is_alive(zenoh_client, scope="cloud", service="archiver", timeout_s=0.5))
    try:
        assert wait_for(lambda: rows(own_weed, "hang") == 100)
    finally:
        restarted.stop()


def test_the_journal_does_not_wait_on_a_hanging_storage_for_a_new_hour(zenoh_client, tmp_path):
    """The first list of a site-hour had the journal worker ask storage (under the store's lock)
    whether part-0 was there; against a storage that takes connections and never answers that
    held every list for 90 s per new site-hour, and a stop behind the lock until the hard exit."""
    silent = socket.create_server(("127.0.0.1", 0))  # the kernel completes connections; no answer
    s3 = {"endpoint": f"http://127.0.0.1:{silent.getsockname()[1]}", "access_key": "archiver-0123", "secret_key": "s3cr3t-0123"}
    settings = Settings(s3=s3, spool_dir=tmp_path / "arch", flush_interval_s=0.2)  # the writer hangs too
    archiver = Archiver(settings, s3=make_s3_client(settings))
    t = (time.time_ns() // HOUR_NS - 1) * HOUR_NS
    try:
        archiver.subscribe(zenoh_client)
        for k, site in enumerate((SITE_A, SITE_B)):  # two new site-hours
            zenoh_client.put(keys.cloud_vehicles(site), make_list(site, 1, n_objects=2, t_ns=t - k * HOUR_NS).to_wire())
        assert wait_for(lambda: archiver.stats.archived == 2, timeout_s=10), f"journal stalled: {archiver.stats}"
        assert _journaled(tmp_path / "arch") == 2
    finally:
        started = time.monotonic()
        archiver.close(timeout_s=1.0)
        stop_s = time.monotonic() - started
        silent.close()
    assert stop_s < 3.0, f"the stop waited {stop_s:.0f} s on storage"


def test_trajectory_api_answers_503_while_storage_is_down(own_weed, tmp_path):
    (port,) = free_ports(1)
    cfg = {"http": {"host": "127.0.0.1", "port": port}, "s3": {**own_weed.s3_settings("trajectory-api", BUCKET)}}
    svc = Service("trajectory-api", cfg, tmp_path)
    url = f"http://127.0.0.1:{port}"
    svc.start(health_url=f"{url}/healthz")
    try:
        params = {"site": SITE_A, "start": "2030-01-01T00:00:00Z", "end": "2030-01-01T00:10:00Z"}
        assert httpx.get(f"{url}/v1/trajectories", params=params, timeout=20).status_code == 200
        own_weed.stop()
        params["start"], params["end"] = "2030-01-02T00:00:00Z", "2030-01-02T00:10:00Z"  # not a cached listing
        r = httpx.get(f"{url}/v1/trajectories", params=params, timeout=30)
        assert r.status_code == 503 and "unavailable" in r.json()["detail"]
        assert httpx.get(f"{url}/healthz", timeout=30).status_code == 503
        own_weed.start()
        assert wait_for(lambda: httpx.get(f"{url}/healthz", timeout=30).status_code == 200)
        assert httpx.get(f"{url}/v1/trajectories", params=params, timeout=20).status_code == 200
    finally:
        svc.stop()
