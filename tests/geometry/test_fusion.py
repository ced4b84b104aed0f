"""Fusion across cameras: regions of interest, border merging, no flicker, no doubles."""

from __future__ import annotations

import numpy as np
import pytest

from msight_edge_perception.geometry.fusion import (
    CameraDetections,
    FusionSettings,
    distance_to_polygon,
    fuse,
    fuse_strict,
    points_in_polygon,
)

ROIS = {"NE": np.array([[0, 0], [90, 0], [90, 90], [0, 90]], float), "NW": np.array([[0, 0], [0, 90], [-90, 90], [-90, 0]], float)}
CAMS = {"NE": np.array([25.0, 25.0]), "NW": np.array([-25.0, 25.0])}
BIAS = {"NE": np.array([0.35, -0.1]), "NW": np.array([-0.35, 0.1])}  # calibration errors pulling apart


def _det(pos: np.ndarray, cls: int = 0, conf: float = 0.9, var: float = 0.1) -> CameraDetections:
    pos = np.atleast_2d(pos)
    n = len(pos)
    cov = np.tile([var, 0.0, var], (n, 1))
    return CameraDetections(np.asarray(pos, float).reshape(n, 2), cov, np.full(n, cls), np.full(n, conf))


def _seen(true_xy: np.ndarray, cam: str, rng: np.random.Generator) -> CameraDetections:
    if np.hypot(*(true_xy - CAMS[cam])) > 40:
        return CameraDetections.empty()
    d = np.hypot(*(true_xy - CAMS[cam]))
    return _det(true_xy + BIAS[cam] + rng.normal(0, 0.05, 2), var=0.05 + (0.01 * d) ** 2)


def test_vehicle_crossing_the_border_neither_flickers_nor_doubles():
    rng = np.random.default_rng(0)
    xs = np.arange(-12.0, 12.0, 0.2)
    counts, strict_counts, pos = [], [], []
    for x in xs:
        truth = np.array([x, 20.0])
        per = {c: _seen(truth, c, rng) for c in ("NE", "NW")}
        out = fuse(per, ROIS)
        counts.append(len(out))
        strict_counts.append(len(fuse_strict(per, ROIS)))
        pos.append(out.enu_m[0] if len(out) else np.full(2, np.nan))
    assert set(counts) == {1}
    jumps = np.hypot(*np.diff(np.array(pos), axis=0).T)
    assert jumps.max() < 0.45  # true step 0.2 m; a hand-over jump would be ~0.7 m
    # the paper's rule, same data: the estimates straddle the border -> doubled or dropped
    assert any(c != 1 for c in strict_counts)


def test_two_vehicles_side_by_side_at_the_border_stay_two():
    per = {"NE": _det(np.array([[0.5, 20.0], [-3.0, 20.2]])), "NW": _det(np.array([[0.3, 20.1], [-3.2, 20.0]]))}
    out = fuse(per, ROIS, FusionSettings(gate_m=2.0))
    assert len(out) == 2
    assert sorted(len(s) for s in out.sources) == [2, 2]


def test_a_group_never_spans_more_than_the_gate():
    # Two cars queued 5 m apart where four quarters meet, each seen by two cameras. The merge
    # joined groups through any one pair within the gate, so NW's far estimate of the first car
    # (1.7 m off) bridged to SW's of the second: one object instead of two.
    rois = {"NE": ROIS["NE"], "NW": ROIS["NW"], "SW": -ROIS["NE"], "SE": -ROIS["NW"]}
    per = {"NE": _det(np.array([[0.5, 2.0]])), "NW": _det(np.array([[0.5, 0.3]])),
           "SW": _det(np.array([[0.5, -2.0]])), "SE": _det(np.array([[0.5, -3.0]]))}
    out = fuse(per, rois)
    assert len(out) == 2
    assert sorted(sorted(c for c, _ in s) for s in out.sources) == [["NE", "NW"], ["SE", "SW"]]


