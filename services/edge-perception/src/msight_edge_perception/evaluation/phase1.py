"""Phase-1 latency (paper, System latency): frames in -> vehicle list published, four cameras.

What runs: the real service process (``msight-edge-perception``) on a rendered four-camera twin
clip (folder sources at 5 fps, the twin rig's calibration files, alignment on), through a real
zenoh router, with the shipped detector (or, when no trained model exists yet, a random-weight
YOLOX-nano exported for timing only: the same graph, so the same time, said in the output). A
subscriber in this process reads each ``VehicleList``'s ``stages_ms``:

* ``latency``: publish time minus the arrival of the newest frame of the cycle (the moment the
  cycle's frame set was complete; arrival = the frame's bytes read, before JPEG decoding) = phase 1;
* ``detect`` (letterbox + model + decode/NMS, four cameras batched), ``localize``, ``fuse``,
  ``track``, ``predict``, ``encode``; and the wire time publish -> received.

Each run starts a fresh service and drops its first lists (model warm-up) and, by default, every
list until each camera has made its first alignment update: that one-time cold start (SIFT + ECC
pyramid, ~1 s of CPU per camera) would otherwise land in the window and slow the detector of the
cycles beside it. The later updates (every ``interval_s``, 30 s per camera by default; ~0.1 s
each) are steady state and stay in when a run is long enough to meet one. The result is the
median over runs of each run's p50. Also timed in-process: tracker + predictor for 50 objects.
The box is shared: the load average before and after is reported with the numbers.
"""

from __future__ import annotations

import argparse
import logging
import os
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import yaml

from msight_shared.cli_args import at_least, non_negative, positive

log = logging.getLogger(__name__)
NS_PER_MS = 1_000_000


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--site", default="state-ellsworth", help="site id or path to a site.yaml")
    parser.add_argument("--runs", type=at_least(1), default=3, help="service runs (median of their p50s)")
    parser.add_argument("--seconds", type=positive, default=20.0, help="lists collected per run, in seconds")
    parser.add_argument("--warmup-lists", type=at_least(0), default=5, help="lists dropped at the start of each run")
    parser.add_argument("--align-warmup-s", type=non_negative, default=60.0,
                        help="wait up to this long for every camera's first alignment update before measuring (0: do not wait)")  # fmt: skip
    parser.add_argument("--clip-seconds", type=positive, default=12.0, help="length of the rendered clip (it loops)")
    parser.add_argument("--seed", type=at_least(0), default=7)
    parser.add_argument("--model", type=Path, action="append", default=None,
                        help="detector ONNX (repeat to compare variants, runs interleaved; default: shipped, else random weights)")  # fmt: skip
    parser.add_argument("--threads", type=at_least(1), default=2, help="detector onnxruntime threads")
    parser.add_argument("--mode", action="append", choices=("batched", "on_arrival"), default=None,
                        help="detector mode (repeat to compare; default batched)")  # fmt: skip
    parser.add_argument("--detect", action="append", choices=("windows", "full"), default=None,
                        help="detection windows (the service default) or whole frames (repeat to compare)")  # fmt: skip
    parser.add_argument("--low-confidence", type=float, action="append", default=None,
                        help="detector.low_confidence_threshold (repeat to compare; 0: off; default: the service's)")  # fmt: skip
    parser.add_argument("--frames", choices=("twin", "real"), default="twin",
                        help="twin: a rendered clip (cameras nearly in lockstep); real: ../shared/real-site (real camera phases)")  # fmt: skip
    parser.add_argument("--work-dir", type=Path, default=None, help="keep the clip and configs here (default: a temp dir)")
    parser.add_argument("--json", action="store_true")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def detector_model(arg: Path | None, work: Path) -> tuple[Path, str]:
    """The model to time: given, shipped, or a random-weight export of the same network (needs torch)."""
    from msight_edge_perception.detection.evaluate import default_model_path

    if arg is not None:
        if not arg.is_file():
            raise FileNotFoundError(f"no detector model at {arg}")
        return arg, f"given ({arg.name})"
    shipped = default_model_path()
    if shipped.is_file():
        return shipped, f"shipped ({shipped.name})"
    try:
        from msight_train.detector.export import export_onnx
        from msight_train.detector.model import YOLOX
    except ImportError as exc:
        raise FileNotFoundError(f"no shipped detector and no torch to export a timing model ({exc}); pass --model") from exc
    path = work / "yolox_nano_random.onnx"
    if not path.is_file():
        export_onnx(YOLOX().eval(), path, (640, 640))
    return path, "random-weight YOLOX-nano 640 (timing only: no trained model yet)"


