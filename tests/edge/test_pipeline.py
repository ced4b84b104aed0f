"""The perception cycle: regions for camera subsets, detections -> localized, fused, tracked lists."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import pytest

from msight_edge_perception.detection.detections import Detections
from msight_edge_perception.detection.detector import FrameResult
from msight_edge_perception.geometry.fusion import CameraDetections, points_in_polygon
from msight_edge_perception.pipeline import (
    STAGES,
    Pipeline,
    RegionPlanner,
    build_tracker,
    camera_model,
    dedup_ground,
    nearest_camera_regions,
)
from msight_edge_perception.sources import Frame
from msight_shared.contracts import VehicleList
from msight_shared.geodesy import EnuFrame

cameras_mod = pytest.importorskip("msight_sim.cameras", reason="msight-sim provides the test camera models")
ENU = EnuFrame(42.22941, -83.73897, 0.0)
S = 1_000_000_000
QUARTERS = {"NE": [[0, 0], [90, 0], [90, 90], [0, 90]], "NW": [[0, 0], [0, 90], [-90, 90], [-90, 0]],
            "SE": [[0, 0], [0, -90], [90, -90], [90, 0]], "SW": [[0, 0], [-90, 0], [-90, -90], [0, -90]]}  # fmt: skip


def _models(ids=("NE", "NW", "SE", "SW")) -> dict:  # noqa: ANN001
    return {c: camera_model(c, cameras_mod.plausible_camera(c, np.zeros(2)).geometry, QUARTERS[c], ENU) for c in ids}


class ProjectingDetector:
    """Test double of the detection stage: boxes around the true ground points as this camera sees them."""

    def __init__(self, models: dict, world_xy: Mapping[str, np.ndarray], score: float = 0.9) -> None:
        self.models, self.world, self.score = models, world_xy, score
        self.calls = 0

    def detect_frames(self, frames: Mapping[str, object]) -> dict[str, FrameResult]:
        self.calls += 1
        out = {}
        for cam in frames:
            uv, ok = self.models[cam].localizer.camera.project_enu(self.world["now"])
            uv = uv[ok]
            xyxy = np.column_stack([uv - 3.0, uv + 3.0]).astype(np.float32)
            out[cam] = FrameResult(cam, Detections(xyxy, np.zeros(len(uv), np.int64), np.full(len(uv), self.score, np.float32)))
        return out


def _frames(cams, t_ns: int) -> dict[str, Frame]:  # noqa: ANN001
    return {c: Frame(c, np.zeros((960, 1280, 3), np.uint8), t_ns, t_ns, 0) for c in cams}


def test_nearest_camera_regions_partition_the_plane() -> None:
    models = _models()
    cells = nearest_camera_regions({c: m.position_enu_m for c, m in models.items()}, 90.0)
    pts = np.random.default_rng(0).uniform(-89, 89, (2000, 2))
    inside = np.stack([points_in_polygon(pts, cells[c]) for c in cells])
    assert (inside.sum(axis=0) == 1).all(), "every point belongs to exactly one camera"
    owner = np.array(list(cells))[inside.argmax(axis=0)]
    d = {k: np.linalg.norm(pts - models[k].position_enu_m, axis=1) for k in cells}
    nearest = np.array(list(d))[np.argmin(np.stack(list(d.values())), axis=0)]
    assert (owner == nearest).all(), "each point's cell is its nearest camera's"


@pytest.mark.parametrize(
    ("present", "probe", "owner"),
    [
        (("NE", "NW", "SE", "SW"), (30.0, 30.0), "NE"),  # the site's quarters
        (("NE", "SW"), (30.0, -30.0), None),  # on the diagonal between the two: either side is fine
        (("NE", "SW"), (35.0, 5.0), "NE"),
        (("NE",), (-40.0, -40.0), "NE"),  # one camera covers everything
        (("NW", "SE", "SW"), (30.0, 30.0), None),  # NE down: a neighbour takes its quarter
    ],
)
def test_region_planner_covers_the_site_for_any_subset(present, probe, owner) -> None:  # noqa: ANN001
    planner = RegionPlanner(_models(), ["NE", "NW", "SE", "SW"])
    regions = planner.regions(list(present))
    assert set(regions) == set(present)
    hits = [c for c, poly in regions.items() if points_in_polygon(np.array([probe]), np.asarray(poly))[0]]
    assert len(hits) == 1
    if owner is not None:
        assert hits == [owner]


def _pipeline(models: dict, detector, predictor: str = "cv") -> Pipeline:  # noqa: ANN001
    tracker, _ = build_tracker(predictor)
    return Pipeline("state-ellsworth", ENU, models, detector, tracker, all_camera_ids=list(QUARTERS))


def _ring(t_s: float, n: int = 6) -> np.ndarray:
    a = np.arange(n) * 2 * np.pi / n + 6.0 * t_s / 18.0
    return np.column_stack([18.0 * np.cos(a), 18.0 * np.sin(a)])


def test_pipeline_tracks_vehicles_seen_by_four_cameras_and_times_each_stage() -> None:
    models = _models()
    world = {"now": _ring(0.0)}
    pipe = _pipeline(models, ProjectingDetector(models, world))
    lists: list[VehicleList] = []
    for k in range(12):
        t = k * 0.4
        world["now"] = _ring(t)
        out = pipe.step(_frames(models, int((1_700_000_000 + t) * S)), seq=k)
        vl = VehicleList.from_wire(out.vehicle_list.to_wire())
        lists.append(vl)
        assert vl.capture_time_ns <= vl.perception_done_ns <= vl.publish_time_ns
        assert set(STAGES) <= set(vl.stages_ms or {})
        assert vl.cameras == ["NE", "NW", "SE", "SW"]
    last = lists[-1]
    assert len(last.objects) == 6, "one object per vehicle: duplicates near borders merged"
    truth = _ring(11 * 0.4)
    est = np.array([(o.x_m, o.y_m) for o in last.objects])
    err = np.min(np.linalg.norm(est[:, None] - truth[None], axis=-1), axis=1)
    assert err.max() < 0.8
    ids_6 = {o.track_id for o in lists[6].objects}
    assert ids_6 == {o.track_id for o in last.objects}, "ids stay the same while the vehicles are seen"
    assert all(o.prediction is not None for o in last.objects)


def test_weak_detections_continue_tracks_but_start_none() -> None:
    models = _models()
    world = {"now": _ring(0.0)}
    det = ProjectingDetector(models, world)
    tracker, _ = build_tracker("cv")
    pipe = Pipeline("state-ellsworth", ENU, models, det, tracker, all_camera_ids=list(QUARTERS), high_confidence=0.25)
    base = 1_700_000_000 * S
    ids = []
    for k in range(11):
        det.score = 0.9 if k < 5 else 0.15  # the detector grows unsure for 6 cycles (> 3 misses)
        world["now"] = _ring(k * 0.4)
        out = pipe.step(_frames(models, base + int(k * 0.4 * S)), seq=k)
        ids.append({o.track_id for o in out.vehicle_list.objects})
    assert len(ids[4]) == 6 and ids[-1] == ids[4], "the weak boxes kept every track, no new ids"
    assert (out.tracks.misses == 0).all()
    # Weak boxes alone, from the start: nothing is confirmed, nothing published.
    tracker, _ = build_tracker("cv")
    pipe = Pipeline("state-ellsworth", ENU, models, det, tracker, all_camera_ids=list(QUARTERS), high_confidence=0.25)
    for k in range(4):
        out = pipe.step(_frames(models, base + int(k * 0.4 * S)), seq=k)
    assert out.vehicle_list.objects == [] and tracker.n_targets == 0


ISLAND = np.array([[-8.0, -8.0], [8.0, -8.0], [8.0, 8.0], [-8.0, 8.0]])  # inside the ring of _ring (18 m)


@pytest.mark.parametrize("zones", [True, False])
def test_detections_in_an_exclusion_zone_start_no_track_and_tracks_are_not_reported_there(zones) -> None:  # noqa: ANN001
    """A steady false alarm on the island (a sign post) and a car driving across it: with the zone, no
    object is ever reported inside it (the false alarm is dropped before fusion, the car's track
    coasts across unreported), the ring traffic is unaffected; without it, both show up there."""
    models = _models()
    world = {"now": _ring(0.0)}
    tracker, _ = build_tracker("cv")
    pipe = Pipeline("state-ellsworth", ENU, models, ProjectingDetector(models, world), tracker, all_camera_ids=list(QUARTERS),
                    exclusion_zones=[ISLAND] if zones else ())  # fmt: skip
    base = 1_700_000_000 * S
    inside_reports, ring_counts = 0, []
    for k in range(14):
        t = k * 0.4
        car = np.array([[-14.0 + 4.0 * t, 1.0]])  # 10 m/s west to east: inside the island for k = 4..8
        world["now"] = np.vstack([_ring(t), [[2.0, 3.0]], car if car[0, 0] < 8.0 else np.zeros((0, 2))])
        out = pipe.step(_frames(models, base + int(t * S)), seq=k)
        xy = np.array([(o.x_m, o.y_m) for o in out.vehicle_list.objects]).reshape(-1, 2)
        inside_reports += int(points_in_polygon(xy, ISLAND).sum())
        ring_counts.append(int((np.hypot(xy[:, 0], xy[:, 1]) > 15.0).sum()))
    assert ring_counts[-1] == 6, "the ring's six vehicles are tracked either way"
    if zones:
        assert inside_reports == 0
        assert pipe.counters.detections_excluded >= 14 and pipe.counters.reports_excluded >= 1
    else:
        assert inside_reports >= 10 and pipe.counters.detections_excluded == 0


class LampHeadDetector(ProjectingDetector):
    """As ProjectingDetector, plus one confident box at fixed pixels of NE's frame: its lamp head."""

    LAMP_XYXY = (870.0, 570.0, 930.0, 600.0)  # its ground point is ~48 m out in the NE quarter, off the ring

    def detect_frames(self, frames: Mapping[str, object]) -> dict[str, FrameResult]:
        out = super().detect_frames(frames)
        if "NE" in out:
            d = out["NE"].detections
            out["NE"] = FrameResult("NE", Detections(np.vstack([d.xyxy, [self.LAMP_XYXY]]), np.append(d.class_id, 0),
                                                     np.append(d.confidence, 0.9)))  # fmt: skip
        return out