def test_one_camera_never_merges_with_itself_and_classes_gate():
    per = {"NE": _det(np.array([[5.0, 20.0], [5.8, 20.0]])), "NW": CameraDetections.empty()}
    assert len(fuse(per, ROIS)) == 2
    per = {"NE": _det(np.array([[0.5, 20.0]]), cls=0), "NW": _det(np.array([[0.2, 20.0]]), cls=1)}
    assert len(fuse(per, ROIS)) == 2
    assert len(fuse(per, ROIS, FusionSettings(same_class=False))) == 1


def test_band_detection_is_kept_when_the_owner_camera_misses_it_and_dropped_far_outside():
    per = {"NE": _det(np.array([[-2.0, 20.0], [-20.0, 20.0]])), "NW": CameraDetections.empty()}
    out = fuse(per, ROIS)
    assert len(out) == 1 and out.enu_m[0, 0] == pytest.approx(-2.0)


def test_merged_position_weights_the_better_camera():
    per = {"NE": _det(np.array([[1.0, 20.0]]), var=0.01), "NW": _det(np.array([[0.0, 20.0]]), var=0.09)}
    out = fuse(per, ROIS)
    assert len(out) == 1
    assert out.enu_m[0, 0] == pytest.approx(0.9, abs=1e-6)
    assert out.cov_enu_m2[0, 0] < 0.01


def test_invalid_detections_are_ignored_and_missing_roi_is_an_error():
    d = CameraDetections(np.array([[5.0, 5.0], [np.nan, np.nan]]), np.tile([0.1, 0, 0.1], (2, 1)), np.zeros(2, int), np.ones(2), np.array([True, False]))
    assert len(fuse({"NE": d}, ROIS)) == 1
    with pytest.raises(KeyError, match="SE"):
        fuse({"SE": d}, ROIS)


@pytest.mark.parametrize("shapes", [((3, 2), (3, 2), (3,), (3,)), ((3, 2), (3, 3), (2,), (3,)), ((3, 2), (3, 3), (3,), (4,))])
def test_camera_detections_check_shapes(shapes):
    e, c, k, f = shapes
    with pytest.raises(ValueError, match="CameraDetections"):
        CameraDetections(np.zeros(e), np.zeros(c), np.zeros(k, int), np.zeros(f))


def test_polygon_helpers():
    sq = ROIS["NE"]
    pts = np.array([[10.0, 10.0], [-1.0, 10.0], [95.0, 95.0]])
    assert points_in_polygon(pts, sq).tolist() == [True, False, False]
    assert distance_to_polygon(pts, sq) == pytest.approx([10.0, 1.0, np.hypot(5, 5)])


def test_merge_is_the_information_weighted_mean():
    """The closed-form 2x2 merge against the textbook formula with matrix inverses."""
    from msight_edge_perception.geometry.fusion import _merge

    rng = np.random.default_rng(3)
    for _ in range(50):
        n = int(rng.integers(1, 4))
        enu = [rng.uniform(-50, 50, (1, 2)) for _ in range(n)]
        cov = []
        for _ in range(n):
            a = rng.normal(size=(2, 2))
            m = a @ a.T + np.eye(2) * 0.05
            cov.append(np.array([[m[0, 0], m[0, 1], m[1, 1]]]))
        tapers = rng.uniform(0.1, 1.0, n)
        members = [(k, 0, float(tapers[k])) for k in range(n)]
        pos, c = _merge(members, enu, cov)
        info, vec = np.zeros((2, 2)), np.zeros(2)
        for k in range(n):
            ve, cen, vn = cov[k][0]
            inv = np.linalg.inv(np.array([[ve, cen], [cen, vn]])) * (tapers[k] / tapers.max())
            info += inv
            vec += inv @ enu[k][0]
        p = np.linalg.inv(info)
        np.testing.assert_allclose(pos, p @ vec, rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(c, [p[0, 0], p[0, 1], p[1, 1]], rtol=1e-6, atol=1e-9)
