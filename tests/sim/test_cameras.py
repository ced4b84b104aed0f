"""The camera interface: plausible stand-ins, the real calibration swapped in by file, drift."""

from __future__ import annotations

import math
from datetime import UTC, datetime, timedelta
from pathlib import Path

import numpy as np
import pytest
import yaml

from msight_shared.camera import CalibrationModel
from msight_sim.cameras import CALIBRATION_UTC, DriftModel, UnknownCamera, load_rig, plausible_camera


def test_plausible_cameras_see_the_roundabout(roadmap):
    for cid in ("NE", "NW", "SE", "SW"):
        cam = plausible_camera(cid, roadmap.centre_m).geometry
        uv, ok = cam.project_enu([[*roadmap.centre_m, 0.0]])
        assert ok[0] and cam.image_size_px == (1280, 960)
        assert 10 < cam.height_m < 12.5


def test_calibration_file_is_used_when_present(tmp_path, site_yaml, roadmap):
    # A copy of the site without its per-camera files: only the SE calibration below exists.
    doc = yaml.safe_load(Path(site_yaml).read_text())
    for cam in doc["cameras"]:
        for key in ("calibration", "landmarks", "standard_image"):
            cam.pop(key, None)
    (tmp_path / "site.yaml").write_text(yaml.safe_dump(doc))
    (tmp_path / "calibration").mkdir()
    stand_in = plausible_camera("SE", roadmap.centre_m).geometry
    cal = CalibrationModel.from_camera(stand_in, camera_id="SE", site_id="state-ellsworth", origin_lat_deg=42.22941,
                                       origin_lon_deg=-83.73897, reference_image="x.jpg")  # fmt: skip
    (tmp_path / "calibration" / "SE.json").write_text(cal.to_json())
    rig = load_rig(tmp_path / "site.yaml", roadmap.centre_m, ["SE", "NE"])
    assert rig["SE"].source == "calibration:SE.json" and rig["NE"].source == "plausible"
    p = [[roadmap.centre_m[0] + 5, roadmap.centre_m[1] - 3, 0.0]]
    assert np.allclose(rig["SE"].geometry.project_enu(p)[0], stand_in.project_enu(p)[0], atol=1e-6)
    forced = load_rig(tmp_path / "site.yaml", roadmap.centre_m, ["SE"], calibration="plausible")
    assert forced["SE"].source == "plausible"


def test_unknown_camera_is_refused(site_yaml, roadmap):
    with pytest.raises(UnknownCamera, match="no camera 'XX'"):
        load_rig(site_yaml, roadmap.centre_m, ["XX"])


def _ground_shift_m(cam, rot, centre) -> float:  # noqa: ANN001
    """How far a ground point near the roundabout appears to move after the camera rotated by ``rot``."""
    from dataclasses import replace

    p = np.array([[centre[0], centre[1], 0.0]])
    uv, _ = cam.project_enu(p)
    back, ok = replace(cam, rotation=rot @ cam.rotation).pixels_to_enu(uv)
    return float(np.hypot(*(back[0] - p[0, :2])))


@pytest.mark.parametrize(("days", "lo_m", "hi_m"), [(0, 0.0, 0.05), (30, 0.8, 3.0), (60, 2.0, 5.0)])
def test_creep_reaches_about_3m_after_two_months(roadmap, days, lo_m, hi_m):
    cam = plausible_camera("SW", roadmap.centre_m).geometry
    drift = DriftModel(seed=3)
    when = CALIBRATION_UTC + timedelta(days=days)  # same hour: no daily sway
    assert lo_m <= _ground_shift_m(cam, drift.rotation("SW", when), roadmap.centre_m) <= hi_m


def test_daily_sway_is_a_few_pixels():
    drift = DriftModel(seed=3)
    base = CALIBRATION_UTC
    afternoon = datetime(2022, 6, 23, 22, 0, tzinfo=UTC)  # 6 pm EDT
    rot = drift.rotation("NE", afternoon) @ drift.rotation("NE", base).T
    angle = math.acos(min(1.0, (np.trace(rot) - 1) / 2))
    assert 1.0 <= angle * 322 <= 6.0  # pixels near the image centre
