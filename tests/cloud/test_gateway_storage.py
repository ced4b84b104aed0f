"""The isolated storage link against a real SeaweedFS: objects per site and minute, outage, restart."""

from __future__ import annotations

import time

import httpx
import pytest
from botocore.exceptions import ClientError
from cloudkit import EDGE_KEY_A, EDGE_KEY_B, SITE_A, SITE_B, Weed, list_objects, make_list, ndjson

from msight_shared.contracts import VehicleList
from tests.support import wait_for

MINUTE_NS = 60 * 10**9


def post(gw, site: str, key: str, lists: list[VehicleList]) -> dict:
    r = httpx.post(f"{gw.url}/v1/sites/{site}/vehicle-lists", content=ndjson(lists),
                   headers={"X-API-Key": key, "Content-Type": "application/x-ndjson"}, timeout=10)  # fmt: skip
    assert r.status_code == 200, r.text
    return r.json()


def stored_lists(weed: Weed, prefix: str = "raw/") -> tuple[list[str], list[VehicleList]]:
    client = weed.client("admin")
    keys = list_objects(client, "msight-raw", prefix)
    lists = []
    for key in keys:
        body = client.get_object(Bucket="msight-raw", Key=key)["Body"].read()
        lists.extend(VehicleList.from_wire(line) for line in body.splitlines() if line)
    return keys, lists


def spool_empty(gw) -> bool:
    text = httpx.get(f"{gw.url}/metrics", timeout=5).text
    return "msight_gateway_spool_segments 0.0" in text


