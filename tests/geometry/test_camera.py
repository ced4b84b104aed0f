"""msight_shared.camera: lens model against OpenCV, round trips, rim guard, calibration file."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from pydantic import ValidationError

from msight_edge_perception.geometry.synthetic import synthetic_camera
from msight_shared.camera import (
    CalibrationModel,
    FisheyeCamera,
    ImageCircle,
    KannalaBrandt,
    nadir_rotation,
    rodrigues,
    rotation_to_rvec,
)
from msight_shared.config_errors import ConfigError

LENSES = [
    (0.0, 0.0, 0.0, 0.0),
    (0.02, -0.012, 0.0, 0.0),
    (-0.03, 0.004, -0.001, 0.0002),
]


def _rays(theta_max_rad: float, n: int = 2000, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    th = rng.uniform(0.0, theta_max_rad, n)
    ph = rng.uniform(0.0, 2 * math.pi, n)
    return np.column_stack([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th)]), th


@pytest.mark.parametrize("k", LENSES)
def test_projection_matches_opencv_fisheye(k):
    intr = KannalaBrandt(340.0, 336.0, 640.0, 478.0, k)
    rays, _ = _rays(math.radians(88.0))  # cv2 uses atan(r/z): only valid in front of the lens
    uv, _ = intr.project_camera(rays)
    ref, _ = cv2.fisheye.projectPoints(rays[:, None, :], np.zeros(3), np.zeros(3), intr.matrix, np.array(k))
    assert np.abs(uv - ref[:, 0]).max() < 1e-9


@pytest.mark.parametrize("k", LENSES)
def test_pixel_ray_round_trip_up_to_the_trusted_angle(k):
    intr = KannalaBrandt(340.0, 336.0, 640.0, 478.0, k, math.radians(100.0))
    rays, th = _rays(intr.theta_limit_rad * 0.999)
    uv, _ = intr.project_camera(rays)
    back, theta, valid = intr.pixels_to_rays(uv)
    assert valid.all()
    assert np.abs(back - rays).max() < 1e-9
    assert np.abs(theta - th).max() < 1e-9


def test_non_monotone_lens_is_cut_where_it_turns():
    intr = KannalaBrandt(300.0, 300.0, 640.0, 480.0, (-0.2, 0.0, 0.0, 0.0), math.radians(110.0))
    # theta_d' = 1 - 0.6 theta^2 -> 0 at theta = 1.29 rad
    assert intr.theta_limit_rad == pytest.approx(math.sqrt(1 / 0.6), abs=2e-3)
    td_max = float(intr.distort_theta(np.array([intr.theta_limit_rad]))[0])
    _, _, valid = intr.pixels_to_rays(np.array([[640.0 + 300.0 * td_max * 1.01, 480.0]]))
    assert not valid[0]


def test_opencv_inverse_fails_near_the_rim_where_ours_holds():
    """The field-notes pitfall: cv2.fisheye.undistortPoints is wrong past theta_d ~ pi/2."""
    intr = KannalaBrandt(330.0, 330.0, 640.0, 480.0, (0.0, 0.0, 0.0, 0.0), math.radians(100.0))
    th = np.radians([95.0])
    uv = np.array([[640.0 + 330.0 * th[0], 480.0]])
    _, theta, valid = intr.pixels_to_rays(uv)
    assert valid[0] and theta[0] == pytest.approx(th[0], abs=1e-9)
    und = cv2.fisheye.undistortPoints(uv[None], intr.matrix, np.zeros(4))[0, 0]
    theta_cv = math.atan(math.hypot(*und))  # the pinhole point cannot represent > 90 degrees
    assert abs(theta_cv - th[0]) > 0.05


def test_ground_round_trip_and_guards():
    cam = synthetic_camera()
    rng = np.random.default_rng(1)
    g = cam.centre_enu_m[:2] + rng.uniform(-60, 60, (3000, 2))
    uv, ok = cam.project_enu(g)
    back, valid = cam.pixels_to_enu(uv[ok])
    assert ok.sum() > 2000 and valid.all()
    assert np.abs(back - g[ok]).max() < 1e-6
    # outside the image circle, and a ray above the horizon: invalid, NaN
    far_rim = np.array([[cam.circle.cx_px + cam.circle.radius_px + 5.0, cam.circle.cy_px]])
    e, v = cam.pixels_to_enu(far_rim)
    assert not v[0] and np.isnan(e).all()
    horizon = cam.project_enu(np.array([[cam.centre_enu_m[0] + 1e4, cam.centre_enu_m[1], cam.centre_enu_m[2] + 10.0]]))[0]
    assert not cam.pixels_to_enu(horizon)[1][0]


def test_homography_matches_pose_within_ninety_degrees():
    cam = synthetic_camera()
    g = cam.centre_enu_m[:2] + np.random.default_rng(2).uniform(-25, 25, (200, 2))
    uv, _ = cam.project_enu(g)
    rays, _, _ = cam.intrinsics.pixels_to_rays(uv)
    und = (cam.intrinsics.matrix @ (rays / rays[:, 2:3]).T).T
    h = cam.homography_undistorted_to_enu()
    w = (h @ und.T).T
    assert np.abs(w[:, :2] / w[:, 2:3] - g).max() < 1e-6


@pytest.mark.parametrize("rvec", [(0.0, 0.0, 0.0), (0.3, -0.2, 0.1), (0.0, 0.0, math.pi - 1e-9), (math.pi, 0.0, 0.0)])
def test_rotation_vector_round_trip(rvec):
    r = rodrigues(rvec)
    assert np.allclose(rodrigues(rotation_to_rvec(r)), r, atol=1e-7)
    assert np.allclose(r, cv2.Rodrigues(np.array(rvec, float))[0], atol=1e-12)


def test_calibration_file_round_trip(tmp_path):
    cam = synthetic_camera()
    model = CalibrationModel.from_camera(cam, camera_id="NE", site_id="syn", origin_lat_deg=42.0, origin_lon_deg=-83.0, reference_image="standard/x.jpg")
    path = tmp_path / "NE.json"
    path.write_text(model.to_json())
    from msight_shared.camera import load_calibration

    back = load_calibration(path).camera()
    g = cam.centre_enu_m[:2] + np.random.default_rng(3).uniform(-40, 40, (100, 2))
    uv, ok = cam.project_enu(g)
    assert np.abs(back.pixels_to_enu(uv[ok])[0] - g[ok]).max() < 1e-6


@pytest.mark.parametrize(
    "edit, field",
    [
        (lambda d: d.update(K=[[300, 0, 640], [0, 300, 480], [0, 1, 1]]), "K"),
        (lambda d: d.update(theta_max_deg=200), "theta_max_deg"),
        (lambda d: d.update(D=[0.0, 0.0]), "D"),
        (lambda d: d.update(colour="red"), "colour"),
    ],
)
def test_bad_calibration_file_names_the_field(tmp_path, edit, field):
    cam = synthetic_camera()
    data = CalibrationModel.from_camera(cam, camera_id="NE", site_id="syn", origin_lat_deg=42.0, origin_lon_deg=-83.0, reference_image="x").model_dump(mode="json")
    edit(data)
    path = tmp_path / "bad.json"
    import json

    path.write_text(json.dumps(data))
    from msight_shared.camera import load_calibration

    with pytest.raises(ConfigError) as info:
        load_calibration(path)
    assert field in str(info.value)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"centre_enu_m": np.array([0.0, 0.0, -1.0])}, "above the ground"),
        ({"rotation": np.diag([1.0, 1.0, -1.0])}, "rotation"),
        ({"centre_enu_m": np.array([0.0, np.nan, 10.0])}, "finite"),
    ],
)
def test_bad_camera_is_refused(kwargs, message):
    base = {"intrinsics": KannalaBrandt(300, 300, 640, 480), "rotation": nadir_rotation(0.0), "centre_enu_m": np.array([0.0, 0.0, 10.0]), "image_size_px": (1280, 960), "circle": ImageCircle(640, 480, 540)}
    base.update(kwargs)
    with pytest.raises(ValueError, match=message):
        FisheyeCamera(**base)


@pytest.mark.parametrize("shape", [(5, 3), (5,), (2, 2, 2)])
def test_pixels_with_a_wrong_shape_are_refused(shape):
    with pytest.raises(ValueError, match="expected shape"):
        synthetic_camera().pixels_to_enu(np.zeros(shape))


def test_model_rejects_non_camera_matrix():
    with pytest.raises(ValidationError):
        CalibrationModel.model_validate({"camera_id": "x"})
