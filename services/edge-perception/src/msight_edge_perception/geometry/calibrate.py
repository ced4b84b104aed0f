"""Landmark calibration of a fisheye camera: Kannala-Brandt lens + pose over the ground plane.

Method (docs/geometry.md explains the choice against the paper's undistorted-image homography):

1. Start: the image circle gives the principal point and, through an equidistant guess
   ``r = f theta`` with the rim at 90-100 degrees, the focal length. The pose comes from a planar
   PnP (IPPE) on the landmarks less than 75 degrees off axis, undistorted with that guess, and
   from a ring of nadir-looking starts (the camera hangs pointing down); the best start after a
   reprojection fit (pose + f, pixels, robust) wins.
2. Refinement: nonlinear least squares on the ground-plane residuals in metres (what the
   calibration is judged by), with a robust soft-L1 loss applied to each landmark's 2-D residual
   (rotation invariant, so one bad landmark is down-weighted as a whole), optionally weighted by
   each landmark's expected error (basemap picking noise + pixel noise times metres per pixel).
3. Model choice: several sets of free lens parameters (f only ... fx, fy, cx, cy, k1..k4) and
   landmark weightings (equal; by expected error; by expected error times the picker's confidence,
   when the file gives one) are fitted; leave-one-out RMSE on the ground chooses, preferring the
   simpler model unless a richer one is better by more than ``SIMPLER_WITHIN``.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares

from msight_shared.camera import (
    FisheyeCamera,
    FloatArray,
    ImageCircle,
    KannalaBrandt,
    nadir_rotation,
    rodrigues,
    rotation_to_rvec,
)

log = logging.getLogger(__name__)

SIGMA_MAP_M = 0.3  # basemap picking noise (0.18 m/px basemap, sub-pixel picks, georef error)
SIGMA_PX = 1.0  # fisheye picking noise
ROBUST_SCALE_M = 1.0  # soft-L1 knee: residuals well below count fully, far above ~ linearly
SIMPLER_WITHIN = 0.03  # a richer lens model must beat a simpler one's LOO RMSE by 3 %
OUTLIER_MIN_M = 1.0
LOO_MISS_M = 10.0  # never call a landmark an outlier below this leave-one-out error
OUTLIER_SIGMAS = 5.0
PRIOR_REF_M = 0.5  # a one-sigma prior deviation costs as much as one landmark 0.5 m off
PRIOR_CENTRE_PX = 20.0  # principal point vs. image-circle centre
PRIOR_K = 0.2  # distortion coefficients vs. 0 (equidistant)
PRIOR_ASPECT = 0.01  # (fx - fy) / f
PNP_MAX_THETA_RAD = math.radians(75.0)
RIM_GUESSES_DEG = (90.0, 100.0)


@dataclass(frozen=True)
class Variant:
    """Which lens parameters a fit may move (the pose, 6 parameters, always moves)."""

    name: str
    aspect: bool  # fx != fy
    centre: bool  # principal point free (with a prior at the circle centre)
    n_k: int  # k1..k_{n_k} free

    @property
    def n_params(self) -> int:
        return 6 + (2 if self.aspect else 1) + (2 if self.centre else 0) + self.n_k


VARIANTS: tuple[Variant, ...] = (
    Variant("f", False, False, 0),
    Variant("f+k1", False, False, 1),
    Variant("f+c+k1", False, True, 1),
    Variant("f+c+k1+k2", False, True, 2),
    Variant("fxfy+c+k1+k2", True, True, 2),
    Variant("f+c+k1..k4", False, True, 4),
)
VARIANT_BY_NAME = {v.name: v for v in VARIANTS}


@dataclass(frozen=True)
class LensBase:
    """Values of the lens parameters a variant keeps fixed (the circle start)."""

    f: float
    cx: float
    cy: float


@dataclass
class Unpacked:
    rot: FloatArray
    centre: FloatArray
    intr: KannalaBrandt


def pack(variant: Variant, rvec: FloatArray, centre: FloatArray, intr: KannalaBrandt) -> FloatArray:
    x = [*rvec, *centre]
    x += [intr.fx, intr.fy] if variant.aspect else [(intr.fx + intr.fy) / 2.0]
    if variant.centre:
        x += [intr.cx, intr.cy]
    x += list(intr.k[: variant.n_k])
    return np.asarray(x, dtype=float)


def unpack(variant: Variant, base: LensBase, x: FloatArray, theta_max_rad: float = math.radians(110.0)) -> Unpacked:
    i = 6
    if variant.aspect:
        fx, fy = x[i], x[i + 1]
        i += 2
    else:
        fx = fy = x[i]
        i += 1
    cx, cy = (x[i], x[i + 1]) if variant.centre else (base.cx, base.cy)
    i += 2 if variant.centre else 0
    k = np.zeros(4)
    k[: variant.n_k] = x[i : i + variant.n_k]
    intr = KannalaBrandt(float(fx), float(fy), float(cx), float(cy), tuple(float(v) for v in k), theta_max_rad)  # type: ignore[arg-type]
    return Unpacked(rodrigues(x[:3]), np.asarray(x[3:6], dtype=float), intr)


def bounds(variant: Variant, base: LensBase) -> tuple[FloatArray, FloatArray]:
    lo = [-10.0] * 3 + [-500.0, -500.0, 1.0]
    hi = [10.0] * 3 + [500.0, 500.0, 60.0]
    nf = 2 if variant.aspect else 1
    lo += [0.5 * base.f] * nf
    hi += [2.0 * base.f] * nf
    if variant.centre:
        lo += [base.cx - 80.0, base.cy - 80.0]
        hi += [base.cx + 80.0, base.cy + 80.0]
    lo += [-1.0] * variant.n_k
    hi += [1.0] * variant.n_k
    return np.asarray(lo), np.asarray(hi)


def project_world(p: Unpacked, enu_m: FloatArray) -> FloatArray:
    pts = np.column_stack([enu_m, np.zeros(len(enu_m))])
    uv, _ = p.intr.project_camera((pts - p.centre) @ p.rot.T)
    return uv


_FIT_GRID = np.linspace(0.0, 2.2, 256)


def ground_points(p: Unpacked, uv: FloatArray) -> tuple[FloatArray, np.ndarray]:
    """Pixels -> ground, inverting the lens on a coarse monotone table plus two Newton steps.

    This runs inside the optimiser (thousands of calls), so it avoids the camera's 4096-entry table.
    """
    intr = p.intr
    xd = (uv[:, 0] - intr.cx) / intr.fx
    yd = (uv[:, 1] - intr.cy) / intr.fy
    td = np.hypot(xd, yd)
    tdg = intr.distort_theta(_FIT_GRID)
    turn = np.flatnonzero(np.diff(tdg) <= 0.0)
    n = int(turn[0]) + 1 if turn.size else len(_FIT_GRID)
    th = np.interp(td, tdg[:n], _FIT_GRID[:n])
    for _ in range(2):
        th = th - (intr.distort_theta(th) - td) / np.maximum(intr.distort_theta_derivative(th), 1e-3)
    ok = td <= tdg[n - 1]
    s = np.where(td > 1e-12, np.sin(th) / np.where(td > 1e-12, td, 1.0), 1.0)
    rays = np.column_stack([xd * s, yd * s, np.cos(th)]) @ p.rot
    down = -rays[:, 2]
    ok &= down > 0.02
    dist = np.where(ok, p.centre[2] / np.where(ok, down, 1.0), 0.0)
    return p.centre[:2] + rays[:, :2] * dist[:, None], ok


def robust_scale(res: FloatArray, scale: float) -> tuple[FloatArray, FloatArray]:
    """Per-landmark soft-L1: 2-D residuals (N, 2) rescaled so the sum of squares is the robust cost.

    Returns the rescaled residuals and each landmark's IRLS weight ``rho'(z)`` at this point.
    """
    z = (res * res).sum(axis=1) / (scale * scale)
    rho = 2.0 * (np.sqrt(1.0 + z) - 1.0)
    factor = np.sqrt(np.where(z > 1e-12, rho / np.maximum(z, 1e-12), 1.0))
    return res * factor[:, None], 1.0 / np.sqrt(1.0 + z)


def prior_residuals(variant: Variant, base: LensBase, p: Unpacked) -> list[float]:
    out: list[float] = []
    f = (p.intr.fx + p.intr.fy) / 2.0
    if variant.aspect:
        out.append((p.intr.fx - p.intr.fy) / (PRIOR_ASPECT * f) * PRIOR_REF_M)
    if variant.centre:
        out += [(p.intr.cx - base.cx) / PRIOR_CENTRE_PX * PRIOR_REF_M, (p.intr.cy - base.cy) / PRIOR_CENTRE_PX * PRIOR_REF_M]
    out += [k / PRIOR_K * PRIOR_REF_M for k in p.intr.k[: variant.n_k]]
    return out


@dataclass(frozen=True)
class Problem:
    """One fitting problem: landmarks (pixels, ENU), per-landmark sigma (metres), the lens base."""

    pixel: FloatArray
    enu_m: FloatArray
    sigma_m: FloatArray
    base: LensBase


def ground_residuals(x: FloatArray, variant: Variant, prob: Problem) -> FloatArray:
    p = unpack(variant, prob.base, x)
    g, ok = ground_points(p, prob.pixel)
    res = g - prob.enu_m
    if not ok.all():
        # A ray that misses the ground: fall back to the reprojection error (~0.1 m per pixel),
        # which stays defined and pulls the ray back down.
        rep = project_world(p, prob.enu_m[~ok]) - prob.pixel[~ok]
        res[~ok] = rep * 0.1
    res = res / prob.sigma_m[:, None]
    scaled, _ = robust_scale(res, ROBUST_SCALE_M / float(np.median(prob.sigma_m)))
    return np.concatenate([scaled.ravel(), prior_residuals(variant, prob.base, p)])


def reprojection_residuals(x: FloatArray, variant: Variant, prob: Problem, scale_px: float = 3.0) -> FloatArray:
    p = unpack(variant, prob.base, x)
    res = project_world(p, prob.enu_m) - prob.pixel
    scaled, _ = robust_scale(res, scale_px)
    return np.concatenate([scaled.ravel(), prior_residuals(variant, prob.base, p)])


def solve(fun, x0: FloatArray, variant: Variant, prob: Problem, max_nfev: int = 400) -> FloatArray:  # type: ignore[no-untyped-def]
    lo, hi = bounds(variant, prob.base)
    x0 = np.clip(x0, lo + 1e-9, hi - 1e-9)
    sol = least_squares(fun, x0, bounds=(lo, hi), args=(variant, prob), method="trf", x_scale="jac", max_nfev=max_nfev)
    return sol.x


# --- starts -------------------------------------------------------------------------------------


def pnp_start(prob: Problem, f: float) -> list[tuple[FloatArray, FloatArray]]:
    """Planar PnP on the landmarks' equidistant-undistorted directions: candidate (rvec, centre)."""
    import cv2

    xd = (prob.pixel[:, 0] - prob.base.cx) / f
    yd = (prob.pixel[:, 1] - prob.base.cy) / f
    th = np.hypot(xd, yd)
    keep = th < PNP_MAX_THETA_RAD
    if keep.sum() < 4:
        return []
    scale = np.tan(th[keep]) / np.maximum(th[keep], 1e-12)
    img = np.column_stack([xd[keep] * scale, yd[keep] * scale]).astype(np.float64)
    obj = np.column_stack([prob.enu_m[keep], np.zeros(keep.sum())]).astype(np.float64)
    try:
        n, rvecs, tvecs, _ = cv2.solvePnPGeneric(obj, img, np.eye(3), None, flags=cv2.SOLVEPNP_IPPE)
    except cv2.error as exc:
        log.debug("PnP start failed: %s", exc)
        return []
    out = []
    for rv, tv in zip(rvecs[:n], tvecs[:n], strict=True):
        rot = rodrigues(rv.ravel())
        centre = -rot.T @ tv.ravel()
        if centre[2] > 0.5:
            out.append((rotation_to_rvec(rot), centre))
    return out


