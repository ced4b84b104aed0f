"""The paper's detection/tracking and prediction tables on the twin: capture (cached) -> replay -> metrics."""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from pathlib import Path

from msight_edge_perception.evaluation.capture import (
    CAMERAS,
    Capture,
    CaptureConfig,
    EvalError,
    file_sha256,
    load_or_build,
)
from msight_edge_perception.evaluation.replay import (
    TruthNoise,
    describe_noise,
    replay,
    score,
    stage_medians,
    trip_frames,
)
from msight_edge_perception.evaluation.report import TRACKING_KEYS, prediction_markdown, tracking_markdown, trip_figure
from msight_edge_perception.settings import CONFIDENCE_THRESHOLD, LOW_CONFIDENCE_THRESHOLD

log = logging.getLogger(__name__)
# Detections are cached down to this score; the operating threshold (--confidence) applies at replay,
# so a threshold sweep needs no second render.
CAPTURE_CONFIDENCE = 0.05


@dataclass(frozen=True)
class EvalSpec:
    site_yaml: Path
    seed: int
    detector: str = "onnx"  # "onnx" (the model) or "truth" (labelled ablation)
    model: Path | None = None
    predictor: str = "transformer"
    predictor_model: Path | None = None
    calibration: str = "plausible"
    drift_days: float = 0.0
    trips: tuple[str, ...] | None = None
    align: bool = True
    drift: bool = True
    pre_roll_s: float = 4.0
    cache_dir: Path | None = None
    noise: TruthNoise = TruthNoise()
    confidence: float = CONFIDENCE_THRESHOLD  # detector operating threshold (onnx), the service's
    low_confidence: float | None = LOW_CONFIDENCE_THRESHOLD  # the tracker's low-score stage up to ``confidence``; None: off
    windows: bool = True  # detect through the service's detection windows (False: whole frames)


def parse_cameras(text: str) -> list[str]:
    cams = [c.strip().upper() for c in text.split(",") if c.strip()]
    bad = [c for c in cams if c not in CAMERAS]
    if not cams or bad or len(set(cams)) != len(cams):
        raise EvalError(f"--cameras must be distinct ids among {','.join(CAMERAS)}, got {text!r}")
    return cams


def capture_for(spec: EvalSpec, cameras: list[str] | None = None) -> tuple[Capture, str]:
    """The cached or freshly rendered capture, and the detector key to replay with.

    With ``spec.windows`` (and a model that runs them) the detections are those of the detection
    windows the service plans for ``cameras`` present (default: all four), a key of their own.
    """
    detector, key = None, "truth"
    window_cameras = None
    if spec.detector == "onnx":
        from msight_edge_perception.detection.evaluate import default_model_path
        from msight_edge_perception.pipeline import build_detector

        path = spec.model or default_model_path()
        if not path.is_file():
            raise EvalError(f"no detector model at {path}: train one (docs/detector.md), pass --model, "
                            "or run the labelled ablation with --detector truth")  # fmt: skip
        detector, name = build_detector(path, confidence=CAPTURE_CONFIDENCE)
        if detector is None:
            raise EvalError(name)
        key = f"{path.name}:{file_sha256(path)}@{CAPTURE_CONFIDENCE}"
        if spec.windows and getattr(detector, "resizable", False):
            window_cameras = tuple(sorted(cameras or CAMERAS))
            from msight_edge_perception.geometry.fusion import FusionSettings
            from msight_edge_perception.pipeline import WINDOW_PLAN_VERSION, Pipeline

            # planned by pipeline.default_window_planner (a replay with another band or range reads them as stale)
            key += (f":windows{WINDOW_PLAN_VERSION}-m{FusionSettings().margin_m:g}-f{Pipeline.fallback_range_m:g}-"
                    + "-".join(window_cameras))  # fmt: skip
    elif spec.detector != "truth":
        raise EvalError(f"--detector must be onnx or truth, got {spec.detector!r}")
    cfg = CaptureConfig(seed=spec.seed, site_yaml=spec.site_yaml.resolve(), calibration=spec.calibration,
                        drift_days=spec.drift_days, trips=spec.trips, align=spec.align, drift=spec.drift,
                        pre_roll_s=spec.pre_roll_s)  # fmt: skip
    return load_or_build(cfg, spec.cache_dir, detector, key, window_cameras), key


def _detector_label(spec: EvalSpec, key: str) -> str:
    if spec.detector == "truth":
        return "ABLATION: twin truth boxes + noise " + ", ".join(f"{k}={v}" for k, v in describe_noise(spec.noise).items())
    low = f", low-score stage from {spec.low_confidence}" if spec.low_confidence else ""
    return f"YOLOX-nano ONNX {key.split('@')[0]}, confidence >= {spec.confidence}{low}"


