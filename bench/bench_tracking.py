"""Tracker + predictor time per frame for a busy scene on this CPU (issue goal: 50 objects <= 5 ms).

    .venv/bin/python bench/bench_tracking.py [--objects 50] [--frames 150] [--threads 1] [--json]

50 vehicles on the roundabout's two rings and its legs, detected every 0.4 s with 0.5 m noise,
5 % of detections dropped and one false alarm per frame. Timed per ``Tracker.update`` call,
which includes the Kalman filters, the IoU + Hungarian association, births / deletions and one
predictor call over all targets. Variants run interleaved frame by frame (so load from other
processes hits them alike) and medians are reported: the ONNX transformer in the loop (the int8
copy the edge runs, ``transformer_int8``, and the float file, ``transformer_onnx``), CV and CTRV
in the loop, and plain Kalman association; plus each ONNX predictor call alone. Besides wall
time, ``*_cpu_p50_ms`` is the process CPU time per call (onnxruntime runs in the calling thread
with 1 intra-op thread): on a box shared with other work it is the cost the call would have on
a core of its own; the 1-minute load average is printed with it.
Bounded: a few seconds of CPU.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time

import numpy as np

from msight_edge_perception.tracking import (
    DEFAULT_MODEL,
    INT8_MODEL,
    ConstantTurnRate,
    ConstantVelocity,
    GroundDetections,
    OnnxPredictor,
    Tracker,
    TrackerConfig,
)

NS = 1_000_000_000


def scene(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per vehicle: ring radius (0 = straight leg), phase / course (rad), speed (m/s), start (2,)."""
    rng = np.random.default_rng(seed)
    n_leg = n // 5
    n_ring = n - n_leg
    radius = np.concatenate([np.where(np.arange(n_ring) % 2, 16.0, 20.0), np.zeros(n_leg)])
    phase = np.concatenate([np.arange(n_ring) * (4 * np.pi / n_ring), np.radians(45.0 + 90.0 * (np.arange(n_leg) % 4))])
    speed = np.concatenate([np.where(np.arange(n_ring) % 2, 6.0, 7.0), rng.uniform(8, 12, n_leg)])
    start = np.concatenate([np.zeros((n_ring, 2)), (24.0 + 3.0 * np.arange(n_leg))[:, None]
                            * np.column_stack([np.cos(phase[n_ring:]), np.sin(phase[n_ring:])])])  # fmt: skip
    return radius, phase, speed, start


def positions(radius, phase, speed, start, t_s: float) -> np.ndarray:
    ring = radius > 0
    a = phase + np.where(ring, speed * t_s / np.maximum(radius, 1.0), 0.0)
    on_ring = np.column_stack([radius * np.cos(a), radius * np.sin(a)])
    on_leg = start + speed[:, None] * t_s * np.column_stack([np.cos(phase), np.sin(phase)])
    return np.where(ring[:, None], on_ring, on_leg)


def frame_detections(world, t_s: float, rng: np.random.Generator) -> GroundDetections:
    xy = positions(*world, t_s)
    keep = rng.random(len(xy)) > 0.05
    noisy = xy[keep] + rng.normal(0.0, 0.5, (int(keep.sum()), 2))
    noisy = np.vstack([noisy, rng.uniform(-45, 45, (1, 2))])
    return GroundDetections.from_arrays(noisy, length_m=4.6, width_m=1.9)


def measure(n_objects: int, frames: int, threads: int) -> dict:
    world = scene(n_objects)
    onnx = OnnxPredictor(DEFAULT_MODEL, intra_op_threads=threads)
    int8 = OnnxPredictor(INT8_MODEL, intra_op_threads=threads)
    variants = {
        "transformer_int8": Tracker(TrackerConfig(association="predictor"), predictor=int8),
        "transformer_onnx": Tracker(TrackerConfig(association="predictor"), predictor=onnx),
        "ctrv": Tracker(TrackerConfig(association="predictor"), predictor=ConstantTurnRate()),
        "cv": Tracker(TrackerConfig(association="predictor"), predictor=ConstantVelocity()),
        "kalman_only": Tracker(TrackerConfig(association="kalman")),
    }
    times: dict[str, list[float]] = {k: [] for k in variants}
    cpu: dict[str, list[float]] = {k: [] for k in variants}
    predict_only: dict[str, list[float]] = {"onnx": [], "int8": []}
    rng = np.random.default_rng(1)
    warmup = 10
    for f in range(frames + warmup):
        t_s = f * 0.4
        dets = frame_detections(world, t_s, rng)
        for name, tracker in variants.items():
            t0, c0 = time.perf_counter(), time.process_time()
            out = tracker.update(dets, int(t_s * NS) + 1)
            dt, dc = time.perf_counter() - t0, time.process_time() - c0
            if f >= warmup:
                times[name].append(dt * 1e3)
                cpu[name].append(dc * 1e3)
        if f >= warmup:
            past = np.stack([positions(*world, t_s - 0.4 * k) for k in range(5, -1, -1)], axis=1)
            for name, predictor in (("onnx", onnx), ("int8", int8)):
                t0 = time.perf_counter()
                predictor.predict(past)
                predict_only[name].append((time.perf_counter() - t0) * 1e3)
    result = {"objects": n_objects, "frames": frames, "onnx_threads": threads,
              "targets_last_frame": variants["transformer_onnx"].n_targets, "reported_last_frame": len(out)}  # fmt: skip
    for name, ts in times.items():
        result[f"{name}_p50_ms"] = statistics.median(ts)
        result[f"{name}_p90_ms"] = float(np.percentile(ts, 90))
        result[f"{name}_cpu_p50_ms"] = statistics.median(cpu[name])
    for name, ts in predict_only.items():
        result[f"{name}_predict_only_p50_ms"] = statistics.median(ts)
    result["load_average_1min"] = os.getloadavg()[0]
    return result


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--objects", type=int, default=50)
    parser.add_argument("--frames", type=int, default=150)
    parser.add_argument("--threads", type=int, default=1, help="onnxruntime intra-op threads")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    result = measure(args.objects, args.frames, args.threads)
    if args.json:
        sys.stdout.write(json.dumps(result) + "\n")
    else:
        for key, value in result.items():
            sys.stdout.write(f"{key:32s} {value:.3f}\n" if isinstance(value, float) else f"{key:32s} {value}\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
