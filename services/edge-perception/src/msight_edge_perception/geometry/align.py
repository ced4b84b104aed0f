"""Run-time image alignment: the current frame -> the standard image, by ECC (Evangelidis 2008).

What localization needs is the map from a pixel of the current frame to the pixel of the standard
image that shows the same ground point; the standard image's calibration applies after it.

* Inputs: grayscale, contrast-normalised (local contrast normalisation) to cope with season and light; the
  current image is the temporal median of the last few frames, which removes moving vehicles.
* Mask (template = standard image): inside the image circle minus a rim band; minus hand-drawn
  static-clutter polygons (pole, lamp head, mast arm: they move with the camera, not with the
  scene); minus vegetation (green, saturated: it changes with the season); minus, when a
  calibration is given, pixels whose ground ray is invalid or lands beyond ``max_ground_range_m``.
* ECC (``cv2.findTransformECCWithMask``) coarse to fine (``scales``, e.g. 1/4 then 1/2), homography
  or affine. OpenCV's warp maps template -> input coordinates, i.e. standard -> frame; the
  frame -> standard map is its inverse.
* Convergence check: ECC must not raise, the transform must be plausible (image-centre shift,
  scale) and its correlation must reach ``min_correlation`` -- or, on a cold start after a season
  change (correlation of a right answer drops to ~0.45, a wrong camera reaches ~0.37), at least
  ``correlation_floor`` with the feature-matched homography agreeing with ECC; routine updates then
  need at least the cold start's correlation less ``correlation_drop``. Otherwise the previous good
  transform is kept and the failure is counted and reported.
* ``BackgroundAligner`` runs this every ``interval_s`` on a worker thread, off the frame path:
  the frame path only hands it a reference to every ``sample_every``-th frame.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field

from msight_edge_perception.geometry.localize import apply_homography
from msight_shared.camera import FisheyeCamera, FloatArray, ImageCircle, KannalaBrandt, rodrigues, rotation_to_rvec
from msight_shared.config_errors import load_yaml_model
from msight_shared.contracts import AlignmentStatus

log = logging.getLogger(__name__)

Motion = Literal["homography", "affine", "rotation", "rotation+centre"]
RAY_MOTIONS = ("rotation", "rotation+centre")
Image = NDArray[np.uint8]
# A clutter polygon: at least 3 finite vertices (an empty one made fillPoly raise cv2.error, which
# no caller expects: the service failed to start instead of losing that camera's mask).
ClutterPoint = tuple[Annotated[float, Field(allow_inf_nan=False)], Annotated[float, Field(allow_inf_nan=False)]]
ClutterPolygon = Annotated[list[ClutterPoint], Field(min_length=3)]


class AlignmentConfig(BaseModel):
    """Per-camera alignment settings (``sites/<site>/calibration/<CAM>.alignment.yaml``).

    ``clutter_polygons_px``: polygons (standard-image pixels) over things fixed to the camera
    (pole, lamp head, mast arm), excluded from the match. ``scales``: pyramid, coarse to fine;
    adding 1.0 gains little accuracy for ~4x the time. ``min_correlation``: below it a result is a
    failure (raising it rejects more bad fits but also more good ones after a season change).
    ``max_shift_px``: largest plausible move of the image centre (full-resolution pixels).
    ``coarse_search``: on a cold start (no previous transform) start ECC from a feature-matched
    homography (SIFT + MAGSAC, at least ``min_feature_inliers``) or a rotation search.
    ``warm_levels`` / ``warm_iterations``: from a previous transform only the finest
    ``warm_levels`` pyramid levels run, with this many iterations (the routine update: the view
    moves by a fraction of a pixel between updates; fewer levels is faster, but a larger jump
    than the finest level can follow fails and falls back to a cold start).
    """

    model_config = ConfigDict(extra="forbid")
    motion: Motion = "homography"
    scales: list[float] = Field(default_factory=lambda: [0.25, 0.5], min_length=1)
    iterations: list[int] = Field(default_factory=lambda: [60, 30], min_length=1)
    epsilon: float = 1e-5
    rim_margin_px: float = 40.0
    max_ground_range_m: float | None = 80.0
    exclude_vegetation: bool = True
    contrast: Literal["lcn", "clahe", "none"] = "lcn"
    blur_px: int = 5
    clutter_polygons_px: list[ClutterPolygon] = Field(default_factory=list)
    clutter_dilate_px: int = 15
    min_correlation: float = 0.5
    correlation_floor: float = 0.3
    correlation_drop: float = 0.1
    feature_agreement_px: float = 8.0
    max_shift_px: float = 80.0
    max_scale_change: float = 0.15
    interval_s: float = Field(default=30.0, gt=0.0)
    median_frames: int = Field(default=9, ge=1, le=64)
    sample_every: int = Field(default=5, ge=1)
    coarse_search: bool = True
    min_feature_inliers: int = 15
    max_turn_deg: float = 25.0
    warm_levels: int = Field(default=1, ge=1)
    warm_iterations: int = Field(default=30, ge=1)


def load_alignment_config(path: Path | None) -> AlignmentConfig:
    return AlignmentConfig() if path is None or not path.exists() else load_yaml_model(path, AlignmentConfig)


@dataclass(frozen=True)
class Alignment:
    """A frame -> standard-image map and how it was obtained.

    Image-space models (homography, affine): ``frame_to_standard`` (3x3, full-resolution pixels)
    is the map. Ray models (rotation, rotation+centre): the frame's camera is the standard camera
    turned by ``rotation_rvec`` (camera frame, ``R_frame = R(rvec) @ R_standard``) with its principal
    point moved by ``principal_shift_px``; that is exact for a turned camera at any depth, where a
    homography between fisheye images is not. ``frame_to_standard`` then holds the homography that
    best fits the ray map (for display and status only). ``map_points`` and ``aligned_camera`` need
    the standard camera for ray models.
    """

    frame_to_standard: FloatArray
    motion: Motion | Literal["identity"] = "identity"
    correlation: float | None = None
    converged: bool = True
    time_ns: int | None = None
    rotation_rvec: tuple[float, float, float] | None = None
    principal_shift_px: tuple[float, float] = (0.0, 0.0)

    @classmethod
    def identity(cls) -> Alignment:
        return cls(np.eye(3))

    @property
    def is_ray_model(self) -> bool:
        return self.rotation_rvec is not None

    def aligned_camera(self, cam: FisheyeCamera) -> FisheyeCamera:
        """The camera that took the frame: the standard camera turned and re-centred (ray models)."""
        if not self.is_ray_model:
            raise ValueError("aligned_camera is defined for ray-model alignments only")
        i = cam.intrinsics
        dx, dy = self.principal_shift_px
        intr = KannalaBrandt(i.fx, i.fy, i.cx + dx, i.cy + dy, i.k, i.theta_max_rad)
        circle = ImageCircle(cam.circle.cx_px + dx, cam.circle.cy_px + dy, cam.circle.radius_px)
        rot = rodrigues(self.rotation_rvec) @ cam.rotation
        return FisheyeCamera(intr, rot, cam.centre_enu_m, cam.image_size_px, circle, cam.max_range_m, cam.min_depression_deg, cam.rim_margin_px)

    def map_points(self, uv: FloatArray, camera: FisheyeCamera | None = None) -> FloatArray:
        """Frame pixels (N, 2) -> standard-image pixels (N, 2)."""
        if not self.is_ray_model:
            return apply_homography(self.frame_to_standard, uv)
        if camera is None:
            raise ValueError("a ray-model alignment needs the standard camera to map points")
        frame_cam = self.aligned_camera(camera)
        rays, _, ok = frame_cam.intrinsics.pixels_to_rays(uv)
        back, _ = camera.intrinsics.project_camera(rays @ rodrigues(self.rotation_rvec))
        back[~ok] = np.nan
        return back

    def shift_px(self, centre: tuple[float, float], camera: FisheyeCamera | None = None) -> float:
        c = np.array([centre], dtype=float)
        if self.is_ray_model and camera is None:
            return float(np.hypot(*(apply_homography(self.frame_to_standard, c) - c)[0]))
        return float(np.hypot(*(self.map_points(c, camera) - c)[0]))


def to_gray(image: Image) -> Image:
    import cv2

    return cv2.cvtColor(image, cv2.COLOR_BGR2GRAY) if image.ndim == 3 else image


# Devillard's 19 compare-exchanges: a[4] ends as the median of nine.
_MEDIAN9 = ((1, 2), (4, 5), (7, 8), (0, 1), (3, 4), (6, 7), (1, 2), (4, 5), (7, 8), (0, 3), (5, 8), (4, 7), (3, 6), (1, 4), (2, 5), (4, 7), (4, 2), (6, 4), (4, 2))


def temporal_median(frames: list[Image]) -> Image:
    """Per-pixel median of grayscale frames: removes vehicles that move over the stack.

    Nine (or three) frames go through a min/max sorting network (~40x faster than ``np.median``).
    """
    if not frames:
        raise ValueError("temporal_median needs at least one frame")
    grays = [to_gray(f) for f in frames]
    if len(grays) == 1:
        return grays[0]
    if len({g.shape for g in grays}) != 1:
        raise ValueError("temporal_median: frames differ in size")
    if len(grays) == 3:
        a, b, c = grays
        return np.maximum(np.minimum(a, b), np.minimum(np.maximum(a, b), c))
    if len(grays) == 9:
        v = list(grays)
        for i, j in _MEDIAN9:
            v[i], v[j] = np.minimum(v[i], v[j]), np.maximum(v[i], v[j])
        return v[4]
    return np.median(np.stack(grays), axis=0).astype(np.uint8)


def vegetation_mask(image_bgr: Image) -> NDArray[np.bool_]:
    """Green, saturated pixels (grass, leaves): their look changes with the season."""
    import cv2

    hsv = cv2.cvtColor(image_bgr, cv2.COLOR_BGR2HSV)
    h, s, v = hsv[..., 0].astype(int), hsv[..., 1].astype(int), hsv[..., 2].astype(int)
    return (h >= 28) & (h <= 95) & (s >= 45) & (v >= 30)


def static_mask(
    standard_bgr: Image,
    cfg: AlignmentConfig,
    circle: ImageCircle,
    camera: FisheyeCamera | None = None,
) -> Image:
    """The template mask (uint8 0/255, standard-image size) of static, season-stable background."""
    import cv2

    h, w = standard_bgr.shape[:2]
    yy, xx = np.mgrid[0:h, 0:w]
    ok = np.hypot(xx - circle.cx_px, yy - circle.cy_px) < circle.radius_px - cfg.rim_margin_px
    if cfg.exclude_vegetation and standard_bgr.ndim == 3:
        veg = vegetation_mask(standard_bgr).astype(np.uint8)
        # Close the speckle of a canopy into one region, then grow it a little.
        veg = cv2.morphologyEx(veg, cv2.MORPH_CLOSE, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (15, 15)))
        veg = cv2.dilate(veg, np.ones((7, 7), np.uint8))
        ok &= veg == 0
    if camera is not None and cfg.max_ground_range_m is not None:
        step = 4
        sub = np.column_stack([xx[::step, ::step].ravel(), yy[::step, ::step].ravel()]).astype(float)
        hits = camera.pixels_to_ground(sub)
        rng = np.hypot(*(hits.enu_m - camera.centre_enu_m[:2]).T)
        good = (hits.valid & (rng <= cfg.max_ground_range_m)).reshape(xx[::step, ::step].shape).astype(np.uint8)
        ok &= cv2.resize(good, (w, h), interpolation=cv2.INTER_NEAREST) > 0
    if cfg.clutter_polygons_px:
        clutter = np.zeros((h, w), np.uint8)
        for poly in cfg.clutter_polygons_px:
            cv2.fillPoly(clutter, [np.round(np.asarray(poly)).astype(np.int32)], 1)
        if cfg.clutter_dilate_px > 0:
            k = 2 * cfg.clutter_dilate_px + 1
            clutter = cv2.dilate(clutter, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k)))
        ok &= clutter == 0
    return ok.astype(np.uint8) * 255


def clutter_input_mask(shape: tuple[int, int], cfg: AlignmentConfig, circle: ImageCircle) -> Image:
    """The input-side mask: the image circle minus the clutter (fixed to the camera, so same pixels)."""
    import cv2

    h, w = shape
    yy, xx = np.mgrid[0:h, 0:w]
    ok = (np.hypot(xx - circle.cx_px, yy - circle.cy_px) < circle.radius_px - cfg.rim_margin_px / 2).astype(np.uint8)
    for poly in cfg.clutter_polygons_px:
        cv2.fillPoly(ok, [np.round(np.asarray(poly)).astype(np.int32)], 0)
    if cfg.clutter_polygons_px and cfg.clutter_dilate_px > 0:
        k = 2 * cfg.clutter_dilate_px + 1
        ok = cv2.erode(ok, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k)))
    return ok * 255


LCN_SIGMA_PX = 8.0  # at the work scale (half resolution): ~16 px of the full image


def _prepare(gray: Image, cfg: AlignmentConfig) -> Image:
    """Contrast normalisation against season and light.

    ``lcn`` (default): local contrast normalisation, (I - local mean) / local std over
    ``LCN_SIGMA_PX``; it evens out shadows and winter/summer brightness, and measured best on the
    real later views (docs/geometry.md). ``clahe``: OpenCV CLAHE. ``none``: raw grey.
    """
    import cv2

    if cfg.contrast == "clahe":
        return cv2.createCLAHE(clipLimit=2.0, tileGridSize=(8, 8)).apply(gray)
    if cfg.contrast == "lcn":
        f = gray.astype(np.float32)
        mu = cv2.GaussianBlur(f, (0, 0), LCN_SIGMA_PX)
        sd = np.sqrt(cv2.GaussianBlur((f - mu) ** 2, (0, 0), LCN_SIGMA_PX)) + 4.0
        return np.clip(128.0 + 40.0 * (f - mu) / sd, 0, 255).astype(np.uint8)
    return gray


def _ecc(tmpl: Image, img: Image, mask: Image, in_mask: Image, warp: np.ndarray, motion: int, crit: tuple[int, int, float], blur: int) -> tuple[float, np.ndarray]:
    """ECC with masks on both images where OpenCV has it (4.12+), else on the template only."""
    import cv2

    if hasattr(cv2, "findTransformECCWithMask"):
        return cv2.findTransformECCWithMask(tmpl, img, mask, in_mask, warp, motion, crit, blur)
    return cv2.findTransformECC(tmpl, img, warp, motion, crit, mask, blur)


def _scale_warp(warp: FloatArray, s: float) -> FloatArray:
    """A full-resolution 3x3 warp expressed at scale ``s`` (or back, with 1/s)."""
    sm = np.diag([s, s, 1.0])
    return sm @ warp @ np.linalg.inv(sm)


@dataclass
class EccResult:
    alignment: Alignment | None  # None: failed
    correlation: float | None
    message: str
    elapsed_ms: float
    cold: bool = False  # a cold start (no previous transform): its correlation becomes the reference


class EccAligner:
    """ECC alignment of frames to one standard image. Not thread-safe; one per camera."""

    def __init__(self, standard_bgr: Image, cfg: AlignmentConfig, circle: ImageCircle, camera: FisheyeCamera | None = None) -> None:
        import cv2

        if len(cfg.iterations) != len(cfg.scales):
            raise ValueError("alignment config: iterations must have one entry per scale")
        if sorted(cfg.scales) != list(cfg.scales) or not 0 < cfg.scales[-1] <= 1.0:
            raise ValueError("alignment config: scales must increase, coarse to fine, within (0, 1]")
        self.cfg = cfg
        self.circle = circle
        self.camera = camera
        self.size = (standard_bgr.shape[1], standard_bgr.shape[0])
        self.work_scale = cfg.scales[-1]
        self.work_size = self._scaled(self.work_scale)
        # Everything runs at the finest pyramid level's resolution ("work"), full res is never needed.
        template = _prepare(self.prepare_frame(standard_bgr), cfg)
        mask_full = static_mask(standard_bgr, cfg, circle, camera)
        in_full = clutter_input_mask((self.size[1], self.size[0]), cfg, circle)
        self.mask = mask_full
        self._levels = []
        for s in cfg.scales:
            size = self._scaled(s)
            t = cv2.resize(template, size, interpolation=cv2.INTER_AREA)
            m = cv2.resize(mask_full, size, interpolation=cv2.INTER_NEAREST)
            im = cv2.resize(in_full, size, interpolation=cv2.INTER_NEAREST)
            self._levels.append((s, t, m, im))
        self._template = template
        self._features: tuple | None = None  # type: ignore[type-arg]
        self._sift = None

    def _scaled(self, s: float) -> tuple[int, int]:
        return (max(8, round(self.size[0] * s)), max(8, round(self.size[1] * s)))

    def prepare_frame(self, frame: Image) -> Image:
        """A frame (BGR or grey, full size) as ECC input: grey at the finest pyramid level's size."""
        import cv2

        gray = to_gray(frame)
        if gray.shape[::-1] == self.work_size:
            return gray
        if gray.shape[::-1] != self.size:
            raise ValueError(f"frame size {gray.shape[::-1]} != standard image {self.size}")
        return cv2.resize(gray, self.work_size, interpolation=cv2.INTER_AREA)

    def align(self, frame_gray: Image, initial: Alignment | None = None, min_correlation: float | None = None) -> EccResult:
        """Frame (grey, full size or ``prepare_frame``d; e.g. a temporal median) -> alignment or failure.

        From ``initial`` (the previous good transform) only the finest ``warm_levels`` run.
        ``min_correlation`` overrides the config's (the background aligner passes its reference).
        """
        import cv2

        t0 = time.perf_counter()
        try:
            frame = _prepare(self.prepare_frame(frame_gray), self.cfg)
        except ValueError as exc:
            return EccResult(None, None, str(exc), 0.0)
        motion = cv2.MOTION_HOMOGRAPHY if self.cfg.motion == "homography" else cv2.MOTION_AFFINE
        # ECC's warp is standard (template) -> frame (input).
        warp = np.eye(3) if initial is None else np.linalg.inv(initial.frame_to_standard)
        levels = list(zip(self._levels, self.cfg.iterations, strict=True))
        feature_h: FloatArray | None = None
        if initial is None and self.cfg.coarse_search:
            feature_h = self._feature_init(frame)
            warp = feature_h if feature_h is not None else self._rotation_init(frame, warp)
        elif initial is not None:
            levels = [(lv, self.cfg.warm_iterations) for lv, _ in levels[-self.cfg.warm_levels :]]
        cc = None
        for (s, tmpl, mask, in_mask), iters in levels:
            img = frame if s == self.work_scale else cv2.resize(frame, tmpl.shape[::-1], interpolation=cv2.INTER_AREA)
            w = _scale_warp(warp, s).astype(np.float32)
            if motion == cv2.MOTION_AFFINE:
                w = w[:2]
            crit = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, iters, self.cfg.epsilon)
            try:
                cc, w = _ecc(tmpl, img, mask, in_mask, w, motion, crit, self.cfg.blur_px)
            except cv2.error as exc:
                msg = str(exc).strip().splitlines()[-1] if str(exc).strip() else "ECC error"
                return EccResult(None, None, f"ECC did not converge at scale {s}: {msg}", (time.perf_counter() - t0) * 1e3, initial is None)
            w3 = np.vstack([w, [0, 0, 1]]) if w.shape[0] == 2 else w
            warp = _scale_warp(w3.astype(np.float64), 1.0 / s)
        elapsed = (time.perf_counter() - t0) * 1e3
        inv = np.linalg.inv(warp)
        alignment = Alignment(inv / inv[2, 2], self.cfg.motion, float(cc), True, time.time_ns())
        threshold = self.cfg.min_correlation if min_correlation is None else min_correlation
        problem = self._implausible(alignment, float(cc), threshold)
        if problem.startswith("correlation") and feature_h is not None:
            agree = self._disagreement_px(warp, feature_h)
            if float(cc) >= self.cfg.correlation_floor and agree <= self.cfg.feature_agreement_px:
                return EccResult(alignment, float(cc), f"ok (correlation {float(cc):.3f}; feature homography agrees within {agree:.1f} px)", elapsed, True)
            problem += f"; feature homography {agree:.1f} px away"
        if problem:
            return EccResult(None, float(cc), problem, elapsed, initial is None)
        return EccResult(alignment, float(cc), "ok", elapsed, initial is None)

    def _disagreement_px(self, warp_a: FloatArray, warp_b: FloatArray) -> float:
        """Largest distance between two standard -> frame maps over the masked region (95th pct)."""
        ys, xs = np.nonzero(self.mask[::16, ::16])
        pts = np.column_stack([xs * 16.0, ys * 16.0])
        if len(pts) == 0:
            return float("inf")
        return float(np.percentile(np.hypot(*(apply_homography(warp_a, pts) - apply_homography(warp_b, pts)).T), 95))

    def _feature_init(self, frame: Image) -> FloatArray | None:
        """SIFT on the masked work-scale images, ratio test, MAGSAC homography (standard -> frame)."""
        import cv2

        s, _, mask, in_mask = self._levels[-1]
        if self._features is None:
            self._sift = cv2.SIFT_create(3000)
            self._features = self._sift.detectAndCompute(self._template, mask)
        ka, da = self._features
        kb, db = self._sift.detectAndCompute(frame, in_mask)
        if da is None or db is None or len(ka) < 8 or len(kb) < 8:
            return None
        pairs = cv2.BFMatcher(cv2.NORM_L2).knnMatch(da, db, k=2)
        good = [p[0] for p in pairs if len(p) == 2 and p[0].distance < 0.8 * p[1].distance]
        if len(good) < self.cfg.min_feature_inliers:
            return None
        pa = np.float32([ka[g.queryIdx].pt for g in good]) / s
        pb = np.float32([kb[g.trainIdx].pt for g in good]) / s
        hom, inl = cv2.findHomography(pa, pb, cv2.USAC_MAGSAC, 4.0 / s)
        if hom is None or inl is None or int(inl.sum()) < self.cfg.min_feature_inliers:
            return None
        log.info("alignment cold start: %d feature inliers of %d matches", int(inl.sum()), len(good))
        return hom.astype(np.float64)

    def _rotation_init(self, frame: Image, warp: FloatArray) -> FloatArray:
        """Best rotation about the image-circle centre (+-30 deg, 3 deg steps) by ECC correlation."""
        import cv2

        s, tmpl, mask, _ = self._levels[0]
        img = cv2.resize(frame, tmpl.shape[::-1], interpolation=cv2.INTER_AREA)  # frame is at work scale
        cx, cy = self.circle.cx_px * s, self.circle.cy_px * s
        best, best_cc = warp, -2.0
        for deg in np.arange(-30.0, 30.1, 3.0):
            rot = np.vstack([cv2.getRotationMatrix2D((cx, cy), float(deg), 1.0), [0, 0, 1]])
            w = rot @ _scale_warp(warp, s)
            warped = cv2.warpPerspective(img, w, tmpl.shape[::-1], flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP)
            cc = cv2.computeECC(tmpl, warped, mask)
            if cc > best_cc:
                best, best_cc = _scale_warp(w, 1.0 / s), cc
        return best

    def _implausible(self, a: Alignment, cc: float, threshold: float | None = None) -> str:
        """Why a result is not acceptable ("" when it is); correlation is checked last."""
        if not np.all(np.isfinite(a.frame_to_standard)):
            return "non-finite transform"
        shift = a.shift_px((self.circle.cx_px, self.circle.cy_px), self.camera)
        if shift > self.cfg.max_shift_px:
            return f"shift {shift:.1f} px beyond {self.cfg.max_shift_px} px"
        j = a.frame_to_standard[:2, :2] / a.frame_to_standard[2, 2]
        det = float(np.linalg.det(j))
        if det <= 0.0:  # no camera motion mirrors the view (|det| alone passed a mirror at scale 1)
            return f"mirrored or singular transform (det {det:.3f})"
        scale = math.sqrt(det)
        if abs(scale - 1.0) > self.cfg.max_scale_change:
            return f"scale change {scale:.3f} beyond +-{self.cfg.max_scale_change}"
        threshold = self.cfg.min_correlation if threshold is None else threshold
        if cc < threshold:
            return f"correlation {cc:.3f} below {threshold:.3f}"
        return ""


