"""msight_shared.camera.load_calibration: a file is refused at load, naming the field, or it gives a camera."""

from pathlib import Path

import pytest

from msight_shared.camera import load_calibration
from msight_shared.config_errors import ConfigError

REPO = Path(__file__).resolve().parents[2]
REAL = REPO / "sites" / "state-ellsworth" / "calibration" / "NE.json"


def test_repository_calibration_gives_a_camera():
    cam = load_calibration(REAL).camera()
    assert cam.image_size_px == (1280, 960) and cam.height_m > 0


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
