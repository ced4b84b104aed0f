"""COCO bounding-box AP (AP50, AP50:95 per class), written to match pycocotools' COCOeval.

Same rules as pycocotools for the "all" area range and 100 detections per image and class:
greedy matching in score order, crowd ground truth ignored (IoU over the detection's own area),
101 recall points, precision made monotone. A test checks it against pycocotools itself; the
service does not need pycocotools (a C extension) to evaluate.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

IOU_THRESHOLDS = np.linspace(0.5, 0.95, 10)
RECALL_POINTS = np.linspace(0.0, 1.0, 101)
MAX_DETECTIONS = 100


@dataclass(frozen=True)
class GroundTruth:
    """One image's labels: ``xyxy (g, 4)``, ``class_id (g,)``, ``iscrowd (g,)`` (crowd = ignored region)."""

    xyxy: np.ndarray
    class_id: np.ndarray
    iscrowd: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))

    def __post_init__(self) -> None:
        xyxy = np.asarray(self.xyxy, np.float64).reshape(-1, 4)
        object.__setattr__(self, "xyxy", xyxy)
        object.__setattr__(self, "class_id", np.asarray(self.class_id, np.int64).reshape(-1))
        crowd = np.asarray(self.iscrowd, bool).reshape(-1)
        object.__setattr__(self, "iscrowd", crowd if crowd.size else np.zeros(len(xyxy), bool))
        if not (len(self.class_id) == len(xyxy) == len(self.iscrowd)):
            raise ValueError(f"ground truth arrays differ in length: {len(xyxy)}, {len(self.class_id)}, {len(self.iscrowd)}")


@dataclass(frozen=True)
class Prediction:
    """One image's detections: ``xyxy (d, 4)``, ``class_id (d,)``, ``score (d,)``."""

    xyxy: np.ndarray
    class_id: np.ndarray
    score: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "xyxy", np.asarray(self.xyxy, np.float64).reshape(-1, 4))
        object.__setattr__(self, "class_id", np.asarray(self.class_id, np.int64).reshape(-1))
        object.__setattr__(self, "score", np.asarray(self.score, np.float64).reshape(-1))
        if not (len(self.class_id) == len(self.xyxy) == len(self.score)):
            raise ValueError("prediction arrays differ in length")


def box_iou_coco(dt: np.ndarray, gt: np.ndarray, iscrowd: np.ndarray) -> np.ndarray:
    """(d, g) IoU as pycocotools computes it: a crowd box's union is the detection's own area."""
    if len(dt) == 0 or len(gt) == 0:
        return np.zeros((len(dt), len(gt)))
    x1 = np.maximum(dt[:, None, 0], gt[None, :, 0])
    y1 = np.maximum(dt[:, None, 1], gt[None, :, 1])
    x2 = np.minimum(dt[:, None, 2], gt[None, :, 2])
    y2 = np.minimum(dt[:, None, 3], gt[None, :, 3])
    inter = np.clip(x2 - x1, 0, None) * np.clip(y2 - y1, 0, None)
    a_dt = ((dt[:, 2] - dt[:, 0]) * (dt[:, 3] - dt[:, 1]))[:, None]
    a_gt = ((gt[:, 2] - gt[:, 0]) * (gt[:, 3] - gt[:, 1]))[None, :]
    union = np.where(iscrowd[None, :], a_dt, a_dt + a_gt - inter)
    return np.where(union > 0, inter / np.where(union > 0, union, 1), 0.0)


@dataclass
class _ImageEval:
    scores: np.ndarray  # (d,) sorted descending
    matched: np.ndarray  # (T, d) bool
    dt_ignore: np.ndarray  # (T, d) bool
    num_gt: int  # non-ignored ground truth


def _pick(ious_d: np.ndarray, eligible: np.ndarray, threshold: float) -> int:
    """pycocotools' choice: the last ground truth with the highest IoU >= threshold, or -1."""
    ok = eligible & (ious_d >= threshold)
    if not ok.any():
        return -1
    best = ious_d[ok].max()
    return int(np.flatnonzero(ok & (ious_d == best))[-1])