def _meta(spec: EvalSpec, cap: Capture, key: str, predictor: str, cameras: list[str]) -> dict:
    return {
        "cameras": cameras, "seed": spec.seed, "detector": _detector_label(spec, key), "predictor": predictor,
        "geometry": ", ".join(f"{c} {cap.geometry_source[c]}" for c in cameras), "calibration": spec.calibration,
        "drift_days": spec.drift_days, "alignment": "ECC ray model, first frames of each clip" if spec.align else "off",
        "trips": len(cap.truths if spec.trips is None else spec.trips),
    }  # fmt: skip


def tracking_result(spec: EvalSpec, cameras: list[str], out_dir: Path | None = None) -> dict:
    """The main-result table's row for a camera setup (mean of trips), per trip, pooled."""
    t0 = time.perf_counter()
    cap, key = capture_for(spec, cameras)
    run = replay(cap, cameras, key, predictor=spec.predictor, predictor_model=spec.predictor_model, noise=spec.noise,
                 confidence=spec.confidence, low_confidence=spec.low_confidence)  # fmt: skip
    metrics = score(cap, run)
    result = _meta(spec, cap, key, run.predictor, cameras)
    result.update({k: metrics["overall"][k] for k in TRACKING_KEYS})
    result["per_trip"] = {t: {"manoeuvre": cap.manoeuvres.get(t, ""), **m} for t, m in metrics["per_trip"].items()}
    result["pooled"] = metrics["pooled"]
    result["stage_ms_median"] = stage_medians(run)
    result["timing_s"] = {**cap.timing_s, "replay_s": run.wall_s, "total_s": time.perf_counter() - t0}
    result["alignment_report"] = cap.alignment_report
    if out_dir is not None:
        _write(out_dir, f"tracking-{'-'.join(cameras)}-seed{spec.seed}-{spec.detector}", tracking_markdown(result),
               trip_frames(cap, run), f"Twin seed {spec.seed}, {' + '.join(cameras)}: truth (blue), detections by track id")  # fmt: skip
        result["outputs"] = str(out_dir)
    return result


def prediction_result(spec: EvalSpec, out_dir: Path | None = None, baselines: tuple[str, ...] = ()) -> dict:
    """The prediction table (FDE at 1.2 s, four cameras): per trip and overall, plus other predictors."""
    t0 = time.perf_counter()
    cap, key = capture_for(spec)
    cams = list(CAMERAS)
    run = replay(cap, cams, key, predictor=spec.predictor, predictor_model=spec.predictor_model, noise=spec.noise,
                 confidence=spec.confidence, low_confidence=spec.low_confidence)  # fmt: skip
    metrics = score(cap, run)
    result = _meta(spec, cap, key, run.predictor, cams)
    result.update(_prediction_view(metrics["overall"], metrics["pooled"]))
    result["per_trip"] = {t: {"manoeuvre": cap.manoeuvres.get(t, ""), **_prediction_view(m, m), "predictions": m["predictions"]}
                          for t, m in metrics["per_trip"].items()}  # fmt: skip
    result["pooled"] = metrics["pooled"]
    result["baselines"] = {}
    for name in baselines:
        other = score(cap, replay(cap, cams, key, predictor=name, noise=spec.noise, confidence=spec.confidence,
                                   low_confidence=spec.low_confidence))
        result["baselines"][name] = {**_prediction_view(other["overall"], other["pooled"]), "mota": other["overall"]["mota"]}
    result["timing_s"] = {**cap.timing_s, "total_s": time.perf_counter() - t0}
    if out_dir is not None:
        _write(out_dir, f"prediction-seed{spec.seed}-{spec.detector}", prediction_markdown(result), trip_frames(cap, run),
               f"Twin seed {spec.seed}, four cameras: truth (blue), detections by track id")  # fmt: skip
        result["outputs"] = str(out_dir)
    return result


def _prediction_view(mean: dict, pooled: dict) -> dict:
    """The paper's prediction table: FP rate over pooled predictions, FDEs as means of trips."""
    return {"fp_rate": pooled["pred_fp_rate"], "fde_lat_m": mean["fde_lat_m"], "fde_lon_m": mean["fde_lon_m"],
            "fde_lat_all_m": mean["fde_lat_all_m"], "fde_lon_all_m": mean["fde_lon_all_m"]}  # fmt: skip


def _write(out_dir: Path, stem: str, markdown: str, trips: dict, title: str) -> None:
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / f"{stem}.md").write_text(markdown, encoding="utf-8")
    trip_figure(trips, out_dir / f"{stem}.png", title)