@pytest.mark.parametrize("masked", [True, False])
def test_a_box_on_the_cameras_own_lamp_head_is_dropped_not_tracked(masked) -> None:  # noqa: ANN001
    """The lamp head is boxed in every frame at the same pixels: a phantom vehicle at one ground
    point for as long as the camera runs. With NE's clutter mask over it, no track there, and the
    ring traffic is unaffected."""
    import dataclasses

    from msight_edge_perception.geometry.clutter import CameraClutter

    models = _models()
    x0, y0, x1, y1 = LampHeadDetector.LAMP_XYXY
    ghost = models["NE"].localizer.pixels_to_enu(np.array([[(x0 + x1) / 2, y1]]), None).enu_m[0]
    if masked:
        lamp = [[x0 - 10, y0 - 10], [x1 + 10, y0 - 10], [x1 + 10, y1 + 10], [x0 - 10, y1 + 10]]
        models["NE"] = dataclasses.replace(models["NE"], clutter=CameraClutter([lamp], 5, models["NE"].frame_hw))
    world = {"now": _ring(0.0)}
    tracker, _ = build_tracker("cv")
    pipe = Pipeline("state-ellsworth", ENU, models, LampHeadDetector(models, world), tracker, all_camera_ids=list(QUARTERS))
    base = 1_700_000_000 * S
    for k in range(8):
        world["now"] = _ring(k * 0.4)
        out = pipe.step(_frames(models, base + int(k * 0.4 * S)), seq=k)
    xy = np.array([(o.x_m, o.y_m) for o in out.vehicle_list.objects]).reshape(-1, 2)
    at_ghost = int((np.hypot(*(xy - ghost).T) < 2.0).sum())
    assert np.isfinite(ghost).all() and int((np.hypot(xy[:, 0], xy[:, 1]) > 15.0).sum()) >= 6
    if masked:
        assert at_ghost == 0 and pipe.counters.detections_on_clutter == 8
    else:
        assert at_ghost == 1 and pipe.counters.detections_on_clutter == 0


