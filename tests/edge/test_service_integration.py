"""The real service process on a twin clip through a real zenoh router: lists, statuses, faults, stop."""

from __future__ import annotations

import json
import shutil
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import yaml

from msight_shared.contracts import CameraState, CameraStatus, VehicleList
from msight_shared.zenoh_config import ZenohSettings, open_session
from tests.conftest import stop_process
from tests.edge.conftest import SITE_YAML
from tests.edge.helpers import build_red_detector

EXE = Path(sys.executable).parent / "msight-edge-perception"


class Inbox:
    """Everything the service publishes on the site's keys, decoded."""

    def __init__(self) -> None:
        self.lists: list[VehicleList] = []
        self.cloud: list[VehicleList] = []  # what the gateway fanned out after the uplink posted it
        self.status: dict[str, list[CameraStatus]] = {}
        self.lock = threading.RLock()  # wait() holds it while the predicate calls latest()

    def __call__(self, sample) -> None:  # noqa: ANN001
        key, payload = str(sample.key_expr), sample.payload.to_bytes()
        with self.lock:
            if key.startswith("msight/cloud/"):
                self.cloud.append(VehicleList.from_wire(payload))
            elif key.endswith("/vehicles"):
                self.lists.append(VehicleList.from_wire(payload))
            elif key.endswith("/status"):
                st = CameraStatus.from_wire(payload)
                self.status.setdefault(st.camera_id, []).append(st)

    def wait(self, what, timeout_s: float, proc: subprocess.Popen, log: Path) -> None:  # noqa: ANN001
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            assert proc.poll() is None, f"service died:\n{log.read_text()[-3000:]}"
            with self.lock:
                if what(self):
                    return
            time.sleep(0.1)
        raise AssertionError(f"timed out; log:\n{log.read_text()[-3000:]}")

    def latest(self, cam: str) -> CameraStatus | None:
        with self.lock:
            return self.status.get(cam, [None])[-1]


def _inject_faults(clip: Path) -> None:
    """SE: one frame that is not an image; SW: one JPEG cut short; NW: one frame stamped an hour late."""
    se = sorted((clip / "SE").glob("*.jpg"))
    se[3].write_bytes(b"\xff\xd8 this is not a JPEG")
    sw = sorted((clip / "SW").glob("*.jpg"))
    sw[5].write_bytes(sw[5].read_bytes()[:5000])
    nw = sorted((clip / "NW").glob("*.jpg"))
    for i, p in enumerate(nw):  # keep replay order by a prefix, then move one stamp by +1 h
        name = p.name
        if i == 7:
            hour = int(name[11:13])
            name = f"{name[:11]}{hour + 1:02d}{name[13:]}"
        p.rename(p.with_name(f"f{i:03d}_{name}"))


EDGE_KEY = "edge-key-state-ellsworth-0123456789"


@pytest.fixture
def gateway_url(tmp_path: Path, zenoh_router: str) -> Iterator[str]:
    """A real cloud gateway (with its SeaweedFS) that accepts this site's edge key."""
    pytest.importorskip("msight_cloud_gateway")
    import hashlib

    from msight_cli.ports import free_ports
    from tests.cloud.cloudkit import Service, Weed

    weed = Weed(tmp_path / "weed")
    weed.start()
    port = free_ports(1)[0]
    cfg = {"zenoh": {"mode": "client", "connect": [zenoh_router]}, "http": {"host": "127.0.0.1", "port": port},
           "s3": weed.s3_settings("gateway", "msight-raw"), "spool_dir": str(tmp_path / "gw-spool"),
           "edge_keys": [{"site": "state-ellsworth", "key_sha256": hashlib.sha256(EDGE_KEY.encode()).hexdigest()}],
           "reader_keys_sha256": []}  # fmt: skip
    gw = Service("cloud-gateway", cfg, tmp_path)
    try:
        gw.start(health_url=f"http://127.0.0.1:{port}/healthz")
        yield f"http://127.0.0.1:{port}"
    finally:
        gw.stop()
        weed.stop()


@pytest.fixture
def service_setup(tmp_path: Path, twin_clip: Path, zenoh_router: str, gateway_url: str) -> tuple[Path, Path, str]:
    from msight_edge_perception.evaluation.twin_site import write_twin_site

    clip = tmp_path / "clip"
    shutil.copytree(twin_clip, clip)
    _inject_faults(clip)
    site = write_twin_site(SITE_YAML, clip, tmp_path / "site", seed=11)
    model = build_red_detector(tmp_path / "det.onnx")
    cfg = {"site": str(site), "zenoh": {"mode": "client", "connect": [zenoh_router]}, "status_period_s": 0.5,
           "camera_timeout_s": 1.5, "detector": {"model_path": str(model)}, "alignment": {"enabled": False},
           "gateway": {"url": gateway_url, "api_key": EDGE_KEY, "spool_dir": str(tmp_path / "edge-spool")}}  # fmt: skip
    path = tmp_path / "edge-perception.yaml"
    path.write_text(yaml.safe_dump(cfg), encoding="utf-8")
    return path, clip, zenoh_router


