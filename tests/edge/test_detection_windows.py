"""Detection windows in the cycle: planned from the regions, the fusion band and the fallback range,
so the lists are those of whole frames, with fewer pixels detected."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import pytest

from msight_edge_perception.detection.detections import Detections
from msight_edge_perception.detection.detector import FrameResult
from msight_edge_perception.detection.letterbox import DetectionWindow
from msight_edge_perception.geometry.fusion import distance_to_polygon, points_in_polygon
from msight_edge_perception.geometry.windows import frame_bounds_px, ground_samples
from msight_edge_perception.pipeline import Pipeline, RegionPlanner, WindowPlanner, build_tracker, camera_model
from msight_edge_perception.sources import Frame
from msight_shared.geodesy import EnuFrame

cameras_mod = pytest.importorskip("msight_sim.cameras", reason="msight-sim provides the test camera models")
ENU = EnuFrame(42.22941, -83.73897, 0.0)
S = 1_000_000_000
QUARTERS = {"NE": [[0, 0], [90, 0], [90, 90], [0, 90]], "NW": [[0, 0], [0, 90], [-90, 90], [-90, 0]],
            "SE": [[0, 0], [0, -90], [90, -90], [90, 0]], "SW": [[0, 0], [-90, 0], [-90, -90], [0, -90]]}  # fmt: skip


def _models() -> dict:
    return {c: camera_model(c, cameras_mod.plausible_camera(c, np.zeros(2)).geometry, QUARTERS[c], ENU) for c in QUARTERS}


class WindowedProjector:
    """Test double of a free-size detector: boxes around the true ground points the camera sees,
    and, given windows, only those whose box centre is inside its camera's window."""

    resizable = True
    input_hw = (480, 640)

    def __init__(self, models: dict, world: Mapping[str, np.ndarray]) -> None:
        self.models, self.world = models, world
        self.windows_seen: list[dict] = []

    def check_windows(self, windows: Mapping[str, DetectionWindow]) -> None:
        pass

    def detect_frames(self, frames: Mapping[str, object], windows: Mapping[str, DetectionWindow] | None = None) -> dict[str, FrameResult]:
        self.windows_seen.append(dict(windows or {}))
        out = {}
        for cam in frames:
            uv, ok = self.models[cam].localizer.camera.project_enu(self.world["now"])
            win = (windows or {}).get(cam)
            if win is not None:
                fh, fw = win.span_hw
                ok &= (uv[:, 0] >= win.x0) & (uv[:, 0] < win.x0 + fw) & (uv[:, 1] >= win.y0) & (uv[:, 1] < win.y0 + fh)
            uv = uv[ok]
            xyxy = np.column_stack([uv - 3.0, uv + 3.0]).astype(np.float32)
            out[cam] = FrameResult(cam, Detections(xyxy, np.zeros(len(uv), np.int64), np.full(len(uv), 0.9, np.float32)))
        return out


def _traffic(t_s: float) -> np.ndarray:
    """Vehicles on a ring, on the quarter borders, far out, and beside the cameras."""
    a = np.arange(8) * 2 * np.pi / 8 + t_s / 3.0
    ring = np.column_stack([20.0 * np.cos(a), 20.0 * np.sin(a)])
    border = np.array([[1.0, 35.0], [-1.5, -42.0], [44.0, 0.5], [-47.0, -1.0]]) + [0.0, 4.0 * t_s]
    far = np.array([[60.0, 55.0], [-70.0, 40.0], [52.0, -64.0], [-58.0, -58.0]])
    return np.vstack([ring, border, far])


def _run(windows_on: bool, cams=tuple(QUARTERS)) -> tuple[list, WindowedProjector]:  # noqa: ANN001
    models = _models()
    world = {"now": _traffic(0.0)}
    det = WindowedProjector(models, world)
    tracker, _ = build_tracker("cv")
    pipe = Pipeline("state-ellsworth", ENU, models, det, tracker, all_camera_ids=list(QUARTERS), detection_windows=windows_on)
    lists = []
    for k in range(10):
        world["now"] = _traffic(k * 0.4)
        frames = {c: Frame(c, np.zeros((960, 1280, 3), np.uint8), int((1_700_000_000 + k * 0.4) * S), 0, k) for c in cams}
        out = pipe.step(frames, seq=k)
        lists.append(sorted((round(o.x_m, 6), round(o.y_m, 6)) for o in out.vehicle_list.objects))
    return lists, det


