"""Landmark calibration on synthetic cameras with known truth."""

from __future__ import annotations

import numpy as np
import pytest

from msight_edge_perception.geometry.calibrate import VARIANT_BY_NAME, calibrate
from msight_edge_perception.geometry.synthetic import synthetic_camera, synthetic_landmarks

FAST = (VARIANT_BY_NAME["f"], VARIANT_BY_NAME["f+c+k1+k2"])


def _world_error(truth, fitted, radius_m: float = 35.0) -> float:
    g = truth.centre_enu_m[:2] + np.random.default_rng(9).uniform(-radius_m, radius_m, (2000, 2))
    uv, ok = truth.project_enu(g)
    e, v = fitted.pixels_to_enu(uv[ok])
    return float(np.sqrt(np.nanmean(np.sum((e[v] - g[ok][v]) ** 2, axis=1))))


@pytest.mark.parametrize(
    "cam_kwargs",
    [
        {},
        {"yaw_deg": -120.0, "tilt_rvec": (-0.1, 0.05, 0.0), "centre_enu_m": (-30.0, 20.0, 9.0)},
        {"k": (0.0, 0.0, 0.0, 0.0), "f_px": 350.0, "principal_px": (640.0, 480.0)},
    ],
)
def test_recovers_a_camera_from_clean_landmarks(cam_kwargs):
    truth = synthetic_camera(**cam_kwargs)
    px, enu, _ = synthetic_landmarks(truth, n=28, pixel_noise_px=0.05, map_noise_m=0.005, max_dist_m=55.0, seed=1)
    res = calibrate(px, enu, truth.circle, truth.image_size_px, variants=(VARIANT_BY_NAME["f+c+k1+k2"],), weightings=("equal",))
    assert res.chosen.rmse_m < 0.05
    assert _world_error(truth, res.camera) < 0.06
    assert np.linalg.norm(res.camera.centre_enu_m[:2] - truth.centre_enu_m[:2]) < 0.3


def test_noisy_landmarks_loo_matches_the_noise_and_model_choice_is_by_loo():
    truth = synthetic_camera()
    px, enu, _ = synthetic_landmarks(truth, n=24, pixel_noise_px=0.7, map_noise_m=0.2, seed=2)
    res = calibrate(px, enu, truth.circle, truth.image_size_px, variants=FAST)
    e, _ = truth.pixels_to_enu(px)
    truth_rmse = float(np.sqrt(np.mean(np.sum((e - enu) ** 2, axis=1))))  # the noise itself, in metres
    assert min(f.rmse_m for f in res.fits if f.weighting == "equal") <= truth_rmse * 1.05
    assert truth_rmse * 0.8 < res.chosen.loo_rmse_m < truth_rmse * 1.6
    assert res.chosen.loo_rmse_m >= res.chosen.rmse_m
    best = min(f.loo_rmse_m for f in res.fits)
    assert res.chosen.loo_rmse_m <= best * 1.03 + 1e-12
    assert _world_error(truth, res.camera) < 0.4
    assert res.outliers == []


def test_planted_outlier_is_flagged_and_down_weighted():
    truth = synthetic_camera()
    px, enu, _ = synthetic_landmarks(truth, n=24, pixel_noise_px=0.5, map_noise_m=0.15, seed=3)
    enu = enu.copy()
    enu[5] += (4.0, -3.0)  # a landmark 5 m off on the basemap
    res = calibrate(px, enu, truth.circle, truth.image_size_px, variants=FAST, weightings=("equal",))
    assert res.outliers == [5]
    assert res.chosen.weight[5] < 0.5
    assert _world_error(truth, res.camera) < 0.4


def test_camera_pose_is_physical():
    truth = synthetic_camera()
    px, enu, _ = synthetic_landmarks(truth, n=20, seed=4)
    res = calibrate(px, enu, truth.circle, truth.image_size_px, variants=(VARIANT_BY_NAME["f"],), weightings=("equal",))
    assert 5.0 < res.camera.height_m < 20.0
    optical_axis_world = res.camera.rotation[2]
    assert optical_axis_world[2] < -0.9  # looking down


def test_confidence_weighting_is_tried_only_when_given():
    truth = synthetic_camera()
    px, enu, _ = synthetic_landmarks(truth, n=16, seed=5)
    plain = calibrate(px, enu, truth.circle, truth.image_size_px, variants=(VARIANT_BY_NAME["f"],))
    assert {f.weighting for f in plain.fits} == {"equal", "expected"}
    conf = ("good",) * 8 + ("poor",) * 8
    rated = calibrate(px, enu, truth.circle, truth.image_size_px, variants=(VARIANT_BY_NAME["f"],), confidence=conf)
    fit = next(f for f in rated.fits if f.weighting == "confidence")
    ref = next(f for f in rated.fits if f.weighting == "expected")
    assert np.allclose(fit.problem.sigma_m / ref.problem.sigma_m, [1.0] * 8 + [2.5] * 8)