def prepare(args: argparse.Namespace, work: Path) -> Path:
    """Render the clip (once) and write its site folder; returns the site file (the real site's
    own file for ``--frames real``)."""
    from msight_edge_perception.evaluation.twin_site import render_clip, write_twin_site
    from msight_edge_perception.geometry.paths import repo_root
    from msight_shared.site import find_site

    site_yaml = find_site(args.site, repo_root() / "sites").resolve()
    if args.frames == "real":
        return site_yaml
    clip = work / "clip"
    if not (clip / "manifest.json").is_file():
        render_clip(site_yaml, clip, args.seed, args.clip_seconds)
    return write_twin_site(site_yaml, clip, work / "site", args.seed)


# With the wait for the first alignment updates: start them early (the service's default waits 10 s).
FIRST_ALIGNMENT_AFTER_S = 3.0


def _config(work: Path, site_path: Path, model: Path, endpoint: str, threads: int, mode: str = "batched",
            low: float | None = None, early_alignment: bool = False, windows: bool = True) -> Path:  # fmt: skip
    doc = {"site": str(site_path), "zenoh": {"mode": "client", "connect": [endpoint]},
           "detector": {"model_path": str(model), "num_threads": threads, "mode": mode, "windows": windows}}  # fmt: skip
    if early_alignment:
        doc["alignment"] = {"first_update_after_s": FIRST_ALIGNMENT_AFTER_S}
    if low is not None:
        doc["detector"]["low_confidence_threshold"] = low
    path = work / "edge-perception.yaml"
    path.write_text(yaml.safe_dump(doc), encoding="utf-8")
    return path


class _Collector:
    def __init__(self) -> None:
        self.lists: list[tuple[int, bytes]] = []
        self.lock = threading.Lock()

    def __call__(self, sample) -> None:  # noqa: ANN001 - zenoh.Sample
        now = time.time_ns()
        with self.lock:
            self.lists.append((now, sample.payload.to_bytes()))


class _AlignmentWatch:
    """Per camera from its status: seen at all, has an aligner, made its first update."""

    def __init__(self) -> None:
        self.seen: set[str] = set()
        self.aligned: set[str] = set()  # cameras with an aligner
        self.done: set[str] = set()  # ... whose first update ran (converged or failed)

    def ready(self, n_cameras: int) -> bool:
        return len(self.seen) >= n_cameras and self.aligned <= self.done

    def __call__(self, sample) -> None:  # noqa: ANN001 - zenoh.Sample
        from msight_shared.contracts import CameraStatus

        try:
            st = CameraStatus.from_wire(sample.payload.to_bytes())
        except ValueError:
            return
        self.seen.add(st.camera_id)
        a = st.alignment
        if a is not None:
            self.aligned.add(st.camera_id)
            if a.last_update_ns is not None or a.failures > 0:
                self.done.add(st.camera_id)


def one_run(config: Path, endpoint: str, seconds: float, warmup: int, log_path: Path,
            align_wait_s: float = 0.0, n_cameras: int = 4) -> dict:  # fmt: skip
    """Start the service, collect its lists for ``seconds`` after ``warmup`` lists (and, with
    ``align_wait_s``, after every camera's first alignment update), stop it."""
    from msight_shared.contracts import VehicleList
    from msight_shared.zenoh_config import ZenohSettings, open_session

    exe = Path(sys.executable).parent / "msight-edge-perception"
    collector = _Collector()
    with open_session(ZenohSettings(mode="client", connect=[endpoint])) as session, open(log_path, "wb") as logf:
        sub = session.declare_subscriber("msight/*/vehicles", collector)
        watch = _AlignmentWatch()
        status_sub = session.declare_subscriber("msight/*/cameras/*/status", watch)
        proc = subprocess.Popen([str(exe), "--config", str(config)], stdout=logf, stderr=subprocess.STDOUT)
        try:
            t_start = time.monotonic()
            deadline = t_start + 120.0
            while len(collector.lists) < warmup and time.monotonic() < deadline and proc.poll() is None:
                time.sleep(0.1)
            align_deadline = time.monotonic() + align_wait_s
            while align_wait_s > 0 and not watch.ready(n_cameras) and time.monotonic() < align_deadline and proc.poll() is None:
                time.sleep(0.1)
            if align_wait_s > 0 and not watch.ready(n_cameras):
                log.warning("measuring before every camera's first alignment update (updated: %s of %s)",
                            sorted(watch.done), sorted(watch.aligned))  # fmt: skip
            aligned, warmup_s = len(watch.done), time.monotonic() - t_start
            with collector.lock:
                collector.lists.clear()
            time.sleep(seconds)
        finally:
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=5)
            sub.undeclare()
            status_sub.undeclare()
    rows = []
    for recv_ns, payload in collector.lists:
        vl = VehicleList.from_wire(payload)
        st = dict(vl.stages_ms or {})
        st["wire"] = (recv_ns - vl.publish_time_ns) / NS_PER_MS
        st["objects"] = float(len(vl.objects))
        st["cameras"] = float(len(vl.cameras))
        rows.append(st)
    out = summarize(rows)
    out.update(cameras_aligned_before=aligned, warmup_s=round(warmup_s, 1))
    return out


