"""Localization: covariance model against Monte Carlo, guards, shapes, alignment, WGS84."""

from __future__ import annotations

import numpy as np
import pytest

from msight_edge_perception.geometry.localize import CameraLocalizer, LocalizedPoints, PositionNoise
from msight_edge_perception.geometry.synthetic import synthetic_camera
from msight_shared.geodesy import EnuFrame


@pytest.mark.parametrize("dist_m", [5.0, 15.0, 30.0, 50.0])
def test_covariance_matches_monte_carlo(dist_m):
    cam = synthetic_camera()
    loc = CameraLocalizer(cam, PositionNoise(sigma_px=1.5, sigma_floor_m=0.0))
    g = cam.centre_enu_m[:2] + dist_m * np.array([np.cos(0.7), np.sin(0.7)])
    uv, ok = cam.project_enu(g[None])
    assert ok[0]
    rng = np.random.default_rng(0)
    samples = uv + rng.normal(0.0, 1.5, (20000, 2))
    e, v = cam.pixels_to_enu(samples)
    mc = np.cov(e[v].T)
    model = loc.pixels_to_enu(uv).cov_enu_m2[0]
    for got, want in [(model[0], mc[0, 0]), (model[2], mc[1, 1])]:
        assert got == pytest.approx(want, rel=0.2)
    # same principal direction
    w_mc, v_mc = np.linalg.eigh(mc)
    w_m, v_m = np.linalg.eigh(np.array([[model[0], model[1]], [model[1], model[2]]]))
    assert abs(abs(v_mc[:, 1] @ v_m[:, 1]) - 1.0) < 0.05


def test_covariance_grows_with_distance_and_has_a_floor():
    cam = synthetic_camera()
    loc = CameraLocalizer(cam, PositionNoise(sigma_px=2.0, sigma_floor_m=0.25))
    d = np.linspace(2.0, 60.0, 30)
    g = cam.centre_enu_m[:2] + d[:, None] * np.array([[np.cos(-2.0), np.sin(-2.0)]])
    uv, ok = cam.project_enu(g)
    pts = loc.pixels_to_enu(uv[ok])
    trace = pts.cov_enu_m2[:, 0] + pts.cov_enu_m2[:, 2]
    assert np.all(np.diff(trace) > 0)
    assert trace[0] >= 2 * 0.25**2
    assert np.all(pts.cov_enu_m2[:, 1] ** 2 <= pts.cov_enu_m2[:, 0] * pts.cov_enu_m2[:, 2] + 1e-12)


def test_invalid_points_are_nan_and_flagged():
    cam = synthetic_camera()
    loc = CameraLocalizer(cam)
    uv = np.array([[cam.circle.cx_px, cam.circle.cy_px], [2.0, 2.0], [cam.circle.cx_px + cam.circle.radius_px - 1.0, cam.circle.cy_px]])
    enu, cov, valid = loc.pixels_to_enu(uv)
    assert valid.tolist() == [True, False, False]
    assert np.isnan(enu[1:]).all() and np.isnan(cov[1:]).all() and np.isfinite(cov[0]).all()


def test_alignment_is_applied_to_the_points():
    cam = synthetic_camera()
    loc = CameraLocalizer(cam)
    uv = np.array([[600.0, 500.0], [800.0, 300.0]])
    t = np.eye(3)
    t[:2, 2] = (7.0, -3.0)
    shifted = loc.pixels_to_enu(uv, t).enu_m
    direct = loc.pixels_to_enu(uv + (7.0, -3.0)).enu_m
    assert np.allclose(shifted, direct)


def test_wgs84_round_trip_and_empty_input():
    enu = EnuFrame(42.2294, -83.739)
    loc = CameraLocalizer(synthetic_camera(), enu=enu)
    pts = loc.pixels_to_enu(np.array([[640.0, 480.0]]))
    lat, lon = loc.enu_to_wgs84(pts.enu_m)
    assert np.allclose(enu.to_enu(lat, lon, 0.0)[:, :2], pts.enu_m, atol=1e-6)
    empty = loc.pixels_to_enu(np.zeros((0, 2)))
    assert len(empty) == 0 and empty.cov_enu_m2.shape == (0, 3)
    with pytest.raises(ValueError, match="no site ENU frame"):
        CameraLocalizer(synthetic_camera()).enu_to_wgs84(pts.enu_m)


@pytest.mark.parametrize(
    "enu, cov, valid",
    [((3, 2), (3, 2), (3,)), ((3, 2), (3, 3), (2,)), ((3, 3), (3, 3), (3,))],
)
def test_localized_points_check_shapes(enu, cov, valid):
    with pytest.raises(ValueError, match="LocalizedPoints"):
        LocalizedPoints(np.zeros(enu), np.zeros(cov), np.zeros(valid, dtype=bool))
