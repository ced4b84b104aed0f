"""A clip of the twin: site, map, cameras (with drift at the clip's time), light, and the recording.

``Scene.open`` gathers everything the renderer needs once; ``Scene.renderer(cam)`` gives the
per-camera frame renderer. Time of day and date can be overridden (datasets balance over them);
by default they come from the recording (its start time) so streams look like that afternoon.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from datetime import UTC, datetime, timedelta
from pathlib import Path

import numpy as np

from msight_shared.site import load_site
from msight_sim.basemap import Basemap, load_basemap
from msight_sim.cameras import DriftModel, TwinCamera, load_rig
from msight_sim.lighting import Lighting, lighting_for
from msight_sim.paths import default_basemap, default_map, twin_dir
from msight_sim.recording import Recording, load_recording
from msight_sim.render import Appearance, FrameRenderer, build_ground_view
from msight_sim.roadmap import RoadMap, load_map

DEFAULT_RECORDING = "traffic.npz"


def parse_utc(text: str) -> datetime:
    return datetime.strptime(text, "%Y-%m-%dT%H:%M:%SZ").replace(tzinfo=UTC)


@dataclass
class Scene:
    site_yaml: Path
    site_id: str
    lat_lon: tuple[float, float]
    roadmap: RoadMap
    basemap: Basemap
    rig: dict[str, TwinCamera]
    recording: Recording
    seed: int
    drift: DriftModel
    _renderers: dict[tuple, FrameRenderer] = field(default_factory=dict)

    @classmethod
    def open(cls, site_yaml: Path, seed: int, recording: Path | None = None, camera_ids: list[str] | None = None,
             calibration: str = "auto", drift_scale: float = 1.0) -> Scene:  # fmt: skip
        site = load_site(site_yaml)
        enu = site.enu
        rm = load_map(site.resolve(site.map) if site.map else default_map(site_yaml), enu)
        bm = load_basemap(default_basemap(site_yaml), enu)
        rig = load_rig(site_yaml, rm.centre_m, camera_ids, calibration)
        rec = load_recording(recording or twin_dir(site_yaml) / DEFAULT_RECORDING)
        return cls(site_yaml, site.id, (site.origin.lat_deg, site.origin.lon_deg), rm, bm, rig, rec, seed,
                   DriftModel(seed, scale=drift_scale))  # fmt: skip

    def clock(self, t_s: float, when_utc: datetime | None = None) -> datetime:
        start = when_utc or parse_utc(self.recording.start_utc)
        return start + timedelta(seconds=t_s)

    def lighting(self, when_utc: datetime, variant: int = 0) -> Lighting:
        return lighting_for(when_utc, *self.lat_lon, np.random.default_rng([self.seed, 3, variant]))

    def renderer(self, cam_id: str, when_utc: datetime, variant: int = 0, drift_days_override: float | None = None) -> FrameRenderer:
        """The frame renderer of ``cam_id`` at ``when_utc`` (cached per camera, time and variant)."""
        key = (cam_id, when_utc, variant, drift_days_override)
        r = self._renderers.get(key)
        if r is None:
            cam = self.rig[cam_id]
            when = when_utc
            if drift_days_override is not None:
                from msight_sim.cameras import CALIBRATION_UTC

                local = when_utc.replace(year=CALIBRATION_UTC.year, month=CALIBRATION_UTC.month, day=CALIBRATION_UTC.day)
                when = local + timedelta(days=drift_days_override)
            geom = cam.drifted(self.drift.rotation(cam_id, when))
            view = build_ground_view(geom, self.basemap)
            poles = [c.pole_enu_m for c in self.rig.values()]
            r = FrameRenderer(view, self.lighting(when_utc, variant), Appearance(self.seed + 17 * variant), poles)
            if len(self._renderers) > 8:
                self._renderers.clear()
            self._renderers[key] = r
        return r