def _evaluate_image(gt_xyxy: np.ndarray, crowd: np.ndarray, dt_xyxy: np.ndarray, dt_score: np.ndarray) -> _ImageEval:
    order_gt = np.argsort(crowd.astype(np.int8), kind="mergesort")
    gt_xyxy, crowd = gt_xyxy[order_gt], crowd[order_gt]
    order_dt = np.argsort(-dt_score, kind="mergesort")[:MAX_DETECTIONS]
    dt_xyxy, dt_score = dt_xyxy[order_dt], dt_score[order_dt]
    ious = box_iou_coco(dt_xyxy, gt_xyxy, crowd)
    t_n, d_n = len(IOU_THRESHOLDS), len(dt_score)
    matched = np.zeros((t_n, d_n), bool)
    dt_ignore = np.zeros((t_n, d_n), bool)
    for ti, t in enumerate(IOU_THRESHOLDS):
        threshold = min(float(t), 1 - 1e-10)
        gt_taken = np.zeros(len(crowd), bool)
        for di in range(d_n):
            eligible = ~gt_taken | crowd
            m = _pick(ious[di], eligible & ~crowd, threshold)
            if m < 0:
                m = _pick(ious[di], eligible & crowd, threshold)
            if m < 0:
                continue
            matched[ti, di] = True
            dt_ignore[ti, di] = bool(crowd[m])
            gt_taken[m] = True
    return _ImageEval(dt_score, matched, dt_ignore, int((~crowd).sum()))


def _average_precision(evals: Sequence[_ImageEval]) -> np.ndarray:
    """(T,) AP over the 101 recall points per IoU threshold; NaN when the class has no ground truth."""
    num_gt = sum(e.num_gt for e in evals)
    if num_gt == 0:
        return np.full(len(IOU_THRESHOLDS), np.nan)
    scores = np.concatenate([e.scores for e in evals]) if evals else np.zeros(0)
    order = np.argsort(-scores, kind="mergesort")
    matched = np.concatenate([e.matched for e in evals], axis=1)[:, order]
    ignore = np.concatenate([e.dt_ignore for e in evals], axis=1)[:, order]
    tp = np.cumsum(matched & ~ignore, axis=1, dtype=np.float64)
    fp = np.cumsum(~matched & ~ignore, axis=1, dtype=np.float64)
    ap = np.zeros(len(IOU_THRESHOLDS))
    for ti in range(len(IOU_THRESHOLDS)):
        if tp.shape[1] == 0:
            continue
        recall = tp[ti] / num_gt
        precision = tp[ti] / (tp[ti] + fp[ti] + np.spacing(1))
        precision = np.maximum.accumulate(precision[::-1])[::-1]
        idx = np.searchsorted(recall, RECALL_POINTS, side="left")
        q = np.where(idx < len(precision), precision[np.minimum(idx, len(precision) - 1)], 0.0)
        ap[ti] = q.mean()
    return ap