class HidingDetector(ProjectingDetector):
    """As ProjectingDetector, but one camera misses the road users in ``hidden`` (their indices)."""

    def __init__(self, models: dict, world_xy: Mapping[str, np.ndarray], camera: str) -> None:
        super().__init__(models, world_xy)
        self.camera, self.hidden = camera, set()

    def detect_frames(self, frames: Mapping[str, object]) -> dict[str, FrameResult]:
        full = self.world["now"]
        out = {}
        for cam in frames:
            keep = [i for i in range(len(full)) if cam != self.camera or i not in self.hidden]
            self.world["now"] = full[keep]
            out.update(super().detect_frames({cam: frames[cam]}))
        self.world["now"] = full
        return out


@pytest.mark.parametrize("continues", [True, False])
def test_a_refused_fallback_continues_the_track_its_owner_missed(continues) -> None:  # noqa: ANN001
    """The owner (NE) misses P for 6 cycles; NW and SE still see it, but as a fallback it is refused:
    Q, 4.5 m away in the next lane, is an object. Offered to the low-score stage, it keeps P's id."""
    models = _models()
    world = {"now": np.zeros((2, 2))}
    det = HidingDetector(models, world, camera="NE")
    tracker, _ = build_tracker("cv")
    pipe = Pipeline("state-ellsworth", ENU, models, det, tracker, all_camera_ids=list(QUARTERS),
                    fallback_continues=continues)  # fmt: skip
    base = 1_700_000_000 * S
    ids = []
    for k in range(11):
        y = 5.0 + 2.0 * k  # both drive north at 5 m/s, P at x = 12 m, Q in the next lane
        world["now"] = np.array([[12.0, y], [16.5, y]])
        det.hidden = {0} if k >= 5 else set()
        out = pipe.step(_frames(models, base + int(k * 0.4 * S)), seq=k)
        ids.append({o.track_id for o in out.vehicle_list.objects})
    assert len(ids[4]) == 2
    if continues:
        assert ids[-1] == ids[4], "P kept its track through the owner's misses"
        assert len(out.vehicle_list.objects) == 2, "and nothing was doubled"
    else:
        assert len(ids[-1] & ids[4]) == 1, "refused and dropped: P's track ended"


