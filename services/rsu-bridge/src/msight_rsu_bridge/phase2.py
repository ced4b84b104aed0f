"""The phase-2 loop on loopback: zenoh -> rsu-bridge process -> RSU emulator process -> decoder.

Used by ``msight eval latency`` and ``bench/bench_phase2.py``. It starts a zenoh router (a
pure-Python session in router mode on a free loopback port), the real ``msight-rsu-bridge`` as a
subprocess, the emulator as a subprocess and a ``V2XListener`` in this process; publishes
synthetic VehicleLists at ``rate_hz`` for ``duration_s``; and joins the bridge's t0 records
with the listener's t1 (``measurement.py``). Every process it starts is stopped by its PID.
"""

from __future__ import annotations

import json
import math
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from msight_shared.contracts import DetectedObject, ObjectClass, VehicleList
from msight_shared.geodesy import EnuFrame

SITE_ID = "phase2-loop"
ORIGIN = (42.2294100, -83.7389700)  # the paper's roundabout


def free_port(kind: int = socket.SOCK_STREAM) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def write_site(folder: Path, site_id: str = SITE_ID) -> Path:
    """A minimal site file (one camera, no calibration) for loops that only need the origin."""
    path = folder / "site.yaml"
    path.write_text(
        f"schema_version: 1\nid: {site_id}\norigin: {{lat_deg: {ORIGIN[0]}, lon_deg: {ORIGIN[1]}, h_m: 0.0}}\n"
        "cameras:\n  - id: cam\n    roi_enu_m: [[-90, -90], [90, -90], [90, 90], [-90, 90]]\n",
        encoding="utf-8",
    )
    return path


def synthetic_list(seq: int, n_objects: int, t_ns: int, frame: EnuFrame, site_id: str = SITE_ID) -> VehicleList:
    """``n_objects`` road users circling the roundabout (radius 20-60 m), deterministic in ``seq``."""
    classes = (
        ObjectClass.CAR,
        ObjectClass.CAR,
        ObjectClass.TRUCK_BUS_TRAILER,
        ObjectClass.MOTORCYCLIST_CYCLIST_PEDESTRIAN,
    )
    i = np.arange(n_objects)
    radius = 20.0 + 40.0 * (i % 7) / 6.0
    speed = 5.0 + (i % 5)
    angle = (i * 2.0 * math.pi / max(n_objects, 1)) + seq * 0.1 * speed / radius
    x, y = radius * np.cos(angle), radius * np.sin(angle)
    lat, lon, _ = frame.to_wgs84(np.stack([x, y], axis=-1))
    heading = np.degrees(-angle) % 360.0  # tangent of the counter-clockwise motion, clockwise from north
    heading = np.where(heading >= 360.0, 0.0, heading)
    objects = [
        DetectedObject(
            track_id=int(k) + 1,
            object_class=classes[int(k) % 4],
            class_confidence=0.9,
            lat_deg=float(lat[k]),
            lon_deg=float(lon[k]),
            x_m=float(x[k]),
            y_m=float(y[k]),
            heading_deg=float(heading[k]),
            speed_mps=float(speed[k]),
            length_m=4.6 if classes[int(k) % 4] is ObjectClass.CAR else 9.0,
            width_m=1.9 if classes[int(k) % 4] is ObjectClass.CAR else 2.5,
            cov_enu_m2=(0.09, 0.01, 0.16),
        )  # fmt: skip
        for k in i
    ]
    return VehicleList(site_id=site_id, seq=seq, capture_time_ns=max(t_ns - 40_000_000, 0), perception_done_ns=t_ns,
                       publish_time_ns=t_ns, objects=objects)  # fmt: skip


