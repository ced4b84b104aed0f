"""Test kit for the cloud services: real SeaweedFS, real service processes, list factories.

Everything binds 127.0.0.1 on free ports and is stopped by PID. Kept apart from the fixtures in
``conftest.py`` so that the lead can move both to ``tests/conftest.py`` unchanged.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import httpx
import yaml

from msight_cli.ports import free_ports
from msight_cli.seaweed import (
    PORT_NAMES,
    RAW_BUCKET,
    TRAJECTORY_BUCKET,
    S3Credentials,
    SeaweedPlan,
    create_buckets,
    s3_client,
    s3_ready,
)
from msight_shared.contracts import DetectedObject, Prediction, VehicleList

BIN = Path(sys.executable).parent
SITE_A, SITE_B = "site-a", "site-b"
EDGE_KEY_A = "edge-key-site-a-0123456789"
EDGE_KEY_B = "edge-key-site-b-0123456789"
READER_KEY = "reader-key-third-party-0123"


def stop_pid(proc: subprocess.Popen[bytes], grace_s: float = 8.0) -> int | None:
    """SIGTERM, wait, then SIGKILL: the process is gone when this returns; its exit code."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout=grace_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=5)
    return proc.returncode


# --- SeaweedFS --------------------------------------------------------------------------------
@dataclass
class Weed:
    """One ``weed mini`` with one identity per service; ``stop``/``start`` keep ports and data."""

    root: Path
    plan: SeaweedPlan = field(init=False)
    admin_ports: tuple[int, int] = field(init=False)
    proc: subprocess.Popen[bytes] | None = None
    config: Path | None = None

    def __post_init__(self) -> None:
        ports = free_ports(len(PORT_NAMES) + 3)
        self.plan = SeaweedPlan(self.root / "data", ports[0], dict(zip(PORT_NAMES, ports[1:], strict=False)))
        self.admin_ports = (ports[-2], ports[-1])
        self.config = self.plan.write_config()

    @property
    def endpoint(self) -> str:
        return self.plan.endpoint

    def creds(self, identity: str) -> S3Credentials:
        return self.plan.identities[identity]

    def client(self, identity: str) -> Any:
        return s3_client(self.endpoint, self.creds(identity))

    def s3_settings(self, identity: str, bucket: str) -> dict[str, str]:
        c = self.creds(identity)
        return {"endpoint": self.endpoint, "access_key": c.access_key, "secret_key": c.secret_key, "bucket": bucket}

    def start(self, timeout_s: float = 30.0) -> None:
        assert self.proc is None and self.config is not None
        argv = self.plan.argv(self.config) + [
            f"-admin.port={self.admin_ports[0]}",
            f"-admin.port.grpc={self.admin_ports[1]}",
        ]
        with open(self.root / "weed.log", "ab") as log:
            self.proc = subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT)
        deadline = time.monotonic() + timeout_s
        while not s3_ready(self.endpoint, self.creds("admin")):
            assert self.proc.poll() is None, (self.root / "weed.log").read_text()[-2000:]
            assert time.monotonic() < deadline, "weed mini did not answer S3 in time"
            time.sleep(0.2)
        create_buckets(self.endpoint, self.creds("admin"), (RAW_BUCKET, TRAJECTORY_BUCKET))

    def stop(self) -> None:
        if self.proc is not None:
            stop_pid(self.proc)
            self.proc = None


class HangingLink:
    """A TCP relay to a real server that can be made to hang: it keeps taking bytes but nothing
    reaches the server and nothing comes back (a storage that stalls, rather than refuses)."""

    def __init__(self, upstream: tuple[str, int]) -> None:
        self.upstream = upstream
        self.hang = threading.Event()
        self._listener = socket.create_server(("127.0.0.1", 0))
        self.port = self._listener.getsockname()[1]
        self._sockets: list[socket.socket] = [self._listener]
        threading.Thread(target=self._accept, daemon=True).start()

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    def _accept(self) -> None:
        while True:
            try:
                client, _ = self._listener.accept()
            except OSError:
                return
            server = socket.create_connection(self.upstream)
            self._sockets += [client, server]
            threading.Thread(target=self._pump, args=(client, server), daemon=True).start()
            threading.Thread(target=self._pump, args=(server, client), daemon=True).start()

    def _pump(self, src: socket.socket, dst: socket.socket) -> None:
        try:
            while data := src.recv(65536):
                if not self.hang.is_set():
                    dst.sendall(data)
        except OSError:
            pass

    def close(self) -> None:
        for sock in self._sockets:
            sock.close()


def list_objects(client: Any, bucket: str, prefix: str = "") -> list[str]:
    keys: list[str] = []
    for page in client.get_paginator("list_objects_v2").paginate(Bucket=bucket, Prefix=prefix):
        keys.extend(o["Key"] for o in page.get("Contents", []))
    return keys