def evaluate(ground_truth: Sequence[GroundTruth], predictions: Sequence[Prediction],
             class_names: Sequence[str]) -> dict[str, object]:  # fmt: skip
    """COCO AP per class and overall. Images pair up by position; returns a JSON-ready dict.

    ``ap50[name]`` / ``ap50_95[name]`` are None for a class without ground truth; the overall
    numbers are means over the classes that have some (as pycocotools does).
    """
    if len(ground_truth) != len(predictions):
        raise ValueError(f"{len(ground_truth)} ground-truth images but {len(predictions)} predictions")
    per_class = np.full((len(class_names), len(IOU_THRESHOLDS)), np.nan)
    for k in range(len(class_names)):
        evals = []
        for gt, dt in zip(ground_truth, predictions, strict=True):
            gm, dm = gt.class_id == k, dt.class_id == k
            if gm.any() or dm.any():
                evals.append(_evaluate_image(gt.xyxy[gm], gt.iscrowd[gm], dt.xyxy[dm], dt.score[dm]))
        per_class[k] = _average_precision(evals)
    has = ~np.isnan(per_class[:, 0])

    def _f(v: float) -> float | None:
        return None if np.isnan(v) else round(float(v), 6)

    return {
        "ap50": {name: _f(per_class[k, 0]) for k, name in enumerate(class_names)},
        "ap50_95": {name: _f(np.nanmean(per_class[k]) if has[k] else np.nan) for k, name in enumerate(class_names)},
        "mean_ap50": _f(per_class[has, 0].mean()) if has.any() else None,
        "mean_ap50_95": _f(per_class[has].mean()) if has.any() else None,
        "images": len(ground_truth),
        "ground_truth_boxes": {name: int(sum(int(((g.class_id == k) & ~g.iscrowd).sum()) for g in ground_truth))
                               for k, name in enumerate(class_names)},  # fmt: skip
    }


ROW_BANDS = (0.0, 1 / 16, 1 / 8, 1 / 4, 3 / 4, 7 / 8, 15 / 16, 1.0)  # of the image height, by box centre
AREA_BANDS_PX2 = (0.0, 500.0, 1500.0, np.inf)  # box area in the original image, px^2


def recall_breakdown(ground_truth: Sequence[GroundTruth], predictions: Sequence[Prediction],
                     heights: Sequence[int], class_names: Sequence[str], *, confidence: float, iou: float = 0.5
                     ) -> dict[str, object]:  # fmt: skip
    """Recall at one operating point, by where a box is in the image and by its size.

    A labelled box counts as found when a detection of its class scoring ``>= confidence``
    overlaps it by ``>= iou`` (per box, not one-to-one: this asks "was it seen", not AP's question).
    AP averages over every score and every place; this shows where the misses are, e.g. near the
    fisheye rim, where the far and the closest road users are.
    """
    rows, areas, classes, found = [], [], [], []
    for gt, pr, height in zip(ground_truth, predictions, heights, strict=True):
        keep = ~gt.iscrowd
        boxes, cls = gt.xyxy[keep], gt.class_id[keep]
        if not len(boxes):
            continue
        strong = pr.score >= confidence
        ious = box_iou_coco(pr.xyxy[strong], boxes, np.zeros(len(boxes), bool))
        same = pr.class_id[strong][:, None] == cls[None, :]
        found.append(((ious >= iou) & same).any(axis=0))
        rows.append((boxes[:, 1] + boxes[:, 3]) / 2 / height)
        areas.append((boxes[:, 2] - boxes[:, 0]) * (boxes[:, 3] - boxes[:, 1]))
        classes.append(cls)
    if not found:
        return {"confidence": confidence, "iou": iou, "boxes": 0}
    row, area, cls, hit = (np.concatenate(v) for v in (rows, areas, classes, found))

    def cell(mask: np.ndarray) -> dict[str, float | int | None]:
        n = int(mask.sum())
        return {"boxes": n, "recall": round(float(hit[mask].mean()), 4) if n else None}

    out: dict[str, object] = {"confidence": confidence, "iou": iou, "boxes": len(hit)}
    for k, name in enumerate(class_names):
        of_class = cls == k
        by_row = {f"{lo:.4g}-{hi:.4g}": cell(of_class & (row >= lo) & ((row < hi) | (hi == 1.0)))
                  for lo, hi in zip(ROW_BANDS[:-1], ROW_BANDS[1:], strict=True)}  # fmt: skip
        by_area = {f"{lo:g}-{hi:g}": cell(of_class & (area >= lo) & (area < hi))
                   for lo, hi in zip(AREA_BANDS_PX2[:-1], AREA_BANDS_PX2[1:], strict=True)}  # fmt: skip
        out[name] = {**cell(of_class), "by_centre_row": by_row, "by_area_px2": by_area}
    return out
