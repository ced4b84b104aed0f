"""Tracker contract and behaviour on analytic ground truth + noise + dropped / false detections."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from msight_edge_perception.tracking import (
    ConstantTurnRate,
    ConstantVelocity,
    GroundDetections,
    IdCounter,
    Tracker,
    TrackerConfig,
)
from msight_shared.contracts import ObjectClass
from msight_shared.geodesy import EnuFrame
from tests.tracking.scenes import NS, Mover, detections_at, roundabout

T0 = 1_700_000_000 * NS
DT_NS = int(0.4 * NS)


def one_car(x_m: float, y_m: float = 0.0, **kw) -> GroundDetections:
    return GroundDetections.from_arrays([[x_m, y_m]], length_m=4.6, width_m=1.9, **kw)


def drive_east(tracker: Tracker, frames: int, speed_mps: float = 10.0, start: int = 0):
    out = None
    for k in range(start, start + frames):
        out = tracker.update(one_car(-20.0 + speed_mps * 0.4 * k), T0 + k * DT_NS)
    return out


def test_empty_frames_delete_after_three_misses():
    tracker = Tracker(TrackerConfig(association="kalman", min_hits=1))
    out = drive_east(tracker, 5)
    (tid,) = out.track_id
    for miss in (1, 2):
        out = tracker.update(GroundDetections.empty(), T0 + (4 + miss) * DT_NS)
        assert list(out.track_id) == [tid] and out.misses[0] == miss  # coasting, still reported
    out = tracker.update(GroundDetections.empty(), T0 + 8 * DT_NS)
    assert len(out) == 0 and tracker.n_targets == 0


def test_coasting_not_reported_when_disabled():
    tracker = Tracker(TrackerConfig(association="kalman", min_hits=1, report_coasting=False))
    drive_east(tracker, 4)
    assert len(tracker.update(GroundDetections.empty(), T0 + 5 * DT_NS)) == 0
    assert tracker.n_targets == 1


@pytest.mark.parametrize("min_hits", [1, 2, 3, 5])
def test_confirmed_after_n_hits(min_hits):
    tracker = Tracker(TrackerConfig(association="kalman", min_hits=min_hits))
    reported = [len(drive_east(tracker, 1, start=k)) for k in range(6)]
    assert reported == [0] * (min_hits - 1) + [1] * (6 - min_hits + 1)


def test_time_must_increase_and_state_is_kept():
    tracker = Tracker(TrackerConfig(association="kalman", min_hits=1))
    drive_east(tracker, 3)
    with pytest.raises(ValueError, match="must increase"):
        tracker.update(one_car(0.0), T0 + 2 * DT_NS)
    assert tracker.n_targets == 1
    assert len(drive_east(tracker, 1, start=3)) == 1


def test_wrong_input_type_is_refused():
    tracker = Tracker(TrackerConfig(association="kalman"))
    with pytest.raises(TypeError, match="GroundDetections"):
        tracker.update(np.zeros((1, 2)), T0)  # type: ignore[arg-type]


def test_predictor_association_needs_a_predictor():
    with pytest.raises(ValueError, match="needs a predictor"):
        Tracker(TrackerConfig(association="predictor"))
    with pytest.raises(ValueError, match="association"):
        TrackerConfig(association="oracle")  # type: ignore[arg-type]


def test_class_by_score_weighted_vote():
    tracker = Tracker(TrackerConfig(association="kalman", min_hits=1))
    plan = [(0, 0.9), (2, 0.3), (0, 0.9), (2, 0.3), (0, 0.9)]
    for k, (cid, score) in enumerate(plan):
        out = tracker.update(one_car(k * 4.0, class_id=cid, score=score), T0 + k * DT_NS)
    assert out.class_id[0] == 0
    assert out.class_confidence[0] == pytest.approx(2.7 / 3.3)


@pytest.mark.parametrize(("vx", "vy", "heading"), [(10.0, 0.0, 90.0), (0.0, 10.0, 0.0), (-7.0, -7.0, 225.0), (0.0, -5.0, 180.0)])
def test_heading_from_motion(vx, vy, heading):
    tracker = Tracker(TrackerConfig(association="kalman", min_hits=1))
    for k in range(8):
        out = tracker.update(GroundDetections.from_arrays([[vx * 0.4 * k, vy * 0.4 * k]]), T0 + k * DT_NS)
    assert abs((out.heading_deg[0] - heading + 180) % 360 - 180) < 2.0
    assert out.speed_mps[0] == pytest.approx(np.hypot(vx, vy), rel=0.05)


def test_standing_object_has_no_heading():
    tracker = Tracker(TrackerConfig(association="kalman", min_hits=1))
    for k in range(5):
        out = tracker.update(GroundDetections.from_arrays([[3.0, 4.0]]), T0 + k * DT_NS)
    assert np.isnan(out.heading_deg[0])
    (obj,) = out.to_detected_objects(EnuFrame(42.0, -83.0))
    assert obj.heading_deg is None


def test_a_heading_a_hair_west_of_north_is_sent_as_north_not_360():
    """-1e-15 deg % 360 is exactly 360.0 in floating point: the contract refuses it, and with it the
    whole vehicle list."""
    tracker = Tracker(TrackerConfig(association="kalman", min_hits=1))
    out = drive_east(tracker, 3)
    out = dataclasses.replace(out, heading_deg=np.full(len(out), -1e-15))
    (obj,) = out.to_detected_objects(EnuFrame(42.0, -83.0))
    assert obj.heading_deg == 0.0


@pytest.mark.parametrize("cov", [(-1e-12, 1e-3, 1.0), (-1e-3, 1e-3, -1e-3), (0.0, 1e-9, 0.0)])
def test_a_covariance_a_rounding_off_psd_is_sent_clamped_not_refused(cov):
    tracker = Tracker(TrackerConfig(association="kalman", min_hits=1))
    out = drive_east(tracker, 3)
    out = dataclasses.replace(out, cov_enu_m2=np.array([cov]))
    (obj,) = out.to_detected_objects(EnuFrame(42.0, -83.0))
    var_e, cov_en, var_n = obj.cov_enu_m2
    assert var_e >= 0.0 and var_n >= 0.0 and cov_en * cov_en <= var_e * var_n


def test_id_counter_is_shared_and_survives_reset():
    ids = IdCounter(start=100)
    a = Tracker(TrackerConfig(association="kalman", min_hits=1), id_counter=ids)
    b = Tracker(TrackerConfig(association="kalman", min_hits=1), id_counter=ids)
    assert drive_east(a, 1).track_id[0] == 100
    assert drive_east(b, 1).track_id[0] == 101
    a.reset()
    assert a.n_targets == 0
    assert drive_east(a, 1).track_id[0] == 102


def test_false_alarms_never_confirmed():
    tracker = Tracker(TrackerConfig(association="kalman", min_hits=2))
    rng = np.random.default_rng(3)
    for k in range(30):
        # A false alarm somewhere new every frame, never twice at the same place.
        out = tracker.update(GroundDetections.from_arrays(rng.uniform(-40, 40, (1, 2)) + [[100.0 * (k % 2), 0.0]]), T0 + k * DT_NS)
        assert len(out) == 0


def test_wire_objects_with_prediction():
    enu = EnuFrame(42.2294100, -83.7389700)
    tracker = Tracker(TrackerConfig(min_hits=1), predictor=ConstantVelocity())
    out = drive_east(tracker, 6)
    (obj,) = out.to_detected_objects(enu)
    assert obj.object_class == ObjectClass.CAR and obj.track_id == out.track_id[0]
    assert obj.heading_deg == pytest.approx(90.0, abs=2.0)
    back = enu.to_enu(obj.lat_deg, obj.lon_deg)
    assert np.allclose(back[:2], [obj.x_m, obj.y_m], atol=1e-3)
    assert obj.prediction is not None and len(obj.prediction.mean_enu_m) == 5
    # 10 m/s east: 1.2 s ahead is 12 m further east.
    assert obj.prediction.mean_enu_m[2][0] == pytest.approx(obj.x_m + 12.0, abs=0.5)
    assert type(obj).from_wire(obj.to_wire()) == obj


class _NanForFirstTarget:
    """A predictor (a broken model file) whose answer for the first target is NaN, every call."""

    name, n_past, n_future, dt_s = "nan", 6, 5, 0.4

    def __init__(self, bad: float = np.nan) -> None:
        self.inner, self.bad = ConstantVelocity(), bad

    def predict(self, past):  # noqa: ANN001, ANN201
        mean, var = self.inner.predict(past)
        if len(mean):
            mean[0] = self.bad
        return mean, var


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_a_predictor_giving_nan_costs_that_prediction_not_the_track_or_the_list(bad):
    """Before: the NaN path put the target at NaN (lost, reborn under a new id every few cycles),
    its history then made the next call raise, and the NaN prediction made the list unsendable."""
    from msight_shared.contracts import VehicleList

    enu = EnuFrame(42.0, -83.0)
    tracker = Tracker(TrackerConfig(min_hits=1, min_hits_predictor=2), predictor=_NanForFirstTarget(bad))
    ids = []
    for k in range(12):
        dets = GroundDetections.from_arrays([[-20.0 + 4.0 * k, 0.0], [0.0, 30.0 - 4.0 * k]], length_m=4.6, width_m=1.9)
        out = tracker.update(dets, T0 + k * DT_NS)
        objs = out.to_detected_objects(enu)
        VehicleList.from_wire(VehicleList(site_id="s", seq=k, capture_time_ns=1, perception_done_ns=1, publish_time_ns=1,
                                          objects=objs).to_wire())  # fmt: skip
        ids.append(sorted(o.track_id for o in objs))
    assert ids[-1] == ids[1] and len(ids[-1]) == 2, "both targets keep their ids"
    first = next(o for o in objs if o.track_id == out.track_id[0])
    assert first.prediction is None, "the NaN row is sent without a prediction"
    assert all(o.prediction is not None for o in objs if o is not first)
    assert first.x_m == pytest.approx(-20.0 + 4.0 * 11, abs=0.5), "tracked on its Kalman prior"


@pytest.mark.parametrize(("mean", "var"), [(2e7, 1.0), (0.0, 1e13)])
def test_a_prediction_beyond_the_contract_bounds_is_left_out_not_the_list(mean, var):
    tracker = Tracker(TrackerConfig(min_hits=1), predictor=ConstantVelocity())
    out = tracker.update(GroundDetections.from_arrays([[0.0, 0.0], [10.0, 0.0]]), T0)
    pm, pv = out.pred_mean_enu_m.copy(), out.pred_var_enu_m2.copy()
    pm[0, -1], pv[0, -1] = mean, var
    objs = dataclasses.replace(out, pred_mean_enu_m=pm, pred_var_enu_m2=pv).to_detected_objects(EnuFrame(42.0, -83.0))
    assert objs[0].prediction is None and objs[1].prediction is not None


def id_switches(assoc: str, predictor, seed: int, *, noise_m=0.5, p_drop=0.1, n_false=1.0, n=20, frames=75) -> tuple[int, float]:
    """ID switches (changes of the track id nearest each vehicle) and the share of vehicle-frames covered."""
    movers = roundabout(n, seed)
    rng = np.random.default_rng(seed)
    tracker = Tracker(TrackerConfig(association=assoc), predictor=predictor)
    seen: dict[int, list[int]] = {i: [] for i in range(len(movers))}
    for f in range(frames):
        t_s = f * 0.4
        dets, _ = detections_at(movers, t_s, rng, noise_m=noise_m, p_drop=p_drop, n_false=n_false)
        out = tracker.update(dets, T0 + f * DT_NS)
        truth = np.array([m.xy(t_s) for m in movers])
        for tid, xy in zip(out.track_id, out.xy_enu_m, strict=True):
            d = np.linalg.norm(truth - xy, axis=1)
            if d.min() < 2.0:
                seen[int(d.argmin())].append(int(tid))
    switches = sum(sum(a != b for a, b in zip(v, v[1:], strict=False)) for v in seen.values())
    coverage = sum(len(v) for v in seen.values()) / (len(movers) * frames)
    return switches, coverage


def test_clean_roundabout_has_no_switches():
    for assoc, pred in (("kalman", None), ("predictor", ConstantTurnRate())):
        switches, coverage = id_switches(assoc, pred, seed=1, noise_m=0.1, p_drop=0.0, n_false=0.0)
        assert switches == 0 and coverage > 0.97


@pytest.mark.parametrize(("assoc", "predictor"), [("kalman", None), ("predictor", ConstantVelocity()), ("predictor", ConstantTurnRate())])
def test_noisy_roundabout_keeps_most_identities(assoc, predictor):
    # 20 vehicles, 0.5 m noise, 10 % dropped detections, one false alarm per frame, 30 s.
    switches, coverage = id_switches(assoc, predictor, seed=2)
    assert coverage > 0.85
    assert switches < 0.05 * 20 * 75  # fewer than one switch per 20 vehicle-frames


def test_single_car_survives_two_dropped_frames_with_same_id():
    tracker = Tracker(TrackerConfig(min_hits=1), predictor=ConstantTurnRate())
    m = Mover(16.0, 0.0, 6.0)
    ids = []
    for k in range(20):
        dets = GroundDetections.empty() if k in (8, 9, 14, 15) else GroundDetections.from_arrays([m.xy(k * 0.4)])
        ids += list(tracker.update(dets, T0 + k * DT_NS).track_id)
    assert len(set(ids)) == 1 and len(ids) == 20


def test_low_score_detections_keep_a_confirmed_track_and_never_start_one():
    tracker = Tracker(TrackerConfig(association="kalman", min_hits=2))
    out = drive_east(tracker, 5)
    (tid,) = out.track_id
    # Five cycles with only a weak box where the car is: the track goes on (without the low
    # stage it would be deleted after three misses) and is reported as detected, not coasting.
    for k in range(5, 10):
        out = tracker.update(GroundDetections.empty(), T0 + k * DT_NS, low=one_car(-20.0 + 4.0 * k, score=0.1))
        assert list(out.track_id) == [tid] and out.misses[0] == 0
    assert abs(out.xy_enu_m[0, 0] - (-20.0 + 4.0 * 9)) < 1.0
    # A weak box far from every target starts nothing, and one beyond low_gate_m continues nothing.
    far = GroundDetections.from_arrays([[0.0, 60.0]], length_m=4.6, width_m=1.9, score=0.1)
    for k in range(10, 15):
        out = tracker.update(GroundDetections.empty(), T0 + k * DT_NS, low=far)
    assert len(out) == 0 and tracker.n_targets == 0


def test_low_score_detections_carry_a_track_for_low_max_run_cycles_only():
    tracker = Tracker(TrackerConfig(association="kalman", min_hits=2, low_max_run=2))
    (tid,) = drive_east(tracker, 5).track_id
    misses = []
    for k in range(5, 9):
        out = tracker.update(GroundDetections.empty(), T0 + k * DT_NS, low=one_car(-20.0 + 4.0 * k, score=0.1))
        misses.append(int(out.misses[0]) if len(out) else None)
    assert misses == [0, 0, 1, 2], "two cycles on weak boxes, then coasting"
    # A regular detection again: the run starts over.
    out = tracker.update(one_car(-20.0 + 4.0 * 9), T0 + 9 * DT_NS)
    assert list(out.track_id) == [tid]
    out = tracker.update(GroundDetections.empty(), T0 + 10 * DT_NS, low=one_car(-20.0 + 4.0 * 10, score=0.1))
    assert list(out.track_id) == [tid] and out.misses[0] == 0


def test_low_score_stage_leaves_regular_matches_alone():
    tracker = Tracker(TrackerConfig(association="kalman", min_hits=1))
    drive_east(tracker, 5)
    # A regular detection and a weak duplicate next to it: the regular one is matched; the weak
    # one has no free target, so it neither updates nor starts anything.
    out = tracker.update(one_car(0.0), T0 + 5 * DT_NS, low=one_car(1.5, score=0.1))
    assert len(out) == 1 and tracker.n_targets == 1
    assert abs(out.xy_enu_m[0, 0]) < 0.8
    with pytest.raises(TypeError, match="low must be"):
        tracker.update(GroundDetections.empty(), T0 + 6 * DT_NS, low=[[0.0, 0.0]])
