"""Draw detections (and optionally ground truth) on images, and tile several into one preview."""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np

from msight_edge_perception.detection.classes import CLASS_NAMES
from msight_edge_perception.detection.detections import Detections

# BGR per class: car orange, truck/bus/trailer red, VRU cyan.
CLASS_COLORS_BGR: tuple[tuple[int, int, int], ...] = ((0, 165, 255), (40, 40, 230), (230, 220, 0))
SHORT_NAMES = ("car", "truck", "vru")


def draw_detections(image_bgr: np.ndarray, dets: Detections, gt_xyxy: np.ndarray | None = None,
                    label: str = "") -> np.ndarray:  # fmt: skip
    """A copy of the image with boxes, scores and bottom-centre points (ground truth thin green)."""
    out = image_bgr.copy()
    if gt_xyxy is not None:
        for x1, y1, x2, y2 in np.asarray(gt_xyxy).reshape(-1, 4).astype(int):
            cv2.rectangle(out, (x1, y1), (x2, y2), (0, 255, 0), 1)
    for (x1, y1, x2, y2), k, s in zip(dets.xyxy.astype(int), dets.class_id, dets.confidence, strict=True):
        color = CLASS_COLORS_BGR[int(k) % len(CLASS_COLORS_BGR)]
        cv2.rectangle(out, (x1, y1), (x2, y2), color, 2)
        cv2.circle(out, ((x1 + x2) // 2, (y1 + y2) // 2), 3, color, -1)
        name = SHORT_NAMES[int(k)] if int(k) < len(SHORT_NAMES) else CLASS_NAMES[int(k)]
        cv2.putText(out, f"{name} {s:.2f}", (x1, max(10, y1 - 3)), cv2.FONT_HERSHEY_SIMPLEX, 0.4, color, 1, cv2.LINE_AA)
    if label:
        cv2.putText(out, label, (8, 24), cv2.FONT_HERSHEY_SIMPLEX, 0.7, (255, 255, 255), 2, cv2.LINE_AA)
    return out


def tile(images: Sequence[np.ndarray], columns: int = 2, tile_width: int = 640) -> np.ndarray:
    """Resize every image to ``tile_width`` wide and lay them out on a grid (black where empty)."""
    if not images:
        raise ValueError("nothing to tile")
    scaled = [cv2.resize(im, (tile_width, max(1, round(im.shape[0] * tile_width / im.shape[1])))) for im in images]
    th = max(s.shape[0] for s in scaled)
    rows = (len(scaled) + columns - 1) // columns
    canvas = np.zeros((rows * th, columns * tile_width, 3), np.uint8)
    for i, s in enumerate(scaled):
        r, c = divmod(i, columns)
        canvas[r * th:r * th + s.shape[0], c * tile_width:(c + 1) * tile_width] = s
    return canvas