@dataclass
class Phase2Result:
    latencies_ms: list[float]
    sent: int  # messages the bridge reports sent
    received: int  # payloads decoded by the listener
    matched: int  # payloads with their t0 record
    duration_s: float
    rate_hz: float
    n_objects: int
    formats: list[str]
    lists_published: int
    bridge_status: dict[str, Any] = field(default_factory=dict)
    decode_ms: list[float] = field(default_factory=list)  # listener: receive -> decoded objects
    emulator_delay_ms: float = 0.0
    emulator_loss: float = 0.0

    def summary(self) -> dict[str, Any]:
        lat = np.asarray(self.latencies_ms, dtype=float)
        pct = (lambda q: round(float(np.percentile(lat, q)), 3)) if lat.size else (lambda q: None)
        lost = max(self.sent - self.received, 0)
        return {
            "phase": 2,
            "path": "rsu-bridge (subprocess) -> RSU emulator (subprocess, UDP) -> decoder, loopback",
            "p50_ms": pct(50), "p90_ms": pct(90), "p99_ms": pct(99),
            "mean_ms": round(float(lat.mean()), 3) if lat.size else None,
            "max_ms": round(float(lat.max()), 3) if lat.size else None,
            "messages_sent": self.sent, "messages_received": self.received, "messages_matched": self.matched,
            "lost": lost, "loss": round(lost / self.sent, 6) if self.sent else None,
            "lists_published": self.lists_published, "rate_hz": self.rate_hz, "objects": self.n_objects,
            "formats": self.formats, "duration_s": self.duration_s,
            "emulator_delay_ms": self.emulator_delay_ms, "emulator_loss": self.emulator_loss,
            "bridge": {k: self.bridge_status.get(k) for k in ("messages", "bytes", "clamps_total", "drops", "lists_rejected")},
            # Where the time goes (p50, ms): bridge encode + send of a whole list (wall time in the
            # bridge process) and decode at the listener; the rest of the total is the emulator,
            # two UDP hops on loopback and three process wake-ups.
            "breakdown_p50_ms": {
                "bridge_encode_send_list": self.bridge_status.get("list_encode_send_ms_p50"),
                "listener_decode": round(float(np.percentile(self.decode_ms, 50)), 3) if self.decode_ms else None,
            },
            "load_avg_1min": round(os.getloadavg()[0], 2),
        }  # fmt: skip


@contextmanager
def _process(cmd: list[str], log_path: Path, env: dict[str, str] | None = None) -> Iterator[subprocess.Popen[bytes]]:
    """A child process stopped by its PID (SIGTERM, then SIGKILL after 5 s)."""
    with open(log_path, "wb") as log_file:
        proc = subprocess.Popen(cmd, stdout=log_file, stderr=subprocess.STDOUT, env=env)
        try:
            yield proc
        finally:
            if proc.poll() is None:
                os.kill(proc.pid, signal.SIGTERM)
                try:
                    proc.wait(timeout=5.0)
                except subprocess.TimeoutExpired:
                    os.kill(proc.pid, signal.SIGKILL)
                    proc.wait(timeout=5.0)


def _router(port: int) -> Any:
    from msight_shared.zenoh_config import ZenohSettings, open_session

    return open_session(ZenohSettings(mode="router", listen=[f"tcp/127.0.0.1:{port}"]))


def wait_alive(
    session: Any,
    scope: str,
    service: str,
    proc: subprocess.Popen[bytes] | None,
    timeout_s: float,
    log_path: Path | None = None,
) -> None:
    """Wait for a service's liveliness token; fail fast (with its log) if the process died."""
    from msight_shared.presence import is_alive

    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if proc is not None and proc.poll() is not None:
            text = log_path.read_text(errors="replace")[-2000:] if log_path is not None else ""
            raise RuntimeError(f"{service} exited with {proc.returncode}:\n{text}")
        if is_alive(session, scope=scope, service=service, timeout_s=0.5):
            return
        time.sleep(0.1)
    raise RuntimeError(f"{service} did not declare presence within {timeout_s} s")