def nadir_starts(prob: Problem, height_m: float = 10.0, n_yaw: int = 12) -> list[tuple[FloatArray, FloatArray]]:
    """Straight-down starts over the landmarks' centroid, every 30 degrees of yaw."""
    c = prob.enu_m.mean(axis=0)
    return [
        (rotation_to_rvec(nadir_rotation(2.0 * math.pi * i / n_yaw)), np.array([c[0], c[1], height_m]))
        for i in range(n_yaw)
    ]


def initial_solution(prob: Problem) -> tuple[FloatArray, float]:
    """Best start after a robust reprojection fit of pose + f (variant "f"). Returns x, cost (px^2)."""
    v = VARIANT_BY_NAME["f"]
    best: tuple[FloatArray, float] | None = None
    for rim_deg in RIM_GUESSES_DEG:
        f0 = prob.base.f * 90.0 / rim_deg
        intr = KannalaBrandt(f0, f0, prob.base.cx, prob.base.cy)
        starts = pnp_start(prob, f0) + nadir_starts(prob)
        for rvec, centre in starts:
            x = solve(reprojection_residuals, pack(v, rvec, centre, intr), v, prob, max_nfev=200)
            cost = float(np.sum(reprojection_residuals(x, v, prob) ** 2))
            if best is None or cost < best[1]:
                best = (x, cost)
    assert best is not None  # nadir starts always exist
    return best


