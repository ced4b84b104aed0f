"""The tracker's input: one frame of fused ground detections as parallel, validated numpy arrays.

Every array has one row per detection. Unknown footprint fields are NaN (a detector that only
gives a ground point): the tracker then uses the class's typical size and the track's heading.
Construction checks shapes, ranges and finiteness and says what it expected and what it got, so
a malformed frame is refused at the door instead of corrupting tracks.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from msight_shared.contracts import ObjectClass

CLASSES: tuple[ObjectClass, ...] = tuple(ObjectClass)
"""``class_id`` i means ``CLASSES[i]`` (the contracts' order: car, truck/bus/trailer, VRU)."""

# Typical ground footprint (length, width) per class, metres, used when a detection has none.
DEFAULT_SIZE_M: dict[ObjectClass, tuple[float, float]] = {
    ObjectClass.CAR: (4.6, 1.9),
    ObjectClass.TRUCK_BUS_TRAILER: (10.0, 2.6),
    ObjectClass.MOTORCYCLIST_CYCLIST_PEDESTRIAN: (1.5, 0.8),
}


def _vector(name: str, value: ArrayLike, n: int, dtype: type) -> NDArray:
    arr = np.asarray(value, dtype=dtype)
    if arr.shape != (n,):
        raise ValueError(f"{name}: expected shape ({n},), got {arr.shape}")
    return arr


@dataclass(frozen=True)
class GroundDetections:
    """Fused ground detections of one frame (site ENU metres).

    ``xy_enu_m`` (n, 2) centres; ``length_m``/``width_m`` (n,) footprint size or NaN;
    ``yaw_deg`` (n,) long-axis direction clockwise from north or NaN; ``class_id`` (n,) index
    into ``CLASSES``; ``score`` (n,) in [0, 1]; ``camera`` (n,) the camera that saw it.
    """

    xy_enu_m: NDArray[np.float64]
    length_m: NDArray[np.float64]
    width_m: NDArray[np.float64]
    yaw_deg: NDArray[np.float64]
    class_id: NDArray[np.int64]
    score: NDArray[np.float64]
    camera: NDArray[np.str_]

    def __post_init__(self) -> None:
        xy = np.asarray(self.xy_enu_m, dtype=np.float64)
        if xy.ndim != 2 or xy.shape[1] != 2:
            raise ValueError(f"xy_enu_m: expected shape (n, 2), got {xy.shape}")
        n = len(xy)
        fields = {
            "length_m": _vector("length_m", self.length_m, n, np.float64),
            "width_m": _vector("width_m", self.width_m, n, np.float64),
            "yaw_deg": _vector("yaw_deg", self.yaw_deg, n, np.float64),
            "class_id": _vector("class_id", self.class_id, n, np.int64),
            "score": _vector("score", self.score, n, np.float64),
            "camera": _vector("camera", self.camera, n, np.str_),
        }
        if not np.isfinite(xy).all():
            raise ValueError("xy_enu_m: every centre must be finite")
        for name in ("length_m", "width_m"):
            size = fields[name]
            known = ~np.isnan(size)
            if not (np.isfinite(size[known]).all() and (size[known] > 0.0).all()):
                raise ValueError(f"{name}: must be NaN (unknown) or finite and > 0")
        if np.isinf(fields["yaw_deg"]).any():
            raise ValueError("yaw_deg: must be NaN (unknown) or finite")
        cid = fields["class_id"]
        if ((cid < 0) | (cid >= len(CLASSES))).any():
            raise ValueError(f"class_id: expected 0..{len(CLASSES) - 1}, got {sorted(set(cid.tolist()))}")
        score = fields["score"]
        if not (np.isfinite(score).all() and ((score >= 0.0) & (score <= 1.0)).all()):
            raise ValueError("score: expected finite values in [0, 1]")
        object.__setattr__(self, "xy_enu_m", xy)
        for name, arr in fields.items():
            object.__setattr__(self, name, arr)

    def __len__(self) -> int:
        return len(self.xy_enu_m)

    @classmethod
    def empty(cls) -> GroundDetections:
        """A frame without detections: an ordinary value, the tracker still advances on it."""
        return cls.from_arrays(np.zeros((0, 2)))

    @classmethod
    def from_arrays(
        cls,
        xy_enu_m: ArrayLike,
        *,
        class_id: ArrayLike | int = 0,
        score: ArrayLike | float = 1.0,
        length_m: ArrayLike | float = np.nan,
        width_m: ArrayLike | float = np.nan,
        yaw_deg: ArrayLike | float = np.nan,
        camera: ArrayLike | str = "",
    ) -> GroundDetections:
        """Build from centres, broadcasting scalar fields to every detection."""
        xy = np.asarray(xy_enu_m, dtype=np.float64)
        n = len(xy) if xy.ndim >= 1 else 0

        def full(value: ArrayLike, dtype: type) -> NDArray:
            arr = np.asarray(value, dtype=dtype)
            return np.repeat(arr[None], n) if arr.ndim == 0 else arr  # repeat keeps string widths

        return cls(xy.reshape(n, -1) if n else np.zeros((0, 2)), full(length_m, np.float64),
                   full(width_m, np.float64), full(yaw_deg, np.float64), full(class_id, np.int64),
                   full(score, np.float64), full(camera, np.str_))  # fmt: skip

    @classmethod
    def from_fused(cls, fused: object) -> GroundDetections:
        """From the multi-camera fusion's ``FusedDetections`` (``enu_m``, ``class_id``,
        ``confidence``, ``sources``): footprints unknown, camera = the first source's camera."""
        sources = getattr(fused, "sources", None) or []
        camera = [src[0][0] if src else "" for src in sources]
        xy = np.asarray(fused.enu_m, dtype=np.float64).reshape(-1, 2)
        return cls.from_arrays(xy, class_id=np.asarray(fused.class_id, dtype=np.int64),
                               score=np.clip(np.asarray(fused.confidence, dtype=np.float64), 0.0, 1.0),
                               camera=camera if len(camera) == len(xy) else "")  # fmt: skip

    @classmethod
    def concatenate(cls, parts: Sequence[GroundDetections]) -> GroundDetections:
        """One frame from several (e.g. per-camera) frames."""
        if not parts:
            return cls.empty()
        return cls(*(np.concatenate([getattr(p, f) for p in parts]) for f in _FIELDS))

    def select(self, index: ArrayLike) -> GroundDetections:
        """A new container with the rows picked by a boolean mask or an index array."""
        idx = np.asarray(index)
        return GroundDetections(*(getattr(self, f)[idx] for f in _FIELDS))

    def footprints(self) -> NDArray[np.float64]:
        """(n, 5) ``(cx, cy, length, width, yaw)`` with class sizes for unknown sizes; yaw stays NaN."""
        default = np.array([DEFAULT_SIZE_M[c] for c in CLASSES])
        length = np.where(np.isnan(self.length_m), default[self.class_id, 0], self.length_m)
        width = np.where(np.isnan(self.width_m), default[self.class_id, 1], self.width_m)
        return np.column_stack([self.xy_enu_m, length, width, self.yaw_deg])


_FIELDS = ("xy_enu_m", "length_m", "width_m", "yaw_deg", "class_id", "score", "camera")