def run_phase2(
    *,
    duration_s: float = 20.0,
    rate_hz: float = 10.0,
    n_objects: int = 50,
    formats: tuple[str, ...] = ("sdsm",),
    delay_ms: float = 0.0,
    loss: float = 0.0,
    workdir: Path | None = None,
) -> Phase2Result:
    """Run the loop once (bounded: ``duration_s`` of publishing plus ~3 s of start and drain)."""
    from msight_rsu_bridge.listener import V2XListener
    from msight_rsu_bridge.service import SERVICE, status_key

    with ExitStack() as stack:
        folder = (
            Path(workdir)
            if workdir is not None
            else Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="msight-phase2-")))
        )
        site_path = write_site(folder)
        frame = EnuFrame(*ORIGIN)
        zport, rsu_port = free_port(), free_port(socket.SOCK_DGRAM)
        listener = stack.enter_context(V2XListener(("127.0.0.1", 0), measure_listen=("127.0.0.1", 0)))
        lhost, lport = listener.address
        mhost, mport = listener.measure_address  # type: ignore[misc]
        config = folder / "rsu-bridge.yaml"
        config.write_text(
            json.dumps(
                {
                    "site": str(site_path),
                    "zenoh": {"mode": "client", "connect": [f"tcp/127.0.0.1:{zport}"]},
                    "rsus": [{"name": "emulator", "host": "127.0.0.1", "port": rsu_port}],
                    "formats": list(formats),
                    "bsm": {"confirm_after": 1},
                    "measurement": {"host": mhost, "port": mport},
                    "status_interval_s": 60.0,
                }
            ),
            encoding="utf-8",
        )  # fmt: skip  (JSON is YAML)
        session = _router(zport)
        stack.callback(session.close)
        emu_log, bridge_log = folder / "emulator.log", folder / "rsu-bridge.log"
        stack.enter_context(_process([sys.executable, "-m", "msight_rsu_bridge.emulator", "--listen", f"127.0.0.1:{rsu_port}",
                                      "--forward", f"{lhost}:{lport}", "--delay-ms", str(delay_ms), "--loss", str(loss)], emu_log))  # fmt: skip
        bridge = stack.enter_context(
            _process([sys.executable, "-m", "msight_rsu_bridge.main", "--config", str(config)], bridge_log)
        )
        wait_alive(session, SITE_ID, SERVICE, bridge, 30.0, bridge_log)
        from msight_shared import keys

        publisher = session.declare_publisher(keys.vehicles(SITE_ID), express=True)
        period_s = 1.0 / rate_hz
        n_lists = max(1, int(round(duration_s * rate_hz)))
        # Lists are built before the clock starts so that building them (pydantic, numpy) does not
        # compete with the decoder for this process's GIL; only the timestamps are set per put.
        lists = [synthetic_list(seq, n_objects, 0, frame) for seq in range(n_lists)]
        listener.warm_up()
        start = time.monotonic()
        for seq, vehicles in enumerate(lists):
            target = start + seq * period_s
            delay = target - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            t_ns = time.time_ns()
            stamped = vehicles.model_copy(
                update={"capture_time_ns": t_ns - 40_000_000, "perception_done_ns": t_ns, "publish_time_ns": t_ns}
            )
            publisher.put(stamped.to_wire())
        time.sleep(max(0.5, 3 * delay_ms / 1000.0))  # drain
        status: dict[str, Any] = {}
        for reply in session.get(status_key(SITE_ID), timeout=2.0):
            if getattr(reply, "ok", None) is not None:
                status = json.loads(reply.ok.payload.to_bytes())
        publisher.undeclare()
        sent = sum(status.get("messages", {}).values())
        return Phase2Result(
            latencies_ms=[v / 1e6 for v in listener.matcher.latencies_ns],
            sent=sent,
            received=listener.stats.sdsm + listener.stats.bsm,
            matched=len(listener.matcher.latencies_ns),
            duration_s=duration_s,
            rate_hz=rate_hz,
            n_objects=n_objects,
            formats=list(formats),
            lists_published=n_lists,
            bridge_status=status,
            emulator_delay_ms=delay_ms,
            emulator_loss=loss,
            decode_ms=[v / 1e6 for v in listener.decode_ns],
        )


def histogram(latencies_ms: list[float], out: Path, title: str) -> None:
    """Latency histogram with p50/p90/p99 marked (Agg backend: no display needed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    lat = np.asarray(latencies_ms, dtype=float)
    fig, ax = plt.subplots(figsize=(7, 4), dpi=120)
    if lat.size:
        hi = float(np.percentile(lat, 99.9)) * 1.1
        ax.hist(np.clip(lat, 0, hi), bins=60, range=(0, hi), color="#4477aa", edgecolor="white")
        for q, style in ((50, "-"), (90, "--"), (99, ":")):
            v = float(np.percentile(lat, q))
            ax.axvline(v, color="#cc3311", linestyle=style, label=f"p{q} = {v:.2f} ms")
        ax.legend()
    ax.set_xlabel("phase-2 latency (ms): just before encoding -> just after decoding")
    ax.set_ylabel("messages")
    ax.set_title(title)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    plt.close(fig)