def past_minute(k: int) -> int:
    """The start (ns) of the minute ``k`` minutes ago, plus one second."""
    now = time.time_ns()
    return (now // MINUTE_NS - k) * MINUTE_NS + 10**9


@pytest.fixture
def own_weed(tmp_path):
    server = Weed(tmp_path / "weed-own")
    server.start()
    try:
        yield server
    finally:
        server.stop()


def test_one_object_per_site_and_minute_with_every_list_once(gateway_factory, own_weed):
    gw = gateway_factory(weed_server=own_weed)
    m3, m2 = past_minute(3), past_minute(2)
    a3 = [make_list(SITE_A, s, t_ns=m3 + s * 10**8) for s in range(0, 20)]
    a2 = [make_list(SITE_A, s, t_ns=m2 + s * 10**8) for s in range(20, 30)]
    b2 = [make_list(SITE_B, s, t_ns=m2 + s * 10**8) for s in range(0, 5)]
    post(gw, SITE_A, EDGE_KEY_A, a3 + a2)
    post(gw, SITE_B, EDGE_KEY_B, b2)
    assert wait_for(lambda: spool_empty(gw) and len(stored_lists(own_weed)[0]) == 3)
    keys, lists = stored_lists(own_weed)
    assert len(keys) == 3
    by_key = {k.split("/")[1]: k for k in keys}
    assert all(k.startswith("raw/site=") and "/date=" in k and "/hour=" in k and k.endswith(".jsonl") for k in keys)
    assert (
        sorted(k.split("/")[-1].split(".")[1] for k in keys).count(time.strftime("%Y%m%dT%H%M", time.gmtime(m2 / 1e9)))
        == 2
    )
    assert set(by_key) == {f"site={SITE_A}", f"site={SITE_B}"}
    assert sorted((vl.site_id, vl.seq) for vl in lists) == sorted((vl.site_id, vl.seq) for vl in a3 + a2 + b2)
    assert {vl.seq: vl for vl in lists if vl.site_id == SITE_A}[5] == a3[5]


def test_storage_down_mid_stream_spools_then_delivers_everything_once(gateway_factory, own_weed):
    gw = gateway_factory(weed_server=own_weed)
    base = past_minute(4)
    sent: list[VehicleList] = []

    def send(seqs: range, minute_offset: int) -> None:
        batch = [make_list(SITE_A, s, t_ns=base + minute_offset * MINUTE_NS + (s % 100) * 10**8) for s in seqs]
        assert post(gw, SITE_A, EDGE_KEY_A, batch)["accepted"] == len(batch)
        sent.extend(batch)

    send(range(0, 50), 0)
    assert wait_for(lambda: spool_empty(gw))
    own_weed.stop()  # storage goes away mid-stream
    send(range(50, 150), 1)
    send(range(150, 200), 2)
    assert wait_for(lambda: httpx.get(f"{gw.url}/healthz").json()["storage_up"] is False)
    assert not spool_empty(gw)
    assert httpx.get(f"{gw.url}/healthz").status_code == 200  # still ready: it spools
    send(range(200, 230), 2)  # more while down, and a resend of some of it
    resend = post(gw, SITE_A, EDGE_KEY_A, sent[180:220])
    assert resend["duplicate"] == 40 and resend["accepted"] == 0
    own_weed.start()  # storage back
    assert wait_for(lambda: spool_empty(gw), timeout_s=30)
    assert httpx.get(f"{gw.url}/healthz").json()["storage_up"] is True
    keys, lists = stored_lists(own_weed)
    seqs = [vl.seq for vl in lists]
    assert len(seqs) == len(sent) == 230  # nothing lost ...
    assert len(set(seqs)) == len(seqs)  # ... nothing doubled
    assert 3 <= len(keys) <= 4  # one object per minute (a second part when a minute reopened after closing)


def test_restart_keeps_idempotency_and_spooled_data(gateway_factory, own_weed, tmp_path):
    spool = tmp_path / "spool-restart"
    gw = gateway_factory(weed_server=own_weed, spool=spool)
    t = past_minute(2)
    lists = [make_list(SITE_A, s, t_ns=t + s * 10**8) for s in range(40)]
    assert post(gw, SITE_A, EDGE_KEY_A, lists[:30])["accepted"] == 30
    t0 = time.monotonic()
    assert gw.stop() in (0, -15)  # SIGTERM (uvicorn re-raises it after its graceful shutdown)
    assert time.monotonic() - t0 < 5.0  # the msight up contract: stop cleanly within 5 s
    assert "gateway stopped" in gw.service.log_path.read_text()  # the lifespan ran to its end
    gw2 = gateway_factory(weed_server=own_weed, spool=spool)
    again = post(gw2, SITE_A, EDGE_KEY_A, lists)  # the edge resends everything it was unsure of
    assert (again["accepted"], again["duplicate"]) == (10, 30)
    assert wait_for(lambda: spool_empty(gw2))
    _, stored = stored_lists(own_weed)
    assert sorted(vl.seq for vl in stored) == list(range(40))


@pytest.mark.parametrize("identity", ["archiver", "trajectory-api"])
@pytest.mark.parametrize("operation", ["get", "put", "list"])
def test_other_services_get_access_denied_on_the_raw_bucket(weed, identity, operation):
    client = weed.client(identity)
    weed.client("gateway").put_object(Bucket="msight-raw", Key="probe/raw.jsonl", Body=b"{}\n")
    calls = {
        "get": lambda: client.get_object(Bucket="msight-raw", Key="probe/raw.jsonl"),
        "put": lambda: client.put_object(Bucket="msight-raw", Key="probe/evil.jsonl", Body=b"x"),
        "list": lambda: client.list_objects_v2(Bucket="msight-raw"),
    }
    with pytest.raises(ClientError) as info:
        calls[operation]()
    assert info.value.response["Error"]["Code"] == "AccessDenied"


@pytest.mark.parametrize(("identity", "bucket", "allowed"), [
    ("gateway", "msight-trajectories", False),
    ("trajectory-api", "msight-trajectories", False),  # read-only: no PUT
    ("archiver", "msight-trajectories", True),
    ("gateway", "msight-raw", True),
])  # fmt: skip
def test_put_rights_per_identity(weed, identity, bucket, allowed):
    client = weed.client(identity)
    if allowed:
        client.put_object(Bucket=bucket, Key=f"probe/{identity}.txt", Body=b"ok")
    else:
        with pytest.raises(ClientError) as info:
            client.put_object(Bucket=bucket, Key=f"probe/{identity}.txt", Body=b"no")
        assert info.value.response["Error"]["Code"] == "AccessDenied"


def test_sigkill_loses_nothing_acked(gateway_factory, own_weed, tmp_path):
    spool = tmp_path / "spool-kill"
    gw = gateway_factory(weed_server=own_weed, spool=spool, segment_grace_s=600)  # nothing closes by itself
    t = past_minute(2)
    lists = [make_list(SITE_A, s, t_ns=t + s * 10**8) for s in range(25)]
    assert post(gw, SITE_A, EDGE_KEY_A, lists)["accepted"] == 25
    assert gw.service.proc is not None
    gw.service.proc.kill()  # no shutdown at all
    gw.service.proc.wait(timeout=10)
    gw.service.proc = None
    gw2 = gateway_factory(weed_server=own_weed, spool=spool)
    assert post(gw2, SITE_A, EDGE_KEY_A, lists)["duplicate"] == 25  # the window survived the kill
    assert wait_for(lambda: spool_empty(gw2))
    _, stored = stored_lists(own_weed)
    assert sorted(vl.seq for vl in stored) == list(range(25))


def test_a_segment_that_always_fails_does_not_hold_back_the_others(gateway_factory, own_weed, tmp_path):
    spool = tmp_path / "spool-poison"
    gw = gateway_factory(weed_server=own_weed, spool=spool)
    poison = spool / "ready" / f"{SITE_A}.20200101T0000.old.00000.jsonl"  # first in name order
    poison.mkdir()  # a directory: reading it fails on every try
    t = past_minute(2)
    lists = [make_list(SITE_A, s, t_ns=t + s * 10**8) for s in range(20)]
    assert post(gw, SITE_A, EDGE_KEY_A, lists)["accepted"] == 20
    assert wait_for(lambda: len(stored_lists(own_weed)[1]) == 20)
    _, stored = stored_lists(own_weed)
    assert sorted(vl.seq for vl in stored) == list(range(20))
    assert poison.is_dir()  # kept, still retried
    text = httpx.get(f"{gw.url}/metrics", timeout=5).text
    assert "msight_gateway_spool_segments 1.0" in text


def test_a_stray_file_in_the_spool_is_left_alone(gateway_factory, own_weed, tmp_path):
    spool = tmp_path / "spool-stray"
    (spool / "ready").mkdir(parents=True)
    (spool / "ready" / "a-stray.jsonl").write_text("{}\n")
    gw = gateway_factory(weed_server=own_weed, spool=spool)
    t = past_minute(2)
    lists = [make_list(SITE_A, s, t_ns=t + s * 10**8) for s in range(10)]
    assert post(gw, SITE_A, EDGE_KEY_A, lists)["accepted"] == 10
    assert wait_for(lambda: len(stored_lists(own_weed)[1]) == 10 and spool_empty(gw))
    keys, stored = stored_lists(own_weed)
    assert sorted(vl.seq for vl in stored) == list(range(10)) and not any("stray" in k for k in keys)
    assert (spool / "ready" / "a-stray.jsonl").read_text() == "{}\n"