def convert(x: FloatArray, src: Variant, dst: Variant, base: LensBase) -> FloatArray:
    p = unpack(src, base, x)
    return pack(dst, x[:3], x[3:6], p.intr)


# --- fit, leave-one-out, model choice --------------------------------------------------------------


@dataclass
class VariantFit:
    variant: Variant
    weighting: str  # "equal" | "expected" | "confidence"
    x: FloatArray
    residual_m: FloatArray  # (N,) norm of ground residual (NaN where invalid)
    loo_enu_m: FloatArray  # (N, 2) leave-one-out predictions
    weight: FloatArray  # (N,) robust weight at the solution
    problem: Problem

    @property
    def key(self) -> str:
        return f"{self.variant.name}/{self.weighting}"

    @property
    def loo_m(self) -> FloatArray:
        return np.hypot(*(self.loo_enu_m - self.problem.enu_m).T)

    @property
    def rmse_m(self) -> float:
        return float(np.sqrt(np.nanmean(self.residual_m**2)))

    @property
    def loo_rmse_m(self) -> float:
        """RMS of the leave-one-out errors; a landmark whose ray misses the ground then counts
        ``LOO_MISS_M`` (a model that cannot even place a held-out landmark must not look good)."""
        e = np.where(np.isfinite(self.loo_m), self.loo_m, LOO_MISS_M)
        return float(np.sqrt(np.mean(e**2)))


