"""Fisheye renderer of the twin: satellite ground remapped through the lens, shaded 3D bodies, truth.

Per camera (once per clip): the ground view is the basemap remapped into the fisheye image through
the camera model (``cv2.remap`` with maps computed on a 2 px grid and upsampled), with sky above the
horizon, the bright rim of the image circle and vignetting baked in. Per frame: cast shadows
(footprint swept along the sun direction), bodies as quads sorted far-to-near (painter's order by
distance from the optical centre, faces split into small quads so the order is right), then the
camera's response (exposure LUT, blur, sensor noise) and the black outside the image circle.

Truth per object (``ObjectTruth``): the paper's box, i.e. the axis-aligned rectangle of the projected
bottom face (sampled densely along its edges because the lens bends them), the projected bottom
centre, the visible fraction (pixels of the object left after occlusion, over the pixels it would
cover alone, inside the image circle), class, id and world position.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np

from msight_shared.camera import FisheyeCamera
from msight_sim.basemap import Basemap
from msight_sim.bodies import DARK, GLASS, LIGHT, RIDER, SKIN, TROUSERS, Quads, body_quads_local, concat, place
from msight_sim.classes import BY_NAME, CLASS_NAMES
from msight_sim.lighting import Lighting
from msight_sim.recording import State

MAX_QUAD_M = 1.6
POLE_HEIGHT_M = 11.6
POLE_WIDTH_M = 0.32
_SHIFT = 2  # fixed-point bits for sub-pixel polygon corners
_SCALE = 1 << _SHIFT


@dataclass
class GroundView:
    """Static part of one camera's image: ground, sky, rim; the image-circle mask."""

    camera: FisheyeCamera
    ground_bgr: np.ndarray
    circle_mask: np.ndarray  # (H, W) uint8, 255 inside the image circle
    circle_mask3: np.ndarray  # (H, W, 3)


