"""Footprint IoU, the detection container, assignment, the batched Kalman step and the baselines."""

from __future__ import annotations

import numpy as np
import pytest
from filterpy.common import Q_discrete_white_noise

from msight_edge_perception.tracking import ConstantTurnRate, ConstantVelocity, GroundDetections, kalman
from msight_edge_perception.tracking.association import associate_distance, associate_iou
from msight_edge_perception.tracking.footprint import iou_matrix, paired_iou

SQUARE = (0.0, 0.0, 2.0, 2.0, 0.0)


@pytest.mark.parametrize(
    ("other", "iou"),
    [
        ((0.0, 0.0, 2.0, 2.0, 0.0), 1.0),
        ((1.0, 0.0, 2.0, 2.0, 0.0), 1 / 3),  # half overlap: 2 / (4 + 4 - 2)
        ((0.0, 0.0, 2.0, 2.0, 45.0), 8 * (np.sqrt(2) - 1) / (8 - 8 * (np.sqrt(2) - 1))),  # octagon
        ((3.0, 0.0, 2.0, 2.0, 0.0), 0.0),
        ((0.0, 0.0, 1.0, 1.0, 30.0), 0.25),  # inside: 1 / 4
        ((0.0, 0.0, 4.0, 1.0, 90.0), 2.0 / 6.0),  # 4 x 1 across a 2 x 2: overlap 2, union 4 + 4 - 2
    ],
)
def test_oriented_iou(other, iou):
    assert paired_iou(np.array([SQUARE]), np.array([other]))[0] == pytest.approx(iou, abs=1e-9)
    assert paired_iou(np.array([other]), np.array([SQUARE]))[0] == pytest.approx(iou, abs=1e-9)


def test_iou_matrix_unknown_yaw_takes_the_other_footprints():
    car_north = np.array([[0.0, 0.0, 4.6, 1.9, 0.0]])
    car_east_unknown = np.array([[0.0, 0.0, 4.6, 1.9, np.nan]])
    car_east = np.array([[0.0, 0.0, 4.6, 1.9, 90.0]])
    assert iou_matrix(car_east_unknown, car_north)[0, 0] == pytest.approx(1.0)
    assert iou_matrix(car_east, car_north)[0, 0] < 0.4
    assert iou_matrix(np.zeros((0, 5)), car_north).shape == (0, 1)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"xy_enu_m": np.zeros((2, 3))}, r"xy_enu_m: expected shape \(n, 2\)"),
        ({"xy_enu_m": [[np.nan, 0.0]]}, "finite"),
        ({"xy_enu_m": [[0.0, 0.0]], "score": 1.5}, "score"),
        ({"xy_enu_m": [[0.0, 0.0]], "class_id": 3}, "class_id"),
        ({"xy_enu_m": [[0.0, 0.0]], "length_m": -1.0}, "length_m"),
        ({"xy_enu_m": [[0.0, 0.0]], "yaw_deg": np.inf}, "yaw_deg"),
        ({"xy_enu_m": [[0.0, 0.0]], "score": [0.5, 0.5]}, r"score: expected shape \(1,\)"),
    ],
)
def test_detections_are_validated(kwargs, match):
    with pytest.raises(ValueError, match=match):
        GroundDetections.from_arrays(**kwargs)


def test_detections_container_ops():
    a = GroundDetections.from_arrays([[0.0, 0.0], [5.0, 5.0]], class_id=[0, 2], camera="NE")
    b = GroundDetections.from_arrays([[9.0, 9.0]], class_id=1, length_m=12.0, width_m=2.5, camera="SW")
    both = GroundDetections.concatenate([a, b, GroundDetections.empty()])
    assert len(both) == 3 and list(both.camera) == ["NE", "NE", "SW"]
    fp = both.footprints()
    assert fp[:, 2].tolist() == [4.6, 1.5, 12.0]  # class sizes where unknown
    assert np.isnan(fp[0, 4])
    sub = both.select(both.class_id > 0)
    assert len(sub) == 2 and sub.class_id.tolist() == [2, 1]
    assert len(GroundDetections.empty()) == 0


def test_assignment_gates():
    iou = np.array([[0.9, 0.0], [0.0, 0.04], [0.3, 0.2]])
    matches, u_det, u_trk = associate_iou(iou, 0.05)
    assert matches.tolist() == [[0, 0], [2, 1]]
    assert u_det.tolist() == [1] and u_trk.tolist() == []
    matches, u_det, u_trk = associate_distance(np.array([[1.0, 5.0], [6.0, 7.0]]), 4.0)
    assert matches.tolist() == [[0, 0]] and u_det.tolist() == [1] and u_trk.tolist() == [1]
    empty = associate_iou(np.zeros((0, 3)), 0.1)
    assert empty[0].shape == (0, 2) and empty[2].tolist() == [0, 1, 2]


def test_process_noise_is_filterpys_per_component():
    cfg = kalman.KalmanConfig()
    q = kalman.process_noise(0.4, cfg)
    ref = Q_discrete_white_noise(dim=2, dt=0.4, var=cfg.accel_std_mps2**2)
    # x and vx: indices 0 and 4 in the SORT ordering
    assert np.allclose(q[np.ix_([0, 4], [0, 4])], ref)
    assert q[0, 1] == 0.0 and q[0, 5] == 0.0