def test_service_publishes_lists_reports_faults_and_stops_cleanly(service_setup, tmp_path: Path) -> None:  # noqa: ANN001
    config, clip, endpoint = service_setup
    inbox = Inbox()
    log = tmp_path / "service.log"
    with open_session(ZenohSettings(mode="client", connect=[endpoint])) as session, open(log, "wb") as logf:
        session.declare_subscriber("msight/state-ellsworth/**", inbox)
        session.declare_subscriber("msight/cloud/sites/state-ellsworth/vehicles", inbox)
        proc = subprocess.Popen([str(EXE), "--config", str(config)], stdout=logf, stderr=subprocess.STDOUT)
        try:
            inbox.wait(lambda b: len(b.lists) >= 12, 60, proc, log)
            with inbox.lock:
                lists = list(inbox.lists)
            seqs = [vl.seq for vl in lists]
            assert seqs == list(range(seqs[0], seqs[0] + len(seqs))), "one list per cycle, seq +1 each"
            for vl in lists:
                assert vl.site_id == "state-ellsworth"
                assert vl.capture_time_ns <= vl.perception_done_ns <= vl.publish_time_ns
                assert vl.publish_time_ns - vl.capture_time_ns < 5 * 10**9, "a recorded clip replays on today's clock"
                assert {"detect", "localize", "fuse", "track", "predict", "encode"} <= set(vl.stages_ms or {})
            assert any(len(vl.cameras) == 4 for vl in lists)
            # The same lists reach the cloud through the gateway (store-and-forward uplink).
            inbox.wait(lambda b: len(b.cloud) >= 5, 30, proc, log)
            by_seq = {vl.seq: vl for vl in lists}
            assert all(vl == by_seq[vl.seq] for vl in inbox.cloud if vl.seq in by_seq)
            gaps = [(b.publish_time_ns - a.publish_time_ns) / 1e9 for a, b in zip(lists[2:], lists[3:], strict=False)]
            assert 0.25 < sorted(gaps)[len(gaps) // 2] < 0.6, "about 2.5 lists per second"

            # The faults that were planted show up in the statuses, the service goes on.
            inbox.wait(lambda b: all(b.latest(c) is not None for c in ("NW", "SE", "SW")), 20, proc, log)
            inbox.wait(lambda b: any("could not be decoded" in s.message or "truncated" in s.message for s in b.status.get("SE", [])), 30, proc, log)
            inbox.wait(lambda b: any("truncated JPEG" in s.message for s in b.status.get("SW", [])), 30, proc, log)
            inbox.wait(lambda b: any("clock jumped" in s.message for s in b.status.get("NW", [])), 30, proc, log)
            assert any(s.state == CameraState.DEGRADED and s.frames_skipped >= 1 for s in inbox.status["SE"])
            # The service's own counters answer on its status key.
            status = [json.loads(r.ok.payload.to_bytes()) for r in session.get("msight/state-ellsworth/status/edge-perception", timeout=5.0)
                      if getattr(r, "ok", None) is not None]  # fmt: skip
            assert len(status) == 1, "one edge-perception answers its status query"
            assert status[0]["published"] >= 12 and status[0]["cycle_errors"] == 0
            assert status[0]["cameras"]["SE"]["frames_skipped"] >= 1 and "detections_on_clutter" in status[0]["pipeline"]

            # A camera whose folder disappears goes down; the lists go on with the others.
            shutil.move(str(clip / "NE"), str(clip / "NE-gone"))
            inbox.wait(lambda b: (s := b.latest("NE")) is not None and s.state == CameraState.DOWN, 20, proc, log)
            n = len(inbox.lists)
            inbox.wait(lambda b: len(b.lists) >= n + 4 and all("NE" not in vl.cameras for vl in b.lists[-3:]), 20, proc, log)
            assert "no frame for" in inbox.latest("NE").message
            assert len(inbox.lists[-1].cameras) >= 2
        finally:
            t0 = time.monotonic()
            proc.send_signal(signal.SIGTERM)
            try:
                rc = proc.wait(timeout=8)
            finally:
                stop_process(proc)
        assert rc == 0, log.read_text()[-2000:]
        assert time.monotonic() - t0 < 5.0, "SIGTERM must stop the service within 5 s"


@pytest.mark.parametrize(
    ("bad", "field"),
    [({"cycle_hz": -1}, "cycle_hz"),
     ({"detector": {"confidence_threshold": 0.2, "low_confidence_threshold": 0.3}}, "low_confidence_threshold")],
)
def test_bad_config_is_one_line_and_exit_2(tmp_path: Path, bad: dict, field: str) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump({"site": str(SITE_YAML), **bad}), encoding="utf-8")
    proc = subprocess.run([str(EXE), "--config", str(path)], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert field in proc.stderr and len(proc.stderr.strip().splitlines()) == 1


def test_healthcheck_fails_when_no_instance_runs(tmp_path: Path, zenoh_router: str) -> None:
    path = tmp_path / "edge.yaml"
    path.write_text(yaml.safe_dump({"site": str(SITE_YAML), "zenoh": {"mode": "client", "connect": [zenoh_router]}}), encoding="utf-8")
    proc = subprocess.run([str(EXE), "--config", str(path), "--healthcheck"], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 1
