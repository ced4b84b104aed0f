"""The paper's metrics on hand-made trips whose answers can be worked out on paper."""

from __future__ import annotations

import json

import numpy as np
import pytest

from msight_edge_perception.metrics import (
    MetricsConfig,
    PerceivedFrame,
    TruthTrajectory,
    evaluate_trips,
    expected_timestamps,
    frames_from_vehicle_lists,
    lat_lon_errors,
)
from msight_shared.contracts import DetectedObject, ObjectClass, Prediction, VehicleList

NS = 1_000_000_000
T0 = 1_700_000_000 * NS
N_GT = 14  # 0 .. 5.2 s every 0.4 s


def east_truth(duration_s: float = 5.2, speed_mps: float = 10.0, y_m: float = 0.0, x0_m: float = -20.0) -> TruthTrajectory:
    """Probe driving east (heading 90 deg) at constant speed, sampled at 50 Hz."""
    t_s = np.arange(0.0, duration_s + 1e-9, 0.02)
    xy = np.column_stack([x0_m + speed_mps * t_s, np.full_like(t_s, y_m)])
    return TruthTrajectory((T0 + t_s * NS).round().astype(np.int64), xy, np.full_like(t_s, 90.0))


def frames(truth: TruthTrajectory, offsets: dict[int, tuple[float, float]] | None = None, *, ids: list[int] | None = None,
           missing: set[int] = frozenset(), extra: tuple[float, float] | None = None, n: int = N_GT,
           pred_offset: tuple[float, float] | None = None) -> list[PerceivedFrame]:  # fmt: skip
    """One frame per expected timestamp k (k * 0.4 s): the probe at truth + (east, north) offset."""
    out = []
    for k in range(n):
        t = T0 + int(k * 0.4 * NS)
        xy_true, _ = truth.at(t)
        rows, tid = [], []
        if k not in missing:
            rows.append(xy_true[0] + np.asarray((offsets or {}).get(k, (0.0, 0.0))))
            tid.append((ids or [1] * n)[k])
        if extra is not None:
            rows.append(xy_true[0] + np.asarray(extra))
            tid.append(99)
        pred = None
        if pred_offset is not None:
            future, _ = truth.at(t + int(3 * 0.4 * NS))  # step K = 3
            path = np.repeat(xy_true, 5, axis=0)
            path[2] = future[0] + np.asarray(pred_offset)
            pred = np.repeat(path[None], len(rows), axis=0)
        out.append(PerceivedFrame(t, np.array(tid), np.array(rows).reshape(-1, 2), pred))
    return out


def single(truth: TruthTrajectory, fr: list[PerceivedFrame]) -> dict:
    return evaluate_trips({"trip": (truth, fr)})["per_trip"]["trip"]


@pytest.mark.parametrize(
    ("est", "heading", "lat", "lon"),
    [
        ((1.0, 0.0), 0.0, 1.0, 0.0),  # heading north: an east error is lateral
        ((0.0, 2.0), 0.0, 0.0, 2.0),
        ((1.0, 0.0), 90.0, 0.0, 1.0),  # heading east: an east error is longitudinal
        ((0.0, -3.0), 90.0, 3.0, 0.0),
        ((1.0, 1.0), 45.0, 0.0, np.sqrt(2.0)),
        ((-1.0, 1.0), 45.0, np.sqrt(2.0), 0.0),
    ],
)
def test_lat_lon_split_along_true_heading(est, heading, lat, lon):
    got_lat, got_lon = lat_lon_errors(np.array([est]), np.zeros((1, 2)), [heading])
    assert got_lat[0] == pytest.approx(lat, abs=1e-9)
    assert got_lon[0] == pytest.approx(lon, abs=1e-9)


def test_expected_timestamps_at_2_5_hz_inside_area():
    truth = east_truth()
    t = expected_timestamps(truth, MetricsConfig())
    assert len(t) == N_GT
    assert np.all(np.diff(t) == int(0.4 * NS))
    # From x = -60 m: the first 1 s is outside the 50 m area (x < -50) and is not a gtDet.
    far = east_truth(x0_m=-60.0)
    assert len(expected_timestamps(far, MetricsConfig())) == N_GT - 3


def test_perfect_trip():
    truth = east_truth()
    m = single(truth, frames(truth))
    assert (m["gt_dets"], m["dets"]) == (N_GT, N_GT)
    assert m["fn_rate"] == 0.0 and m["fp_rate"] == 0.0 and m["id_switches"] == 0
    assert m["lat_error_m"] == pytest.approx(0.0, abs=1e-9)
    assert m["longest_track_pct"] == 100.0 and m["mota"] == 1.0


def test_errors_are_means_over_true_positives():
    truth = east_truth()
    # Heading east: a north offset is lateral, an east offset longitudinal.
    m = single(truth, frames(truth, {k: (0.5, 1.0) for k in range(N_GT)}))
    assert m["lat_error_m"] == pytest.approx(1.0)
    assert m["lon_error_m"] == pytest.approx(0.5)
    assert m["fp_rate"] == 0.0


def test_large_lateral_error_is_false_positive_and_false_negative():
    truth = east_truth()
    m = single(truth, frames(truth, {2: (0.0, 2.0), 7: (0.0, -1.6)}))
    assert m["fp_rate"] == pytest.approx(2 / N_GT)
    assert m["fn_rate"] == pytest.approx(2 / N_GT)
    assert m["mota"] == pytest.approx(1 - 4 / N_GT)
    assert m["lat_error_m"] == pytest.approx(0.0, abs=1e-9)  # the FPs are not in the mean