def metres_per_pixel(p: Unpacked, uv: FloatArray, worst: bool = False) -> FloatArray:
    """Ground displacement of a one-pixel error at each landmark: RMS over directions, or the worst.

    The worst direction is radial (along the bearing from the camera), up to ``1 / cos(nadir)``
    times the other at grazing angles.
    """
    g0, ok0 = ground_points(p, uv)
    gu, oku = ground_points(p, uv + [1.0, 0.0])
    gv, okv = ground_points(p, uv + [0.0, 1.0])
    ju, jv = gu - g0, gv - g0
    if worst:
        a, b, c = (ju * ju).sum(1), (ju * jv).sum(1), (jv * jv).sum(1)
        m = np.sqrt((a + c) / 2.0 + np.sqrt(((a - c) / 2.0) ** 2 + b * b))
    else:
        m = np.sqrt(((ju * ju).sum(1) + (jv * jv).sum(1)) / 2.0)
    return np.where(ok0 & oku & okv, m, 1.0)


def evaluate_fit(x: FloatArray, variant: Variant, prob: Problem) -> tuple[FloatArray, FloatArray]:
    p = unpack(variant, prob.base, x)
    g, ok = ground_points(p, prob.pixel)
    norm = np.where(ok, np.hypot(*(g - prob.enu_m).T), np.nan)
    _, w = robust_scale((g - prob.enu_m) / prob.sigma_m[:, None], ROBUST_SCALE_M / float(np.median(prob.sigma_m)))
    return norm, np.where(ok, w, 0.0)


