"""Class-typical 3D bodies of road users as unions of boxes, turned into shaded, subdivided quads.

A body is a few boxes in the object frame (x forward, y left, z up, metres, origin at the bottom
centre of the bounding box): a sedan is a lower body and a glass cabin, a semi a tractor and a
trailer, a cyclist a frame and a rider. Each box has a top colour and horizontal side bands (glass
band, dark wheel band). Faces are subdivided so that no quad is longer than ``max_quad_m``: the
fisheye bends straight edges, and painter's-order sorting by quad centre is only right for small quads.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# Colour "kinds" resolved per object: 0 body, 1 glass, 2 dark (tyres, chassis), 3 rider/clothes,
# 4 light grey (cargo box, roof), 5 skin, 6 trousers.
BODY, GLASS, DARK, RIDER, LIGHT, SKIN, TROUSERS = range(7)


@dataclass(frozen=True)
class Box:
    """Fractions of (length, width, height): x0, x1, y0, y1, z0, z1; top colour; side bands (z0, z1, kind)."""

    x: tuple[float, float]
    y: tuple[float, float]
    z: tuple[float, float]
    top: int
    bands: tuple[tuple[float, float, int], ...]  # in fractions of the box's own height, bottom to top


def _car(cabin_x: tuple[float, float], body_top: float, cabin_w: float = 0.88) -> tuple[Box, ...]:
    return (
        Box((-0.5, 0.5), (-0.5, 0.5), (0.06, body_top), BODY, ((0.0, 0.35, DARK), (0.35, 1.0, BODY))),
        Box(cabin_x, (-cabin_w / 2, cabin_w / 2), (body_top, 1.0), BODY, ((0.0, 0.85, GLASS), (0.85, 1.0, BODY))),
    )


SHAPES: dict[str, tuple[Box, ...]] = {
    "sedan": _car((-0.30, 0.20), 0.55),
    "probe": _car((-0.30, 0.20), 0.55),
    "suv": _car((-0.47, 0.22), 0.58, 0.92),
    "pickup": (
        Box((-0.5, 0.5), (-0.5, 0.5), (0.08, 0.55), BODY, ((0.0, 0.4, DARK), (0.4, 1.0, BODY))),
        Box((-0.08, 0.22), (-0.46, 0.46), (0.55, 1.0), BODY, ((0.0, 0.8, GLASS), (0.8, 1.0, BODY))),
        Box((-0.5, -0.1), (-0.5, 0.5), (0.55, 0.66), DARK, ((0.0, 1.0, BODY),)),
    ),
    "van": (
        Box((-0.5, 0.36), (-0.5, 0.5), (0.06, 1.0), BODY, ((0.0, 0.2, DARK), (0.2, 0.62, BODY), (0.62, 0.85, GLASS), (0.85, 1.0, BODY))),
        Box((0.36, 0.5), (-0.48, 0.48), (0.06, 0.5), BODY, ((0.0, 0.4, DARK), (0.4, 1.0, BODY))),
    ),
    "box_truck": (
        Box((0.26, 0.5), (-0.47, 0.47), (0.06, 0.78), BODY, ((0.0, 0.25, DARK), (0.25, 0.6, BODY), (0.6, 0.92, GLASS), (0.92, 1.0, BODY))),
        Box((-0.5, 0.25), (-0.5, 0.5), (0.22, 1.0), LIGHT, ((0.0, 1.0, LIGHT),)),
        Box((-0.5, 0.26), (-0.4, 0.4), (0.06, 0.22), DARK, ((0.0, 1.0, DARK),)),
    ),
    "semi": (
        Box((0.35, 0.5), (-0.48, 0.48), (0.08, 0.92), BODY, ((0.0, 0.3, DARK), (0.3, 0.62, BODY), (0.62, 0.88, GLASS), (0.88, 1.0, BODY))),
        Box((-0.5, 0.31), (-0.5, 0.5), (0.30, 1.0), LIGHT, ((0.0, 1.0, LIGHT),)),
        Box((-0.5, 0.35), (-0.36, 0.36), (0.06, 0.30), DARK, ((0.0, 1.0, DARK),)),
    ),
    "bus": (Box((-0.5, 0.5), (-0.5, 0.5), (0.05, 1.0), BODY, ((0.0, 0.12, DARK), (0.12, 0.38, BODY), (0.38, 0.82, GLASS), (0.82, 1.0, BODY))),),
    "motorcycle": (
        Box((-0.5, 0.5), (-0.22, 0.22), (0.12, 0.52), DARK, ((0.0, 0.5, DARK), (0.5, 1.0, BODY))),
        Box((-0.28, 0.08), (-0.45, 0.45), (0.52, 1.0), RIDER, ((0.0, 1.0, RIDER),)),
    ),
    "bicycle": (
        Box((-0.5, 0.5), (-0.1, 0.1), (0.15, 0.52), DARK, ((0.0, 1.0, DARK),)),
        Box((-0.22, 0.12), (-0.5, 0.5), (0.45, 0.88), RIDER, ((0.0, 1.0, RIDER),)),
        Box((-0.08, 0.08), (-0.2, 0.2), (0.88, 1.0), SKIN, ((0.0, 1.0, SKIN),)),
    ),
    "pedestrian": (
        Box((-0.3, 0.3), (-0.35, 0.35), (0.0, 0.5), TROUSERS, ((0.0, 1.0, TROUSERS),)),
        Box((-0.45, 0.45), (-0.5, 0.5), (0.5, 0.86), RIDER, ((0.0, 1.0, RIDER),)),
        Box((-0.2, 0.2), (-0.22, 0.22), (0.87, 1.0), SKIN, ((0.0, 1.0, SKIN),)),
    ),
    # A street-light pole with its lamp head (static clutter in every real view).
    "pole": (
        Box((-0.5, 0.5), (-0.5, 0.5), (0.0, 1.0), LIGHT, ((0.0, 1.0, LIGHT),)),
    ),
}

# Unit face definitions: for each face, an origin corner and two edge directions (in box units 0..1),
# and the outward normal. Order: bottom, top, -x (rear), +x (front), -y (right), +y (left).
_FACES = (
    ((0, 0, 0), (0, 1, 0), (1, 0, 0), (0, 0, -1)),
    ((0, 0, 1), (1, 0, 0), (0, 1, 0), (0, 0, 1)),
    ((0, 0, 0), (0, 0, 1), (0, 1, 0), (-1, 0, 0)),
    ((1, 0, 0), (0, 1, 0), (0, 0, 1), (1, 0, 0)),
    ((0, 0, 0), (1, 0, 0), (0, 0, 1), (0, -1, 0)),
    ((0, 1, 0), (0, 0, 1), (1, 0, 0), (0, 1, 0)),
)


@dataclass
class Quads:
    """Many quads: corners (n, 4, 3) world metres, normals (n, 3), colour kind (n,), owner (n,)."""

    corners: np.ndarray
    normals: np.ndarray
    kind: np.ndarray
    owner: np.ndarray

    @classmethod
    def empty(cls) -> Quads:
        return cls(np.zeros((0, 4, 3)), np.zeros((0, 3)), np.zeros(0, np.int64), np.zeros(0, np.int64))


def _box_quads(lo: np.ndarray, hi: np.ndarray, bands: tuple, top: int, max_quad_m: float):  # noqa: ANN202
    """Quads of one axis-aligned box in the object frame (bottom face dropped: never seen from above)."""
    size = hi - lo
    corners, normals, kinds = [], [], []
    for f, (o, a, b, n) in enumerate(_FACES):
        if f == 0:
            continue
        o, a, b = np.array(o, float), np.array(a, float), np.array(b, float)
        len_a, len_b = float(np.abs(a * size).sum()), float(np.abs(b * size).sum())
        na, nb = max(1, int(np.ceil(len_a / max_quad_m))), max(1, int(np.ceil(len_b / max_quad_m)))
        # Side faces are split at the band boundaries (their z runs along a or b).
        z_axis_b = b[2] != 0
        z_axis_a = a[2] != 0
        ta = np.linspace(0, 1, na + 1)
        tb = np.linspace(0, 1, nb + 1)
        if f >= 2:
            cuts = sorted({0.0, 1.0, *[z for band in bands for z in band[:2]]})
            if z_axis_b:
                tb = np.unique(np.concatenate([tb, cuts]))
            elif z_axis_a:
                ta = np.unique(np.concatenate([ta, cuts]))
        for i in range(len(ta) - 1):
            for j in range(len(tb) - 1):
                q = np.array([o + ta[i] * a + tb[j] * b, o + ta[i + 1] * a + tb[j] * b,
                              o + ta[i + 1] * a + tb[j + 1] * b, o + ta[i] * a + tb[j + 1] * b])  # fmt: skip
                corners.append(lo + q * size)
                normals.append(n)
                if f == 1:
                    kinds.append(top)
                else:
                    zc = float(q[:, 2].mean())
                    kinds.append(next((k for z0, z1, k in bands if z0 <= zc <= z1), bands[-1][2]))
    return corners, normals, kinds


_CACHE: dict[tuple, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}


def body_quads_local(shape: str, size_m: tuple[float, float, float], max_quad_m: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Quads of a body in its own frame, cached by shape, size (cm) and quad size."""
    key = (shape, *(round(s * 100) for s in size_m), round(max_quad_m * 100))
    hit = _CACHE.get(key)
    if hit is not None:
        return hit
    dims = np.array(size_m, float)
    corners, normals, kinds = [], [], []
    for box in SHAPES[shape]:
        lo = np.array([box.x[0], box.y[0], box.z[0]]) * dims
        hi = np.array([box.x[1], box.y[1], box.z[1]]) * dims
        c, n, k = _box_quads(lo, hi, box.bands, box.top, max_quad_m)
        corners += c
        normals += n
        kinds += k
    out = (np.array(corners), np.array(normals, float), np.array(kinds, np.int64))
    if len(_CACHE) > 4096:
        _CACHE.clear()
    _CACHE[key] = out
    return out


def place(local: tuple[np.ndarray, np.ndarray, np.ndarray], xy_m: np.ndarray, heading_rad: float, owner: int) -> Quads:
    """Quads of a body placed at ground position ``xy_m`` facing ``heading_rad``."""
    corners, normals, kinds = local
    c, s = np.cos(heading_rad), np.sin(heading_rad)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    world = corners @ rot.T + np.array([xy_m[0], xy_m[1], 0.0])
    return Quads(world, normals @ rot.T, kinds, np.full(len(kinds), owner, np.int64))


def concat(parts: list[Quads]) -> Quads:
    if not parts:
        return Quads.empty()
    return Quads(np.concatenate([p.corners for p in parts]), np.concatenate([p.normals for p in parts]),
                 np.concatenate([p.kind for p in parts]), np.concatenate([p.owner for p in parts]))  # fmt: skip