def test_missing_detections_and_neighbours_are_false_negatives_only():
    truth = east_truth()
    # A vehicle in the next lane (3.5 m north) is always there; it is not the probe.
    m = single(truth, frames(truth, missing={3, 4, 5}, extra=(0.0, 3.5)))
    assert m["fn_rate"] == pytest.approx(3 / N_GT)
    assert m["fp_rate"] == 0.0 and m["dets"] == N_GT - 3


def test_id_switch_longest_track_and_mota():
    truth = east_truth()
    ids = [1] * 7 + [2] * 7  # the paper's figure: ID 1, then ID 2 -> 1 switch, longest track 50 %
    m = single(truth, frames(truth, ids=ids))
    assert m["id_switches"] == 1
    assert m["longest_track_pct"] == pytest.approx(50.0)
    assert m["mota"] == pytest.approx(1 - 1 / N_GT)
    back = [1] * 5 + [2] * 4 + [1] * 5  # 1 -> 2 -> 1: two switches, track 1 has 10 frames
    m = single(truth, frames(truth, ids=back))
    assert m["id_switches"] == 2
    assert m["longest_track_pct"] == pytest.approx(100 * 10 / N_GT)


@pytest.mark.parametrize(
    ("offset", "fde_lat", "fde_lon", "pred_fp"),
    [((0.6, 0.3), 0.3, 0.6, 0.0), ((-1.0, 0.0), 0.0, 1.0, 0.0), ((0.0, 2.0), None, None, 1.0)],
)
def test_prediction_fde_at_1_2_s(offset, fde_lat, fde_lon, pred_fp):
    truth = east_truth()
    m = single(truth, frames(truth, pred_offset=offset))
    assert m["predictions"] == N_GT - 3  # the last 1.2 s of the trip has no truth 1.2 s ahead
    assert m["pred_fp_rate"] == pytest.approx(pred_fp)
    if fde_lat is None:
        assert m["fde_lat_m"] is None and m["fde_lat_all_m"] == pytest.approx(2.0)
    else:
        assert m["fde_lat_m"] == pytest.approx(fde_lat)
        assert m["fde_lon_m"] == pytest.approx(fde_lon)


def test_prediction_past_the_truth_is_not_scored():
    truth = east_truth(duration_s=4.0)  # truth ends at 4 s: predictions from t > 2.8 s have no truth
    m = single(truth, frames(truth, pred_offset=(0.0, 0.0), n=11))
    assert m["gt_dets"] == 11 and m["predictions"] == 8


def test_overall_is_mean_of_trips_and_pooled_sums_counts():
    truth = east_truth()
    result = evaluate_trips({"a": (truth, frames(truth)), "b": (truth, frames(truth, missing=set(range(5))))})
    assert result["per_trip"]["b"]["fn_rate"] == pytest.approx(5 / N_GT)
    assert result["overall"]["fn_rate"] == pytest.approx(5 / N_GT / 2)
    assert result["pooled"]["fn_rate"] == pytest.approx(5 / (2 * N_GT))
    assert set(result["overall"]) >= {"fn_rate", "fp_rate", "lat_error_m", "lon_error_m", "id_switches",
                                      "longest_track_pct", "mota", "fde_lat_m", "fde_lon_m"}  # fmt: skip
    json.dumps(result)  # JSON-ready


def test_frames_from_vehicle_lists_round_trip():
    truth = east_truth()
    lists = []
    for k, fr in enumerate(frames(truth, pred_offset=(0.0, 0.0))):
        objs = [DetectedObject(track_id=int(fr.track_id[0]), object_class=ObjectClass.CAR, lat_deg=0.0, lon_deg=0.0,
                               x_m=float(fr.xy_enu_m[0, 0]), y_m=float(fr.xy_enu_m[0, 1]), cov_enu_m2=(0.1, 0.0, 0.1),
                               prediction=Prediction(mean_enu_m=[tuple(p) for p in fr.pred_enu_m[0]],
                                                     var_enu_m2=[(1.0, 1.0)] * 5))]  # fmt: skip
        lists.append(VehicleList(site_id="s", seq=k, capture_time_ns=fr.t_ns, perception_done_ns=fr.t_ns,
                                 publish_time_ns=fr.t_ns, objects=objs))  # fmt: skip
    m = single(truth, frames_from_vehicle_lists(lists))
    assert m["fn_rate"] == 0.0 and m["predictions"] == N_GT - 3
    assert m["fde_lat_m"] == pytest.approx(0.0, abs=1e-6)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"t_ns": [1], "xy_enu_m": [[0, 0]], "heading_deg": [0]}, "n >= 2"),
        ({"t_ns": [2, 1], "xy_enu_m": [[0, 0], [1, 1]], "heading_deg": [0, 0]}, "increasing"),
        ({"t_ns": [1, 2], "xy_enu_m": [[0, 0]], "heading_deg": [0, 0]}, "do not match"),
        ({"t_ns": [1, 2], "xy_enu_m": [[0, 0], [np.nan, 0]], "heading_deg": [0, 0]}, "finite"),
    ],
)
def test_truth_validation(kwargs, match):
    with pytest.raises(ValueError, match=match):
        TruthTrajectory(**kwargs)
