"""Boxes on a camera's own pole / lamp head (geometry/clutter.py)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from msight_edge_perception.geometry.align import Alignment
from msight_edge_perception.geometry.clutter import CameraClutter, boxes_in_standard, load_clutter

REPO = Path(__file__).resolve().parents[2]
LAMP = [[100, 100], [200, 100], [200, 160], [100, 160]]


def test_share_of_each_box_on_the_clutter():
    clutter = CameraClutter([LAMP], 0, (480, 640))
    boxes = np.array([
        [110, 110, 190, 150],  # on the lamp head
        [150, 100, 250, 160],  # half on it
        [300, 300, 340, 330],  # elsewhere
        [120, 120, 120, 140],  # no area
        [-50, 90, 150, 170],   # partly outside the image: the part inside counts
    ], dtype=float)  # fmt: skip
    share = clutter.share(boxes)
    assert share[0] == pytest.approx(1.0)
    assert share[1] == pytest.approx(0.5, abs=0.02)
    assert share[2] == 0.0 and share[3] == 0.0
    assert share[4] == pytest.approx(50 * 60 / (150 * 80), abs=0.02)  # of the 150 x 80 px inside the image


def test_dilation_grows_the_clutter():
    box = np.array([[201, 120, 215, 140]], dtype=float)  # just right of the lamp head
    assert CameraClutter([LAMP], 0, (480, 640)).share(box)[0] == 0.0
    assert CameraClutter([LAMP], 25, (480, 640)).share(box)[0] > 0.9


def test_boxes_are_compared_through_the_alignment():
    """A frame shifted 30 px right of the standard image: its boxes map back 30 px left."""
    shift = np.array([[1.0, 0.0, -30.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    boxes = np.array([[140.0, 110.0, 220.0, 150.0]])
    std = boxes_in_standard(boxes, Alignment(shift, "homography"), None)
    assert std == pytest.approx(np.array([[110.0, 110.0, 190.0, 150.0]]))
    clutter = CameraClutter([LAMP], 0, (480, 640))
    assert clutter.share(std)[0] == pytest.approx(1.0) and clutter.share(boxes)[0] < 0.8
    assert boxes_in_standard(boxes, None, None) is not None and (boxes_in_standard(boxes, None, None) == boxes).all()


def test_the_real_cameras_have_clutter_and_a_file_without_polygons_has_none(tmp_path):
    for cam in ("NE", "NW", "SE", "SW"):
        clutter = load_clutter(REPO / "sites" / "state-ellsworth" / "calibration" / f"{cam}.alignment.yaml", (960, 1280))
        assert clutter is not None and 0.005 < clutter.mask.mean() < 0.2, cam
    plain = tmp_path / "X.alignment.yaml"
    plain.write_text("motion: rotation\n")
    assert load_clutter(plain, (960, 1280)) is None
    assert load_clutter(tmp_path / "missing.yaml", (960, 1280)) is None
