"""The twin's cameras: the real calibration when there is one, a plausible stand-in otherwise, plus drift.

Interface (what the renderer and the ground truth use): ``load_rig(site_yaml, ...)`` returns
``TwinCamera`` objects whose ``geometry`` is a ``msight_shared.camera.FisheyeCamera`` (Kannala-Brandt
lens + pose over the ground plane, world ENU -> pixel). How a camera is chosen, per camera id:

1. the site file's ``cameras[].calibration`` path, if set;
2. else ``sites/<site>/calibration/<CAM>.json`` if it exists (the landmark calibration's output);
3. else a plausible GridSmart-like fisheye on the corner pole (``plausible_camera``).

``source`` says which one was used, so a dataset records whether it was rendered with the real
calibration. Passing ``calibration="plausible"`` forces the stand-in (for tests that must not
change when the calibration is refitted).

Drift (``DriftModel``): the paper's pole deformation, as a small rotation of the camera about its
own centre: a daily thermal sway (peak mid-afternoon, a few pixels) and a slow creep that grows
linearly from the calibration date and, uncorrected, moves ground points by about 3 m after two
months (the paper's August error of 2.97 m).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from msight_shared.camera import FisheyeCamera, ImageCircle, KannalaBrandt, load_calibration, rodrigues
from msight_shared.site import load_site
from msight_sim.paths import calibration_dir

IMAGE_SIZE_PX = (1280, 960)
CALIBRATION_UTC = datetime(2022, 6, 23, 14, 0, 0, tzinfo=UTC)  # 10 am EDT, the paper's
# Plausible poles: on the corner islands ~44 m from the centre, 11 m up (site ENU from the centre);
# chosen so the central island sits near the top rim as in the real views.
_POLES_M = {"NE": (31.0, 31.5), "NW": (-31.5, 31.0), "SE": (31.5, -31.0), "SW": (-31.0, -31.5)}


class UnknownCamera(KeyError):
    """A camera id the site does not have."""

    def __str__(self) -> str:
        return str(self.args[0])


@dataclass(frozen=True)
class TwinCamera:
    id: str
    geometry: FisheyeCamera  # the nominal (calibration-time) geometry
    source: str  # "calibration:<path>" or "plausible"
    pole_enu_m: np.ndarray  # (3,) foot of the pole the camera hangs from

    def drifted(self, rotation_delta: np.ndarray) -> FisheyeCamera:
        """The geometry after the pole moved: ``R' = dR @ R`` about the optical centre."""
        return replace(self.geometry, rotation=rotation_delta @ self.geometry.rotation)


def look_at_rotation(centre: np.ndarray, target: np.ndarray, tilt_deg: float) -> np.ndarray:
    """World->camera rotation looking down, tilted ``tilt_deg`` toward ``target``, image up toward it."""
    u = np.array([target[0] - centre[0], target[1] - centre[1], 0.0])
    u /= np.linalg.norm(u)
    t = math.radians(tilt_deg)
    z = math.cos(t) * np.array([0.0, 0.0, -1.0]) + math.sin(t) * u
    up = u - (u @ z) * z
    y = -up / np.linalg.norm(up)
    x = np.cross(y, z)
    return np.stack([x, y, z])


def plausible_camera(cam_id: str, centre_m: np.ndarray) -> TwinCamera:
    """A GridSmart-like fisheye (KB, near-equidistant, ~1050 px image circle, ~190 deg) on the corner pole."""
    if cam_id not in _POLES_M:
        raise UnknownCamera(f"no plausible pole for camera {cam_id!r} (have {sorted(_POLES_M)})")
    off = np.array(_POLES_M[cam_id])
    pole = np.array([centre_m[0] + off[0], centre_m[1] + off[1], 0.0])
    # The camera hangs on a mast arm 2.5 m from the pole, toward the roundabout.
    toward = -off / np.linalg.norm(off)
    c = np.array([pole[0] + 2.5 * toward[0], pole[1] + 2.5 * toward[1], 11.0])
    intr = KannalaBrandt(322.0, 322.0, 630.0, 478.0, (-0.010, 0.0015, 0.0, 0.0), math.radians(100.0))
    rot = look_at_rotation(c, centre_m, 4.0)
    geom = FisheyeCamera(intr, rot, c, IMAGE_SIZE_PX, ImageCircle(630.0, 478.0, 526.0), max_range_m=150.0)
    return TwinCamera(cam_id, geom, "plausible", pole)