# --- service processes ------------------------------------------------------------------------
@dataclass
class Service:
    """A service started as ``msight-<name> --config FILE`` (what ``msight up`` does)."""

    name: str
    config: dict[str, Any]
    workdir: Path
    proc: subprocess.Popen[bytes] | None = None

    @property
    def log_path(self) -> Path:
        return self.workdir / f"{self.name}.log"

    def start(self, *, health_url: str | None = None, ready_file_check: Any = None, timeout_s: float = 30.0) -> None:
        cfg = self.workdir / f"{self.name}.yaml"
        cfg.write_text(yaml.safe_dump(self.config))
        env = {k: v for k, v in os.environ.items() if not k.startswith("MSIGHT_")}
        with open(self.log_path, "ab") as log:
            self.proc = subprocess.Popen([str(BIN / f"msight-{self.name}"), "--config", str(cfg)],
                                         stdout=log, stderr=subprocess.STDOUT, env=env)  # fmt: skip
        deadline = time.monotonic() + timeout_s
        while True:
            assert self.proc.poll() is None, self.log_path.read_text()[-3000:]
            assert time.monotonic() < deadline, f"{self.name} not ready:\n" + self.log_path.read_text()[-3000:]
            if health_url is not None:
                try:
                    if httpx.get(health_url, timeout=1.0).status_code == 200:
                        return
                except httpx.HTTPError:
                    pass
            elif ready_file_check is not None and ready_file_check():
                return
            time.sleep(0.1)

    def stop(self) -> int | None:
        code = stop_pid(self.proc) if self.proc is not None else None
        self.proc = None
        return code


# --- data -------------------------------------------------------------------------------------
def make_list(site: str, seq: int, *, n_objects: int = 30, t_ns: int | None = None, track0: int = 0) -> VehicleList:
    """A valid list: ``n_objects`` cars on a line, track ids ``track0..``, predictions included."""
    t = time.time_ns() if t_ns is None else t_ns
    objects = [
        DetectedObject(
            track_id=track0 + i, object_class="car", class_confidence=0.9,
            lat_deg=42.30 + 1e-5 * i, lon_deg=-83.70 + 1e-6 * seq, x_m=1.5 * i, y_m=0.1 * seq,
            heading_deg=90.0, speed_mps=8.0, length_m=4.5, width_m=1.8, cov_enu_m2=(0.2, 0.01, 0.2),
            prediction=Prediction(mean_enu_m=[(1.5 * i + k, 0.1 * seq) for k in range(5)],
                                  var_enu_m2=[(0.1 * k, 0.1 * k) for k in range(5)]),
        )
        for i in range(n_objects)
    ]  # fmt: skip
    return VehicleList(site_id=site, seq=seq, capture_time_ns=t, perception_done_ns=t, publish_time_ns=t,
                       cameras=["cam-1"], objects=objects)  # fmt: skip


def ndjson(lists: list[VehicleList]) -> bytes:
    return b"\n".join(vl.to_wire() for vl in lists) + b"\n"


@dataclass
class Collector:
    """Samples received by a zenoh subscriber, thread-safe."""

    payloads: list[bytes] = field(default_factory=list)
    keys: list[str] = field(default_factory=list)
    lock: threading.Lock = field(default_factory=threading.Lock)

    def __call__(self, sample: Any) -> None:
        with self.lock:
            self.payloads.append(sample.payload.to_bytes())
            self.keys.append(str(sample.key_expr))

    def count(self) -> int:
        with self.lock:
            return len(self.payloads)


def synth_hour_table(*, hour_start_ns: int, rate_hz: float = 2.5, concurrent: int = 30, life_s: float = 60.0):
    """One site-hour of archiver-format points: ``concurrent`` tracks alive at any time, each
    ``life_s`` long, a new id every ``life_s / concurrent`` seconds, moving east at 10 m/s."""
    import numpy as np
    import pyarrow as pa

    from msight_archiver.trajectories import SCHEMA

    dt_ns = int(1e9 / rate_hz)
    times = np.arange(hour_start_ns, hour_start_ns + 3600 * 10**9, dt_ns, dtype=np.int64)
    spacing_ns = int(life_s * 1e9 / concurrent)
    first_id = (hour_start_ns - int(life_s * 1e9)) // spacing_ns + 1
    rows_t, rows_id = [], []
    for k in range(concurrent + 1):
        ids = (times - k * spacing_ns) // spacing_ns  # the track born k slots ago at each time
        alive = (ids >= first_id) & ((times - ids * spacing_ns) < life_s * 1e9)
        rows_t.append(times[alive])
        rows_id.append(ids[alive])
    t = np.concatenate(rows_t)
    tid = np.concatenate(rows_id)
    age_s = (t - tid * spacing_ns) / 1e9
    n = len(t)
    classes = np.array(["car", "truck_bus_trailer", "motorcyclist_cyclist_pedestrian"])[tid % 3]
    x = -300.0 + 10.0 * age_s
    y = (tid % 7) * 3.5
    table = pa.table({
        "track_id": tid, "t_ns": t, "seq": (t - hour_start_ns) // dt_ns, "object_class": classes,
        "class_confidence": np.full(n, 0.9, np.float32), "lat_deg": 42.3 + y / 111_000.0,
        "lon_deg": -83.7 + x / 82_000.0, "x_m": x, "y_m": y, "heading_deg": np.full(n, 90.0, np.float32),
        "speed_mps": np.full(n, 10.0, np.float32), "length_m": np.full(n, 4.5, np.float32),
        "width_m": np.full(n, 1.8, np.float32), "var_e_m2": np.full(n, 0.2, np.float32),
        "cov_en_m2": np.zeros(n, np.float32), "var_n_m2": np.full(n, 0.2, np.float32),
    }, schema=SCHEMA)  # fmt: skip
    return table.sort_by([("track_id", "ascending"), ("t_ns", "ascending")])
