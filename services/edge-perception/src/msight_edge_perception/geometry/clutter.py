"""Things fixed to a camera (its pole, lamp head, signal head, sensor box) seen by that camera.

The detector boxes a lamp head as a vehicle in nearly every frame (real footage: NW's lamp head
gave a regular detection in 77 of 150 frames, all at one ground point): a phantom vehicle that the
tracker confirms and the site then publishes for as long as it runs. Such a box lies on the same
pixels in every frame, so it is recognised in the image: a box whose area lies mostly on the
camera's clutter polygons (``clutter_polygons_px`` of its alignment settings, drawn on the
standard image and grown by ``clutter_dilate_px``, as the aligner masks them) is dropped. A road
user passing behind the thin pole keeps most of its box off the pole, and stays.

Boxes are compared in standard-image pixels, through the frame's alignment: a camera turned on
its mount (NE between June and October 2022) turns its own pole in the image as it turns the
scene (a pure rotation moves every depth alike).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
# A box with at least this share of its area on the clutter is the clutter. Lower drops more
# false alarms but also road users partly behind a lamp head; the lamp-head boxes of the real
# footage lie 80-100 % on it.
MAX_SHARE = 0.5


class CameraClutter:
    """A camera's clutter mask (standard-image size) with a summed-area table for box shares."""

    def __init__(self, polygons_px: Sequence[Sequence[Sequence[float]]], dilate_px: int, image_hw: tuple[int, int]) -> None:
        import cv2

        h, w = image_hw
        mask = np.zeros((h, w), np.uint8)
        for poly in polygons_px:
            cv2.fillPoly(mask, [np.round(np.asarray(poly, dtype=np.float64)).astype(np.int32)], 1)
        if dilate_px > 0:
            k = 2 * dilate_px + 1
            mask = cv2.dilate(mask, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k)))
        self.image_hw = (h, w)
        self.mask = mask.astype(bool)
        self._sat = cv2.integral(mask).astype(np.float64)  # (h + 1, w + 1)

    @classmethod
    def from_alignment(cls, cfg, image_hw: tuple[int, int]) -> CameraClutter | None:  # noqa: ANN001 - AlignmentConfig
        """From a camera's alignment settings; None when they name no clutter."""
        if not cfg.clutter_polygons_px:
            return None
        return cls(cfg.clutter_polygons_px, cfg.clutter_dilate_px, image_hw)

    def share(self, xyxy: FloatArray) -> FloatArray:
        """(N,) share of each box's area (standard-image pixels, (N, 4) x1 y1 x2 y2) on the clutter;
        0 for a box with no area or none of it inside the image."""
        h, w = self.image_hw
        b = np.asarray(xyxy, dtype=np.float64).reshape(-1, 4)
        x0 = np.clip(np.floor(b[:, 0]), 0, w).astype(np.int64)
        y0 = np.clip(np.floor(b[:, 1]), 0, h).astype(np.int64)
        x1 = np.clip(np.ceil(b[:, 2]), 0, w).astype(np.int64)
        y1 = np.clip(np.ceil(b[:, 3]), 0, h).astype(np.int64)
        s = self._sat
        on = s[y1, x1] - s[y0, x1] - s[y1, x0] + s[y0, x0]
        area = (x1 - x0) * (y1 - y0)
        return np.where(area > 0, on / np.maximum(area, 1), 0.0)


def boxes_in_standard(xyxy: FloatArray, alignment, camera) -> FloatArray:  # noqa: ANN001 - Alignment, FisheyeCamera
    """Frame boxes (N, 4) -> the standard-image boxes around their mapped corners (no alignment:
    the same boxes). A corner the alignment cannot map keeps the frame box."""
    b = np.asarray(xyxy, dtype=np.float64).reshape(-1, 4)
    if alignment is None or len(b) == 0:
        return b
    corners = np.concatenate([b[:, [0, 1]], b[:, [2, 1]], b[:, [0, 3]], b[:, [2, 3]]])
    mapped = np.asarray(alignment.map_points(corners, camera), dtype=np.float64).reshape(4, len(b), 2)
    out = np.column_stack([mapped[..., 0].min(0), mapped[..., 1].min(0), mapped[..., 0].max(0), mapped[..., 1].max(0)])
    bad = ~np.isfinite(out).all(axis=1)
    out[bad] = b[bad]
    return out


def load_clutter(alignment_yaml, image_hw: tuple[int, int]) -> CameraClutter | None:  # noqa: ANN001 - Path
    """The clutter of a camera's alignment settings file (none when the file or its polygons are
    absent); a malformed file is a ConfigError, as for the aligner."""
    from msight_edge_perception.geometry.align import load_alignment_config

    return CameraClutter.from_alignment(load_alignment_config(alignment_yaml), image_hw)
