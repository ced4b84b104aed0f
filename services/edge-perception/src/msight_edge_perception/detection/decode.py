"""YOLOX output decoding and class-aware NMS, in numpy.

The ONNX model outputs ``(B, N, 5 + C)`` per anchor: ``dx, dy, log_w, log_h`` (raw), then the
objectness and class probabilities (sigmoid applied inside the model). Anchors are the grid cells
of strides 8, 16, 32 in that order, row-major inside each level. Decoding follows YOLOX:
``xy = (dxy + grid) * stride``, ``wh = exp(log_wh) * stride``; score = objectness * class probability.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from msight_edge_perception.detection.detections import Detections
from msight_edge_perception.detection.letterbox import LetterboxInfo

STRIDES: tuple[int, ...] = (8, 16, 32)


@dataclass(frozen=True)
class Thresholds:
    """Post-processing knobs.

    ``confidence``: raising it drops false positives but loses faint or occluded objects.
    ``nms_iou``: raising it keeps more overlapping boxes (queues of cars) but risks duplicates.
    ``max_detections``: cap per image; bounds NMS time when a model misbehaves.
    """

    confidence: float = 0.3
    nms_iou: float = 0.45
    max_detections: int = 300
    class_agnostic: bool = False

    def __post_init__(self) -> None:
        if not 0.0 <= self.confidence <= 1.0 or not 0.0 < self.nms_iou <= 1.0 or self.max_detections < 1:
            raise ValueError(f"invalid thresholds: {self}")


@lru_cache(maxsize=8)
def anchor_grid(input_hw: tuple[int, int], strides: tuple[int, ...] = STRIDES) -> tuple[np.ndarray, np.ndarray]:
    """(N, 2) float32 cell coordinates (x, y) and (N,) float32 stride of every anchor."""
    grids, strides_out = [], []
    for s in strides:
        h, w = input_hw[0] // s, input_hw[1] // s
        yv, xv = np.meshgrid(np.arange(h, dtype=np.float32), np.arange(w, dtype=np.float32), indexing="ij")
        grids.append(np.stack([xv, yv], axis=-1).reshape(-1, 2))
        strides_out.append(np.full(h * w, s, np.float32))
    grid, stride = np.concatenate(grids), np.concatenate(strides_out)
    grid.setflags(write=False)
    stride.setflags(write=False)
    return grid, stride


def num_anchors(input_hw: tuple[int, int], strides: tuple[int, ...] = STRIDES) -> int:
    return sum((input_hw[0] // s) * (input_hw[1] // s) for s in strides)


def decode_boxes_xyxy(raw_reg: np.ndarray, grid: np.ndarray, stride: np.ndarray) -> np.ndarray:
    """(n, 4) raw regression of n anchors -> (n, 4) xyxy in network-input pixels."""
    xy = (raw_reg[:, :2] + grid) * stride[:, None]
    half_wh = np.exp(np.minimum(raw_reg[:, 2:4], 20.0)) * stride[:, None] / 2  # clamp: no inf from a wild logit
    return np.concatenate([xy - half_wh, xy + half_wh], axis=1)


def iou_one_to_many(box: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    x1 = np.maximum(box[0], boxes[:, 0])
    y1 = np.maximum(box[1], boxes[:, 1])
    x2 = np.minimum(box[2], boxes[:, 2])
    y2 = np.minimum(box[3], boxes[:, 3])
    inter = np.clip(x2 - x1, 0, None) * np.clip(y2 - y1, 0, None)
    area = (box[2] - box[0]) * (box[3] - box[1])
    areas = (boxes[:, 2] - boxes[:, 0]) * (boxes[:, 3] - boxes[:, 1])
    return inter / np.maximum(area + areas - inter, 1e-9)


def nms_xyxy(boxes: np.ndarray, scores: np.ndarray, iou_threshold: float, max_keep: int | None = None) -> np.ndarray:
    """Greedy NMS; indices of the kept boxes, highest score first."""
    order = np.argsort(-scores, kind="stable")
    keep: list[int] = []
    while order.size and (max_keep is None or len(keep) < max_keep):
        i = int(order[0])
        keep.append(i)
        if order.size == 1:
            break
        rest = order[1:]
        order = rest[iou_one_to_many(boxes[i], boxes[rest]) <= iou_threshold]
    return np.asarray(keep, dtype=np.int64)


def batched_nms_xyxy(boxes: np.ndarray, scores: np.ndarray, class_id: np.ndarray, iou_threshold: float,
                     max_keep: int | None = None) -> np.ndarray:  # fmt: skip
    """Class-aware NMS: boxes of different classes never suppress each other (offset trick)."""
    if boxes.shape[0] == 0:
        return np.zeros(0, np.int64)
    offset = class_id.astype(np.float32)[:, None] * (float(boxes.max()) + 1.0)
    return nms_xyxy(boxes + offset, scores, iou_threshold, max_keep)


def postprocess(raw: np.ndarray, info: LetterboxInfo, input_hw: tuple[int, int], thresholds: Thresholds) -> Detections:
    """One image's ``(N, 5 + C)`` output -> Detections in original-image pixels, after NMS.

    Filters on objectness first (score <= objectness), so only candidates are decoded.
    """
    grid, stride = anchor_grid(input_hw)
    if raw.ndim != 2 or raw.shape[0] != grid.shape[0] or raw.shape[1] < 6:
        raise ValueError(f"raw output must be ({grid.shape[0]}, 5 + C), got {raw.shape}")
    cand = np.flatnonzero(raw[:, 4] >= thresholds.confidence)
    if cand.size == 0:
        return Detections.empty()
    sub = raw[cand]
    cls_prob = sub[:, 5:]
    class_id = cls_prob.argmax(axis=1)
    score = sub[:, 4] * cls_prob[np.arange(cand.size), class_id]
    ok = score >= thresholds.confidence
    if not ok.any():
        return Detections.empty()
    cand, sub, class_id, score = cand[ok], sub[ok], class_id[ok], score[ok]
    boxes = decode_boxes_xyxy(sub[:, :4], grid[cand], stride[cand]) / info.ratio
    if info.offset_xy != (0, 0):
        boxes += np.asarray(info.offset_xy * 2, np.float32)  # (x0, y0, x0, y0)
    h, w = info.original_hw
    boxes[:, 0::2] = np.clip(boxes[:, 0::2], 0, w)
    boxes[:, 1::2] = np.clip(boxes[:, 1::2], 0, h)
    if thresholds.class_agnostic:
        keep = nms_xyxy(boxes, score, thresholds.nms_iou, thresholds.max_detections)
    else:
        keep = batched_nms_xyxy(boxes, score, class_id, thresholds.nms_iou, thresholds.max_detections)
    return Detections(boxes[keep], class_id[keep], score[keep])
