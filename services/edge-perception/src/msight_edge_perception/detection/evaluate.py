"""Evaluate a detector model: COCO AP on a labelled twin set, and counts + previews on real frames.

AP is computed at a low confidence threshold (0.01, as YOLOX evaluates) so that the precision-
recall curve is complete; the service's operating threshold is a separate setting.
"""

from __future__ import annotations

import logging
import statistics
import time
from collections.abc import Iterator, Sequence
from pathlib import Path

import cv2
import numpy as np

from msight_edge_perception.detection.classes import CLASS_NAMES
from msight_edge_perception.detection.coco_eval import Prediction, evaluate, recall_breakdown
from msight_edge_perception.detection.dataset import CocoImage, load_coco
from msight_edge_perception.detection.detections import Detections
from msight_edge_perception.detection.detector import DetectorSettings, OnnxDetector
from msight_edge_perception.detection.preview import draw_detections, tile
from msight_edge_perception.settings import CONFIDENCE_THRESHOLD  # the service's operating point

log = logging.getLogger(__name__)

EVAL_CONFIDENCE = 0.01
EVAL_NMS_IOU = 0.45
CAMERAS = ("NE", "NW", "SE", "SW")


def default_model_path() -> Path:
    """The shipped model inside this package."""
    return Path(__file__).resolve().parents[1] / "models" / "yolox_nano_twin.onnx"


def _chunks(items: Sequence, n: int) -> Iterator[Sequence]:
    for i in range(0, len(items), n):
        yield items[i:i + n]


def _read(path: Path) -> np.ndarray | None:
    return cv2.imread(str(path), cv2.IMREAD_COLOR)


def predict_dataset(detector: OnnxDetector, images: Sequence[CocoImage], batch: int = 4
                    ) -> tuple[list[Detections], list[float]]:  # fmt: skip
    """Detections for every image (empty for unreadable ones) and the per-batch wall times (ms/image)."""
    dets: list[Detections] = []
    times_ms: list[float] = []
    for chunk in _chunks(images, batch):
        frames = {str(i): _read(im.path) for i, im in enumerate(chunk)}
        t0 = time.perf_counter()
        results = detector.detect_frames(frames)
        times_ms.append((time.perf_counter() - t0) * 1e3 / len(chunk))
        dets.extend(results[str(i)].detections or Detections.empty() for i in range(len(chunk)))
    return dets, times_ms


def evaluate_model(model_path: Path, data: Path, *, max_images: int | None = None, num_threads: int = 2,
                   preview: Path | None = None, preview_images: int = 4) -> dict[str, object]:  # fmt: skip
    """AP50 and AP50:95 per class of ``model_path`` on the COCO set ``data``; optional preview PNG."""
    images = load_coco(data)[:max_images]
    if not images:
        raise ValueError(f"{data}: no images to evaluate")
    detector = OnnxDetector(DetectorSettings(model_path=model_path, confidence_threshold=EVAL_CONFIDENCE,
                                             nms_iou_threshold=EVAL_NMS_IOU, max_detections=100,
                                             num_threads=num_threads))  # fmt: skip
    dets, times_ms = predict_dataset(detector, images)
    preds = [Prediction(d.xyxy, d.class_id, d.confidence) for d in dets]
    truth = [im.ground_truth() for im in images]
    metrics = evaluate(truth, preds, CLASS_NAMES)
    metrics["recall_at_operating_point"] = recall_breakdown(
        truth, preds, [im.height for im in images], CLASS_NAMES, confidence=CONFIDENCE_THRESHOLD
    )
    metrics.update(model=str(model_path), data=str(data), input_hw=list(detector.input_hw),
                   ms_per_image_batch4_median=round(statistics.median(times_ms), 2),
                   frames_skipped=sum(c.frames_skipped for c in detector.counters.values()))  # fmt: skip
    if preview is not None:
        shown = [draw_detections(_read(im.path), d.with_min_confidence(0.3), im.xyxy, im.path.name)
                 for im, d in list(zip(images, dets, strict=True))[:preview_images]]  # fmt: skip
        write_png(preview, tile(shown))
        metrics["preview"] = str(preview)
    return metrics


def write_png(path: Path, image: np.ndarray) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(path), image):
        raise OSError(f"could not write {path}")


def frame_sets(frames_dir: Path, cameras: Sequence[str] = CAMERAS) -> list[dict[str, Path]]:
    """Real footage ``frames_dir/<camera>/*.jpg`` grouped into frame sets by sorted position."""
    lists = {c: sorted((frames_dir / c).glob("*.jpg")) for c in cameras if (frames_dir / c).is_dir()}
    if not lists:
        raise FileNotFoundError(f"no camera folders {list(cameras)} under {frames_dir}")
    n = min(len(v) for v in lists.values())
    return [{c: v[i] for c, v in lists.items()} for i in range(n)]


def run_on_frames(model_path: Path, frames_dir: Path, out_dir: Path | None, *, confidence: float = 0.3,
                  max_sets: int | None = None, preview_every: int = 30, num_threads: int = 2) -> dict[str, object]:  # fmt: skip
    """Unlabelled frames: detections per class per frame set, and tiled previews every N sets."""
    detector = OnnxDetector(DetectorSettings(model_path=model_path, confidence_threshold=confidence,
                                             num_threads=num_threads))  # fmt: skip
    sets = frame_sets(frames_dir)[:max_sets]
    per_camera = {c: [] for c in sets[0]}
    previews, times_ms = [], []
    for i, paths in enumerate(sets):
        frames = {c: _read(p) for c, p in paths.items()}
        t0 = time.perf_counter()
        results = detector.detect_frames(frames)
        times_ms.append((time.perf_counter() - t0) * 1e3)
        for c, r in results.items():
            per_camera[c].append([int((r.detections.class_id == k).sum()) for k in range(len(CLASS_NAMES))]
                                 if r.detections is not None else None)  # fmt: skip
        if out_dir is not None and i % preview_every == 0:
            shown = [draw_detections(frames[c], results[c].detections or Detections.empty(), label=f"{c} {paths[c].stem}")
                     for c in paths if frames[c] is not None]  # fmt: skip
            path = out_dir / f"frameset_{i:04d}.png"
            write_png(path, tile(shown))
            previews.append(str(path))
    summary = {}
    for c, rows in per_camera.items():
        ok = np.asarray([r for r in rows if r is not None]).reshape(-1, len(CLASS_NAMES))
        summary[c] = {"frames": len(rows), "skipped": sum(r is None for r in rows),
                      "mean_per_frame": {n: round(float(ok[:, k].mean()), 3) if len(ok) else None
                                         for k, n in enumerate(CLASS_NAMES)}}  # fmt: skip
    return {"model": str(model_path), "frames_dir": str(frames_dir), "frame_sets": len(sets),
            "confidence": confidence, "per_camera": summary, "ms_per_frame_set_median": round(statistics.median(times_ms), 1),
            "previews": previews}  # fmt: skip