def _remap_points(img: NDArray, xy: NDArray[np.float32], interp: int) -> NDArray:
    """Sample ``img`` at points (N, 2) with cv2.remap (maps folded into rows: remap wants < 32767 columns)."""
    import cv2

    n = len(xy)
    cols = 1024
    rows = max(1, -(-n // cols))
    pad = np.full((rows * cols, 2), -1.0, np.float32)
    pad[:n] = xy
    out = cv2.remap(img, pad[:, 0].reshape(rows, cols), pad[:, 1].reshape(rows, cols), interp, borderMode=cv2.BORDER_CONSTANT)
    return out.reshape(-1)[:n]


class RayAligner:
    """Alignment as a camera turn (3 DOF), optionally with a principal-point shift (5 DOF).

    Photometric Gauss-Newton on the same masked, CLAHE-normalised images as ``EccAligner``, with
    the ECC objective (correlation of zero-mean, unit-norm intensities): template samples are the
    standard image's masked pixels, whose rays are turned into the frame's camera and projected
    with its lens. Why: a pole that bends tilts the camera, and a tilt is not a homography between
    fisheye images (on a synthetic 2-degree tilt the best homography still leaves 0.27 m RMS on the
    ground within 45 m); a turn of the rays is exact at any depth. A cold start converts the
    homography of an ``EccAligner`` cold start into the nearest turn (Kabsch on rays).
    """

    PRIOR_SHIFT_PX = 10.0  # principal-point shift vs. 0: keeps it from trading off with a tilt
    MAX_SAMPLES = 12000  # per level: plenty for 3-5 parameters; the cost is linear in it

    def __init__(self, standard_bgr: Image, cfg: AlignmentConfig, circle: ImageCircle, camera: FisheyeCamera) -> None:
        import cv2

        if camera is None:
            raise ValueError("a ray-model alignment needs the standard image's calibration")
        self.cfg, self.circle, self.camera = cfg, circle, camera
        self.ecc = EccAligner(standard_bgr, cfg.model_copy(update={"motion": "homography"}), circle, camera)
        self.size, self.work_scale, self.mask = self.ecc.size, self.ecc.work_scale, self.ecc.mask
        self.n_params = 5 if cfg.motion == "rotation+centre" else 3
        self._levels = []
        for s, tmpl, mask, in_mask in self.ecc._levels:
            ys, xs = np.nonzero(mask)
            step = max(1, int(math.ceil(len(xs) / self.MAX_SAMPLES)))
            ys, xs = ys[::step], xs[::step]
            uv = np.column_stack([(xs + 0.5) / s - 0.5, (ys + 0.5) / s - 0.5])
            rays, _, ok = camera.intrinsics.pixels_to_rays(uv)
            t = cv2.GaussianBlur(tmpl, (self.cfg.blur_px, self.cfg.blur_px), 0).astype(np.float32)[ys[ok], xs[ok]]
            self._levels.append((s, rays[ok], t.astype(np.float64), in_mask))

    def prepare_frame(self, frame: Image) -> Image:
        return self.ecc.prepare_frame(frame)

    def _project(self, rays: FloatArray, p: FloatArray) -> FloatArray:
        """Standard-camera rays -> frame pixels (full resolution) for parameters p."""
        i = self.camera.intrinsics
        turned = rays @ rodrigues(p[:3]).T
        dx, dy = (p[3], p[4]) if self.n_params == 5 else (0.0, 0.0)
        intr = KannalaBrandt(i.fx, i.fy, i.cx + dx, i.cy + dy, i.k, i.theta_max_rad)
        return intr.project_camera(turned)[0]

    def _level(self, img: Image, s: float, rays: FloatArray, t: FloatArray, in_mask: Image, p: FloatArray, iters: int) -> tuple[FloatArray, float]:
        import cv2

        blur = cv2.GaussianBlur(img, (self.cfg.blur_px, self.cfg.blur_px), 0).astype(np.float32)
        gx = cv2.Sobel(blur, cv2.CV_32F, 1, 0, ksize=3) / 8.0
        gy = cv2.Sobel(blur, cv2.CV_32F, 0, 1, ksize=3) / 8.0
        h, w = blur.shape

        def sample(pp: FloatArray) -> tuple[FloatArray, np.ndarray, FloatArray]:
            uf = self._project(rays, pp)
            xl = (s * (uf + 0.5) - 0.5).astype(np.float32)
            ok = (xl[:, 0] >= 0) & (xl[:, 1] >= 0) & (xl[:, 0] <= w - 1) & (xl[:, 1] <= h - 1)
            ok &= _remap_points(in_mask, xl, cv2.INTER_NEAREST) > 0
            vals = _remap_points(blur, xl, cv2.INTER_LINEAR).astype(np.float64)
            return vals, ok, xl

        # Element-wise sums, not BLAS: on a shared 2-core box BLAS threads stall (~5 ms per dot).
        def corr(vals: FloatArray, ok: np.ndarray) -> float:
            a, b = t[ok] - t[ok].mean(), vals[ok] - vals[ok].mean()
            return float((a * b).sum() / (math.sqrt((a * a).sum() * (b * b).sum()) + 1e-12))

        eps = np.array([1e-4, 1e-4, 1e-4, 0.05, 0.05])[: self.n_params]
        cc = -1.0
        for _ in range(iters):
            vals, ok, xl = sample(p)
            if ok.sum() < 500:
                raise RuntimeError(f"only {int(ok.sum())} template pixels fall inside the frame")
            cc = corr(vals, ok)
            ix = _remap_points(gx, xl, cv2.INTER_LINEAR)[ok].astype(np.float64)
            iy = _remap_points(gy, xl, cv2.INTER_LINEAR)[ok].astype(np.float64)
            jac = np.empty((int(ok.sum()), self.n_params))
            for k in range(self.n_params):
                dp = np.zeros(self.n_params)
                dp[k] = eps[k]
                d = (s * self._project(rays[ok], p + dp) - s * self._project(rays[ok], p)) / eps[k]
                jac[:, k] = ix * d[:, 0] + iy * d[:, 1]
            tv, iv = t[ok] - t[ok].mean(), vals[ok] - vals[ok].mean()
            tn, ni = tv / math.sqrt((tv * tv).sum()), math.sqrt((iv * iv).sum())
            r = tn - iv / ni
            jn = -(jac - jac.mean(axis=0)) / ni
            a, b = np.einsum("ij,ik->jk", jn, jn), -np.einsum("ij,i->j", jn, r)
            if self.n_params == 5:
                wgt = 1.0 / (self.PRIOR_SHIFT_PX**2) * (r @ r) / max(len(r), 1) * 100.0
                a[3:, 3:] += np.eye(2) * wgt
                b[3:] -= wgt * p[3:]
            step = np.linalg.solve(a + 1e-9 * np.eye(self.n_params), b)
            for _ in range(4):  # backtrack if the correlation drops
                v2, ok2, _ = sample(p + step)
                if ok2.sum() >= 500 and corr(v2, ok2) >= cc - 1e-7:
                    break
                step = step / 2.0
            p = p + step
            if np.abs(step[:3]).max() < 1e-5 and (self.n_params == 3 or np.abs(step[3:]).max() < 1e-2):
                break
        vals, ok, _ = sample(p)
        return p, corr(vals, ok)

    def _from_homography(self, h_frame_to_std: FloatArray) -> FloatArray:
        """The turn (Kabsch on rays) nearest to an image-space homography, over the masked region."""
        _, rays_s, _, _ = self._levels[-1]
        sub = rays_s[:: max(1, len(rays_s) // 3000)]
        us, _ = self.camera.intrinsics.project_camera(sub)
        uf = apply_homography(np.linalg.inv(h_frame_to_std), us)
        rays_f, _, ok = self.camera.intrinsics.pixels_to_rays(uf)
        a, b = sub[ok], rays_f[ok]
        u, _, vt = np.linalg.svd(b.T @ a)
        d = np.sign(np.linalg.det(u @ vt))
        rot = u @ np.diag([1.0, 1.0, d]) @ vt
        p = np.zeros(self.n_params)
        p[:3] = rotation_to_rvec(rot)
        return p

    def align(self, frame_gray: Image, initial: Alignment | None = None, min_correlation: float | None = None) -> EccResult:
        """As ``EccAligner.align``. A cold start is accepted when the ECC cold start it starts from
        was, and the turn correlates at least ``correlation_drop`` as well (a turn has fewer degrees of
        freedom than a homography, so it may correlate a little less)."""
        import cv2

        t0 = time.perf_counter()
        try:
            work = self.prepare_frame(frame_gray)
        except ValueError as exc:
            return EccResult(None, None, str(exc), 0.0)
        levels = self._levels
        cold_ok, threshold = False, self.cfg.min_correlation if min_correlation is None else min_correlation
        if initial is not None and initial.is_ray_model:
            p = np.zeros(self.n_params)
            p[:3] = initial.rotation_rvec
            if self.n_params == 5:
                p[3:] = initial.principal_shift_px
            levels = levels[-self.cfg.warm_levels :]
            iters = [self.cfg.warm_iterations] * len(levels)
        else:
            cold = self.ecc.align(work, None)
            if cold.alignment is None:
                return EccResult(None, cold.correlation, f"cold start: {cold.message}", (time.perf_counter() - t0) * 1e3, True)
            p = self._from_homography(cold.alignment.frame_to_standard)
            iters = list(self.cfg.iterations)
            cold_ok = True
            threshold = max(self.cfg.correlation_floor, min(threshold, float(cold.correlation or 0.0) - self.cfg.correlation_drop))
        frame = _prepare(work, self.cfg)
        cc = -1.0
        try:
            for (s, rays, t, in_mask), it in zip(levels, iters, strict=True):
                img = frame if s == self.work_scale else cv2.resize(frame, in_mask.shape[::-1], interpolation=cv2.INTER_AREA)
                p, cc = self._level(img, s, rays, t, in_mask, p, it)
        except (RuntimeError, np.linalg.LinAlgError) as exc:
            return EccResult(None, None, f"ray alignment failed: {exc}", (time.perf_counter() - t0) * 1e3, cold_ok)
        elapsed = (time.perf_counter() - t0) * 1e3
        shift = (float(p[3]), float(p[4])) if self.n_params == 5 else (0.0, 0.0)
        approx = self._display_homography(p)
        a = Alignment(approx, self.cfg.motion, float(cc), True, time.time_ns(), tuple(float(v) for v in p[:3]), shift)  # type: ignore[arg-type]
        problem = self.ecc._implausible(a, float(cc), threshold)
        if not problem and math.degrees(float(np.linalg.norm(p[:3]))) > self.cfg.max_turn_deg:
            problem = f"turn {math.degrees(float(np.linalg.norm(p[:3]))):.1f} deg beyond {self.cfg.max_turn_deg} deg"
        return EccResult(None if problem else a, float(cc), problem or "ok", elapsed, cold_ok)

    def _display_homography(self, p: FloatArray) -> FloatArray:
        import cv2

        _, rays, _, _ = self._levels[-1]
        sub = rays[:: max(1, len(rays) // 150)]
        us, _ = self.camera.intrinsics.project_camera(sub)
        uf = self._project(sub, p)
        h, _ = cv2.findHomography(uf, us, 0)
        return h if h is not None else np.eye(3)


def make_aligner(standard_bgr: Image, cfg: AlignmentConfig, circle: ImageCircle, camera: FisheyeCamera | None) -> EccAligner | RayAligner:
    """The aligner for ``cfg.motion``: ECC for image-space models, ``RayAligner`` for ray models."""
    if cfg.motion in RAY_MOTIONS:
        if camera is None:
            raise ValueError(f"motion {cfg.motion!r} needs the camera's calibration")
        return RayAligner(standard_bgr, cfg, circle, camera)
    return EccAligner(standard_bgr, cfg, circle, camera)


def warp_frame(frame: Image, alignment: Alignment, camera: FisheyeCamera | None = None, size: tuple[int, int] | None = None) -> Image:
    """The paper's path: resample the frame into the standard image's geometry.

    ``cv2.warpPerspective`` for image-space models; for ray models a ``cv2.remap`` through the
    standard camera's rays turned into the frame's camera (needs ``camera``).
    """
    import cv2

    h, w = frame.shape[:2]
    if not alignment.is_ray_model:
        return cv2.warpPerspective(frame, alignment.frame_to_standard, size or (w, h), flags=cv2.INTER_LINEAR)
    if camera is None:
        raise ValueError("a ray-model alignment needs the standard camera to warp a frame")
    ww, hh = size or (w, h)
    yy, xx = np.mgrid[0:hh, 0:ww]
    uv = np.column_stack([xx.ravel(), yy.ravel()]).astype(np.float64)
    rays, _, ok = camera.intrinsics.pixels_to_rays(uv)
    fwd, _ = alignment.aligned_camera(camera).intrinsics.project_camera(rays @ rodrigues(alignment.rotation_rvec).T)
    fwd[~ok] = -1.0
    mx = fwd[:, 0].reshape(hh, ww).astype(np.float32)
    my = fwd[:, 1].reshape(hh, ww).astype(np.float32)
    return cv2.remap(frame, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)


@dataclass
class _State:
    current: Alignment = field(default_factory=Alignment.identity)
    has_good: bool = False
    last_update_ns: int | None = None
    last_correlation: float | None = None
    failures: int = 0
    consecutive_failures: int = 0
    message: str = "no alignment yet"
    last_elapsed_ms: float | None = None
    reference_correlation: float | None = None  # of the last accepted cold start


class BackgroundAligner:
    """Keeps one camera's alignment fresh on a worker thread.

    Contract: call ``submit(frame)`` from the frame path for every frame (it keeps a reference to
    every ``sample_every``-th one; nothing is computed there) and read ``current()`` whenever a
    frame is localized (returns the last good alignment; identity before the first success).
    ``start()`` / ``stop()`` run the worker; ``update_now()`` runs one update synchronously.
    A failed update keeps the previous transform, counts the failure and says why in ``status()``.
    """

    def __init__(self, aligner: EccAligner | RayAligner, clock_ns: Callable[[], int] = time.time_ns) -> None:
        self.aligner = aligner
        self.cfg = aligner.cfg
        self._clock = clock_ns
        self._frames: deque[Image] = deque(maxlen=self.cfg.median_frames)
        self._count = 0
        self._lock = threading.Lock()
        self._state = _State()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def submit(self, frame: Image) -> None:
        self._count += 1
        if self._count % self.cfg.sample_every == 1 or self.cfg.sample_every == 1:
            self._frames.append(frame)

    def current(self) -> Alignment:
        return self._state.current

    def update_now(self) -> EccResult | None:
        """One alignment update from the buffered frames; None when no frame was submitted yet.

        Never raises: whatever one update throws (cv2.error on a frame OpenCV refuses) is a failure
        like any other, counted and shown in ``status()``; the service's loop calls this directly.
        """
        try:
            return self._update()
        except Exception as exc:
            log.exception("alignment update crashed; keeping the previous transform")
            with self._lock:
                self._state.failures += 1
                self._state.consecutive_failures += 1
                self._state.message = f"alignment update crashed ({type(exc).__name__}, see log); keeping the previous transform"
            return EccResult(None, None, f"alignment update crashed: {exc}", 0.0)

    def _update(self) -> EccResult | None:
        frames = list(self._frames)
        if not frames:
            return None
        try:
            gray = temporal_median([self.aligner.prepare_frame(f) for f in frames])
        except ValueError as exc:
            gray, bad = None, str(exc)
        if gray is None:
            with self._lock:
                self._state.failures += 1
                self._state.consecutive_failures += 1
                self._state.message = f"{bad}; keeping the previous transform"
            return EccResult(None, None, bad, 0.0)
        with self._lock:
            prev = self._state.current if self._state.has_good else None
            ref = self._state.reference_correlation
        floor = self.cfg.min_correlation if ref is None else max(self.cfg.correlation_floor, min(self.cfg.min_correlation, ref - self.cfg.correlation_drop))
        result = self.aligner.align(gray, prev, floor if prev is not None else None)
        if result.alignment is None and prev is not None:
            # Retry from scratch once: the last good transform may be far from the new view.
            retry = self.aligner.align(gray, None)
            if retry.alignment is not None:
                result = replace(retry, elapsed_ms=result.elapsed_ms + retry.elapsed_ms)
        now = self._clock()
        with self._lock:
            st = self._state
            st.last_elapsed_ms = result.elapsed_ms
            st.last_correlation = result.correlation
            if result.alignment is not None:
                if result.cold:
                    st.reference_correlation = result.correlation
                st.current = replace(result.alignment, time_ns=now)
                st.has_good, st.last_update_ns, st.consecutive_failures, st.message = True, now, 0, "ok"
            else:
                st.failures += 1
                st.consecutive_failures += 1
                st.message = f"{result.message}; keeping the previous transform"
                log.warning("alignment failed (%d in a row): %s", st.consecutive_failures, st.message)
        return result

    def status(self) -> AlignmentStatus:
        with self._lock:
            st = self._state
            corr = None if st.last_correlation is None else float(np.clip(st.last_correlation, -1.0, 1.0))
            return AlignmentStatus(
                converged=st.has_good and st.consecutive_failures == 0,
                last_update_ns=st.last_update_ns,
                correlation=corr,
                shift_px=st.current.shift_px((self.aligner.circle.cx_px, self.aligner.circle.cy_px), self.aligner.camera),
                failures=st.failures,
                message=st.message[:500],
            )

    def _run(self) -> None:
        while not self._stop.wait(self.cfg.interval_s):
            self.update_now()  # never raises: a crashed update is counted there

    def start(self) -> None:
        if self._thread is not None:
            return
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="alignment", daemon=True)
        self._thread.start()

    def stop(self, timeout_s: float = 5.0) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout_s)
            self._thread = None
