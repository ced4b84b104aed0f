"""Pictures that check a calibration by eye.

* ``basemap_in_fisheye``: the satellite basemap resampled through the calibration into the fisheye
  view (every pixel -> ground -> WGS84 -> basemap pixel), blended over the real image: a lane
  marking that is off shows as a double line.
* ``draw_landmarks``: each landmark's picked pixel (green), where the calibration projects its
  ground position (red), and the residual vector between them, with its id and error in metres.
* ``birdseye``: a camera's image resampled onto a site ENU grid (metres), for comparing cameras.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from msight_shared.camera import FisheyeCamera, FloatArray
from msight_shared.geodesy import BasemapGeoref, EnuFrame

Image = NDArray[np.uint8]


def _poly_terms(en: FloatArray) -> FloatArray:
    e, n = en[:, 0] / 100.0, en[:, 1] / 100.0
    return np.column_stack([np.ones_like(e), e, n, e * n, e * e, n * n, e * e * n, e * n * n, e**3, n**3])


def enu_to_basemap_poly(georef: BasemapGeoref, enu: EnuFrame, tolerance_px: float = 0.02) -> FloatArray | None:
    """A cubic polynomial site ENU (e, n) -> basemap pixel, if it matches the exact map within tolerance.

    Why: the exact path (ENU -> WGS84 -> bilinear Newton inverse) costs seconds per megapixel; over a
    ~200 m basemap a cubic fit is exact to a few hundredths of a pixel (checked on a 17x17 grid).
    """
    gx, gy = np.meshgrid(np.linspace(-0.5, georef.width - 0.5, 17), np.linspace(-0.5, georef.height - 0.5, 17))
    px = np.column_stack([gx.ravel(), gy.ravel()])
    lat, lon = georef.pixel_to_wgs84(px)
    en = enu.to_enu(lat, lon, 0.0)[:, :2]
    a = _poly_terms(en)
    sol, *_ = np.linalg.lstsq(a, px, rcond=None)
    err = float(np.abs(a @ sol - px).max())
    return sol if err <= tolerance_px else None


def enu_to_basemap(georef: BasemapGeoref, enu: EnuFrame, en_m: FloatArray) -> FloatArray:
    """Ground ENU (N, 2) -> basemap pixels (N, 2): polynomial when exact enough, else exact."""
    poly = enu_to_basemap_poly(georef, enu)
    if poly is not None:
        return _poly_terms(en_m) @ poly
    lat, lon, _ = enu.to_wgs84(en_m)
    return georef.wgs84_to_pixel(lat, lon)


def fisheye_ground_lookup(cam: FisheyeCamera, enu: EnuFrame, georef: BasemapGeoref, size: tuple[int, int]) -> tuple[NDArray[np.float32], NDArray[np.float32], NDArray[np.bool_]]:
    """For every fisheye pixel, the basemap pixel showing its ground point (maps for cv2.remap)."""
    w, h = size
    yy, xx = np.mgrid[0:h, 0:w]
    uv = np.column_stack([xx.ravel(), yy.ravel()]).astype(np.float64)
    g, ok = cam.pixels_to_enu(uv)
    mx = np.full(len(uv), -1.0)
    my = np.full(len(uv), -1.0)
    if ok.any():
        bm = enu_to_basemap(georef, enu, g[ok])
        mx[ok], my[ok] = bm[:, 0], bm[:, 1]
    inside = ok & (mx >= 0) & (my >= 0) & (mx <= georef.width - 1) & (my <= georef.height - 1)
    return mx.reshape(h, w).astype(np.float32), my.reshape(h, w).astype(np.float32), inside.reshape(h, w)


def basemap_in_fisheye(cam: FisheyeCamera, image_bgr: Image, basemap_bgr: Image, georef: BasemapGeoref, enu: EnuFrame, alpha: float = 0.5) -> Image:
    """The basemap seen through the calibration, blended over the fisheye image."""
    import cv2

    h, w = image_bgr.shape[:2]
    mx, my, inside = fisheye_ground_lookup(cam, enu, georef, (w, h))
    warped = cv2.remap(basemap_bgr, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
    out = image_bgr.copy()
    blend = cv2.addWeighted(image_bgr, 1.0 - alpha, warped, alpha, 0.0)
    out[inside] = blend[inside]
    return out


def draw_landmarks(image_bgr: Image, cam: FisheyeCamera, ids: tuple[str, ...], pixel: FloatArray, enu_m: FloatArray, residual_m: FloatArray, outliers: set[str] | None = None, scale: float = 1.0) -> Image:
    """Picked pixel (green dot), projection of the ground position (red cross), residual vector.

    ``scale`` lengthens the residual vectors (pixels) when they are too short to see.
    """
    import cv2

    out = image_bgr.copy()
    proj, ok = cam.project_enu(enu_m)
    outliers = outliers or set()
    for i, lid in enumerate(ids):
        p = tuple(int(round(c)) for c in pixel[i])
        colour = (0, 0, 255) if lid in outliers else (0, 255, 255)
        cv2.circle(out, p, 4, (0, 255, 0), -1, cv2.LINE_AA)
        if ok[i]:
            q = pixel[i] + scale * (proj[i] - pixel[i])
            qi = tuple(int(round(c)) for c in q)
            cv2.line(out, p, qi, colour, 2, cv2.LINE_AA)
            cv2.drawMarker(out, qi, (0, 0, 255), cv2.MARKER_CROSS, 10, 2, cv2.LINE_AA)
        r = residual_m[i]
        label = f"{lid} {r:.2f}m" if np.isfinite(r) else f"{lid} n/a"
        cv2.putText(out, label, (p[0] + 6, p[1] - 6), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 3, cv2.LINE_AA)
        cv2.putText(out, label, (p[0] + 6, p[1] - 6), cv2.FONT_HERSHEY_SIMPLEX, 0.4, colour, 1, cv2.LINE_AA)
    return out


def birdseye(cam: FisheyeCamera, image_bgr: Image, east_m: tuple[float, float], north_m: tuple[float, float], res_m: float, frame_to_standard: FloatArray | None = None) -> tuple[Image, NDArray[np.bool_]]:
    """The camera's view of the ground on an ENU grid (row 0 = north edge), and where it is valid.

    ``frame_to_standard``: the alignment of ``image_bgr`` to the standard image (None: it is the
    standard image); ground points are projected into the standard image, then mapped back.
    """
    import cv2

    e = np.arange(east_m[0], east_m[1], res_m)
    n = np.arange(north_m[1], north_m[0], -res_m)
    ee, nn = np.meshgrid(e, n)
    uv, ok = cam.project_enu(np.column_stack([ee.ravel(), nn.ravel()]))
    if frame_to_standard is not None:
        from msight_edge_perception.geometry.localize import apply_homography

        uv = apply_homography(np.linalg.inv(frame_to_standard), uv)
    mx = np.where(ok, uv[:, 0], -1).reshape(ee.shape).astype(np.float32)
    my = np.where(ok, uv[:, 1], -1).reshape(ee.shape).astype(np.float32)
    img = cv2.remap(image_bgr, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
    return img, ok.reshape(ee.shape)
