"""Ground footprints (oriented rectangles in site ENU metres) and their IoU, vectorised.

A footprint row is ``(cx_m, cy_m, length_m, width_m, yaw_deg)`` with ``yaw_deg`` the direction of
the long axis, clockwise from north like every heading in MSight. The IoU of two oriented
rectangles is exact: the intersection is the convex polygon of the corners of each rectangle that
lie inside the other plus the crossings of their edges, ordered by angle around its centroid and
measured with the shoelace formula; all pairs at once, no Python loop.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
_EPS_M = 1e-9


def heading_axes(yaw_deg: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Unit forward and right vectors (..., 2) in ENU for headings clockwise from north."""
    yaw = np.radians(yaw_deg)
    forward = np.stack([np.sin(yaw), np.cos(yaw)], axis=-1)
    right = np.stack([np.cos(yaw), -np.sin(yaw)], axis=-1)
    return forward, right


def corners_enu_m(footprints: FloatArray) -> FloatArray:
    """(P, 5) footprints -> (P, 4, 2) corners in order around the rectangle."""
    centre = footprints[:, None, 0:2]
    forward, right = heading_axes(footprints[:, 4])
    half_l = (footprints[:, 2] / 2.0)[:, None, None]
    half_w = (footprints[:, 3] / 2.0)[:, None, None]
    signs = np.array([[1.0, 1.0], [1.0, -1.0], [-1.0, -1.0], [-1.0, 1.0]])  # (forward, right)
    return centre + signs[None, :, 0:1] * half_l * forward[:, None, :] + signs[None, :, 1:2] * half_w * right[:, None, :]


def _inside(points: FloatArray, footprints: FloatArray) -> NDArray[np.bool_]:
    """points (P, M, 2) inside the rectangles (P, 5), borders included."""
    forward, right = heading_axes(footprints[:, 4])
    rel = points - footprints[:, None, 0:2]
    along = np.abs(np.einsum("pmk,pk->pm", rel, forward))
    across = np.abs(np.einsum("pmk,pk->pm", rel, right))
    return (along <= footprints[:, 2:3] / 2.0 + 1e-7) & (across <= footprints[:, 3:4] / 2.0 + 1e-7)


def _edge_crossings(ca: FloatArray, cb: FloatArray) -> tuple[FloatArray, NDArray[np.bool_]]:
    """Crossings of the 4 edges of A with the 4 edges of B: points (P, 16, 2) and validity."""
    pa, da = ca, np.roll(ca, -1, axis=1) - ca  # (P, 4, 2)
    pb, db = cb, np.roll(cb, -1, axis=1) - cb
    pa_, da_ = pa[:, :, None, :], da[:, :, None, :]
    pb_, db_ = pb[:, None, :, :], db[:, None, :, :]
    denom = da_[..., 0] * db_[..., 1] - da_[..., 1] * db_[..., 0]  # (P, 4, 4)
    diff = pb_ - pa_
    safe = np.where(np.abs(denom) < _EPS_M, 1.0, denom)
    t = (diff[..., 0] * db_[..., 1] - diff[..., 1] * db_[..., 0]) / safe
    u = (diff[..., 0] * da_[..., 1] - diff[..., 1] * da_[..., 0]) / safe
    valid = (np.abs(denom) >= _EPS_M) & (t >= 0.0) & (t <= 1.0) & (u >= 0.0) & (u <= 1.0)
    points = pa_ + t[..., None] * da_
    return points.reshape(len(ca), 16, 2), valid.reshape(len(ca), 16)


def _convex_area(points: FloatArray, valid: NDArray[np.bool_]) -> FloatArray:
    """Area of the convex polygon spanned by the valid points of each row (0 if fewer than 3)."""
    n_valid = valid.sum(axis=1)
    weights = valid.astype(np.float64)
    centroid = (points * weights[..., None]).sum(axis=1) / np.maximum(n_valid, 1)[:, None]
    rel = points - centroid[:, None, :]
    angle = np.where(valid, np.arctan2(rel[..., 1], rel[..., 0]), np.inf)
    order = np.argsort(angle, axis=1)
    rel = np.take_along_axis(rel, order[..., None], axis=1)
    # Invalid points sort last: replace them by the last valid one, which adds zero area.
    last = np.maximum(n_valid - 1, 0)
    idx = np.minimum(np.arange(points.shape[1])[None, :], last[:, None])
    rel = np.take_along_axis(rel, idx[..., None], axis=1)
    nxt = np.roll(rel, -1, axis=1)
    area = 0.5 * np.abs((rel[..., 0] * nxt[..., 1] - rel[..., 1] * nxt[..., 0]).sum(axis=1))
    return np.where(n_valid >= 3, area, 0.0)


