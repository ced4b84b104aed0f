"""Site configuration: one YAML file per site, validated, with paths resolved against the file.

Relative paths in a site file are relative to the folder of that file. The real footage beside
the repository is reached as ``../../../shared/real-site/...`` from ``sites/<site>/``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from msight_shared.config_errors import ConfigError, load_yaml_model
from msight_shared.contracts import ID_PATTERN, MAX_CAMERAS
from msight_shared.geodesy import EnuFrame

Point2 = tuple[float, float]
# Site ENU metres for polygons a user types: finite, and within 10 km of the origin (a site is an
# intersection; a far value is a typo or a unit mix-up, not a place).
SitePoint2 = tuple[
    Annotated[float, Field(ge=-1e4, le=1e4, allow_inf_nan=False)],
    Annotated[float, Field(ge=-1e4, le=1e4, allow_inf_nan=False)],
]


def polygon_area_m2(poly: list[Point2] | list[SitePoint2]) -> float:
    """Shoelace area of a simple polygon (m^2); NaN for non-finite vertices."""
    xy = np.asarray(poly, dtype=float)
    return float(0.5 * abs(np.dot(xy[:, 0], np.roll(xy[:, 1], 1)) - np.dot(xy[:, 1], np.roll(xy[:, 0], 1))))


class Origin(BaseModel):
    model_config = ConfigDict(extra="forbid")
    lat_deg: Annotated[float, Field(ge=-90.0, le=90.0)]
    lon_deg: Annotated[float, Field(ge=-180.0, le=180.0)]
    h_m: Annotated[float, Field(ge=-1000.0, le=10000.0, allow_inf_nan=False)] = 0.0  # ellipsoidal height


class StreamSource(BaseModel):
    """Where a camera's frames come from: a folder of images, a video file, an RTSP/HTTP URL, the twin."""

    model_config = ConfigDict(extra="forbid")
    kind: Literal["folder", "video", "url", "twin"]
    uri: str = Field(min_length=1)
    fps: Annotated[float, Field(gt=0.0, le=60.0)] = 5.0
    loop: bool = True
    # url only: opening the stream / waiting for its next frame longer than this reconnects
    # (FFmpeg's own limit is 30 s each). Longer rides out a slow link; shorter finds a stall sooner.
    open_timeout_s: Annotated[float, Field(gt=0.0, le=60.0)] = 10.0
    read_timeout_s: Annotated[float, Field(gt=0.0, le=60.0)] = 5.0


class CameraConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")
    id: Annotated[str, Field(pattern=ID_PATTERN)]
    calibration: Path | None = None  # calibration JSON; absent until the camera is calibrated
    landmarks: Path | None = None
    standard_image: Path | None = None  # alignment reference
    source: StreamSource | None = None
    roi_enu_m: list[Point2] = Field(min_length=3)  # region of interest polygon, site ENU metres

    @field_validator("roi_enu_m")
    @classmethod
    def _roi_has_area(cls, poly: list[Point2]) -> list[Point2]:
        if not polygon_area_m2(poly) > 1.0:
            raise ValueError("region of interest has (almost) no area: give >= 3 non-collinear points")
        return poly


class ExclusionZone(BaseModel):
    """Ground where no road user can be (a central island's lawn, a building): a detection there is
    a false alarm of the detector (a lamp post, a sign, a bush), so the edge drops it, and a track
    coasting across it is not reported there."""

    model_config = ConfigDict(extra="forbid")
    name: str = Field(default="", max_length=64)
    polygon_enu_m: list[SitePoint2] = Field(min_length=3, max_length=256)

    @field_validator("polygon_enu_m")
    @classmethod
    def _has_area(cls, poly: list[SitePoint2]) -> list[SitePoint2]:
        if not polygon_area_m2(poly) > 1.0:
            raise ValueError("exclusion zone has (almost) no area: give >= 3 non-collinear points")
        return poly


class RsuEndpoint(BaseModel):
    model_config = ConfigDict(extra="forbid")
    name: Annotated[str, Field(pattern=ID_PATTERN)]
    host: str = Field(min_length=1)
    port: Annotated[int, Field(ge=1, le=65535)] = 1516


class SiteConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")
    schema_version: Literal[1] = 1
    id: Annotated[str, Field(pattern=ID_PATTERN)]
    name: str = ""
    origin: Origin
    evaluation_radius_m: Annotated[float, Field(gt=0.0)] = 50.0
    cameras: list[CameraConfig] = Field(min_length=1)
    rsus: list[RsuEndpoint] = Field(default_factory=list)
    map: Path | None = None  # GeoJSON lane map (digital twin)
    exclusion_zones: list[ExclusionZone] = Field(default_factory=list, max_length=64)
    root: Path = Path(".")  # folder of the site file; set by load_site

    @field_validator("cameras")
    @classmethod
    def _fits_a_vehicle_list(cls, cameras: list[CameraConfig]) -> list[CameraConfig]:
        # Why: a site that loads with more would fail every cycle when its VehicleList is built.
        if len(cameras) > MAX_CAMERAS:
            raise ValueError(f"a site has at most {MAX_CAMERAS} cameras (all a VehicleList can name), got {len(cameras)}")
        return cameras

    @model_validator(mode="after")
    def _unique_and_not_reserved(self) -> SiteConfig:
        if self.id == "cloud":
            raise ValueError("site id 'cloud' is reserved")
        ids = [c.id for c in self.cameras]
        dup = sorted({i for i in ids if ids.count(i) > 1})
        if dup:
            raise ValueError(f"camera ids must be unique, repeated: {dup}")
        return self

    @property
    def enu(self) -> EnuFrame:
        return EnuFrame(self.origin.lat_deg, self.origin.lon_deg, self.origin.h_m)

    def camera(self, camera_id: str) -> CameraConfig:
        for cam in self.cameras:
            if cam.id == camera_id:
                return cam
        raise KeyError(f"site {self.id!r} has no camera {camera_id!r} (has {[c.id for c in self.cameras]})")

    def resolve(self, path: Path | str) -> Path:
        """A path from this site file, made absolute."""
        p = Path(path)
        return p if p.is_absolute() else (self.root / p).resolve()


def load_site(path: Path | str) -> SiteConfig:
    """Load and validate a site file; raises ConfigError naming file, field and fix."""
    path = Path(path).resolve()
    site = load_yaml_model(path, SiteConfig)
    site = site.model_copy(update={"root": path.parent})
    for i, cam in enumerate(site.cameras):
        for field in ("calibration", "landmarks", "standard_image"):
            value = getattr(cam, field)
            if value is not None and not site.resolve(value).exists():
                raise ConfigError(path, f"cameras[{i}].{field}", f"{value} does not exist", "fix the path (relative to the site file) or remove the field")
    return site


def find_site(name_or_path: str, sites_dir: Path) -> Path:
    """A site given by id (``sites/<id>/site.yaml``) or by a path to its YAML file."""
    p = Path(name_or_path)
    if p.suffix in (".yaml", ".yml"):
        return p
    candidate = sites_dir / name_or_path / "site.yaml"
    if not candidate.exists():
        known = sorted(d.name for d in sites_dir.iterdir() if (d / "site.yaml").exists()) if sites_dir.is_dir() else []
        raise ConfigError(candidate, "<file>", f"no site {name_or_path!r}", f"use one of {known} or a path to a site.yaml")
    return candidate
