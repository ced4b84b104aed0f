"""Replay a cached twin capture through localization, fusion, tracking and prediction; score it.

The very ``Pipeline`` of the service runs here (``step_detections``: the detect stage was done when
the capture was rendered), one fresh tracker per clip, for the cameras of a setup; the wire
``VehicleList``s it produces are what the paper's metrics (``metrics.evaluate_trips``) judge.

Detections come from the ONNX model (the honest path) or, for the labelled ablation only, from
``TruthDetector``: the renderer's truth boxes with misses, occlusion, pixel noise and false alarms
added. The ablation measures localization, fusion and tracking on their own, with a detector of
known quality; it is never used by the service.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field

import numpy as np

from msight_edge_perception.detection.detections import Detections
from msight_edge_perception.detection.detector import FrameResult
from msight_edge_perception.evaluation.capture import CAMERAS, Capture, TruthBoxes
from msight_edge_perception.geometry.fusion import FusionSettings
from msight_edge_perception.metrics import (
    MetricsConfig,
    PerceivedFrame,
    TruthTrajectory,
    evaluate_trips,
    frames_from_vehicle_lists,
)
from msight_edge_perception.pipeline import Pipeline, build_tracker, camera_model, confidence_split, exclusion_polygons
from msight_edge_perception.settings import CONFIDENCE_THRESHOLD
from msight_edge_perception.sources import Frame
from msight_shared.contracts import VehicleList
from msight_shared.site import load_site

log = logging.getLogger(__name__)
_NO_IMAGE = np.zeros((0, 0, 3), np.uint8)


@dataclass(frozen=True)
class TruthNoise:
    """ABLATION ONLY (``TruthDetector``): how the truth boxes are degraded into detections.

    ``min_visible``: objects less visible than this (occluded) are missed; ``miss_rate``: further
    random misses; ``centre_sigma_px``: Gaussian noise on the box centre (the ground point);
    ``false_alarms_per_frame``: Poisson mean of spurious boxes inside the image circle.
    """

    min_visible: float = 0.3
    miss_rate: float = 0.05
    centre_sigma_px: float = 1.0
    false_alarms_per_frame: float = 0.2
    confidence: float = 0.9


class TruthDetector:
    """ABLATION ONLY: detections made from the twin's truth boxes plus ``TruthNoise``. Clearly not a
    detector: it needs the truth, which only the twin has; the service never uses it."""

    name = "truth boxes + noise (ablation)"

    def __init__(self, noise: TruthNoise, seed: int) -> None:
        self.noise, self.seed = noise, seed

    def detections(self, truth: TruthBoxes, circle: object, key: Sequence[int]) -> Detections:
        n = self.noise
        rng = np.random.default_rng([self.seed, 41, *key])
        keep = (truth.visible >= n.min_visible) & (rng.random(len(truth.visible)) >= n.miss_rate)
        boxes = truth.xyxy[keep].astype(np.float64)
        shift = rng.normal(0.0, n.centre_sigma_px, (len(boxes), 2))
        boxes = boxes + np.concatenate([shift, shift], axis=1)
        n_fa = int(rng.poisson(n.false_alarms_per_frame))
        r = circle.radius_px * 0.9 * np.sqrt(rng.random(n_fa))  # type: ignore[attr-defined]
        a = rng.uniform(0.0, 2 * np.pi, n_fa)
        cx, cy = circle.cx_px + r * np.cos(a), circle.cy_px + r * np.sin(a)  # type: ignore[attr-defined]
        fa = np.column_stack([cx - 6, cy - 4, cx + 6, cy + 4])
        xyxy = np.vstack([boxes, fa]) if n_fa else boxes
        cls = np.concatenate([truth.class_id[keep], np.zeros(n_fa, np.int64)])
        conf = np.full(len(xyxy), n.confidence, np.float32)
        xyxy = np.maximum(xyxy, 0.0)
        xyxy[:, 2:] = np.maximum(xyxy[:, 2:], xyxy[:, :2])
        return Detections(xyxy.astype(np.float32), cls, conf)


@dataclass
class ReplayResult:
    """Vehicle lists per clip (window), their tracks per cycle, and the stage times."""

    lists: list[list[VehicleList]]
    predictor: str
    stage_ms: dict[str, list[float]] = field(default_factory=dict)
    wall_s: float = 0.0


def replay(cap: Capture, cameras: Sequence[str], detector: str, *, predictor: str = "transformer",
           predictor_model=None, fusion: FusionSettings | None = None, noise: TruthNoise | None = None,
           confidence: float = CONFIDENCE_THRESHOLD, low_confidence: float | None = None,
           fallback_range_m: float = 50.0) -> ReplayResult:  # noqa: ANN001  # fmt: skip
    """Run the pipeline over every clip of ``cap`` with the cameras of the setup.

    ``detector``: ``"truth"`` (ablation) or the model key of ``cap.detections``; ``confidence``: the
    operating threshold applied to the cached model detections; ``low_confidence`` (below it):
    the detections down to it feed the tracker's low-score stage (``Pipeline.high_confidence``).
    """
    floor, high = confidence_split(confidence, low_confidence or 0.0)
    if detector == "truth":
        high = 0.0  # the ablation's boxes all have one score
    site = load_site(cap.config["site_yaml"])
    rois = {c.id: c.roi_enu_m for c in site.cameras}
    models = {c: camera_model(c, cap.geometry[c], rois[c], site.enu, cap.geometry_source[c]) for c in cameras}
    truth_det = TruthDetector(noise or TruthNoise(), int(cap.config["seed"])) if detector == "truth" else None
    if truth_det is None and detector not in cap.detections:
        raise KeyError(f"capture has no detections of model {detector!r} (has {sorted(cap.detections)})")
    t0 = time.perf_counter()
    out = ReplayResult([], "")
    seq = 0
    for w_i, window in enumerate(cap.windows):
        tracker, out.predictor = build_tracker(predictor, predictor_model)
        pipe = Pipeline(site.id, site.enu, models, None, tracker, fusion or FusionSettings(), all_camera_ids=list(CAMERAS),
                        fallback_range_m=fallback_range_m, high_confidence=high,
                        exclusion_zones=exclusion_polygons(site))  # fmt: skip
        lists = []
        for k in range(len(window.times_s)):
            frames, results, aligns = {}, {}, {}
            for c in cameras:
                clip = window.cameras[c]
                t_ns = clip.capture_ns[k]
                frames[c] = Frame(c, _NO_IMAGE, t_ns, t_ns, k)
                if truth_det is not None:
                    dets = truth_det.detections(clip.truth[k], cap.geometry[c].circle, (w_i, CAMERAS.index(c), k))
                else:
                    dets = cap.detections[detector][w_i][c][k].with_min_confidence(floor)
                results[c] = FrameResult(c, dets)
                aligns[c] = clip.alignment
            res = pipe.step_detections(frames, results, seq, alignments=aligns)
            seq += 1
            lists.append(res.vehicle_list)
            for name, v in res.stages_ms.items():
                out.stage_ms.setdefault(name, []).append(v)
        out.lists.append(lists)
    out.wall_s = time.perf_counter() - t0
    return out


def _shift(frames: list[PerceivedFrame], centre: np.ndarray) -> list[PerceivedFrame]:
    """Frames in coordinates about the roundabout centre (the evaluation area is 50 m around it)."""
    return [PerceivedFrame(f.t_ns, f.track_id, f.xy_enu_m - centre,
                           None if f.pred_enu_m is None else f.pred_enu_m - centre, f.pred_dt_s) for f in frames]  # fmt: skip


def trip_frames(cap: Capture, result: ReplayResult) -> dict[str, tuple[TruthTrajectory, list[PerceivedFrame]]]:
    """Per trip: its truth and the perceived frames of its clip, both about the roundabout centre."""
    c = cap.centre_m
    out = {}
    for window, lists in zip(cap.windows, result.lists, strict=True):
        frames = _shift(frames_from_vehicle_lists(lists), c)
        for trip in window.trips:
            tr = cap.truths[trip]
            out[trip] = (TruthTrajectory(tr.t_ns, tr.xy_enu_m - c, tr.heading_deg), frames)
    return dict(sorted(out.items(), key=lambda kv: _trip_number(kv[0])))


def _trip_number(name: str) -> int:
    digits = "".join(ch for ch in name if ch.isdigit())
    return int(digits) if digits else 0


def score(cap: Capture, result: ReplayResult, metrics: MetricsConfig | None = None) -> dict:
    """The paper's metrics over the trips of the capture (``metrics.evaluate_trips``)."""
    return evaluate_trips(trip_frames(cap, result), metrics or MetricsConfig())


def stage_medians(result: ReplayResult) -> dict[str, float]:
    """Median time per stage of the replay (latency / frame age are meaningless offline: not reported)."""
    return {k: float(np.median(v)) for k, v in result.stage_ms.items() if v and k not in ("latency", "frame_age")}


def describe_noise(noise: TruthNoise) -> dict:
    return asdict(noise)