def leave_one_out(x: FloatArray, variant: Variant, prob: Problem) -> FloatArray:
    """Where each landmark's pixel lands when the camera is fitted without it (N, 2; NaN: missed).

    Warm-started from the full fit; the LOO error is the distance to the landmark's position.
    """
    n = len(prob.pixel)
    out = np.full((n, 2), np.nan)
    for i in range(n):
        keep = np.arange(n) != i
        sub = Problem(prob.pixel[keep], prob.enu_m[keep], prob.sigma_m[keep], prob.base)
        xi = solve(ground_residuals, x, variant, sub, max_nfev=100)
        g, ok = ground_points(unpack(variant, prob.base, xi), prob.pixel[i : i + 1])
        if ok[0]:
            out[i] = g[0]
    return out


CONFIDENCE_SCALE = {"good": 1.0, "fair": 1.5, "poor": 2.5}  # multiplies a landmark's expected error


def fit_variant(x_init: FloatArray, variant: Variant, prob: Problem, weighting: str, with_loo: bool = True, scale: FloatArray | None = None) -> VariantFit:
    """Fit one lens variant with one landmark weighting, and its leave-one-out predictions.

    ``equal``: every landmark counts the same. ``expected``: by its expected error (basemap noise
    and one pixel at its range). ``confidence``: that, times the picker's confidence ``scale``.
    """
    p0 = unpack(VARIANT_BY_NAME["f"], prob.base, x_init)
    x0 = convert(x_init, VARIANT_BY_NAME["f"], variant, prob.base)
    if weighting == "equal":
        sigma = np.ones(len(prob.pixel))
    else:
        mpp = metres_per_pixel(p0, prob.pixel)
        sigma = np.sqrt(SIGMA_MAP_M**2 + (SIGMA_PX * mpp) ** 2)
        if weighting == "confidence":
            if scale is None:
                raise ValueError("confidence weighting needs the landmarks' confidence scale")
            sigma = sigma * scale
    prob_w = Problem(prob.pixel, prob.enu_m, sigma, prob.base)
    x = solve(ground_residuals, x0, variant, prob_w)
    res, w = evaluate_fit(x, variant, prob_w)
    loo = leave_one_out(x, variant, prob_w) if with_loo else np.full((len(res), 2), np.nan)
    return VariantFit(variant, weighting, x, res, loo, w, prob_w)


def choose(fits: list[VariantFit]) -> VariantFit:
    """Smallest LOO RMSE, unless a model with fewer parameters is within ``SIMPLER_WITHIN`` of it."""
    best = min(fits, key=lambda f: f.loo_rmse_m)
    ok = [f for f in fits if f.loo_rmse_m <= best.loo_rmse_m * (1.0 + SIMPLER_WITHIN)]
    return min(ok, key=lambda f: (f.variant.n_params, f.loo_rmse_m))


@dataclass
class CalibrationResult:
    camera: FisheyeCamera
    chosen: VariantFit
    fits: list[VariantFit]
    init_cost_px2: float
    reprojection_px: FloatArray
    outliers: list[int] = field(default_factory=list)

    @property
    def variants_tried(self) -> dict[str, float | None]:
        return {f.key: (round(f.loo_rmse_m, 4) if math.isfinite(f.loo_rmse_m) else None) for f in self.fits}


