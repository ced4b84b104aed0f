"""The georeferenced satellite basemap (read from ../shared at run time, never copied into the repo)."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from msight_shared.geodesy import BasemapGeoref, EnuFrame


class BasemapError(FileNotFoundError):
    """The basemap image or its corner file is missing or unreadable."""


def load_basemap_georef(jpg: Path) -> BasemapGeoref:
    """Georeference of ``jpg`` from the ``.json`` of corner coordinates beside it."""
    import cv2

    meta = jpg.with_suffix(".json")
    if not jpg.is_file() or not meta.is_file():
        raise BasemapError(f"basemap {jpg} (and {meta.name} beside it) not found: the twin reads it from ../shared/real-site")
    img = cv2.imread(str(jpg), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise BasemapError(f"basemap {jpg} could not be decoded")
    return BasemapGeoref.from_corners(json.loads(meta.read_text()), img.shape[1], img.shape[0])


@dataclass(frozen=True)
class Basemap:
    """The basemap image with an affine ENU -> pixel map (exact to << 1 px over 200 m: see BasemapGeoref)."""

    image_bgr: np.ndarray
    enu_to_px: np.ndarray  # (2, 3) affine: px = A @ (e, n, 1)
    metres_per_px: float

    def px_of(self, enu_m: np.ndarray) -> np.ndarray:
        e = np.asarray(enu_m, float)
        a = self.enu_to_px
        x, y = e[..., 0], e[..., 1]
        return np.stack([a[0, 0] * x + a[0, 1] * y + a[0, 2], a[1, 0] * x + a[1, 1] * y + a[1, 2]], axis=-1)


def remove_map_labels(img: np.ndarray) -> np.ndarray:
    """Inpaint the map service's street names and pins (white glyphs in a black outline).

    Why: the labels would be painted on the road in every rendered view, which no real camera sees.
    Road paint is white too but has no black outline, so it survives.
    """
    import cv2

    grey = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
    sat = cv2.cvtColor(img, cv2.COLOR_BGR2HSV)[..., 1]
    k = np.ones((5, 5), np.uint8)
    dark = (grey < 50).astype(np.uint8)
    white = ((grey > 215) & (sat < 40)).astype(np.uint8)
    mask = cv2.dilate(cv2.dilate(dark, k) & cv2.dilate(white, k), np.ones((3, 3), np.uint8), iterations=2)
    return cv2.inpaint(img, mask * 255, 4, cv2.INPAINT_TELEA)


def load_basemap(jpg: Path, enu: EnuFrame, clean_labels: bool = True) -> Basemap:
    """Image (labels inpainted) and a least-squares affine fit of ENU -> basemap pixel over a 21 x 21 grid."""
    import cv2

    georef = load_basemap_georef(jpg)
    img = cv2.imread(str(jpg), cv2.IMREAD_COLOR)
    if clean_labels:
        img = remove_map_labels(img)
    g = np.linspace(-0.5, georef.width - 0.5, 21)
    px = np.stack(np.meshgrid(g, g), -1).reshape(-1, 2)
    lat, lon = georef.pixel_to_wgs84(px)
    e = enu.to_enu(lat, lon)[:, :2]
    design = np.column_stack([e, np.ones(len(e))])
    sol, *_ = np.linalg.lstsq(design, px, rcond=None)
    a = sol.T
    mpp = float(1.0 / np.sqrt(abs(np.linalg.det(a[:, :2]))))
    return Basemap(img, a, mpp)
