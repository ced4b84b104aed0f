"""msight_shared.camera.load_calibration: a file is refused at load, naming the field, or it gives a camera."""

import json
from pathlib import Path

import pytest

from msight_shared.camera import load_calibration
from msight_shared.config_errors import ConfigError

REPO = Path(__file__).resolve().parents[2]
REAL = REPO / "sites" / "state-ellsworth" / "calibration" / "NE.json"
NAN = float("nan")


def _write(tmp_path: Path, edit) -> Path:
    data = json.loads(REAL.read_text())
    edit(data)
    path = tmp_path / "NE.json"
    path.write_text(json.dumps(data))  # json writes NaN as the literal the parser accepts
    return path


def _set(key, value):
    return lambda d: d.update({key: value})


def _set_k(row, col, value):
    return lambda d: d["K"][row].__setitem__(col, value)


def test_repository_calibration_gives_a_camera():
    cam = load_calibration(REAL).camera()
    assert cam.image_size_px == (1280, 960) and cam.height_m > 0


@pytest.mark.parametrize(
    "edit, field, problem",
    [
        (_set("camera_centre_enu_m", [0.0, 0.0, -5.0]), "camera_centre_enu_m", "above the ground"),
        (_set("camera_centre_enu_m", [0.0, 0.0, 0.0]), "camera_centre_enu_m", "above the ground"),
        (_set("camera_centre_enu_m", [NAN, 0.0, 10.0]), "camera_centre_enu_m[0]", "finite"),
        (_set("rvec_world_to_camera", [NAN, 0.0, 0.0]), "rvec_world_to_camera[0]", "finite"),
        (_set_k(0, 2, NAN), "K[0][2]", "finite"),
        (_set_k(1, 1, NAN), "K[1][1]", "finite"),
        (_set_k(0, 0, -276.0), "K", "fx, fy > 0"),
        (_set_k(0, 2, 5000.0), "K", "principal point"),
        (_set("image_circle_px", [NAN, 0.0, 0.0]), "image_circle_px[0]", "finite"),
        (_set("image_circle_px", [640.0, 480.0, 0.0]), "image_circle_px", "radius"),
        (_set("image_circle_px", [-10.0, 480.0, 500.0]), "image_circle_px", "inside the image"),
        (_set("image_size_px", [0, 0]), "image_size_px[0]", "greater than 0"),
        (_set("image_size_px", [-1280, -960]), "image_size_px[0]", "greater than 0"),
        (_set("H_undistorted_to_enu", [[NAN, 0, 0], [0, 1, 0], [0, 0, 1]]), "H_undistorted_to_enu[0][0]", "finite"),
    ],
)
def test_values_the_camera_cannot_use_are_refused_at_load(tmp_path, edit, field, problem):
    path = _write(tmp_path, edit)
    with pytest.raises(ConfigError) as info:
        load_calibration(path)
    assert info.value.field == field and str(path) in str(info.value)
    assert problem in info.value.problem


def test_a_folder_is_refused_as_unreadable(tmp_path):
    with pytest.raises(ConfigError) as info:
        load_calibration(tmp_path)
    assert info.value.field == "<file>" and "cannot read" in info.value.problem


def test_a_file_that_is_not_utf8_is_refused(tmp_path):
    path = tmp_path / "NE.json"
    path.write_bytes(b"\xff\xfe{garbage")
    with pytest.raises(ConfigError) as info:
        load_calibration(path)
    assert info.value.field == "<file>" and "UTF-8" in info.value.problem
