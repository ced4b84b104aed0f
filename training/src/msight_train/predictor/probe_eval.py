"""Tracker + predictor on the twin's probe trips, scored with the paper's metrics.

    .venv/bin/python -m msight_train.predictor.probe_eval --recording sites/state-ellsworth/twin/traffic.npz \\
        --trips sites/state-ellsworth/twin/probe_trips.csv.gz --model services/.../models/predictor.onnx

No camera is simulated here: every road user of the recording within ``range_m`` becomes a
ground detection at 2.5 Hz with Gaussian error along / across its heading (``sigma_lon_m`` /
``sigma_lat_m``), a ``p_drop`` chance of being missed and ``false_per_frame`` false alarms, so
what is measured is the tracker and the predictor, not the detector. The same detections feed
one tracker per predictor (transformer, CTRV, CV, and plain Kalman association with CV
predictions); the probes' 50 Hz truth scores each with ``msight_edge_perception.metrics``.
"""

from __future__ import annotations

import argparse
import csv
import gzip
import json
import sys
from pathlib import Path

import numpy as np

from msight_edge_perception.metrics import MetricsConfig, PerceivedFrame, TruthTrajectory, evaluate_trips
from msight_edge_perception.tracking import (
    ConstantTurnRate,
    ConstantVelocity,
    OnnxPredictor,
    Tracker,
    TrackerConfig,
)
from msight_train.predictor.dataset import DetectionNoise, load_twin_recording, simulated_detections

NS = 1_000_000_000


def read_probe_trips(path: Path) -> dict[str, TruthTrajectory]:
    """The twin's probe truth (gzip CSV, 50 Hz). Its ``heading_deg`` is counter-clockwise from east
    (the recording's convention); converted here to MSight's clockwise from north."""
    rows: dict[str, list[tuple[float, float, float, float]]] = {}
    with gzip.open(path, "rt") as f:
        for r in csv.DictReader(f):
            rows.setdefault(r["trip"], []).append((float(r["t_s"]), float(r["x_m"]), float(r["y_m"]), float(r["heading_deg"])))
    out = {}
    for name, vals in rows.items():
        a = np.array(vals)
        out[name] = TruthTrajectory(np.round(a[:, 0] * NS).astype(np.int64), a[:, 1:3], (90.0 - a[:, 3]) % 360.0)
    return out


def run(recording: Path, trips: Path, model: Path | None, *, seed: int = 0, sigma_lat_m: float = 0.5,
        sigma_lon_m: float = 0.7, p_drop: float = 0.1, false_per_frame: float = 1.0, range_m: float = 90.0,
        train_until_s: float | None = None) -> dict:  # fmt: skip
    traj = load_twin_recording(recording)
    noise = DetectionNoise(sigma_lat_m, sigma_lon_m, p_drop, false_per_frame, range_m)
    truths = read_probe_trips(trips)
    variants: dict[str, Tracker] = {}
    if model is not None:
        onnx = OnnxPredictor(model)
        variants["transformer"] = Tracker(TrackerConfig(association="predictor"), predictor=onnx)
        variants["kalman_assoc_transformer_pred"] = Tracker(TrackerConfig(association="kalman"), predictor=onnx)
    variants["ctrv"] = Tracker(TrackerConfig(association="predictor"), predictor=ConstantTurnRate())
    variants["cv"] = Tracker(TrackerConfig(association="predictor"), predictor=ConstantVelocity())
    variants["kalman_assoc_cv_pred"] = Tracker(TrackerConfig(association="kalman"), predictor=ConstantVelocity())
    frames: dict[str, list[PerceivedFrame]] = {k: [] for k in variants}
    rng = np.random.default_rng(seed)
    for frame in range(0, traj.n_frames, 4):  # 2.5 Hz on the 10 Hz clock
        dets, _, _ = simulated_detections(traj, frame, rng, noise)
        t_ns = frame * NS // 10
        for name, tracker in variants.items():
            out = tracker.update(dets, t_ns + 1)
            frames[name].append(PerceivedFrame(t_ns, out.track_id, out.xy_enu_m, out.pred_mean_enu_m, out.pred_dt_s))
    result: dict[str, object] = {"detections": {"sigma_lat_m": sigma_lat_m, "sigma_lon_m": sigma_lon_m, "p_drop": p_drop,
                                                "false_per_frame": false_per_frame, "rate_hz": 2.5, "seed": seed}}  # fmt: skip
    for name, fr in frames.items():
        result[name] = evaluate_trips({trip: (truth, fr) for trip, truth in truths.items()}, MetricsConfig())
    if train_until_s is not None:
        held = [t for t, tr in truths.items() if tr.t_ns[0] / NS >= train_until_s]
        result["held_out_trips"] = held
        for name, fr in frames.items():
            sub = {t: (truths[t], fr) for t in held}
            result[f"{name}_held_out"] = evaluate_trips(sub, MetricsConfig())["overall"] if sub else None
    return result


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--recording", type=Path, required=True)
    parser.add_argument("--trips", type=Path, required=True)
    parser.add_argument("--model", type=Path)
    parser.add_argument("--train-until-s", type=float, help="trips starting after this time are held out")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    result = run(args.recording, args.trips, args.model, seed=args.seed, train_until_s=args.train_until_s)
    text = json.dumps(result, indent=1)
    if args.out:
        args.out.write_text(text + "\n")
    summary = {k: {m: v["overall"][m] for m in ("fn_rate", "fp_rate", "id_switches", "mota", "fde_lat_m", "fde_lon_m")}
               for k, v in result.items() if isinstance(v, dict) and "overall" in v}  # fmt: skip
    sys.stdout.write(json.dumps(summary, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