def _detail_texture(hw: tuple[int, int], seed: int) -> np.ndarray:
    """Fine multiplicative grain (asphalt, grass): the 0.18 m basemap is blurrier than the lens near nadir."""
    rng = np.random.default_rng(seed)
    fine = rng.normal(0, 1, (hw[0], hw[1])).astype(np.float32)
    coarse = cv2.resize(rng.normal(0, 1, (hw[0] // 8, hw[1] // 8)).astype(np.float32), (hw[1], hw[0]))
    return 1.0 + 0.06 * cv2.GaussianBlur(fine, (3, 3), 0.8) + 0.03 * coarse


@dataclass(frozen=True)
class ObjectTruth:
    obj_id: str
    cls: str
    category_id: int
    bbox_xyxy: tuple[float, float, float, float]
    bottom_centre_px: tuple[float, float]
    visible_fraction: float
    world_xy_m: tuple[float, float]
    heading_deg: float
    size_m: tuple[float, float, float]
    speed_mps: float

    def to_json(self) -> dict:
        return {"id": self.obj_id, "class": self.cls, "category_id": self.category_id,
                "bbox_xyxy": [round(v, 2) for v in self.bbox_xyxy],
                "bottom_centre_px": [round(v, 2) for v in self.bottom_centre_px],
                "visible_fraction": round(self.visible_fraction, 4),
                "world_xy_m": [round(v, 3) for v in self.world_xy_m], "heading_deg": round(self.heading_deg, 2),
                "size_m": [round(v, 2) for v in self.size_m], "speed_mps": round(self.speed_mps, 2)}  # fmt: skip


def project(cam: FisheyeCamera, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World ENU (N, 3) -> pixels (N, 2) and 'in front of the lens within its trusted angle' (N,)."""
    xyz = (pts - cam.centre_enu_m) @ cam.rotation.T
    uv, theta = cam.intrinsics.project_camera(xyz)
    return uv, theta <= cam.intrinsics.theta_limit_rad


def build_ground_view(cam: FisheyeCamera, basemap: Basemap, step_px: int = 2) -> GroundView:
    """Remap the basemap into the fisheye view; sky where rays point up; rim and vignetting baked in."""
    w, h = cam.image_size_px
    gw, gh = w // step_px + 2, h // step_px + 2
    gu, gv = np.meshgrid(np.arange(gw) * step_px, np.arange(gh) * step_px)
    uv = np.column_stack([gu.ravel(), gv.ravel()]).astype(np.float64)
    rays_cam, theta, ok = cam.intrinsics.pixels_to_rays(uv)
    rays = rays_cam @ cam.rotation
    down = -rays[:, 2]
    hit = ok & (down > 0.02)
    s = np.where(hit, cam.centre_enu_m[2] / np.where(hit, down, 1.0), 0.0)
    enu = cam.centre_enu_m[:2] + rays[:, :2] * s[:, None]
    px = basemap.px_of(enu)
    # Upsample the coarse maps to full resolution (bilinear; the lens is smooth at 2 px).
    mx = cv2.resize(px[:, 0].reshape(gh, gw).astype(np.float32), (gw * step_px, gh * step_px), interpolation=cv2.INTER_LINEAR)[:h, :w]
    my = cv2.resize(px[:, 1].reshape(gh, gw).astype(np.float32), (gw * step_px, gh * step_px), interpolation=cv2.INTER_LINEAR)[:h, :w]
    # Far ground beyond the basemap: mirrored imagery (plausible texture, squeezed near the horizon).
    ground = cv2.remap(basemap.image_bgr, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT_101)
    up = cv2.resize(np.clip(rays[:, 2], -1, 1).reshape(gh, gw).astype(np.float32), (gw * step_px, gh * step_px))[:h, :w]
    sky = up > -0.02
    elev = np.clip(up, 0, 1)[..., None]
    sky_col = (1 - elev) * np.array([215, 205, 195], np.float32) + elev * np.array([235, 200, 160], np.float32)
    ground = np.where(sky[..., None], sky_col.astype(np.uint8), ground)
    mult, add, mask = _lens_look(cam.circle.cx_px, cam.circle.cy_px, cam.circle.radius_px, h, w)
    ground = np.clip(ground.astype(np.float32) * mult + add, 0, 255).astype(np.uint8)
    return GroundView(cam, cv2.bitwise_and(ground, ground, mask=mask), mask, cv2.merge([mask, mask, mask]))


_LOOK: dict[tuple, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}


def _lens_look(cx: float, cy: float, radius: float, h: int, w: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Image-space look of the lens as ``out = ground * mult + add``: haze toward the horizon,
    vignetting, the fine ground grain and the bright rim of the image circle; plus the circle mask.
    Cached per image circle (it does not depend on the pose)."""
    key = (round(cx, 2), round(cy, 2), round(radius, 2), h, w)
    hit = _LOOK.get(key)
    if hit is not None:
        return hit
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    r = np.hypot(xx - cx, yy - cy) / radius
    haze = (np.clip((r - 0.75) / 0.25, 0, 1) * 0.35)[..., None]
    vig = (1.0 - 0.35 * np.clip(r, 0, 1) ** 3)[..., None] * _detail_texture((h, w), 99)[..., None]
    rim = np.exp(-(((r - 0.985) / 0.012) ** 2))[..., None]
    mult = ((1 - haze) * vig * (1 - rim)).astype(np.float32)
    add = (haze * np.array([200, 190, 180], np.float32) * vig * (1 - rim) + rim * np.array([250, 215, 170], np.float32)).astype(np.float32)
    mask = (r <= 1.0).astype(np.uint8) * 255
    if len(_LOOK) > 8:
        _LOOK.clear()
    _LOOK[key] = (mult, add, mask)
    return mult, add, mask


@dataclass
class Appearance:
    """Per-object palette (7 colour kinds, BGR float) drawn from the render seed and the object id."""

    seed: int
    _cache: dict[str, np.ndarray] = field(default_factory=dict)

    def palette(self, obj_id: str, colour_rgb: np.ndarray, cls: str) -> np.ndarray:
        p = self._cache.get(obj_id)
        if p is not None:
            return p
        rng = np.random.default_rng([self.seed, *obj_id.encode()])
        body = np.clip(np.asarray(colour_rgb, float)[::-1] * rng.uniform(0.85, 1.12) + rng.normal(0, 6, 3), 0, 255)
        glass = np.clip(np.array([62, 52, 42]) * rng.uniform(0.6, 1.5) + rng.normal(0, 5, 3), 0, 255)
        clothes = rng.integers(15, 230, 3).astype(float)
        if rng.random() < 0.4:
            clothes = np.full(3, rng.uniform(15, 60))
        light = np.full(3, rng.uniform(195, 245)) + rng.normal(0, 4, 3)
        if cls in ("box_truck", "semi") and rng.random() < 0.3:
            light = body.copy()
        skin = np.array([90, 130, 190]) * rng.uniform(0.45, 1.05)
        trousers = np.array([70, 45, 30]) * rng.uniform(0.4, 1.4)
        p = np.zeros((7, 3))
        p[0], p[GLASS], p[DARK], p[RIDER], p[LIGHT], p[SKIN], p[TROUSERS] = body, glass, np.full(3, rng.uniform(22, 40)), clothes, light, skin, trousers
        self._cache[obj_id] = p
        return p


def shape_of(cls: str) -> str:
    return cls if cls in ("sedan", "probe", "suv", "pickup", "van", "box_truck", "semi", "bus", "motorcycle", "bicycle", "pedestrian") else "sedan"


def pole_quads(poles: list[np.ndarray], own: int = -1) -> Quads:
    """The four street-light poles (static occluders, owner ids -1, -2, ...); fine quads for ``own``."""
    parts = []
    for i, p in enumerate(poles):
        local = body_quads_local("pole", (POLE_WIDTH_M, POLE_WIDTH_M, POLE_HEIGHT_M), 0.4 if i == own else 3.0)
        q = place(local, p[:2], 0.0, -1 - i)
        parts.append(q)
    return concat(parts)


class FrameRenderer:
    """Renders one camera's frames of a clip (fixed drift and light). Not thread-safe (reuses buffers)."""

    def __init__(self, view: GroundView, lighting: Lighting, appearance: Appearance, poles: list[np.ndarray],
                 n_variants: int = 4) -> None:  # fmt: skip
        self.view, self.light, self.appearance = view, lighting, appearance
        self.cam = view.camera
        self.lut = lighting.lut()
        near = int(np.argmin([np.hypot(*(p[:2] - self.cam.centre_enu_m[:2])) for p in poles])) if poles else -1
        self.static = pole_quads(poles, near)
        h, w = view.ground_bgr.shape[:2]
        self.hw = (h, w)
        self.labels = np.zeros((h, w), np.uint16)
        self.scratch = np.zeros((h, w), np.uint8)
        # Exposure and sensor noise are baked into a few variants of the static ground (picked per
        # frame); bodies get the same LUT on their colours and noise only where they are drawn.
        base = cv2.LUT(view.ground_bgr, self.lut)
        self.noise = _noise_patterns(self.hw, lighting.noise_sigma)
        self.variants = []
        for k in range(n_variants):
            oy, ox = 16 * k, 16 * k
            v = cv2.subtract(cv2.add(base, self.noise[0][oy:oy + h, ox:ox + w]), self.noise[1][oy:oy + h, ox:ox + w])
            self.variants.append(cv2.bitwise_and(v, view.circle_mask3))

    # -- geometry ---------------------------------------------------------------------------
    def _scene_quads(self, st: State) -> tuple[Quads, list[int]]:
        c = self.cam.centre_enu_m
        dist = np.hypot(st.xy_m[:, 0] - c[0], st.xy_m[:, 1] - c[1])
        idx = [int(i) for i in np.nonzero(dist < self.cam.max_range_m)[0]]
        parts = [self.static]
        for i in idx:
            cls = CLASS_NAMES[int(st.cls[i])]
            # Far bodies are small in the image: coarser quads are as right and cheaper.
            quad_m = MAX_QUAD_M if dist[i] < 30.0 else 2.5 * MAX_QUAD_M
            local = body_quads_local(shape_of(cls), tuple(st.size_m[i]), quad_m)
            parts.append(place(local, st.xy_m[i], float(st.heading_rad[i]), i))
        return concat(parts), idx

    def _colours(self, q: Quads, st: State) -> np.ndarray:
        """Shaded BGR colour per quad (Lambert sun + ambient; glass reflects the sky)."""
        L = self.light
        pal = np.zeros((len(q.kind), 3))
        for o in np.unique(q.owner):
            sel = q.owner == o
            if o < 0:
                pal[sel] = np.array([150.0, 150.0, 146.0])
                continue
            p = self.appearance.palette(str(st.ids[o]), st.colour_rgb[o], CLASS_NAMES[int(st.cls[o])])
            pal[sel] = p[q.kind[sel]]
        lambert = np.clip(q.normals @ L.sun_enu, 0, 1)
        shade = L.ambient + (1 - L.ambient) * lambert * (0.35 + L.shadow_strength / 0.55 * 0.65)
        shade = shade + 0.12 * q.normals[:, 2]  # sky light from above
        col = pal * shade[:, None]
        glass = q.kind == GLASS
        col[glass] += 40.0 * np.clip(q.normals[glass, 2], 0, 1)[:, None] + 10.0
        col = np.clip(col, 0, 255).astype(np.uint8)
        # The camera's exposure (same LUT as the baked ground).
        return np.stack([self.lut[col[:, c], 0, c] for c in range(3)], axis=1).astype(np.float64)

    def _project_quads(self, q: Quads) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Visible (front-facing, projectable) quads: their fixed-point pixel corners, order, mask."""
        centroid = q.corners.mean(axis=1)
        to_cam = self.cam.centre_enu_m - centroid
        front = np.einsum("ij,ij->i", q.normals, to_cam) > 0
        uv, ok = project(self.cam, q.corners.reshape(-1, 3))
        ok = ok.reshape(-1, 4).all(axis=1) & front
        pts = np.round(uv.reshape(-1, 4, 2) * _SCALE).astype(np.int32)
        depth = np.hypot(np.hypot(to_cam[:, 0], to_cam[:, 1]), to_cam[:, 2])
        order = np.nonzero(ok)[0]
        order = order[np.argsort(-depth[order], kind="stable")]
        return pts, order, ok

    # -- drawing ----------------------------------------------------------------------------
    def _shadows(self, img: np.ndarray, st: State, idx: list[int]) -> None:
        """Cast shadows: each body's footprint swept along the sun, darkened where it falls (soft edges)."""
        sun = self.light.sun_enu
        if self.light.shadow_strength < 0.02 or not idx:
            return
        sweep = -sun[:2] / max(sun[2], 0.15)
        ii = np.array(idx)
        L, W, H = st.size_m[ii, 0], st.size_m[ii, 1], st.size_m[ii, 2]
        c, s = np.cos(st.heading_rad[ii]), np.sin(st.heading_rad[ii])
        f = np.stack([c, s], -1)
        lft = np.stack([-s, c], -1)
        signs = np.array([(1, 1), (1, -1), (-1, -1), (-1, 1)], float)
        base = st.xy_m[ii, None, :] + signs[None, :, 0:1] * f[:, None, :] * (L / 2)[:, None, None] \
            + signs[None, :, 1:2] * lft[:, None, :] * (W / 2)[:, None, None]
        pts8 = np.concatenate([base, base + sweep[None, None, :] * (0.85 * H)[:, None, None]], axis=1)
        rings = []
        for k in range(len(ii)):
            hull = cv2.convexHull(pts8[k].astype(np.float32)).reshape(-1, 2).astype(np.float64)
            nxt = np.roll(hull, -1, axis=0)
            t = np.array([0.0, 0.25, 0.5, 0.75])[None, :, None]
            rings.append((hull[:, None, :] * (1 - t) + nxt[:, None, :] * t).reshape(-1, 2))
        sizes = [len(r) for r in rings]
        allp = np.vstack(rings)
        uv, ok = project(self.cam, np.column_stack([allp, np.zeros(len(allp))]))
        pix = np.round(uv * _SCALE).astype(np.int32)
        mask = self.scratch
        h, w = self.hw
        strength = int(self.light.shadow_strength * 256)
        start = 0
        for n in sizes:
            sl = slice(start, start + n)
            start += n
            if not ok[sl].all():
                continue
            poly = pix[sl]
            x0, y0 = np.maximum(poly.min(axis=0) // _SCALE - 1, 0)
            x1, y1 = np.minimum(poly.max(axis=0) // _SCALE + 2, [w, h])
            if x1 <= x0 or y1 <= y0:
                continue
            roi = (slice(y0, y1), slice(x0, x1))
            mask[roi] = 0
            cv2.fillPoly(mask, [poly], 255, cv2.LINE_AA, _SHIFT)
            m = cv2.merge([mask[roi]] * 3)
            img[roi] = cv2.subtract(img[roi], cv2.multiply(img[roi], m, scale=strength / (256.0 * 255.0)))
            mask[roi] = 0

    def render(self, st: State, rng: np.random.Generator, truth: bool = True) -> tuple[np.ndarray, list[ObjectTruth]]:
        """One frame (BGR uint8) and the truth of the objects in view (empty when ``truth`` is False)."""
        img = self.variants[int(rng.integers(0, len(self.variants)))].copy()
        q, idx = self._scene_quads(st)
        self._shadows(img, st, idx)
        pts, order, _ = self._project_quads(q)
        colours = self._colours(q, st)
        labels = self.labels
        if truth:
            labels[:] = 0
        for k in order:
            cv2.fillConvexPoly(img, pts[k], colours[k].tolist(), cv2.LINE_AA, _SHIFT)
            if truth:
                o = int(q.owner[k])
                cv2.fillConvexPoly(labels, pts[k], (o + 1) if o >= 0 else 65535, cv2.LINE_8, _SHIFT)
        self._finish_regions(img, pts[order], q.owner[order], rng)
        objs = self._truth(st, idx, q, pts, order) if truth else []
        return img, objs

    def _finish_regions(self, img: np.ndarray, pts: np.ndarray, owners: np.ndarray, rng: np.random.Generator) -> None:
        """Lens blur, sensor noise and the image-circle cut, only where bodies were drawn."""
        if len(pts) == 0:
            return
        h, w = self.hw
        oy, ox = int(rng.integers(0, 64)), int(rng.integers(0, 64))
        sigma = float(rng.uniform(0.5, 1.0))
        for o in np.unique(owners):
            p = pts[owners == o].reshape(-1, 2) >> _SHIFT
            x0, y0 = np.maximum(p.min(axis=0) - 2, 0)
            x1, y1 = np.minimum(p.max(axis=0) + 3, [w, h])
            if x1 - x0 < 2 or y1 - y0 < 2:
                continue
            roi = (slice(y0, y1), slice(x0, x1))
            patch = cv2.GaussianBlur(img[roi], (3, 3), sigma)
            patch = cv2.add(patch, self.noise[0][oy + y0:oy + y1, ox + x0:ox + x1])
            patch = cv2.subtract(patch, self.noise[1][oy + y0:oy + y1, ox + x0:ox + x1])
            img[roi] = cv2.bitwise_and(patch, self.view.circle_mask3[roi])

    # -- truth ------------------------------------------------------------------------------
    def bottom_box(self, xy: np.ndarray, heading: float, size: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
        """Projected bottom face: (xyxy box, bottom-centre pixel, all points projectable)."""
        L, W = float(size[0]), float(size[1])
        t = np.linspace(-1, 1, 9)
        edge = np.concatenate([np.column_stack([t, np.ones(9)]), np.column_stack([np.ones(9), t]),
                               np.column_stack([t, -np.ones(9)]), np.column_stack([-np.ones(9), t])])  # fmt: skip
        c, s = math.cos(heading), math.sin(heading)
        local = edge * np.array([L / 2, W / 2])
        world = np.column_stack([xy[0] + local[:, 0] * c - local[:, 1] * s, xy[1] + local[:, 0] * s + local[:, 1] * c,
                                 np.zeros(len(local))])  # fmt: skip
        pts = np.vstack([world, [xy[0], xy[1], 0.0]])
        uv, ok = project(self.cam, pts)
        box = np.array([uv[:-1, 0].min(), uv[:-1, 1].min(), uv[:-1, 0].max(), uv[:-1, 1].max()])
        return box, uv[-1], bool(ok.all())

    def _truth(self, st: State, idx: list[int], q: Quads, pts: np.ndarray, order: np.ndarray) -> list[ObjectTruth]:
        w, h = self.cam.image_size_px
        circle = self.view.circle_mask
        out = []
        owners = q.owner[order]
        for i in idx:
            box, bc, ok = self.bottom_box(st.xy_m[i], float(st.heading_rad[i]), st.size_m[i])
            if not ok or not self.cam.circle.contains(bc[None, :])[0]:
                continue
            clipped = (max(box[0], 0.0), max(box[1], 0.0), min(box[2], w - 1.0), min(box[3], h - 1.0))
            if clipped[2] <= clipped[0] or clipped[3] <= clipped[1]:
                continue
            full, seen = self._silhouette_area(pts[order[owners == i]], circle, i + 1)
            vis = float(seen) / full if full > 0 else 0.0
            cls = CLASS_NAMES[int(st.cls[i])]
            out.append(ObjectTruth(str(st.ids[i]), cls, BY_NAME[cls].category_id, clipped, (float(bc[0]), float(bc[1])),
                                   min(vis, 1.0), (float(st.xy_m[i, 0]), float(st.xy_m[i, 1])),
                                   float(np.degrees(st.heading_rad[i]) % 360), tuple(float(v) for v in st.size_m[i]),
                                   float(st.speed_mps[i])))  # fmt: skip
        return out

    def _silhouette_area(self, quads: np.ndarray, circle: np.ndarray, label: int) -> tuple[int, int]:
        """Pixels the object would cover alone, and those of them still showing it (inside the circle)."""
        if len(quads) == 0:
            return 0, 0
        allp = quads.reshape(-1, 2) >> _SHIFT
        x0, y0 = np.maximum(allp.min(axis=0) - 1, 0)
        x1, y1 = np.minimum(allp.max(axis=0) + 2, [self.hw[1], self.hw[0]])
        if x1 <= x0 or y1 <= y0:
            return 0, 0
        sub = np.zeros((y1 - y0, x1 - x0), np.uint8)
        off = np.array([x0, y0], np.int32) * _SCALE
        for p in quads:
            cv2.fillConvexPoly(sub, p - off, 1, cv2.LINE_8, _SHIFT)
        alone = (sub > 0) & (circle[y0:y1, x0:x1] > 0)
        seen = alone & (self.labels[y0:y1, x0:x1] == label)
        return int(np.count_nonzero(alone)), int(np.count_nonzero(seen))


_NOISE: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}


def _noise_patterns(hw: tuple[int, int], sigma: float) -> tuple[np.ndarray, np.ndarray]:
    """Two fixed uint8 noise images (positive, negative parts), 64 px larger than a frame each way.

    Why fixed: drawing 3.7 M normals per frame costs more than the whole render; a random crop of a
    pre-drawn pattern is visually the same sensor noise at the cost of two saturating adds.
    """
    key = (hw, round(sigma, 1))
    hit = _NOISE.get(key)
    if hit is None:
        rng = np.random.default_rng(12345)
        n = rng.normal(0, sigma, (hw[0] + 64, hw[1] + 64, 3)).astype(np.float32)
        hit = (np.clip(n, 0, 255).astype(np.uint8), np.clip(-n, 0, 255).astype(np.uint8))
        if len(_NOISE) > 8:
            _NOISE.clear()
        _NOISE[key] = hit
    return hit