def test_pipeline_goes_on_when_cameras_drop_out_and_clocks_misbehave() -> None:
    models = _models()
    world = {"now": _ring(0.0)}
    det = ProjectingDetector(models, world)
    pipe = _pipeline(models, det)
    base = 1_700_000_000 * S
    for k in range(5):
        world["now"] = _ring(k * 0.4)
        pipe.step(_frames(models, base + int(k * 0.4 * S)), seq=k)
    # NE and NW go down: the others still publish, and cover their quarters where they see.
    out = pipe.step(_frames(["SE", "SW"], base + int(5 * 0.4 * S)), seq=5)
    assert out.vehicle_list.cameras == ["SE", "SW"]
    # A repeated capture time (clock stuck) is bumped, not refused.
    out = pipe.step(_frames(["SE", "SW"], base + int(5 * 0.4 * S)), seq=6)
    assert pipe.counters.clock_bumps == 1 and out.tracker_t_ns > base + int(5 * 0.4 * S)
    # A long gap (everything out for a minute) resets the tracker instead of coasting.
    out = pipe.step(_frames(models, base + 70 * S), seq=7)
    assert pipe.counters.tracker_resets == 1 and len(out.vehicle_list.objects) == 0
    # No camera at all: a valid, empty list.
    out = pipe.step({}, seq=8)
    assert out.vehicle_list.objects == [] and out.vehicle_list.cameras == []


def test_a_camera_clock_set_back_resets_the_tracker_instead_of_freezing_its_time() -> None:
    # A single camera whose clock guard re-based onto a clock set back 60 s: the list time goes back
    # once; the tracker starts again on the new time instead of advancing 1 ms a cycle for 60 s.
    models = _models(("NE",))
    world = {"now": _ring(0.0)}
    pipe = _pipeline(models, ProjectingDetector(models, world))
    base = 1_700_000_000 * S
    times = [base + int(k * 0.4 * S) for k in range(5)] + [base + int(k * 0.4 * S) - 60 * S for k in range(5, 10)]
    outs = []
    for k, t in enumerate(times):
        world["now"] = _ring(k * 0.4)
        outs.append(pipe.step(_frames(["NE"], t), seq=k))
    assert pipe.counters.tracker_resets == 1 and pipe.counters.clock_bumps == 0
    assert [o.tracker_t_ns for o in outs[5:]] == times[5:], "the tracker runs on the camera's time again"
    assert len(outs[-1].vehicle_list.objects) > 0, "and tracks again"


def test_pipeline_without_detector_or_calibration_publishes_empty_lists() -> None:
    models = _models(("NE",))
    pipe = _pipeline(models, None)
    out = pipe.step(_frames(["NE", "NW"], 1_700_000_000 * S), seq=0)
    assert out.vehicle_list.objects == [] and out.detections == {}
    assert out.vehicle_list.cameras == []