def _calibration_path(site_yaml: Path, cam_id: str) -> Path | None:
    site = load_site(site_yaml)
    cfg = site.camera(cam_id)
    if cfg.calibration is not None:
        return site.resolve(cfg.calibration)
    p = calibration_dir(site_yaml) / f"{cam_id}.json"
    return p if p.is_file() else None


def load_rig(site_yaml: Path, centre_m: np.ndarray, camera_ids: list[str] | None = None,
             calibration: str = "auto") -> dict[str, TwinCamera]:  # fmt: skip
    """The site's cameras (all, or ``camera_ids``); ``calibration``: "auto" or "plausible"."""
    site = load_site(site_yaml)
    known = [c.id for c in site.cameras]
    ids = camera_ids or known
    for cid in ids:
        if cid not in known:
            raise UnknownCamera(f"site {site.id!r} has no camera {cid!r} (has {known})")
    if calibration not in ("auto", "plausible"):
        raise ValueError(f"calibration must be 'auto' or 'plausible', got {calibration!r}")
    rig = {}
    for cid in ids:
        path = _calibration_path(site_yaml, cid) if calibration == "auto" else None
        if path is None:
            rig[cid] = plausible_camera(cid, centre_m)
            continue
        geom = load_calibration(path).camera()
        geom = replace(geom, max_range_m=max(geom.max_range_m, 150.0))
        c = geom.centre_enu_m
        away = np.array([c[0] - centre_m[0], c[1] - centre_m[1]])
        away /= max(np.linalg.norm(away), 1e-9)
        pole = np.array([c[0] + 2.5 * away[0], c[1] + 2.5 * away[1], 0.0])
        rig[cid] = TwinCamera(cid, geom, f"calibration:{path.name}", pole)
    return rig


@dataclass(frozen=True)
class DriftModel:
    """Pole deformation as a camera rotation (radians) at a given instant; seeded per camera.

    ``sway_rad``: amplitude of the daily thermal sway (about 3 px at f = 336 px/rad for 0.009);
    ``creep_rad_per_day``: slow creep rate (0.00055 rad/day moves a ground point 30 m from an 11 m high
    camera by about 3 m in 60 days). Directions are drawn from the seed and the camera id.
    """

    seed: int
    sway_rad: float = 0.009
    creep_rad_per_day: float = 0.00055
    scale: float = 1.0  # 0 disables drift

    def rotation(self, cam_id: str, when_utc: datetime, utc_offset_h: float = -4.0) -> np.ndarray:
        rng = np.random.default_rng([self.seed, sum(map(ord, cam_id)) + 7])
        sway_axis = rng.normal(size=3) * np.array([1.0, 1.0, 0.3])
        creep_axis = rng.normal(size=3) * np.array([1.0, 1.0, 0.2])
        sway_axis /= np.linalg.norm(sway_axis)
        creep_axis /= np.linalg.norm(creep_axis)
        days = (when_utc - CALIBRATION_UTC).total_seconds() / 86400.0
        local_h = (when_utc.hour + when_utc.minute / 60 + utc_offset_h) % 24
        # Zero at 10 am (the calibration hour), largest in the late afternoon (the paper's 6 pm view).
        sway = self.sway_rad * (math.sin(2 * math.pi * (local_h - 10.0) / 24.0) + 0.0)
        creep = self.creep_rad_per_day * max(days, 0.0)
        return rodrigues(self.scale * (sway * sway_axis + creep * creep_axis))
