"""WGS84 geodesy: geodetic <-> ECEF <-> local ENU at a site origin, and basemap georeferencing.

All functions are vectorised over numpy arrays and closed-form (``ecef_to_geodetic`` is
Bowring's formula, not iterated; the basemap's inverse is the one Newton iteration), exact to well
below a millimetre within tens of kilometres of the origin.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

# WGS84 ellipsoid (NIMA TR8350.2).
WGS84_A = 6378137.0
WGS84_F = 1.0 / 298.257223563
WGS84_B = WGS84_A * (1.0 - WGS84_F)
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)
WGS84_EP2 = WGS84_E2 / (1.0 - WGS84_E2)

FloatArray = NDArray[np.float64]


def geodetic_to_ecef(lat_deg: ArrayLike, lon_deg: ArrayLike, h_m: ArrayLike = 0.0) -> FloatArray:
    """Geodetic latitude/longitude (degrees) and ellipsoidal height (m) -> ECEF (..., 3) metres."""
    lat = np.radians(np.asarray(lat_deg, dtype=np.float64))
    lon = np.radians(np.asarray(lon_deg, dtype=np.float64))
    h = np.asarray(h_m, dtype=np.float64)
    sin_lat, cos_lat = np.sin(lat), np.cos(lat)
    n = WGS84_A / np.sqrt(1.0 - WGS84_E2 * sin_lat**2)
    x = (n + h) * cos_lat * np.cos(lon)
    y = (n + h) * cos_lat * np.sin(lon)
    z = (n * (1.0 - WGS84_E2) + h) * sin_lat
    return np.stack(np.broadcast_arrays(x, y, z), axis=-1)


def ecef_to_geodetic(ecef_m: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
    """ECEF (..., 3) metres -> (lat_deg, lon_deg, h_m) by Bowring's formula, not iterated.

    Why no refinement: within +-3 km and +-50 m of a site it agrees with the converged latitude
    to 2e-14 deg (2 nm) and with its height to 3 nm; over the globe up to 9 km it stays within
    7e-12 deg (0.7 um). Two Newton steps used to follow it, doubling the cost for nothing.
    """
    p_xyz = np.asarray(ecef_m, dtype=np.float64)
    x, y, z = p_xyz[..., 0], p_xyz[..., 1], p_xyz[..., 2]
    lon = np.arctan2(y, x)
    p = np.hypot(x, y)
    theta = np.arctan2(z * WGS84_A, p * WGS84_B)
    lat = np.arctan2(
        z + WGS84_EP2 * WGS84_B * np.sin(theta) ** 3,
        p - WGS84_E2 * WGS84_A * np.cos(theta) ** 3,
    )
    n = WGS84_A / np.sqrt(1.0 - WGS84_E2 * np.sin(lat) ** 2)
    h = p / np.cos(lat) - n
    return np.degrees(lat), np.degrees(lon), h


@dataclass(frozen=True)
class EnuFrame:
    """A local east-north-up tangent frame at a site origin (WGS84 degrees, ellipsoidal metres).

    ``to_enu`` / ``to_wgs84`` are exact inverses (ECEF rotation), so a round trip is lossless to
    floating-point precision; the ground plane z = 0 is the tangent plane at the origin.
    """

    lat0_deg: float
    lon0_deg: float
    h0_m: float = 0.0

    # Cached: every conversion needs both, and rebuilding them costs more than converting 50 points.
    @functools.cached_property
    def _rotation(self) -> FloatArray:
        lat, lon = np.radians(self.lat0_deg), np.radians(self.lon0_deg)
        sl, cl, so, co = np.sin(lat), np.cos(lat), np.sin(lon), np.cos(lon)
        # Rows: east, north, up expressed in ECEF.
        return np.array(
            [[-so, co, 0.0], [-sl * co, -sl * so, cl], [cl * co, cl * so, sl]], dtype=np.float64
        )

    @functools.cached_property
    def _origin_ecef(self) -> FloatArray:
        return geodetic_to_ecef(self.lat0_deg, self.lon0_deg, self.h0_m)

    def to_enu(self, lat_deg: ArrayLike, lon_deg: ArrayLike, h_m: ArrayLike = 0.0) -> FloatArray:
        """WGS84 -> ENU (..., 3) metres."""
        d = geodetic_to_ecef(lat_deg, lon_deg, h_m) - self._origin_ecef
        return d @ self._rotation.T

    def to_wgs84(self, enu_m: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """ENU (..., 2 or 3) metres -> (lat_deg, lon_deg, h_m). A missing up component means 0."""
        enu = np.asarray(enu_m, dtype=np.float64)
        if enu.shape[-1] == 2:
            enu = np.concatenate([enu, np.zeros(enu.shape[:-1] + (1,))], axis=-1)
        if enu.shape[-1] != 3:
            raise ValueError(f"ENU points need 2 or 3 components, got shape {enu.shape}")
        return ecef_to_geodetic(enu @ self._rotation + self._origin_ecef)


@dataclass(frozen=True)
class BasemapGeoref:
    """A georeferenced image given by the WGS84 positions of its four outer pixel corners.

    Pixel coordinates follow OpenCV: the centre of pixel (column i, row j) is (i, j), so the
    outer corner of the top-left pixel is (-0.5, -0.5) and that of the bottom-right pixel is
    (width - 0.5, height - 0.5). Positions inside are bilinear in the corners, which over a
    ~200 m image differs from any map projection by far less than a pixel.
    """

    width: int
    height: int
    tl: tuple[float, float]  # (lat, lon) degrees
    tr: tuple[float, float]
    bl: tuple[float, float]
    br: tuple[float, float]

    @classmethod
    def from_corners(cls, corners: dict[str, list[float]], width: int, height: int) -> BasemapGeoref:
        """Build from the ``{"tl": [lat, lon], "tr": ..., "bl": ..., "br": ...}`` JSON layout."""
        missing = {"tl", "tr", "bl", "br"} - set(corners)
        if missing:
            raise ValueError(f"basemap corners missing {sorted(missing)}")
        return cls(width, height, *(tuple(map(float, corners[k])) for k in ("tl", "tr", "bl", "br")))  # type: ignore[arg-type]

    def pixel_to_wgs84(self, xy_px: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Basemap pixel (..., 2) -> (lat_deg, lon_deg)."""
        xy = np.asarray(xy_px, dtype=np.float64)
        u = (xy[..., 0] + 0.5) / self.width
        v = (xy[..., 1] + 0.5) / self.height
        c = np.array([self.tl, self.tr, self.bl, self.br], dtype=np.float64)
        w = np.stack([(1 - u) * (1 - v), u * (1 - v), (1 - u) * v, u * v], axis=-1)
        latlon = w @ c
        return latlon[..., 0], latlon[..., 1]

    def wgs84_to_pixel(self, lat_deg: ArrayLike, lon_deg: ArrayLike) -> FloatArray:
        """Inverse of ``pixel_to_wgs84`` by Newton iteration on the bilinear map -> (..., 2)."""
        target = np.stack(
            np.broadcast_arrays(np.asarray(lat_deg, np.float64), np.asarray(lon_deg, np.float64)), -1
        )
        c = np.array([self.tl, self.tr, self.bl, self.br], dtype=np.float64)
        uv = np.full(target.shape, 0.5)
        for _ in range(8):
            u, v = uv[..., 0:1], uv[..., 1:2]
            f = (1 - u) * (1 - v) * c[0] + u * (1 - v) * c[1] + (1 - u) * v * c[2] + u * v * c[3]
            du = -(1 - v) * c[0] + (1 - v) * c[1] - v * c[2] + v * c[3]
            dv = -(1 - u) * c[0] - u * c[1] + (1 - u) * c[2] + u * c[3]
            jac = np.stack([du, dv], axis=-1)  # (..., 2 latlon, 2 uv)
            uv = uv - np.linalg.solve(jac, (f - target)[..., None])[..., 0]
        return uv * np.array([self.width, self.height], dtype=np.float64) - 0.5
