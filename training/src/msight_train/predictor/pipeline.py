"""The whole predictor run: data -> scenes -> split -> train -> held-out comparison -> ONNX.

The held-out comparison scores the transformer (through the exported ONNX file, i.e. what the
edge runs), constant velocity and constant turn rate on the same held-out scenes, with clean
histories and with noisy ones (0.3 m, roughly the tracker's position error).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from msight_edge_perception.tracking import ConstantTurnRate, ConstantVelocity, OnnxPredictor
from msight_train.predictor.dataset import (
    Scenes,
    Trajectories,
    build_scenes,
    load_twin_recording,
    split_at,
    time_cut,
    tracked_scenes,
)
from msight_train.predictor.evaluate import fde, mean_only

log = logging.getLogger(__name__)
EVAL_NOISE_M = (0.0, 0.3)


@dataclass(frozen=True)
class PipelineOptions:
    recordings: list[Path] = field(default_factory=list)
    synthetic_minutes: float | None = None
    out: Path = Path("predictor.onnx")
    minutes: float = 12.0
    held_out: float = 0.2
    noise_max_m: float = 0.3
    offset_noise_max_m: float = 0.0
    d_ff: int = 512
    n_freq: int = 6
    threads: int = 1
    seed: int = 0
    batch_scenes: int = 8
    tracked_seeds: int = 0
    tracked_phases: tuple[int, ...] = (0, 1, 2, 3)
    init_from: Path | None = None
    lr: float = 4e-4
    int8: bool = True  # also write the int8 copy the edge runs (``quantize.write_int8_copy``)


def load_scenes(opts: PipelineOptions) -> tuple[Scenes, Scenes, dict[str, Scenes], dict]:
    """Train / validation / test scenes; each recording is split by time on its own.

    With ``tracked_seeds`` the training data also holds scenes whose histories are the tracker's
    output on simulated detections (``tracked_scenes``), split at the same times; the test then
    has both kinds: ``truth`` histories and ``tracked`` histories.
    """
    sources: list[tuple[str, Trajectories]] = []
    if opts.synthetic_minutes:
        from msight_train.predictor.synthetic import simulate

        sources.append((f"synthetic:{opts.synthetic_minutes}min:seed{opts.seed}", simulate(opts.synthetic_minutes * 60, opts.seed)))
    for path in opts.recordings:
        sources.append((str(path), load_twin_recording(path)))
    if not sources:
        raise ValueError("no data: give --recording or --synthetic-minutes")
    parts: dict[str, list[Scenes]] = {"train": [], "val": [], "test_truth": [], "test_tracked": []}
    info = {}
    for name, traj in sources:
        probes = traj.objects_named("probe")  # the probe-trip vehicles are never training targets
        kinds = {"truth": build_scenes(traj, context_only=probes)}
        if opts.tracked_seeds:
            kinds["tracked"] = tracked_scenes(traj, seeds=tuple(range(opts.tracked_seeds)), phases=opts.tracked_phases,
                                              context_only=probes)
        cut = time_cut(kinds["truth"], opts.held_out)
        info[name] = {"objects": len(traj.first), "minutes": traj.n_frames * 0.1 / 60, "test_from_s": cut / 10.0,
                      "context_only_objects": [str(traj.names[k]) for k in probes] if traj.names is not None else []}  # fmt: skip
        for kind, scenes in kinds.items():
            rest, test = split_at(scenes, cut)
            train, val = split_at(rest, time_cut(rest, 0.1))
            parts["train"].append(train)
            parts["val"].append(val)
            parts[f"test_{kind}"].append(test)
            info[name][kind] = {"scenes": scenes.n_scenes, "train": train.n_scenes, "val": val.n_scenes, "test": test.n_scenes}
    tests = {k.removeprefix("test_"): concat(v) for k, v in parts.items() if k.startswith("test_") and v}
    return concat(parts["train"]), concat(parts["val"]), tests, info


def concat(parts: list[Scenes]) -> Scenes:
    if len(parts) == 1:
        return parts[0]
    starts, offset = [], 0
    for p in parts:
        starts.append(p.start[:-1] + offset)
        offset += int(p.start[-1])
    cat = {f: np.concatenate([getattr(p, f) for p in parts]) for f in
           ("past", "future", "future_valid", "future_heading_deg", "n_real_past", "class_id", "anchor_frame")}  # fmt: skip
    return Scenes(start=np.concatenate([*starts, [offset]]).astype(np.int64), **cat)


def compare(tests: dict[str, Scenes], onnx_path: Path | None) -> dict[str, dict]:
    """FDE@1.2 s of each predictor on the held-out scenes: truth histories clean and with 0.3 m
    noise, and (when built) the tracker's histories of noisy detections."""
    predictors = {"cv_last_step": mean_only(ConstantVelocity(n_fit=2).predict),
                  "cv_fit3": mean_only(ConstantVelocity(n_fit=3).predict),
                  "ctrv": mean_only(ConstantTurnRate().predict)}  # fmt: skip
    if onnx_path is not None:
        predictors["transformer"] = mean_only(OnnxPredictor(onnx_path, intra_op_threads=1).predict)
    out: dict[str, dict] = {}
    cases = [(f"truth_noise_{n:.1f}m", "truth", n) for n in EVAL_NOISE_M] + [("tracked", "tracked", 0.0)]
    for key, kind, noise in cases:
        if kind in tests:
            out[key] = {name: fde(fn, tests[kind], noise_m=noise, seed=1) for name, fn in predictors.items()}
    return out


def run_pipeline(opts: PipelineOptions) -> dict:
    from msight_train.predictor.export import export_onnx, load_onnx_weights, onnx_config
    from msight_train.predictor.model import PredictorConfig, TrajectoryPredictor
    from msight_train.predictor.train import TrainConfig, train

    train_set, val_set, tests, info = load_scenes(opts)
    log.info("data: %s", info)
    if min(train_set.n_scenes, val_set.n_scenes, tests["truth"].n_scenes) == 0:
        raise ValueError(f"too little data for train / validation / test: {info}")
    model_cfg = PredictorConfig(d_ff=opts.d_ff, n_freq=opts.n_freq)
    init = None
    if opts.init_from is not None:
        init = load_onnx_weights(TrajectoryPredictor(onnx_config(opts.init_from)), opts.init_from)
        model_cfg = init.cfg
    train_cfg = TrainConfig(max_minutes=opts.minutes, noise_max_m=opts.noise_max_m, offset_noise_max_m=opts.offset_noise_max_m, threads=opts.threads, seed=opts.seed,
                            batch_scenes=opts.batch_scenes, lr=opts.lr)
    model, log_ = train(train_set, val_set, model_cfg, train_cfg, init=init)
    export_onnx(model, opts.out, extra_metadata={"data": ",".join(info), "steps": str(log_["steps"])})
    report = {"data": info, "training": log_, "test": compare(tests, opts.out), "onnx": str(opts.out),
              "init_from": str(opts.init_from) if opts.init_from else None}
    from msight_train.predictor.quantize import remove_stale_copy, write_int8_copy

    if opts.int8:
        report["int8"] = write_int8_copy(opts.out, tests["truth"])
    else:
        report["int8"] = {"written": False, "removed_stale_copy": remove_stale_copy(opts.out)}
    return report