def summarize(rows: list[dict[str, float]]) -> dict:
    """p50 / p90 of each stage over the lists of one run (lists with all four cameras only)."""
    full = [r for r in rows if r.get("cameras", 0) >= 4 and "latency" in r]
    out: dict = {"lists": len(rows), "lists_four_cameras": len(full)}
    for key in sorted({k for r in full for k in r}):
        vals = [r[key] for r in full if key in r]
        out[f"{key}_p50"] = float(np.percentile(vals, 50))
        out[f"{key}_p90"] = float(np.percentile(vals, 90))
    return out


def tracker_50_objects(frames: int = 80) -> dict:
    """Tracker + transformer predictor for 50 objects on two ring lanes (ms per update)."""
    from msight_edge_perception.pipeline import build_tracker
    from msight_edge_perception.tracking import GroundDetections

    tracker, name = build_tracker("transformer")
    rng = np.random.default_rng(0)
    n = 50
    radius = np.where(np.arange(n) % 2, 16.0, 20.5)
    phase = np.arange(n) * (4 * np.pi / n)
    times = []
    for f in range(frames + 10):
        t = f * 0.4
        a = phase + 6.0 * t / radius
        xy = np.column_stack([radius * np.cos(a), radius * np.sin(a)]) + rng.normal(0, 0.4, (n, 2))
        dets = GroundDetections.from_arrays(xy)
        t0 = time.perf_counter()
        tracker.update(dets, int(t * 1e9) + 1)
        if f >= 10:
            times.append((time.perf_counter() - t0) * 1e3)
    return {"predictor": name, "objects": n, "p50_ms": statistics.median(times), "p90_ms": float(np.percentile(times, 90))}


def run_phase1(args: argparse.Namespace) -> dict:
    """Every model variant ``--runs`` times (interleaved, so load from other processes hits them alike)."""
    from msight_shared.zenoh_config import ZenohSettings, open_session

    tmp = None
    if args.work_dir is None:
        tmp = tempfile.TemporaryDirectory(prefix="msight-phase1-")
        work = Path(tmp.name)
    else:
        work = args.work_dir
        work.mkdir(parents=True, exist_ok=True)
    try:
        load_before = os.getloadavg()
        site_path = prepare(args, work)
        from msight_shared.site import load_site

        n_cameras = len(load_site(site_path).cameras)
        models = [detector_model(m, work) for m in (args.model or [None])]
        lows = args.low_confidence or [None]
        detects = args.detect or ["windows"]
        variants = [(m, f"{label}, {mode}" + ("" if low is None else f", low {low}") + ("" if len(detects) == 1 else f", {det}"),
                     mode, low, det == "windows")
                    for m, label in models for mode in (args.mode or ["batched"]) for low in lows for det in detects]  # fmt: skip
        endpoint = f"tcp/127.0.0.1:{free_port()}"
        runs: dict[str, list[dict]] = {label: [] for _, label, _, _, _ in variants}
        with open_session(ZenohSettings(mode="router", listen=[endpoint])):
            time.sleep(0.5)
            for i in range(args.runs):
                for j, (model, label, mode, low, windows) in enumerate(variants):
                    config = _config(work, site_path, model, endpoint, args.threads, mode, low,
                                     early_alignment=args.align_warmup_s > 0, windows=windows)  # fmt: skip
                    runs[label].append(one_run(config, endpoint, args.seconds, args.warmup_lists, work / f"service-{i}-{j}.log",
                                               args.align_warmup_s, n_cameras))  # fmt: skip
        track = tracker_50_objects()
        result = {
            "what": "phase 1: frames in -> vehicle list published, four cameras, median over runs of per-run p50 (ms)",
            "frames": args.frames, "detect": detects, "detector_threads": args.threads, "cpus": os.cpu_count(), "runs": args.runs,
            "seconds_per_run": args.seconds,
            "load_avg_before": [round(x, 2) for x in load_before], "load_avg_after": [round(x, 2) for x in os.getloadavg()],
            "variants": {label: {"median_of_runs": _median_of_runs(rs), "per_run": rs} for label, rs in runs.items()},
            "tracker_predictor_50_objects": track,
        }  # fmt: skip
        return result
    finally:
        if tmp is not None:
            tmp.cleanup()


def _median_of_runs(runs: list[dict]) -> dict[str, float]:
    keys = sorted({k for r in runs for k in r if k.endswith("_p50") or k.endswith("_p90")})
    return {k: statistics.median([r[k] for r in runs if k in r]) for k in keys}
