"""Detection pixels -> site ENU metres (and WGS84), with a position covariance per point.

The chain, vectorised over all detections of a frame:
frame pixel -> (alignment) standard-image pixel -> lens inverse -> ray -> ground plane -> ENU -> WGS84.
The alignment is a 3x3 map from the current frame to the standard image (see ``align.py``), applied
to the points, not to the image: no resampling, a few microseconds.

Position covariance model (docs/geometry.md): the detection point's pixel noise ``sigma_px``
becomes an angular noise ``sigma_px / f_local`` (``f_local``: the lens's pixels per radian at that
point, the smaller of its radial and tangential values). A ray at angle ``nu`` from straight down,
from height ``h``, meets the ground ``rho = h tan(nu)`` away; an angular error ``d`` moves the point
by ``h d / cos(nu)^2`` along the bearing and ``h d / cos(nu)`` across it. So along-bearing noise
grows like ``(h^2 + rho^2) / h`` (quadratically with distance) and across-bearing noise like the
slant range. An isotropic floor ``sigma_floor_m`` (the calibration's leave-one-out error per axis)
is added: ``cov = s_a^2 b b^T + s_c^2 (I - b b^T) + s_floor^2 I`` with ``b`` the unit bearing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from msight_shared.camera import BoolArray, CalibrationModel, FisheyeCamera, FloatArray, as_points
from msight_shared.geodesy import EnuFrame


@dataclass(frozen=True)
class PositionNoise:
    """Inputs of the covariance model.

    ``sigma_px``: noise of the detection's ground-contact pixel (box bottom centre); raising it
    widens every covariance, most at long range. ``sigma_floor_m``: per-axis error that remains at
    any range (calibration, ground not flat); set it from the calibration's leave-one-out RMSE.
    """

    sigma_px: float = 2.0
    sigma_floor_m: float = 0.3

    def __post_init__(self) -> None:
        if not (self.sigma_px >= 0 and self.sigma_floor_m >= 0):
            raise ValueError("noise sigmas must be >= 0")


@dataclass(frozen=True)
class LocalizedPoints:
    """Localized detections of one camera and frame: ``enu_m`` (N, 2), ``cov_enu_m2`` (N, 3) as
    (var_e, cov_en, var_n), ``valid`` (N,). Invalid rows (rim, above the horizon, out of range)
    hold NaN. Unpacks as ``enu, cov, valid = points``."""

    enu_m: FloatArray
    cov_enu_m2: FloatArray
    valid: BoolArray

    def __post_init__(self) -> None:
        n = self.enu_m.shape[0] if self.enu_m.ndim == 2 else -1
        if self.enu_m.shape != (n, 2) or self.cov_enu_m2.shape != (n, 3) or self.valid.shape != (n,):
            raise ValueError(
                f"LocalizedPoints needs enu_m (N, 2), cov_enu_m2 (N, 3), valid (N,); got "
                f"{self.enu_m.shape}, {self.cov_enu_m2.shape}, {self.valid.shape}"
            )

    def __iter__(self):  # type: ignore[no-untyped-def]
        return iter((self.enu_m, self.cov_enu_m2, self.valid))

    def __len__(self) -> int:
        return int(self.enu_m.shape[0])

    @classmethod
    def empty(cls) -> LocalizedPoints:
        return cls(np.zeros((0, 2)), np.zeros((0, 3)), np.zeros(0, dtype=bool))


class LocalWgs84:
    """ENU (e, n, up = 0) -> WGS84 by a cubic polynomial fitted to the exact map around the origin.

    Why: the exact path (ECEF, Bowring + Newton) costs ~0.1 ms per 200 points; within
    ``extent_m`` of the origin the polynomial matches it to well under a millimetre (checked at
    construction on a grid; points beyond the extent use the exact path).
    """

    def __init__(self, enu: EnuFrame, extent_m: float = 300.0, tolerance_m: float = 1e-3) -> None:
        self.enu, self.extent_m = enu, extent_m
        g = np.linspace(-extent_m, extent_m, 25)
        ee, nn = np.meshgrid(g, g)
        en = np.column_stack([ee.ravel(), nn.ravel()])
        lat, lon, _ = enu.to_wgs84(en)
        a = self._terms(en)
        self._coef, *_ = np.linalg.lstsq(a, np.column_stack([lat - enu.lat0_deg, lon - enu.lon0_deg]), rcond=None)
        fit = a @ self._coef
        err_m = np.hypot((fit[:, 0] - (lat - enu.lat0_deg)) * 111_000.0, (fit[:, 1] - (lon - enu.lon0_deg)) * 111_000.0 * math.cos(math.radians(enu.lat0_deg)))
        self.max_error_m = float(err_m.max())
        self.usable = self.max_error_m <= tolerance_m

    def _terms(self, en: FloatArray) -> FloatArray:
        e, n = en[:, 0] / self.extent_m, en[:, 1] / self.extent_m
        return np.column_stack([np.ones_like(e), e, n, e * e, e * n, n * n, e**3, e * e * n, e * n * n, n**3])

    def __call__(self, enu_m: FloatArray) -> tuple[FloatArray, FloatArray]:
        if not self.usable:
            lat, lon, _ = self.enu.to_wgs84(enu_m)
            return lat, lon
        d = self._terms(enu_m) @ self._coef
        lat, lon = d[:, 0] + self.enu.lat0_deg, d[:, 1] + self.enu.lon0_deg
        far = np.abs(enu_m).max(axis=1) > self.extent_m
        if far.any():
            lat[far], lon[far], _ = self.enu.to_wgs84(enu_m[far])
        return lat, lon


def apply_homography(h: FloatArray, uv: FloatArray) -> FloatArray:
    """(3, 3) projective map applied to points (N, 2)."""
    w = uv[:, 0] * h[2, 0] + uv[:, 1] * h[2, 1] + h[2, 2]
    out = np.empty_like(uv)
    out[:, 0] = (uv[:, 0] * h[0, 0] + uv[:, 1] * h[0, 1] + h[0, 2]) / w
    out[:, 1] = (uv[:, 0] * h[1, 0] + uv[:, 1] * h[1, 1] + h[1, 2]) / w
    return out


class CameraLocalizer:
    """Pixels of one camera -> ground positions and covariances. Stateless per call; thread-safe.

    ``frame_to_standard``: the current alignment (3x3, frame pixel -> standard-image pixel), or
    None for none; pass it per call so the tracker can read it once per frame from the aligner.
    """

    def __init__(self, calibration: CalibrationModel | FisheyeCamera, noise: PositionNoise | None = None, enu: EnuFrame | None = None) -> None:
        if isinstance(calibration, CalibrationModel):
            self.camera = calibration.camera()
            self.enu = enu or EnuFrame(calibration.origin_lat_deg, calibration.origin_lon_deg, calibration.origin_h_m)
            if noise is None and calibration.fit is not None and calibration.fit.loo_rmse_m is not None:
                noise = PositionNoise(sigma_floor_m=calibration.fit.loo_rmse_m / math.sqrt(2.0))
        else:
            self.camera = calibration
            self.enu = enu
        self.noise = noise or PositionNoise()
        self._wgs84 = LocalWgs84(self.enu) if self.enu is not None else None
        self._cache: tuple[object, FisheyeCamera] | None = None

    def pixels_to_enu(self, uv_px: ArrayLike, alignment: object | None = None) -> LocalizedPoints:
        """Frame pixels (N, 2) -> ``LocalizedPoints`` in site ENU metres.

        ``alignment``: None, a 3x3 frame -> standard map, or an ``align.Alignment``. A ray-model
        alignment (a turned camera) is applied exactly by localizing with the turned camera.
        """
        uv = as_points(uv_px, 2, "uv_px")
        cam = self.camera
        if alignment is not None and getattr(alignment, "is_ray_model", False):
            cam = self._aligned(alignment)
        elif alignment is not None:
            h = getattr(alignment, "frame_to_standard", alignment)
            uv = apply_homography(np.asarray(h, dtype=np.float64), uv)
        hits = cam.pixels_to_ground(uv)
        cov = self._covariance(cam, hits.enu_m, hits.cos_nadir, hits.theta_rad)
        cov[~hits.valid] = np.nan
        return LocalizedPoints(hits.enu_m, cov, hits.valid)

    def _aligned(self, alignment: object) -> FisheyeCamera:
        """The turned camera of a ray-model alignment, built once per alignment object."""
        if self._cache is None or self._cache[0] is not alignment:
            self._cache = (alignment, alignment.aligned_camera(self.camera))  # type: ignore[attr-defined]
        return self._cache[1]

    def enu_to_wgs84(self, enu_m: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Ground ENU (N, 2) -> (lat_deg, lon_deg); needs the site frame."""
        if self._wgs84 is None:
            raise ValueError("this localizer has no site ENU frame: construct it with enu=...")
        return self._wgs84(np.asarray(enu_m, dtype=np.float64))

    def _covariance(self, cam: FisheyeCamera, enu: FloatArray, cos_nadir: FloatArray, theta: FloatArray) -> FloatArray:
        intr = cam.intrinsics
        f = 0.5 * (intr.fx + intr.fy)
        radial = f * intr.distort_theta_derivative(theta)
        with np.errstate(invalid="ignore", divide="ignore"):
            tangential = np.where(theta > 1e-6, f * intr.distort_theta(theta) / np.sin(np.maximum(theta, 1e-6)), f)
        ang = self.noise.sigma_px / np.maximum(np.minimum(radial, tangential), 1e-6)
        h = cam.height_m
        cn = np.maximum(cos_nadir, 1e-3)
        s_along = h * ang / (cn * cn)
        s_across = h * ang / cn
        d = enu - cam.centre_enu_m[:2]
        rho = np.hypot(d[:, 0], d[:, 1])
        with np.errstate(invalid="ignore", divide="ignore"):
            be = np.where(rho > 1e-6, d[:, 0] / np.maximum(rho, 1e-6), 1.0)
            bn = np.where(rho > 1e-6, d[:, 1] / np.maximum(rho, 1e-6), 0.0)
        va, vc, fl = s_along * s_along, s_across * s_across, self.noise.sigma_floor_m**2
        cov = np.empty((len(enu), 3))
        cov[:, 0] = va * be * be + vc * bn * bn + fl
        cov[:, 1] = (va - vc) * be * bn
        cov[:, 2] = va * bn * bn + vc * be * be + fl
        return cov
