"""Plane geometry on polylines in site ENU metres (pure numpy, vectorised where it matters).

Why a module of its own: the map builder, the SUMO network writer, the probe trips and the renderer
all need the same offsets, arcs and arc-length parametrisations, and must agree to the millimetre.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


def as_xy(points: ArrayLike) -> FloatArray:
    """(N, 2) float64 copy of ``points``; a clear error for any other shape."""
    arr = np.array(points, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 2 or len(arr) < 2:
        raise ValueError(f"a polyline needs shape (N>=2, 2), got {arr.shape}")
    return arr


def cumulative_length_m(xy: FloatArray) -> FloatArray:
    """Arc length at each vertex, starting at 0."""
    seg = np.hypot(*np.diff(xy, axis=0).T)
    return np.concatenate([[0.0], np.cumsum(seg)])


def vertex_normals(xy: FloatArray) -> FloatArray:
    """Unit left normals at each vertex (average of the adjacent segments' normals)."""
    d = np.diff(xy, axis=0)
    d /= np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-12)[:, None]
    t = np.empty_like(xy)
    t[0], t[-1] = d[0], d[-1]
    t[1:-1] = d[:-1] + d[1:]
    t /= np.maximum(np.hypot(t[:, 0], t[:, 1]), 1e-12)[:, None]
    return np.column_stack([-t[:, 1], t[:, 0]])


def offset_polyline(xy: ArrayLike, offset_m: ArrayLike) -> FloatArray:
    """Shift each vertex along its left normal by ``offset_m`` (scalar or per vertex; negative = right)."""
    p = as_xy(xy)
    off = np.broadcast_to(np.asarray(offset_m, dtype=np.float64), (len(p),))
    return p + vertex_normals(p) * off[:, None]


def resample(xy: ArrayLike, step_m: float) -> FloatArray:
    """Points every ``step_m`` along the polyline, always keeping both ends."""
    p = as_xy(xy)
    s = cumulative_length_m(p)
    n = max(2, int(math.ceil(s[-1] / step_m)) + 1)
    t = np.linspace(0.0, s[-1], n)
    return np.column_stack([np.interp(t, s, p[:, 0]), np.interp(t, s, p[:, 1])])


def point_at(xy: FloatArray, s_m: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Positions (N, 2) and headings (N,) (radians, counter-clockwise from east) at arc lengths ``s_m``."""
    s = cumulative_length_m(xy)
    q = np.clip(np.asarray(s_m, dtype=np.float64), 0.0, s[-1])
    pos = np.column_stack([np.interp(q, s, xy[:, 0]), np.interp(q, s, xy[:, 1])])
    seg = np.clip(np.searchsorted(s, q, side="right") - 1, 0, len(xy) - 2)
    d = xy[seg + 1] - xy[seg]
    return pos, np.arctan2(d[:, 1], d[:, 0])


def arc(centre: ArrayLike, radius_m: float, start_rad: float, end_rad: float, step_m: float = 1.0) -> FloatArray:
    """Points on a circle from ``start_rad`` to ``end_rad`` (counter-clockwise if end > start)."""
    c = np.asarray(centre, dtype=np.float64)
    n = max(2, int(math.ceil(abs(end_rad - start_rad) * radius_m / step_m)) + 1)
    a = np.linspace(start_rad, end_rad, n)
    return np.column_stack([c[0] + radius_m * np.cos(a), c[1] + radius_m * np.sin(a)])


def cubic_bezier(p0: ArrayLike, d0: ArrayLike, p1: ArrayLike, d1: ArrayLike, step_m: float = 0.5) -> FloatArray:
    """A smooth curve from ``p0`` leaving along unit ``d0`` to ``p1`` arriving along unit ``d1``.

    Control arms are a third of the chord (a good approximation of a circular blend for the
    gentle entry and exit curves of a roundabout).
    """
    a, b = np.asarray(p0, float), np.asarray(p1, float)
    arm = np.hypot(*(b - a)) / 3.0
    c0, c1 = a + arm * np.asarray(d0, float), b - arm * np.asarray(d1, float)
    n = max(4, int(math.ceil(3 * arm / step_m)) + 1)
    t = np.linspace(0.0, 1.0, n)[:, None]
    return (1 - t) ** 3 * a + 3 * (1 - t) ** 2 * t * c0 + 3 * (1 - t) * t**2 * c1 + t**3 * b


def clip_from_radius(xy: FloatArray, centre: ArrayLike, radius_m: float) -> FloatArray:
    """The part of an outward polyline beyond ``radius_m`` from ``centre``, starting exactly on that circle."""
    c = np.asarray(centre, float)
    r = np.hypot(xy[:, 0] - c[0], xy[:, 1] - c[1])
    idx = np.nonzero(r >= radius_m)[0]
    if idx.size == 0:
        raise ValueError(f"polyline never reaches {radius_m:.1f} m from the centre")
    i = int(idx[0])
    if i == 0:
        return xy.copy()
    # Solve |a + t (b - a) - c| = radius on the crossing segment.
    a, b = xy[i - 1] - c, xy[i] - c
    d = b - a
    qa, qb, qc = d @ d, 2 * a @ d, a @ a - radius_m**2
    t = (-qb + math.sqrt(max(qb * qb - 4 * qa * qc, 0.0))) / (2 * qa)
    return np.vstack([c + a + t * d, xy[i:]])


def wrap_angle(a: ArrayLike) -> FloatArray:
    """Angles wrapped to (-pi, pi]."""
    return np.asarray((np.asarray(a, float) + math.pi) % (2 * math.pi) - math.pi)
