"""The fisheye image circle: where the lit disc ends. A start for the principal point and focal length.

The border is taken row by row (first and last pixel above a threshold on the blurred grey image)
in rows where the disc does not touch the image edge, then a circle is fitted by algebraic least
squares and refined after dropping points more than a few pixels off (trees and bright sky at the
rim can bleed past the border). The images here are clipped at the top and bottom, which is why
rows, not a contour, are used.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from msight_shared.camera import FloatArray, ImageCircle

BORDER_THRESHOLD = 25  # grey level separating the lit disc from the black surround
BLUR_PX = 7


def border_points(gray: NDArray[np.uint8], threshold: int = BORDER_THRESHOLD) -> FloatArray:
    """Left and right ends of the lit run in each row whose run does not touch the image edge."""
    import cv2

    blurred = cv2.GaussianBlur(gray, (BLUR_PX, BLUR_PX), 0)
    lit = blurred > threshold
    pts: list[tuple[float, float]] = []
    width = gray.shape[1]
    for row in range(gray.shape[0]):
        cols = np.flatnonzero(lit[row])
        if cols.size < 20:
            continue
        left, right = int(cols[0]), int(cols[-1])
        if left > 1:
            pts.append((left - 0.5, float(row)))
        if right < width - 2:
            pts.append((right + 0.5, float(row)))
    return np.array(pts, dtype=float).reshape(-1, 2)


def fit_circle_points(pts: FloatArray, trim_px: float = 3.0, rounds: int = 3) -> ImageCircle:
    """Kasa algebraic circle fit, re-run on the points within ``trim_px`` of the previous circle."""
    if len(pts) < 10:
        raise ValueError(f"need at least 10 border points for a circle fit, got {len(pts)}")
    keep = np.ones(len(pts), dtype=bool)
    cx = cy = r = 0.0
    for _ in range(rounds + 1):
        x, y = pts[keep, 0], pts[keep, 1]
        a = np.column_stack([x, y, np.ones_like(x)])
        b = x * x + y * y
        sol, *_ = np.linalg.lstsq(a, b, rcond=None)
        cx, cy = sol[0] / 2.0, sol[1] / 2.0
        r = float(np.sqrt(sol[2] + cx * cx + cy * cy))
        dist = np.abs(np.hypot(pts[:, 0] - cx, pts[:, 1] - cy) - r)
        new_keep = dist < trim_px
        if new_keep.sum() < 10 or np.array_equal(new_keep, keep):
            break
        keep = new_keep
    return ImageCircle(float(cx), float(cy), r)


def fit_image_circle(image: NDArray[np.uint8], threshold: int = BORDER_THRESHOLD) -> ImageCircle:
    """Image circle of a fisheye image (BGR or grey)."""
    import cv2

    gray = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY) if image.ndim == 3 else image
    return fit_circle_points(border_points(gray, threshold))