def rim_theta(intr: KannalaBrandt, circle: ImageCircle) -> float:
    """Largest field angle inside the image circle (over the circle's points, lens inverted)."""
    ang = np.linspace(0, 2 * math.pi, 72, endpoint=False)
    rim = np.column_stack([circle.cx_px + circle.radius_px * np.cos(ang), circle.cy_px + circle.radius_px * np.sin(ang)])
    td = np.hypot((rim[:, 0] - intr.cx) / intr.fx, (rim[:, 1] - intr.cy) / intr.fy)
    th = td.copy()
    for _ in range(20):
        th = np.clip(th - (intr.distort_theta(th) - td) / np.maximum(intr.distort_theta_derivative(th), 1e-3), 0.0, 3.0)
    return float(min(th.max(), math.radians(120.0)))


def expected_sigma_m(x: FloatArray, variant: Variant, prob: Problem) -> FloatArray:
    """Each landmark's expected ground error: basemap noise and pixel noise times metres per pixel."""
    mpp = metres_per_pixel(unpack(variant, prob.base, x), prob.pixel, worst=True)
    return np.sqrt(SIGMA_MAP_M**2 + (SIGMA_PX * mpp) ** 2)


def flag_outliers(loo_m: FloatArray, sigma_m: FloatArray) -> list[int]:
    """Landmarks whose leave-one-out error is far beyond what their range explains.

    The LOO error is divided by the landmark's expected error (far landmarks are allowed more);
    a landmark is an outlier when that ratio exceeds ``OUTLIER_SIGMAS`` times its robust spread
    over all landmarks and the error itself exceeds ``OUTLIER_MIN_M``.
    """
    z = loo_m / sigma_m
    finite = z[np.isfinite(z)]
    if finite.size < 3:
        return []
    scale = float(np.median(finite)) / 1.1774  # median of a 2-D Gaussian error norm = 1.1774 sigma
    bad = ~np.isfinite(z) | ((z > OUTLIER_SIGMAS * scale) & (loo_m > OUTLIER_MIN_M))
    return [int(i) for i in np.nonzero(bad)[0]]


def calibrate(
    pixel: FloatArray,
    enu_m: FloatArray,
    circle: ImageCircle,
    image_size_px: tuple[int, int],
    variants: tuple[Variant, ...] = VARIANTS,
    weightings: tuple[str, ...] = ("equal", "expected", "confidence"),
    confidence: tuple[str | None, ...] | None = None,
) -> CalibrationResult:
    """Fit a fisheye camera to landmarks (pixels in the reference image, ground ENU metres).

    ``confidence``: the pickers' per-landmark good/fair/poor (None: not given); the "confidence"
    weighting is only tried when at least one landmark has one.
    """
    base = LensBase(f=circle.radius_px / (math.pi / 2.0), cx=circle.cx_px, cy=circle.cy_px)
    prob = Problem(np.asarray(pixel, float), np.asarray(enu_m, float), np.ones(len(pixel)), base)
    scale = None
    if confidence is not None and any(c is not None for c in confidence):
        scale = np.array([CONFIDENCE_SCALE.get(c or "fair", 1.5) for c in confidence])
    weightings = tuple(w for w in weightings if w != "confidence" or scale is not None)
    x_init, cost = initial_solution(prob)
    fits = [fit_variant(x_init, v, prob, w, scale=scale) for v in variants for w in weightings]
    chosen = choose(fits)
    p = unpack(chosen.variant, base, chosen.x)
    theta_max = min(rim_theta(p.intr, circle), p.intr.theta_limit_rad)
    intr = KannalaBrandt(p.intr.fx, p.intr.fy, p.intr.cx, p.intr.cy, p.intr.k, theta_max)
    cam = FisheyeCamera(intr, p.rot, p.centre, image_size_px, circle)
    rep = np.hypot(*(project_world(p, prob.enu_m) - prob.pixel).T)
    log.info("calibration: %s, rmse %.3f m, loo %.3f m", chosen.key, chosen.rmse_m, chosen.loo_rmse_m)
    sigma = expected_sigma_m(chosen.x, chosen.variant, prob)
    return CalibrationResult(cam, chosen, fits, cost, rep, flag_outliers(chosen.loo_m, sigma))
