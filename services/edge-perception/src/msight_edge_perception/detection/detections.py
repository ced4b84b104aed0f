"""``Detections``: one typed, checked container for the boxes of one image.

Boxes are the minimum bounding rectangle of an object's *bottom surface* in original-image
pixels, ``xyxy`` (x1, y1, x2, y2), so a box's centre is the ground point to project. Filtering,
NMS and merging return new containers; ``Detections.empty()`` is "nothing seen", an ordinary value.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Detections:
    """Parallel arrays: ``xyxy (n, 4) float32``, ``class_id (n,) int64``, ``confidence (n,) float32``."""

    xyxy: np.ndarray
    class_id: np.ndarray
    confidence: np.ndarray

    def __post_init__(self) -> None:
        xyxy = np.asarray(self.xyxy, dtype=np.float32)
        class_id = np.asarray(self.class_id, dtype=np.int64)
        confidence = np.asarray(self.confidence, dtype=np.float32)
        if xyxy.ndim != 2 or xyxy.shape[1] != 4:
            raise ValueError(f"xyxy must have shape (n, 4), got {xyxy.shape}")
        n = xyxy.shape[0]
        if class_id.shape != (n,):
            raise ValueError(f"class_id must have shape ({n},), got {class_id.shape}")
        if confidence.shape != (n,):
            raise ValueError(f"confidence must have shape ({n},), got {confidence.shape}")
        if not np.isfinite(xyxy).all() or not np.isfinite(confidence).all():
            raise ValueError("xyxy and confidence must be finite")
        if n and ((xyxy[:, 2] < xyxy[:, 0]).any() or (xyxy[:, 3] < xyxy[:, 1]).any()):
            raise ValueError("boxes must have x2 >= x1 and y2 >= y1")
        if n and (class_id < 0).any():
            raise ValueError("class_id must be >= 0")
        # frozen dataclass: store the normalised arrays (copies only where a cast was needed)
        object.__setattr__(self, "xyxy", xyxy)
        object.__setattr__(self, "class_id", class_id)
        object.__setattr__(self, "confidence", confidence)

    @classmethod
    def empty(cls) -> Detections:
        return cls(np.zeros((0, 4), np.float32), np.zeros(0, np.int64), np.zeros(0, np.float32))

    @classmethod
    def merge(cls, parts: Sequence[Detections]) -> Detections:
        if not parts:
            return cls.empty()
        return cls(np.concatenate([p.xyxy for p in parts]), np.concatenate([p.class_id for p in parts]),
                   np.concatenate([p.confidence for p in parts]))  # fmt: skip

    def __len__(self) -> int:
        return int(self.xyxy.shape[0])

    def __getitem__(self, index: np.ndarray | slice | Sequence[int]) -> Detections:
        """A new container with the rows selected by a boolean mask, an index array or a slice."""
        if isinstance(index, int | np.integer):
            index = [int(index)]
        return Detections(self.xyxy[index], self.class_id[index], self.confidence[index])

    def with_min_confidence(self, threshold: float) -> Detections:
        return self[self.confidence >= threshold]

    def bottom_center_xy(self) -> np.ndarray:
        """(n, 2) centres of the bottom rectangles: the image point that lies on the ground."""
        return np.stack([(self.xyxy[:, 0] + self.xyxy[:, 2]) / 2, (self.xyxy[:, 1] + self.xyxy[:, 3]) / 2], axis=1)

    def area_px2(self) -> np.ndarray:
        return (self.xyxy[:, 2] - self.xyxy[:, 0]) * (self.xyxy[:, 3] - self.xyxy[:, 1])
