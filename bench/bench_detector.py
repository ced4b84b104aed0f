"""Detector speed on this CPU: bare ``session.run`` vs the whole per-image path, 4 cameras, fp32 vs INT8,
whole frames vs the service's detection windows.

    .venv/bin/python bench/bench_detector.py [--model M.onnx] [--threads 2] [--runs 30] [--int8] [--json]
    .venv/bin/python bench/bench_detector.py --decode-load 4   # one image, alone vs beside 4 JPEG-decoding threads

The whole path is what the service runs per frame: letterbox, session.run, decode, class-aware NMS
(``OnnxDetector.detect_frames``). Bare and whole-path runs are interleaved (A, B, A, B, ...) so that
load from other processes on the shared cores hits both alike; medians are reported. Without
``--model`` it uses the shipped model, else exports a random-weight YOLOX-nano (needs torch).
The order of the measurements is shuffled every round. With the real frames and a model of free
input size, ``win_1`` / ``win_4`` are the whole path through the detection windows the service
plans for the real site's calibrations (``pipeline.WindowPlanner``), beside the whole frames. Inputs are real 1280x960 fisheye frames from ../shared/real-site when present, noise otherwise.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

from msight_edge_perception.detection.detector import DetectorSettings, OnnxDetector
from msight_edge_perception.detection.evaluate import CAMERAS, default_model_path, frame_sets
from msight_edge_perception.detection.letterbox import letterbox_into

REAL_SITE_FRAMES = Path(__file__).resolve().parents[2] / "shared" / "real-site" / "frames"


def load_frames(n_sets: int) -> list[dict[str, np.ndarray]]:
    if REAL_SITE_FRAMES.is_dir():
        sets = frame_sets(REAL_SITE_FRAMES)[: n_sets * 10 : 10]
        return [{c: cv2.imread(str(p)) for c, p in s.items()} for s in sets]
    rng = np.random.default_rng(0)
    return [{c: rng.integers(0, 255, (960, 1280, 3), dtype=np.uint8) for c in CAMERAS} for _ in range(n_sets)]


def model_path(arg: Path | None, img_size: int, tmp: Path) -> tuple[Path, str]:
    if arg is not None:
        return arg, "given"
    shipped = default_model_path()
    if shipped.is_file() and img_size == 640:
        return shipped, "shipped (trained)"
    from msight_train.detector.export import export_onnx
    from msight_train.detector.model import YOLOX

    return export_onnx(YOLOX().eval(), tmp / "random.onnx", (img_size, img_size)), "random weights"


def site_windows(det: OnnxDetector) -> dict:
    """The detection windows of the real site's four calibrated cameras, keyed by frame folder
    (the site file maps cameras to folders: NE's frames are in frames/NW and NW's in frames/NE)."""
    from msight_edge_perception.geometry.paths import resolve_site
    from msight_edge_perception.pipeline import camera_model, default_window_planner
    from msight_edge_perception.service import resolve_calibration
    from msight_shared.camera import load_calibration

    if not REAL_SITE_FRAMES.is_dir() or not det.resizable:
        return {}
    site = resolve_site("state-ellsworth")
    models = {c.id: camera_model(c.id, load_calibration(resolve_calibration(site, c)), c.roi_enu_m, site.enu) for c in site.cameras}
    windows = default_window_planner(models, det).windows(list(models))
    return {Path(str(c.source.uri)).name: windows[c.id] for c in site.cameras if c.id in windows}


def measure(det: OnnxDetector, frames: list[dict[str, np.ndarray]], runs: int, warmup: int) -> dict[str, float]:
    """Interleaved medians (ms): bare run (1 image), whole path (1 image), bare run (4), whole path (4 cameras),
    and the whole path through the detection windows (1 image, 4 cameras) when there are any."""
    one = {"NE": frames[0]["NE"]}
    bare1 = np.empty((1, 3, *det.input_hw), np.float32)
    letterbox_into(frames[0]["NE"], bare1[0])
    bare4 = np.empty((4, 3, *det.input_hw), np.float32)
    for i, c in enumerate(CAMERAS):
        letterbox_into(frames[0][c], bare4[i])
    wins = site_windows(det)
    times: dict[str, list[float]] = {"bare_1": [], "full_1": [], "bare_4": [], "full_4": []}
    if wins:
        times.update(win_1=[], win_4=[])
    post: list[float] = []
    order_rng = np.random.default_rng(0)
    for r in range(warmup + runs):
        fs = frames[r % len(frames)]
        one = {"NE": fs["NE"]}
        steps = (("bare_1", lambda: det.run_raw(bare1)), ("full_1", lambda one=one: det.detect_frames(one)),
                 ("bare_4", lambda: det.run_raw(bare4)), ("full_4", lambda fs=fs: det.detect_frames(fs)))  # fmt: skip
        if wins:
            steps += (("win_1", lambda one=one: det.detect_frames(one, wins)), ("win_4", lambda fs=fs: det.detect_frames(fs, wins)))
        for j in order_rng.permutation(len(steps)):  # shuffled: the first step of a round pays thread wake-up
            name, fn = steps[j]
            t0 = time.perf_counter()
            fn()
            if r >= warmup:
                times[name].append((time.perf_counter() - t0) * 1e3)
    raw = det.run_raw(bare1)
    from msight_edge_perception.detection.decode import postprocess
    from msight_edge_perception.detection.letterbox import LetterboxInfo

    info = LetterboxInfo(0.5, (960, 1280), (480, 640))
    for _ in range(runs):
        t0 = time.perf_counter()
        postprocess(raw[0], info, det.input_hw, det.thresholds)
        post.append((time.perf_counter() - t0) * 1e3)
    med = {k: round(statistics.median(v), 2) for k, v in times.items()}
    med["decode_nms_1"] = round(statistics.median(post), 3)
    med["ratio_full_over_bare_1"] = round(med["full_1"] / med["bare_1"], 3)
    med["ratio_full_over_bare_4"] = round(med["full_4"] / med["bare_4"], 3)
    if wins:
        med["ratio_win_over_full_4"] = round(med["win_4"] / med["full_4"], 3)
        med["window_input_hw"] = list(next(iter(wins.values())).input_hw)
    med["detections_frame0"] = len(det.detect_frames(one)["NE"].detections)
    return med


def under_decode_load(det: OnnxDetector, frames: list[dict[str, np.ndarray]], n_threads: int, rounds: int = 3,
                      calls: int = 40) -> dict[str, list[float]]:  # fmt: skip
    """One-image whole path (ms, median of ``calls``), alone and while ``n_threads`` threads decode
    real JPEGs at 5 fps each, as the service's camera threads do; ``rounds`` times in turn."""
    import threading

    files = sorted(REAL_SITE_FRAMES.glob("*/*.jpg"))[:80] if REAL_SITE_FRAMES.is_dir() else []
    blobs = [p.read_bytes() for p in files] or [cv2.imencode(".jpg", frames[0]["NE"])[1].tobytes()]
    imgs = [fs["NE"] for fs in frames]
    stop = threading.Event()

    def decode(offset: int) -> None:
        k = offset
        while not stop.is_set():
            t0 = time.perf_counter()
            cv2.imdecode(np.frombuffer(blobs[k % len(blobs)], np.uint8), cv2.IMREAD_COLOR)
            k += 1
            stop.wait(max(0.0, 0.2 - (time.perf_counter() - t0)))

    def median_call() -> float:
        ts = []
        for i in range(calls):
            t0 = time.perf_counter()
            det.detect_frames({"NE": imgs[i % len(imgs)]})
            ts.append((time.perf_counter() - t0) * 1e3)
            time.sleep(0.02)  # the service's detector also idles between frames
        return round(statistics.median(ts), 2)

    out: dict[str, list[float]] = {"alone": [], f"beside_{n_threads}_decoders": []}
    for _ in range(rounds):
        out["alone"].append(median_call())
        stop.clear()
        threads = [threading.Thread(target=decode, args=(i * 7,), daemon=True) for i in range(n_threads)]
        for t in threads:
            t.start()
        out[f"beside_{n_threads}_decoders"].append(median_call())
        stop.set()
        for t in threads:
            t.join()
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--model", type=Path, default=None)
    p.add_argument("--img-size", type=int, default=640)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--runs", type=int, default=30)
    p.add_argument("--warmup", type=int, default=5)
    p.add_argument("--int8", action="store_true", help="also quantize (static QDQ) and measure the INT8 model")
    p.add_argument("--int8-model", type=Path, default=None, help="measure this INT8 file instead of quantizing")
    p.add_argument("--decode-load", type=int, default=0, metavar="THREADS",
                   help="instead: one image alone vs beside THREADS threads decoding JPEGs at 5 fps")  # fmt: skip
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    frames = load_frames(8)
    with tempfile.TemporaryDirectory() as tmp:
        path, origin = model_path(args.model, args.img_size, Path(tmp))
        results = {"model": str(path), "weights": origin, "threads": args.threads, "runs": args.runs,
                   "input": "real-site 1280x960" if REAL_SITE_FRAMES.is_dir() else "noise 1280x960"}  # fmt: skip
        det = OnnxDetector(DetectorSettings(model_path=path, num_threads=args.threads))
        if args.decode_load:
            for _ in range(args.warmup):
                det.detect_frames({"NE": frames[0]["NE"]})
            results["one_image_ms"] = under_decode_load(det, frames, args.decode_load)
            sys.stdout.write(json.dumps(results, indent=None if args.json else 2) + "\n")
            return 0
        results["fp32"] = measure(det, frames, args.runs, args.warmup)
        results["fp32"]["file_mb"] = round(path.stat().st_size / 2**20, 2)
        int8 = args.int8_model
        if args.int8 and int8 is None:
            from msight_edge_perception.detection.quantize import quantize_int8

            int8 = quantize_int8(path, Path(tmp) / "int8.onnx", [f[c] for f in frames for c in CAMERAS][:16], det.input_hw)
        if int8 is not None:
            det8 = OnnxDetector(DetectorSettings(model_path=int8, num_threads=args.threads))
            results["int8"] = measure(det8, frames, args.runs, args.warmup)
            results["int8"]["file_mb"] = round(Path(int8).stat().st_size / 2**20, 2)
    if args.json:
        sys.stdout.write(json.dumps(results) + "\n")
    else:
        sys.stdout.write(json.dumps(results, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