def test_pipeline_skips_a_camera_whose_frame_the_detector_refused() -> None:
    models = _models(("NE", "SW"))

    class Refusing:
        def detect_frames(self, frames):  # noqa: ANN001, ANN202
            return {c: FrameResult(c, None, "frame is 64x48, expected 1280x960") for c in frames}

    pipe = _pipeline(models, Refusing())
    out = pipe.step(_frames(["NE", "SW"], 1_700_000_000 * S), seq=0)
    assert out.vehicle_list.cameras == [] and out.detections["NE"].error.startswith("frame is")


@pytest.mark.parametrize(
    ("arrival_ms", "expected_ms"),
    [
        ([13, 34, 80, 129], 193),  # the real cameras' phases: open after the 84 ms gap, before 13 (+200)
        ([5.7, 12.9, 21.1, 34.4], 185.7),  # the twin's clock offsets: nearly in lockstep
        ([0, 100], 80),  # two cameras half a period apart: equal gaps, the first one wins
    ],
)
def test_cycle_window_opens_after_the_largest_phase_gap(arrival_ms, expected_ms) -> None:  # noqa: ANN001
    from msight_edge_perception.service import window_phase_ns

    ms = 1_000_000
    base = 1_700_000_000 * S  # any multiple of the period
    phase = window_phase_ns([base + int(a * ms) for a in arrival_ms], 200 * ms, 20 * ms)
    assert phase == pytest.approx(expected_ms * ms, abs=1000)


def _greedy_dedup_keep(enu: np.ndarray, class_id: np.ndarray, score: np.ndarray, valid: np.ndarray,
                       vehicle_m: float, vru_m: float) -> np.ndarray:  # fmt: skip
    """The rule written out pair by pair: best score first, a detection is dropped when a kept one
    of its group (vehicle or VRU) lies closer than the group's radius; invalid rows stay."""
    keep = np.ones(len(enu), dtype=bool)
    kept: list[int] = []
    for i in sorted(np.nonzero(valid)[0], key=lambda k: -score[k]):
        vru = class_id[i] == 2
        radius = vru_m if vru else vehicle_m
        if any((class_id[j] == 2) == vru and np.hypot(*(enu[i] - enu[j])) < radius for j in kept):
            keep[i] = False
        else:
            kept.append(i)
    return keep


def test_dedup_ground_is_greedy_ground_nms_per_group() -> None:
    # Two cars 1 m apart (the weaker goes), a pedestrian next to them (other group: stays), two
    # pedestrians 0.3 m apart (the weaker goes), an invalid row (stays, untouched).
    enu = np.array([[0.0, 0.0], [1.0, 0.0], [0.5, 0.5], [10.0, 0.0], [10.3, 0.0], [np.nan, np.nan]])
    dets = CameraDetections(enu, np.tile([0.1, 0.0, 0.1], (6, 1)), np.array([0, 1, 2, 2, 2, 0]),
                            np.array([0.5, 0.9, 0.8, 0.7, 0.6, 0.4]), np.array([True] * 5 + [False]))  # fmt: skip
    out = dedup_ground(dets, vehicle_m=2.0, vru_m=0.5)
    np.testing.assert_array_equal(out.confidence, [0.9, 0.8, 0.7, 0.4])
    rng = np.random.default_rng(5)
    for _ in range(200):
        n = int(rng.integers(0, 40))
        enu = rng.uniform(-15, 15, (n, 2))
        class_id, score = rng.integers(0, 3, n), rng.choice(np.linspace(0.05, 1.0, 8), n)  # ties included
        valid = rng.random(n) > 0.1
        enu[~valid] = np.nan
        dets = CameraDetections(enu, np.tile([0.1, 0.0, 0.1], (n, 1)), class_id, score, valid)
        keep = _greedy_dedup_keep(enu, class_id, score, valid, 2.5, 0.8)
        out = dedup_ground(dets, vehicle_m=2.5, vru_m=0.8)
        np.testing.assert_array_equal(out.enu_m, enu[keep])
        np.testing.assert_array_equal(out.confidence, score[keep])


class _FixedTracks:
    """Stands in for the tracker: every update returns the same ``TrackSet``."""

    predictor = None

    def __init__(self, tracks) -> None:  # noqa: ANN001
        self.tracks = tracks

    def update(self, detections, t_ns, low=None):  # noqa: ANN001, ANN201
        return self.tracks

    def reset(self) -> None: ...

    def confirmed_xy(self) -> np.ndarray:
        return np.zeros((0, 2))