@pytest.mark.parametrize("cams", [tuple(QUARTERS), ("NE", "SW"), ("NE",)])
def test_windows_give_the_lists_of_whole_frames(cams) -> None:  # noqa: ANN001
    whole, det_whole = _run(False, cams)
    windowed, det = _run(True, cams)
    assert all(w == {} for w in det_whole.windows_seen), "windows off: none passed"
    assert windowed == whole and len(whole[-1]) >= 8
    if len(cams) == 4:
        wins = det.windows_seen[-1]
        assert set(wins) == set(cams)
        assert all(w.input_hw[1] < 640 for w in wins.values()), "the plausible rig's quarters need less than the whole width"


def test_the_planner_follows_the_cameras_present_and_their_alignment() -> None:
    models = _models()
    regions = RegionPlanner(models, list(QUARTERS))
    det = WindowedProjector(models, {"now": np.zeros((0, 2))})
    planner = WindowPlanner(models, regions, det, margin_m=4.0, fallback_range_m=50.0)
    four = planner.windows(list(QUARTERS))
    assert planner.windows(list(QUARTERS)) is four, "cached while nothing changes"
    alone = planner.windows(["NE"]).get("NE")
    site = regions.regions(["NE"])["NE"]  # alone, NE's region is the whole site
    need = frame_bounds_px(models["NE"].localizer.camera, ground_samples(models["NE"].localizer.camera, site, grow_m=4.0, disk_radius_m=50.0))
    assert need is not None
    if alone is not None:
        fh, fw = alone.span_hw
        assert alone.x0 <= need[0] and need[2] <= alone.x0 + fw and alone.y0 <= need[1] and need[3] <= alone.y0 + fh
    shift = np.array([[1.0, 0.0, 40.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])  # frame -> standard: the frame moved 40 px left
    moved = planner.windows(list(QUARTERS), {"NE": shift})
    assert moved is not four
    assert moved["NE"].x0 < four["NE"].x0 and moved["NE"].x0 % 64 == 0, "follows the frame, on the grid"
    assert moved["NW"] == four["NW"]
    off = WindowPlanner(models, regions, object(), margin_m=4.0, fallback_range_m=50.0)
    assert off.windows(list(QUARTERS)) == {}, "a detector without free input size: whole frames"
    singular = np.zeros((3, 3))
    broken = planner.windows(list(QUARTERS), {"NE": singular})
    assert "NE" not in broken and set(broken) == {"NW", "SE", "SW"}, "a broken transform: NE is detected whole, the others as planned"


class BrokenGeometryPlanner(WindowPlanner):
    def _plan(self, present, alignments):  # noqa: ANN001, ANN202
        raise ValueError("region must be a polygon")


def test_a_planning_failure_means_whole_frames_not_a_failed_cycle() -> None:
    models = _models()
    det = WindowedProjector(models, {"now": np.zeros((0, 2))})
    planner = BrokenGeometryPlanner(models, RegionPlanner(models, list(QUARTERS)), det, margin_m=4.0, fallback_range_m=50.0)
    assert planner.windows(list(QUARTERS)) == {}


def test_ground_samples_cover_the_region_and_its_bounds_hold_them() -> None:
    cam = _models()["NE"].localizer.camera
    region = np.asarray(QUARTERS["NE"], float)
    strict = ground_samples(cam, region, grow_m=0.0, reach_m=0.0, heights_m=(0.0,))
    grown = ground_samples(cam, region, grow_m=4.0, disk_radius_m=50.0)
    assert (points_in_polygon(strict[:, :2], region) | (distance_to_polygon(strict[:, :2], region) < 1e-9)).all()
    assert len(grown) > len(strict) and set(np.unique(grown[:, 2])) == {0.0, 2.0, 4.5}
    b_strict, b_grown = frame_bounds_px(cam, strict), frame_bounds_px(cam, grown)
    assert b_strict is not None and b_grown is not None
    assert b_grown[0] <= b_strict[0] and b_grown[1] <= b_strict[1] and b_grown[2] >= b_strict[2] and b_grown[3] >= b_strict[3]
    uv, ok = cam.project_enu(grown)
    uv = uv[ok]
    assert (uv[:, 0] >= b_grown[0]).all() and (uv[:, 0] <= b_grown[2]).all()
    assert frame_bounds_px(cam, np.zeros((0, 3))) is None
    with pytest.raises(ValueError, match="polygon"):
        ground_samples(cam, np.zeros((2, 2)), grow_m=1.0)
