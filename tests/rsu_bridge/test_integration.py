"""End to end: real zenoh router, the real rsu-bridge process, the RSU emulator, a vehicle listener."""

from __future__ import annotations

import json
import math
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from msight_rsu_bridge.emulator import EmulatorThread, RsuEmulator
from msight_rsu_bridge.listener import V2XListener
from msight_rsu_bridge.phase2 import wait_alive
from msight_rsu_bridge.service import SERVICE, status_key
from msight_shared import keys
from tests.support import wait_for

from .conftest import SITE_ID, free_port, make_list, random_objects


@pytest.fixture()
def loop(tmp_path: Path, site_path: Path, zenoh_router):
    """Router + listener + emulator + bridge subprocess; yields (session, listener, emulator, bridge)."""
    session, zport = zenoh_router
    received: list = []
    listener = V2XListener(
        measure_listen=("127.0.0.1", 0), on_objects=lambda f, objs: received.append((f, objs))
    ).start()
    emulator = EmulatorThread(RsuEmulator([listener.address])).start()
    mhost, mport = listener.measure_address
    config = tmp_path / "rsu-bridge.yaml"
    config.write_text(json.dumps({
        "site": str(site_path),
        "zenoh": {"mode": "client", "connect": [f"tcp/127.0.0.1:{zport}"]},
        "rsus": [{"name": "emulator", "host": "127.0.0.1", "port": emulator.address[1]}],
        "formats": ["sdsm", "bsm"],
        "bsm": {"confirm_after": 1},
        "measurement": {"host": mhost, "port": mport},
        "status_interval_s": 0.5,
    }))  # fmt: skip
    log_path = tmp_path / "bridge.log"
    log_file = open(log_path, "wb")
    bridge = subprocess.Popen(
        [sys.executable, "-m", "msight_rsu_bridge.main", "--config", str(config)],
        stdout=log_file,
        stderr=subprocess.STDOUT,
    )
    try:
        wait_alive(session, SITE_ID, SERVICE, bridge, 30.0, log_path)
        yield session, listener, emulator, bridge, received, log_path
    finally:
        if bridge.poll() is None:
            os.kill(bridge.pid, signal.SIGTERM)
            try:
                bridge.wait(timeout=10)
            except subprocess.TimeoutExpired:
                os.kill(bridge.pid, signal.SIGKILL)
                bridge.wait(timeout=5)
        log_file.close()
        emulator.stop()
        listener.stop()


def query_status(session) -> dict:
    for reply in session.get(status_key(SITE_ID), timeout=2.0):
        if getattr(reply, "ok", None) is not None:
            return json.loads(reply.ok.payload.to_bytes())
    return {}


