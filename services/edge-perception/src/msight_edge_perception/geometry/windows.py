"""Which part of a camera's frame can matter: the pixels of the ground it is responsible for.

The pipeline keeps a camera's detection only inside its region (grown by the fusion band) or, as a
fallback, within a range of the camera (pipeline.py). A vehicle elsewhere in its frame is dropped
after localization, so the detector need not look there. This module projects that ground, and
the vehicles standing on it, into the frame and returns the pixel box that holds it; the detector
then runs on that window only (detection/letterbox.py, pipeline.plan_windows).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from msight_edge_perception.geometry.fusion import distance_to_polygon, points_in_polygon
from msight_edge_perception.geometry.localize import apply_homography
from msight_shared.camera import FisheyeCamera, FloatArray

# Tall vehicles: a box reaches up to the roof of a truck or bus standing on the region's edge.
VEHICLE_HEIGHTS_M = (0.0, 2.0, 4.5)
# Half a long vehicle: a box whose footprint point is inside reaches this far out on the ground.
VEHICLE_REACH_M = 6.0
MAX_SAMPLES_PER_AXIS = 600


def ground_samples(camera: FisheyeCamera, region_enu_m: FloatArray, *, grow_m: float, disk_radius_m: float = 0.0,
                   heights_m: Sequence[float] = VEHICLE_HEIGHTS_M, reach_m: float = VEHICLE_REACH_M,
                   spacing_m: float = 1.0) -> FloatArray:  # fmt: skip
    """ENU points (N, 3) of the ground that can matter, at each of ``heights_m``: inside the region
    grown by ``grow_m`` or within ``disk_radius_m`` of the camera's footprint, both widened by
    ``reach_m``; only ground within the camera's ``max_range_m`` (farther is never localized)."""
    region = np.asarray(region_enu_m, dtype=np.float64).reshape(-1, 2)
    if len(region) < 3 or not np.isfinite(region).all():
        raise ValueError(f"region must be a polygon of >= 3 finite ENU points, got {region.shape}")
    foot = np.asarray(camera.centre_enu_m[:2], dtype=np.float64)
    grow = grow_m + reach_m
    disk = disk_radius_m + reach_m if disk_radius_m > 0 else 0.0
    lo = np.maximum(np.minimum(region.min(axis=0) - grow, foot - disk), foot - camera.max_range_m)
    hi = np.minimum(np.maximum(region.max(axis=0) + grow, foot + disk), foot + camera.max_range_m)
    if (hi <= lo).any():
        return np.zeros((0, 3))
    step = max(spacing_m, float((hi - lo).max()) / MAX_SAMPLES_PER_AXIS)
    e, n = np.meshgrid(np.arange(lo[0], hi[0] + step, step), np.arange(lo[1], hi[1] + step, step))
    pts = np.column_stack([e.ravel(), n.ravel()])
    from_foot = np.hypot(*(pts - foot).T)
    pts, from_foot = pts[from_foot <= camera.max_range_m], from_foot[from_foot <= camera.max_range_m]
    wanted = points_in_polygon(pts, region) | (distance_to_polygon(pts, region) <= grow)
    if disk > 0:
        wanted |= from_foot <= disk
    pts = pts[wanted]
    return np.concatenate([np.column_stack([pts, np.full(len(pts), float(z))]) for z in heights_m]) if len(pts) else np.zeros((0, 3))


def frame_bounds_px(camera: FisheyeCamera, samples_enu_m: FloatArray,
                    standard_to_frame: FloatArray | None = None) -> tuple[float, float, float, float] | None:  # fmt: skip
    """Pixel box (u0, v0, u1, v1), clipped to the frame, of the samples the camera sees; None when
    it sees none. ``standard_to_frame``: the inverse of the current alignment's homography (the
    frame has moved against the calibration's standard image); for a ray-model alignment pass the
    turned camera instead."""
    if len(samples_enu_m) == 0:
        return None
    uv, ok = camera.project_enu(samples_enu_m)
    uv = uv[ok]
    if len(uv) == 0:
        return None
    if standard_to_frame is not None:
        uv = apply_homography(np.asarray(standard_to_frame, dtype=np.float64), uv)
        uv = uv[np.isfinite(uv).all(axis=1)]
        if len(uv) == 0:
            return None
    w, h = camera.image_size_px
    u0, v0 = np.clip(uv.min(axis=0), 0.0, [w, h])
    u1, v1 = np.clip(uv.max(axis=0), 0.0, [w, h])
    return float(u0), float(v0), float(u1), float(v1)