def test_batched_kalman_equals_filterpy_step_by_step():
    cfg = kalman.KalmanConfig()
    rng = np.random.default_rng(0)
    z0 = np.column_stack([rng.uniform(-30, 30, (4, 2)), np.full(4, 8.7), np.full(4, 2.4)])
    filters = [kalman.new_filter(z, cfg) for z in z0]
    x, p = kalman.initial_state(z0, cfg)
    for step in range(12):
        dt = 0.4 if step % 3 else 0.25
        for kf in filters:
            kalman.predict(kf, dt, cfg)
        x, p = kalman.batch_predict(x, p, dt, cfg)
        z = z0 + np.column_stack([step * rng.normal(1.0, 0.3, (4, 2)), rng.normal(0, 0.2, (4, 2))])
        for kf, zi in zip(filters, z, strict=True):
            kf.update(zi.reshape(4, 1))
        x, p = kalman.batch_update(x, p, z, cfg)
        for i, kf in enumerate(filters):
            assert np.allclose(kf.x[:, 0], x[i], atol=1e-9)
            assert np.allclose(kf.P, p[i], atol=1e-9)


@pytest.mark.parametrize("n_fit", [2, 3, 6])
def test_constant_velocity_is_exact_on_a_line(n_fit):
    t = np.arange(-5, 1) * 0.4
    past = np.stack([np.column_stack([3.0 + 10.0 * t, -2.0 + 5.0 * t])] * 2)
    mean, var = ConstantVelocity(n_fit=n_fit).predict(past)
    assert np.allclose(mean[0, :, 0], 3.0 + 10.0 * 0.4 * np.arange(1, 6))
    assert np.allclose(mean[0, :, 1], -2.0 + 5.0 * 0.4 * np.arange(1, 6))
    assert (np.diff(var[0, :, 0]) > 0).all()  # uncertainty grows with the horizon


@pytest.mark.parametrize(("radius", "speed", "sign"), [(16.0, 6.0, 1), (20.0, 8.0, -1), (30.0, 12.0, 1)])
def test_constant_turn_rate_is_exact_on_a_circle(radius, speed, sign):
    t = np.arange(-5, 6) * 0.4
    a = 0.3 + sign * speed / radius * t
    pts = radius * np.column_stack([np.cos(a), np.sin(a)])
    mean, _ = ConstantTurnRate().predict(pts[None, :6])
    assert np.allclose(mean[0], pts[6:], atol=0.05)
    cv, _ = ConstantVelocity().predict(pts[None, :6])
    assert np.linalg.norm(cv[0, 2] - pts[8]) > 0.5  # a straight line leaves the circle


def test_constant_turn_rate_standing_still_stays():
    past = np.full((1, 6, 2), 5.0) + np.random.default_rng(1).normal(0, 0.05, (1, 6, 2))
    mean, _ = ConstantTurnRate().predict(past)
    assert np.linalg.norm(mean[0, -1] - past[0, -1]) < 0.5


@pytest.mark.parametrize("shape", [(2, 5, 2), (6, 2), (1, 6, 3)])
def test_baselines_refuse_bad_shapes(shape):
    for p in (ConstantVelocity(), ConstantTurnRate()):
        with pytest.raises(ValueError, match="expected shape"):
            p.predict(np.zeros(shape))


def test_detections_from_fusion_output():
    from msight_edge_perception.geometry.fusion import FusedDetections

    fused = FusedDetections(np.array([[1.0, 2.0], [3.0, 4.0]]), np.zeros((2, 3)), np.array([0, 1]), np.array([0.8, 0.6]),
                            [[("NE", 0)], [("SW", 3), ("SE", 1)]])  # fmt: skip
    dets = GroundDetections.from_fused(fused)
    assert dets.xy_enu_m.tolist() == [[1.0, 2.0], [3.0, 4.0]]
    assert dets.camera.tolist() == ["NE", "SW"] and dets.class_id.tolist() == [0, 1]
    assert np.isnan(dets.length_m).all()


def test_iou_of_rectangles_with_one_yaw_matches_the_polygon_clipping():
    from msight_edge_perception.tracking.footprint import _polygon_iou

    rng = np.random.default_rng(11)
    n = 2000
    a = np.column_stack([rng.uniform(-3, 3, (n, 2)), rng.uniform(0.5, 12, (n, 2)), rng.uniform(-360, 720, n)])
    b = np.column_stack([a[:, 0:2] + rng.uniform(-6, 6, (n, 2)), rng.uniform(0.5, 12, (n, 2)), a[:, 4]])
    b[::7, 0:4] = a[::7, 0:4]  # identical, and sharing an edge below
    b[1::7, 0] = a[1::7, 0] + (a[1::7, 2] + b[1::7, 2]) / 2 * np.sin(np.radians(a[1::7, 4]))
    b[1::7, 1] = a[1::7, 1] + (a[1::7, 2] + b[1::7, 2]) / 2 * np.cos(np.radians(a[1::7, 4]))
    fast = paired_iou(a, b)
    np.testing.assert_allclose(fast, _polygon_iou(a, b), atol=1e-9)
    assert (fast > 0).mean() > 0.3 and (fast == 0).mean() > 0.1  # both regimes exercised
    mixed = b.copy()
    mixed[::2, 4] += 30.0  # half the pairs take the polygon path, in the same call
    np.testing.assert_allclose(paired_iou(a, mixed), _polygon_iou(a, mixed), atol=1e-9)