def paired_iou(a: FloatArray, b: FloatArray) -> FloatArray:
    """IoU of footprint a[i] with b[i] for every row: (P, 5), (P, 5) -> (P,)."""
    a = np.asarray(a, dtype=np.float64).reshape(-1, 5)
    b = np.asarray(b, dtype=np.float64).reshape(-1, 5)
    if a.shape != b.shape:
        raise ValueError(f"paired_iou needs equal row counts, got {a.shape} and {b.shape}")
    if len(a) == 0:
        return np.zeros(0)
    # Pairs with one yaw (every pair with an unknown yaw, i.e. every fused detection) are two
    # aligned rectangles: closed form, ~5x cheaper than the polygon clipping.
    same = a[:, 4] == b[:, 4]
    if same.all():
        return _aligned_iou(a, b)
    out = np.empty(len(a))
    out[same] = _aligned_iou(a[same], b[same])
    out[~same] = _polygon_iou(a[~same], b[~same])
    return out


def _aligned_iou(a: FloatArray, b: FloatArray) -> FloatArray:
    """IoU of rectangles that share their yaw (sizes >= 0): the overlaps along and across it."""
    forward, right = heading_axes(a[:, 4])
    d = b[:, 0:2] - a[:, 0:2]
    along, across = (d * forward).sum(axis=1), (d * right).sum(axis=1)
    ha_l, ha_w, hb_l, hb_w = a[:, 2] / 2.0, a[:, 3] / 2.0, b[:, 2] / 2.0, b[:, 3] / 2.0
    over_l = np.minimum(ha_l, along + hb_l) - np.maximum(-ha_l, along - hb_l)
    over_w = np.minimum(ha_w, across + hb_w) - np.maximum(-ha_w, across - hb_w)
    inter = np.maximum(over_l, 0.0) * np.maximum(over_w, 0.0)
    union = a[:, 2] * a[:, 3] + b[:, 2] * b[:, 3] - inter
    return np.clip(inter / np.maximum(union, _EPS_M), 0.0, 1.0)


def _polygon_iou(a: FloatArray, b: FloatArray) -> FloatArray:
    """IoU of any two oriented rectangles: the convex polygon of their intersection."""
    if len(a) == 0:
        return np.zeros(0)
    ca, cb = corners_enu_m(a), corners_enu_m(b)
    crossings, crossing_ok = _edge_crossings(ca, cb)
    points = np.concatenate([ca, cb, crossings], axis=1)
    valid = np.concatenate([_inside(ca, b), _inside(cb, a), crossing_ok], axis=1)
    inter = _convex_area(points, valid)
    union = a[:, 2] * a[:, 3] + b[:, 2] * b[:, 3] - inter
    return np.clip(inter / np.maximum(union, _EPS_M), 0.0, 1.0)


def iou_matrix(dets: FloatArray, trks: FloatArray) -> FloatArray:
    """IoU (D, T) of every detection footprint with every track footprint.

    A NaN yaw (orientation unknown, e.g. a detector that only gives a ground point) takes the
    other footprint's yaw in that pair, so the pair is compared as aligned rectangles; two
    unknown yaws compare as north-aligned. Pairs whose circumscribed circles do not touch have
    IoU 0 and are not computed, so the cost grows with the number of overlapping pairs, not D * T.
    """
    dets = np.asarray(dets, dtype=np.float64).reshape(-1, 5)
    trks = np.asarray(trks, dtype=np.float64).reshape(-1, 5)
    out = np.zeros((len(dets), len(trks)))
    if len(dets) == 0 or len(trks) == 0:
        return out
    radius_d = 0.5 * np.hypot(dets[:, 2], dets[:, 3])
    radius_t = 0.5 * np.hypot(trks[:, 2], trks[:, 3])
    dist = np.linalg.norm(dets[:, None, 0:2] - trks[None, :, 0:2], axis=-1)
    di, ti = np.nonzero(dist < radius_d[:, None] + radius_t[None, :])
    if len(di):
        a, b = dets[di], trks[ti]
        yaw_a = np.where(np.isnan(a[:, 4]), b[:, 4], a[:, 4])
        yaw_b = np.where(np.isnan(b[:, 4]), yaw_a, b[:, 4])
        a[:, 4], b[:, 4] = np.nan_to_num(yaw_a), np.nan_to_num(yaw_b)
        out[di, ti] = paired_iou(a, b)
    return out
