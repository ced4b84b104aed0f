"""A site folder that runs the service on a rendered twin clip: calibration files of the twin's rig,
standard images at the calibration instant, and folder sources on the clip's camera folders.

Used by the phase-1 benchmark and the service's integration tests, so they exercise the real
service (folder sources, calibration files, alignment) on frames with known geometry.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml

from msight_shared.camera import CalibrationModel
from msight_shared.site import load_site


def render_clip(site_yaml: Path, out: Path, seed: int, seconds: float, start_s: float = 100.0, fps: float = 5.0,
                cameras: list[str] | None = None, calibration: str = "plausible") -> dict:  # fmt: skip
    """``msight sim render`` into ``out`` (frames named by capture time, truth beside them)."""
    from msight_sim.streams import RenderRequest
    from msight_sim.streams import render_clip as sim_render

    return sim_render(RenderRequest(site_yaml=site_yaml, seed=seed, seconds=seconds, out=out, start_s=start_s, fps=fps,
                                    cameras=cameras, calibration=calibration, overwrite=True))  # fmt: skip


def write_twin_site(site_yaml: Path, clip_dir: Path, out_dir: Path, seed: int, calibration: str = "plausible",
                    cameras: list[str] | None = None, fps: float = 5.0, loop: bool = True) -> Path:  # fmt: skip
    """Write ``out_dir/site.yaml`` (+ calibration/, standard/) for the clip in ``clip_dir``; returns its path."""
    import cv2

    from msight_sim.cameras import CALIBRATION_UTC
    from msight_sim.scene import Scene

    site = load_site(site_yaml)
    ids = cameras or [c.id for c in site.cameras]
    scene = Scene.open(site_yaml, seed, camera_ids=ids, calibration=calibration)
    (out_dir / "calibration").mkdir(parents=True, exist_ok=True)
    (out_dir / "standard").mkdir(parents=True, exist_ok=True)
    entries = []
    for cam in site.cameras:
        if cam.id not in ids:
            continue
        geom = scene.rig[cam.id].geometry
        std = out_dir / "standard" / f"{cam.id}.jpg"
        r = scene.renderer(cam.id, CALIBRATION_UTC, drift_days_override=0.0)
        img, _ = r.render(scene.recording.state_at(0.0), np.random.default_rng([seed, 99]), truth=False)
        cv2.imwrite(str(std), img)
        model = CalibrationModel.from_camera(geom, camera_id=cam.id, site_id=site.id, origin_lat_deg=site.origin.lat_deg,
                                             origin_lon_deg=site.origin.lon_deg, origin_h_m=site.origin.h_m,
                                             reference_image=str(std))  # fmt: skip
        (out_dir / "calibration" / f"{cam.id}.json").write_text(model.to_json(), encoding="utf-8")
        # The twin's drift is a turn of the camera about its centre: the exact ray model aligns it.
        (out_dir / "calibration" / f"{cam.id}.alignment.yaml").write_text("motion: rotation\n", encoding="utf-8")
        entries.append({"id": cam.id, "calibration": f"calibration/{cam.id}.json", "standard_image": f"standard/{cam.id}.jpg",
                        "source": {"kind": "folder", "uri": str((clip_dir / cam.id).resolve()), "fps": fps, "loop": loop},
                        "roi_enu_m": [list(p) for p in cam.roi_enu_m]})  # fmt: skip
    doc = {"schema_version": 1, "id": site.id, "name": f"{site.name} (twin clip, seed {seed})",
           "origin": {"lat_deg": site.origin.lat_deg, "lon_deg": site.origin.lon_deg, "h_m": site.origin.h_m},
           "evaluation_radius_m": site.evaluation_radius_m, "cameras": entries,
           "exclusion_zones": [z.model_dump(mode="json") for z in site.exclusion_zones]}  # fmt: skip
    path = out_dir / "site.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False), encoding="utf-8")
    return path
