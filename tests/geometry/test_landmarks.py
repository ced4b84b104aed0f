"""Bad landmark files get a clear error that names the landmark."""

from __future__ import annotations

import shutil

import pytest
import yaml

from msight_edge_perception.geometry.synthetic import synthetic_georef
from msight_edge_perception.geometry.workflow import CameraFiles, load_camera_landmarks
from msight_shared.config_errors import ConfigError
from msight_shared.site import load_site


def _copy_site(syn_site, tmp_path):
    site_yaml, data, _ = syn_site
    dst = tmp_path / "site"
    shutil.copytree(site_yaml.parent, dst)
    return dst / "site.yaml", data


def _edit(path, fn):
    d = yaml.safe_load(path.read_text())
    fn(d)
    path.write_text(yaml.safe_dump(d, sort_keys=False))


def _collinear(d):
    georef = synthetic_georef()
    for i, e in enumerate(d["landmarks"]):
        e["basemap_px"] = [400.0 + 0.01 * i, 300.0 + 10.0 * i]
        lat, lon = georef.pixel_to_wgs84(e["basemap_px"])
        e["lat"], e["lon"] = float(lat), float(lon)


@pytest.mark.parametrize(
    "edit, expect",
    [
        (lambda d: d.update(landmarks=d["landmarks"][:5]), "at least 6"),
        (lambda d: d["landmarks"][3].update(pixel=[5.0, 5.0]), "NE04"),
        (lambda d: d["landmarks"][2].update(basemap_px=[900.0, 10.0]), "NE03"),
        (lambda d: d["landmarks"][7].update(lat=d["landmarks"][7]["lat"] + 1e-4), "NE08"),
        (lambda d: d["landmarks"][1].update(id="NE01"), "repeated"),
        (_collinear, "collinear"),
        (lambda d: d.update(camera="SW"), "camera"),
    ],
)
def test_bad_landmarks_are_refused_naming_the_landmark(syn_site, tmp_path, edit, expect):
    site_yaml, data = _copy_site(syn_site, tmp_path)
    lm = site_yaml.parent / "landmarks" / "NE.yaml"
    _edit(lm, edit)
    site = load_site(site_yaml)
    with pytest.raises(ConfigError) as info:
        load_camera_landmarks(site, CameraFiles.of(site, "NE", data))
    assert expect in str(info.value)
    assert "NE.yaml" in str(info.value)


def test_good_landmarks_load(syn_site):
    site_yaml, data, _ = syn_site
    site = load_site(site_yaml)
    lms, circle, ref = load_camera_landmarks(site, CameraFiles.of(site, "NE", data))
    assert len(lms) == 20 and lms.pixel.shape == (20, 2) and ref.shape == (960, 1280, 3)
    ids, px, enu = lms.later("later")
    assert len(ids) == 10 and px.shape == enu.shape == (10, 2)
    assert abs(circle.radius_px - 540.0) < 3.0
