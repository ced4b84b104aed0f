"""Landmark files (``sites/<site>/landmarks/<CAM>.yaml``, see docs/helpers/landmark-format.md).

A landmark is one ground feature picked in a camera's standard image and in the satellite basemap.
Loading validates every outside input and names the landmark at fault: too few landmarks, nearly
collinear ones, a pixel outside the image circle, a basemap pixel outside the basemap, or a
latitude/longitude that disagrees with its basemap pixel.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from msight_shared.camera import FloatArray, ImageCircle
from msight_shared.config_errors import ConfigError, load_yaml_model
from msight_shared.geodesy import BasemapGeoref, EnuFrame

MIN_LANDMARKS = 6
# Smallest / largest spread of the landmarks' ground positions (singular values): below this the
# set is nearly collinear and the camera's roll about that line is not determined.
MIN_SPREAD_RATIO = 0.08
MIN_SPREAD_M = 3.0
# A landmark's lat/lon must be its basemap pixel's position within this (it is derived from it).
LATLON_TOLERANCE_M = 0.5

Vec2 = tuple[float, float]


class LandmarkEntry(BaseModel):
    model_config = ConfigDict(extra="ignore")
    id: str = Field(min_length=1)
    kind: str = "other"
    description: str = ""
    pixel: Vec2
    basemap_px: Vec2
    lat: float = Field(ge=-90.0, le=90.0)
    lon: float = Field(ge=-180.0, le=180.0)
    later_pixels: dict[str, Vec2] = Field(default_factory=dict)
    how: str = ""
    confidence: Literal["good", "fair", "poor"] | None = None  # optional: the picker's own judgement


class LandmarkFile(BaseModel):
    """The YAML file as written by the landmark pickers (unknown extra keys are ignored)."""

    model_config = ConfigDict(extra="ignore")
    schema_version: int = 1
    camera: str
    standard_image: str
    frames_folder: str | None = None
    later_views: dict[str, str] = Field(default_factory=dict)
    basemap: str
    landmarks: list[LandmarkEntry] = Field(default_factory=list)


@dataclass(frozen=True)
class LandmarkSet:
    """Validated landmarks of one camera, as arrays: ``pixel`` (N, 2), ``enu_m`` (N, 2)."""

    camera: str
    ids: tuple[str, ...]
    pixel: FloatArray
    enu_m: FloatArray
    file: LandmarkFile
    path: Path

    def __post_init__(self) -> None:
        n = len(self.ids)
        if self.pixel.shape != (n, 2) or self.enu_m.shape != (n, 2):
            raise ValueError(f"landmark arrays must be ({n}, 2), got {self.pixel.shape} and {self.enu_m.shape}")

    def __len__(self) -> int:
        return len(self.ids)

    @property
    def confidence(self) -> tuple[str | None, ...]:
        return tuple(e.confidence for e in self.file.landmarks)

    def later(self, view: str) -> tuple[tuple[str, ...], FloatArray, FloatArray]:
        """Landmarks re-located in a later view: ids, pixels in that view, ENU (the same ground)."""
        idx = [i for i, e in enumerate(self.file.landmarks) if view in e.later_pixels]
        px = np.array([self.file.landmarks[i].later_pixels[view] for i in idx], dtype=float).reshape(-1, 2)
        return tuple(self.ids[i] for i in idx), px, self.enu_m[idx].reshape(-1, 2)


def load_basemap_georef(image_path: Path) -> BasemapGeoref:
    """The basemap's georeference from the ``.json`` corner file beside the image."""
    corners_path = image_path.with_suffix(".json")
    try:
        corners = json.loads(corners_path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise ConfigError(corners_path, "<file>", f"cannot read basemap corners ({exc})", "put the tl/tr/bl/br JSON beside the basemap") from None
    width, height = _image_size(image_path)
    return BasemapGeoref.from_corners(corners, width, height)


def _image_size(path: Path) -> tuple[int, int]:
    import cv2

    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise ConfigError(path, "<file>", "image not found or unreadable", "check the path")
    return int(img.shape[1]), int(img.shape[0])


def load_landmarks(
    path: Path,
    data_root: Path,
    enu: EnuFrame,
    circle: ImageCircle | None = None,
    min_landmarks: int = MIN_LANDMARKS,
) -> LandmarkSet:
    """Read and validate a landmark file; ``data_root`` is what its image paths are relative to.

    ``circle``: the standard image's image circle; landmarks outside it are refused.
    """
    lf = load_yaml_model(path, LandmarkFile)
    if len(lf.landmarks) < min_landmarks:
        raise ConfigError(path, "landmarks", f"{len(lf.landmarks)} landmarks, at least {min_landmarks} are needed", "pick more landmarks spread over the view")
    ids = [e.id for e in lf.landmarks]
    dup = sorted({i for i in ids if ids.count(i) > 1})
    if dup:
        raise ConfigError(path, "landmarks", f"repeated landmark ids {dup}", "give every landmark its own id")
    georef = load_basemap_georef(data_root / lf.basemap)
    pixel = np.array([e.pixel for e in lf.landmarks], dtype=float)
    bm = np.array([e.basemap_px for e in lf.landmarks], dtype=float)
    for i, e in enumerate(lf.landmarks):
        x, y = bm[i]
        if not (-0.5 <= x <= georef.width - 0.5 and -0.5 <= y <= georef.height - 0.5):
            raise ConfigError(path, f"landmarks[{i}] ({e.id}).basemap_px", f"{list(bm[i])} is outside the {georef.width}x{georef.height} basemap", "re-pick it inside the basemap")
        if circle is not None and not circle.contains(pixel[i : i + 1])[0]:
            r = float(np.hypot(pixel[i, 0] - circle.cx_px, pixel[i, 1] - circle.cy_px))
            raise ConfigError(path, f"landmarks[{i}] ({e.id}).pixel", f"{list(pixel[i])} is outside the image circle ({r:.0f} px from its centre, radius {circle.radius_px:.0f} px)", "re-pick it inside the fisheye image")
    lat = np.array([e.lat for e in lf.landmarks])
    lon = np.array([e.lon for e in lf.landmarks])
    enu_m = enu.to_enu(lat, lon, 0.0)[:, :2]
    lat_b, lon_b = georef.pixel_to_wgs84(bm)
    enu_b = enu.to_enu(lat_b, lon_b, 0.0)[:, :2]
    gap = np.hypot(*(enu_m - enu_b).T)
    for i in np.nonzero(gap > LATLON_TOLERANCE_M)[0]:
        e = lf.landmarks[int(i)]
        raise ConfigError(path, f"landmarks[{i}] ({e.id}).lat/lon", f"lat/lon is {gap[i]:.2f} m from its basemap_px position", "recompute lat/lon with BasemapGeoref.pixel_to_wgs84(basemap_px)")
    _check_spread(path, tuple(ids), enu_m)
    return LandmarkSet(lf.camera, tuple(ids), pixel, enu_m, lf, path)


def _check_spread(path: Path, ids: tuple[str, ...], enu_m: FloatArray) -> None:
    centred = enu_m - enu_m.mean(axis=0)
    s = np.linalg.svd(centred / np.sqrt(len(enu_m)), compute_uv=False)
    if s[1] < MIN_SPREAD_M or s[1] < MIN_SPREAD_RATIO * s[0]:
        raise ConfigError(path, "landmarks", f"landmarks {list(ids)} are nearly collinear on the ground (spread {s[0]:.1f} m x {s[1]:.1f} m)", "add landmarks off the line they lie on")