def _track_set(n: int, misses: np.ndarray):  # noqa: ANN202
    from msight_edge_perception.tracking.tracks import TrackSet

    xy = np.column_stack([np.arange(n) % 40 * 4.0 - 80.0, np.arange(n) // 40 * 4.0 - 80.0])
    return TrackSet(0, np.arange(n, dtype=np.int64), xy, np.zeros((n, 2)), np.full(n, np.nan), np.full(n, 4.6),
                    np.full(n, 1.9), np.zeros(n, np.int64), np.ones(n), np.tile([0.5, 0.0, 0.5], (n, 1)),
                    np.asarray(misses, np.int64), np.zeros((n, 0, 2)), np.zeros((n, 0, 2)))  # fmt: skip


def test_more_than_max_objects_keeps_the_tracks_detected_now_before_the_coasting_ones() -> None:
    """Before: the first 1024 in the tracker's order, i.e. the older tracks coasting through a miss
    (stale positions) were sent and tracks detected in this very cycle were dropped."""
    from msight_shared.contracts import MAX_OBJECTS

    n = MAX_OBJECTS + 100
    misses = np.zeros(n, np.int64)
    misses[:300] = [1, 2] * 150  # the oldest 300 coast
    pipe = Pipeline("state-ellsworth", ENU, _models(), None, _FixedTracks(_track_set(n, misses)),  # type: ignore[arg-type]
                    all_camera_ids=list(QUARTERS))  # fmt: skip
    vl = pipe.step_detections(_frames(["NE"], 1_700_000_000 * S), {}, seq=0).vehicle_list
    ids = [o.track_id for o in vl.objects]
    assert len(ids) == MAX_OBJECTS and pipe.counters.objects_truncated == 100
    assert set(range(300, n)) <= set(ids), "every track detected in this cycle is sent"
    assert set(ids) - set(range(300, n)) == set(range(0, 300, 2)) | set(range(1, 100, 2)), "then the fewest misses, oldest first"
    assert ids == sorted(ids), "in the tracker's order"


def test_a_wall_clock_stepped_back_between_done_and_publish_still_gives_a_valid_list() -> None:
    t = 1_700_000_000 * S
    clock = iter([t + 10_000, t + 5_000])  # done, then publish: NTP stepped the clock back in between
    models = _models(("NE",))
    pipe = Pipeline("state-ellsworth", ENU, models, None, build_tracker("cv")[0], clock_ns=lambda: next(clock))
    vl = pipe.step_detections(_frames(["NE"], t), {}, seq=0).vehicle_list
    assert vl.capture_time_ns <= vl.perception_done_ns <= vl.publish_time_ns


def test_a_camera_outside_the_regions_square_still_gets_a_region_for_any_subset() -> None:
    """B stands 100 m up the north approach, behind C, outside the square the regions span (60 m):
    with D down, its nearest-camera cell within that square was empty and fusion raised on it."""
    from types import SimpleNamespace

    from msight_edge_perception.geometry.fusion import FusionSettings, fuse

    def cam(x: float, y: float, roi) -> SimpleNamespace:  # noqa: ANN001
        return SimpleNamespace(position_enu_m=np.array([x, y]), roi_enu_m=np.asarray(roi, dtype=np.float64))

    cams = {"A": cam(0, 0, [[-30, -30], [30, -30], [30, 30], [-30, 30]]), "B": cam(0, 100, [[-10, 40], [10, 40], [10, 60], [-10, 60]]),
            "C": cam(0, 50, [[-20, 30], [20, 30], [20, 60], [-20, 60]]), "D": cam(-40, 0, [[-60, -30], [-30, -30], [-30, 30], [-60, 30]])}  # fmt: skip
    regions = RegionPlanner(cams, list(cams)).regions(["A", "B", "C"])  # type: ignore[arg-type]
    assert all(len(r) >= 3 for r in regions.values())
    assert points_in_polygon(np.array([[0.0, 90.0]]), regions["B"])[0]
    det = CameraDetections(np.array([[0.0, 90.0]]), np.array([[0.5, 0.0, 0.5]]), np.array([0]), np.array([0.9]))
    assert len(fuse({"B": det}, {"B": regions["B"]}, FusionSettings())) == 1