def test_published_lists_arrive_decoded_within_quantisation(loop, frame) -> None:
    session, listener, emulator, bridge, received, log_path = loop
    pub = session.declare_publisher(keys.vehicles(SITE_ID), express=True)
    base = random_objects(frame, 30, 100, spread_m=90.0)
    lists = []
    for seq in range(3):  # the same 30 tracks, moving 0.7 m east per list
        objects = []
        for i, o in enumerate(base):
            lat, lon, _ = frame.to_wgs84([o.x_m + 0.7 * seq, o.y_m])
            objects.append(
                o.model_copy(
                    update={"track_id": i + 1, "x_m": o.x_m + 0.7 * seq, "lat_deg": float(lat), "lon_deg": float(lon)}
                )
            )
        lists.append(make_list(objects, seq, time.time_ns()))
        pub.put(lists[-1].to_wire())
        time.sleep(0.1)
    good = lists[-1].to_wire()
    nan = re.sub(rb'"x_m":[-+0-9.eE]+', b'"x_m":NaN', good, count=1)
    assert nan != good and b"NaN" in nan
    pub.put(nan)  # rejected
    pub.put(re.sub(rb'"y_m":[-+0-9.eE]+', b'"y_m":Infinity', good, count=1))  # rejected
    pub.put(good.replace(b'"schema_version":1,', b""))  # accepted: schema_version has a default
    pub.put(good.replace(b'"seq":2,', b""))  # rejected: a required field is missing
    vehicles_per_list = sum(o.object_class.value != "motorcyclist_cyclist_pedestrian" for o in lists[0].objects)
    expected_bsm = 4 * vehicles_per_list  # 3 lists + the good list republished without schema_version
    assert wait_for(lambda: listener.stats.bsm >= expected_bsm and listener.stats.sdsm >= 4), (
        listener.stats,
        log_path.read_text()[-3000:],
    )
    status = {}
    assert wait_for(lambda: status.update(query_status(session)) or status.get("lists_rejected") == 3)
    assert status["lists_in"] == 4 and status["messages"] == {"sdsm": listener.stats.sdsm, "bsm": listener.stats.bsm}
    assert status["drops"] == 0 and emulator.emulator.stats.malformed_datagram == 0

    # SDSM objects match the published objects of their list within quantisation
    sdsm = [objs for f, objs in received if f.message_id == 41]
    by_id = {o.track_id: o for o in lists[0].objects}
    first = sdsm[0]
    assert len(first) == 30
    for got in first:
        obj = by_id[got.object_id]
        assert abs(got.x_m - obj.x_m) <= 0.05 + 1e-9 and abs(got.y_m - obj.y_m) <= 0.05 + 1e-9
        assert (got.speed_mps is None) == (obj.speed_mps is None)
        if obj.speed_mps is not None:
            assert abs(got.speed_mps - obj.speed_mps) <= 0.01 + 1e-9
        if obj.heading_deg is not None:
            assert abs((got.heading_deg - obj.heading_deg + 180) % 360 - 180) <= 0.00625 + 1e-9
        assert got.object_class == obj.object_class

    # Proxy-BSMs: one per vehicle per list, temporary ids stable across the lists
    bsm_lists = [
        [objs[0] for f, objs in received if f.message_id == 20][k * vehicles_per_list : (k + 1) * vehicles_per_list]
        for k in range(3)
    ]
    ids = [sorted(o.temp_id for o in group) for group in bsm_lists]
    assert ids[0] == ids[1] == ids[2] and len(set(ids[0])) == vehicles_per_list
    for got in bsm_lists[0]:
        nearest = min(
            (o for o in lists[0].objects), key=lambda o: math.hypot(o.lat_deg - got.lat_deg, o.lon_deg - got.lon_deg)
        )
        assert (
            abs(got.lat_deg - nearest.lat_deg) <= 0.5e-7 + 1e-12
            and abs(got.lon_deg - nearest.lon_deg) <= 0.5e-7 + 1e-12
        )

    # phase-2 latency was measured for every message, out of band
    assert wait_for(lambda: len(listener.matcher.latencies_ns) == listener.stats.sdsm + listener.stats.bsm)
    assert all(0 < v < 2_000_000_000 for v in listener.matcher.latencies_ns)


def test_healthcheck_sees_the_running_bridge(loop, tmp_path: Path) -> None:
    config = next(p for p in tmp_path.iterdir() if p.name == "rsu-bridge.yaml")
    ok = subprocess.run(
        [sys.executable, "-m", "msight_rsu_bridge.main", "--config", str(config), "--healthcheck"], timeout=60
    )
    assert ok.returncode == 0


def test_bridge_stops_cleanly_on_sigterm(loop) -> None:
    session, listener, emulator, bridge, received, log_path = loop
    t = time.monotonic()
    os.kill(bridge.pid, signal.SIGTERM)
    assert bridge.wait(timeout=5.0) == 0
    assert time.monotonic() - t < 5.0
    assert "final status" in log_path.read_text()


def test_bridge_exits_1_when_zenoh_is_unreachable(tmp_path: Path, site_path: Path) -> None:
    config = tmp_path / "c.yaml"
    config.write_text(
        json.dumps(
            {
                "site": str(site_path),
                "zenoh": {"mode": "client", "connect": [f"tcp/127.0.0.1:{free_port()}"], "connect_timeout_ms": 500},
            }
        )
    )
    proc = subprocess.run(
        [sys.executable, "-m", "msight_rsu_bridge.main", "--config", str(config)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 1 and "cannot open zenoh session" in proc.stderr
    health = subprocess.run([sys.executable, "-m", "msight_rsu_bridge.main", "--config", str(config), "--healthcheck"],
                            capture_output=True, text=True, timeout=60)  # fmt: skip
    assert health.returncode == 1 and health.stderr.startswith("unhealthy")
