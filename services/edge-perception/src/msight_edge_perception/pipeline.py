"""One perception cycle: the cameras' frames -> detections -> ground positions -> fusion -> tracks
+ predictions -> one ``VehicleList`` with its per-stage times (paper: Perception Algorithm).

Contract of ``Pipeline.step(frames, seq)``: call it once per cycle from one thread, with the frame
each camera contributes to this cycle (cameras without a fresh frame are simply absent). It never
raises on bad frames or missing cameras: a frame the detector refuses is skipped and counted by the
detector, a camera without a calibration is not detected at all, and the tracker advances with
whatever was seen (also nothing). Capture times that do not increase are bumped (and counted), a
gap longer than ``reset_gap_s`` (forward or back) resets the tracker, so a clock jump can never crash
the cycle.

Regions of interest: with every configured camera present, each camera keeps its region from the
site file (the paper's quarters). When some are missing (a camera down, or an evaluation subset
such as NE + SW), the remaining cameras split the plane by nearest camera (a Voronoi partition of
their ground positions, clipped to the site's extent), so a dead camera's quarter is covered by
its neighbours as far as they can see, instead of being dropped.

Detection windows: the detector looks only at the part of each frame that holds the ground this
cycle can use from that camera (its region and fusion band, the fallback range: ``WindowPlanner``),
planned for the cameras present, when the model's input size is free. ``detection_windows=False``
looks at whole frames.

Camera clutter (``geometry/clutter.py``): a box lying mostly on the camera's own pole, lamp head
or sensor box is dropped before localization.

Exclusion zones (the site's ``exclusion_zones``): ground no road user can be on. Detections there
are dropped before fusion (regular and low-score ones), so they neither start nor continue a track,
and a track whose reported position lies in one (one coasting across it) is left out of the list.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from msight_edge_perception.detection.detections import Detections
from msight_edge_perception.detection.detector import FrameResult, ModelError
from msight_edge_perception.detection.letterbox import DetectionWindow, fit_windows
from msight_edge_perception.geometry.clutter import MAX_SHARE as CLUTTER_MAX_SHARE
from msight_edge_perception.geometry.clutter import CameraClutter, boxes_in_standard
from msight_edge_perception.geometry.fusion import (
    CameraDetections,
    FusedDetections,
    FusionSettings,
    fuse,
    points_in_polygon,
)
from msight_edge_perception.geometry.localize import CameraLocalizer
from msight_edge_perception.geometry.windows import frame_bounds_px, ground_samples
from msight_edge_perception.sources import Frame
from msight_edge_perception.tracking.detections import GroundDetections
from msight_edge_perception.tracking.tracker import IdCounter, Tracker, TrackerConfig
from msight_edge_perception.tracking.tracks import TrackSet
from msight_shared.camera import CalibrationModel, FisheyeCamera
from msight_shared.contracts import MAX_OBJECTS, VehicleList
from msight_shared.geodesy import EnuFrame

log = logging.getLogger(__name__)
FloatArray = NDArray[np.float64]
NS_PER_MS = 1_000_000
STAGES = ("detect", "localize", "fuse", "track", "predict", "encode")


class FrameDetector(Protocol):
    """What the pipeline needs of a detector (``OnnxDetector`` has it): one batched call per cycle.
    ``windows`` is passed only to a detector with ``resizable`` true (``check_windows``, ``input_hw``)."""

    def detect_frames(self, frames: Mapping[str, object],
                      windows: Mapping[str, DetectionWindow] | None = None) -> dict[str, FrameResult]: ...


@dataclass(frozen=True)
class CameraModel:
    """One camera as the pipeline sees it: its localizer, ground position, region, and frame size."""

    camera_id: str
    localizer: CameraLocalizer
    roi_enu_m: FloatArray  # (K, 2) site ENU polygon from the site file
    source: str = ""  # where the geometry came from (calibration file, twin rig)
    clutter: CameraClutter | None = None  # things fixed to the camera, whose boxes are dropped

    @property
    def position_enu_m(self) -> FloatArray:
        return np.asarray(self.localizer.camera.centre_enu_m[:2], dtype=np.float64)

    @property
    def frame_hw(self) -> tuple[int, int]:
        w, h = self.localizer.camera.image_size_px
        return int(h), int(w)


# -- regions ---------------------------------------------------------------------------------------


def _clip_half_plane(poly: FloatArray, normal: FloatArray, offset: float) -> FloatArray:
    """Sutherland-Hodgman: the part of convex ``poly`` where ``p . normal <= offset``."""
    out: list[FloatArray] = []
    n = len(poly)
    for i in range(n):
        a, b = poly[i], poly[(i + 1) % n]
        da, db = a @ normal - offset, b @ normal - offset
        if da <= 0:
            out.append(a)
        if (da < 0 < db) or (db < 0 < da):
            out.append(a + (b - a) * (da / (da - db)))
    return np.array(out).reshape(-1, 2)


def nearest_camera_regions(positions_enu_m: Mapping[str, FloatArray], extent_m: float) -> dict[str, FloatArray]:
    """Voronoi cells of the cameras' ground positions inside the square of half-side ``extent_m``.

    Each cell is where that camera is the nearest one: the natural hand-over for a camera subset.
    """
    square = np.array([[-extent_m, -extent_m], [extent_m, -extent_m], [extent_m, extent_m], [-extent_m, extent_m]], dtype=np.float64)
    cells = {}
    for cam, p in positions_enu_m.items():
        cell = square
        for other, q in positions_enu_m.items():
            if other == cam or np.allclose(p, q):
                continue
            normal = np.asarray(q, float) - np.asarray(p, float)
            cell = _clip_half_plane(cell, normal, float(normal @ (np.asarray(p, float) + np.asarray(q, float)) / 2.0))
        cells[cam] = cell
    return cells


class RegionPlanner:
    """Regions of interest for whichever subset of cameras delivered this cycle (cached per subset)."""

    def __init__(self, cameras: Mapping[str, CameraModel], all_camera_ids: Sequence[str]) -> None:
        self.cameras = dict(cameras)
        self.all_ids = frozenset(all_camera_ids)
        rois = [c.roi_enu_m for c in cameras.values()]
        self.extent_m = float(max(np.abs(r).max() for r in rois)) if rois else 90.0
        # ... and every camera: one outside the regions' square, behind another camera, got an
        # empty cell, and an empty polygon made fusion raise (every cycle of that subset lost).
        self.extent_m = max([self.extent_m, *(float(np.abs(c.position_enu_m).max()) + 1.0 for c in cameras.values())])
        self._cache: dict[frozenset[str], dict[str, FloatArray]] = {}

    def regions(self, present: Sequence[str]) -> dict[str, FloatArray]:
        key = frozenset(present)
        hit = self._cache.get(key)
        if hit is None:
            if key >= self.all_ids:
                hit = {c: self.cameras[c].roi_enu_m for c in key}
            else:
                hit = nearest_camera_regions({c: self.cameras[c].position_enu_m for c in key}, self.extent_m)
            self._cache[key] = hit
        return hit


# Bumped when window planning changes what is detected (the twin evaluation's cached detections).
WINDOW_PLAN_VERSION = 2


class WindowPlanner:
    """Detection windows for the cameras present and their current alignments.

    A camera's window holds, seen at vehicle heights, the ground of its region for that subset of
    cameras grown by the fusion band, and the ground within the fallback range of it: every place
    a detection of it can be kept (``geometry/windows.py``). The ground is sampled once per subset;
    a new alignment (the camera moved against its calibration) only re-projects it. Empty when the
    detector cannot run windows (a fixed input size), when they would not be smaller than whole
    frames, or when planning fails (logged; whole frames are never wrong, only slower).

    Plan for the cameras that will deliver: a camera that drops out after planning hands its
    region to its neighbours (``RegionPlanner``), whose windows then hold only their own regions
    and the fallback range for that cycle.
    """

    def __init__(self, cameras: Mapping[str, CameraModel], regions: RegionPlanner, detector: object | None,
                 margin_m: float, fallback_range_m: float, pad_px: float = 16.0) -> None:  # fmt: skip
        self.cameras, self.regions, self.detector = dict(cameras), regions, detector
        self.margin_m, self.fallback_range_m, self.pad_px = margin_m, fallback_range_m, pad_px
        self.enabled = bool(getattr(detector, "resizable", False))
        self._samples: dict[tuple[frozenset[str], str], FloatArray] = {}
        # per set of cameras: the alignments planned with (compared by identity) and the windows
        self._plans: dict[frozenset[str], tuple[dict[str, object | None], dict[str, DetectionWindow]]] = {}

    def windows(self, present: Sequence[str], alignments: Mapping[str, object | None] | None = None) -> dict[str, DetectionWindow]:
        key = frozenset(c for c in present if c in self.cameras)
        if not self.enabled or not key:
            return {}
        align = {c: (alignments or {}).get(c) for c in key}
        hit = self._plans.get(key)
        if hit is not None and all(hit[0][c] is align[c] for c in key):
            return hit[1]
        try:
            windows = self._plan(key, align)
        except Exception as exc:  # a broken geometry or alignment must not fail the cycle: whole frames
            log.warning("detection windows for %s could not be planned, whole frames are detected: %s", sorted(key), exc)
            windows = {}
        if windows and (hit is None or hit[1] != windows):  # said once per change, not at every alignment update
            hw = next(iter(windows.values())).input_hw
            log.info("detection windows for %s: %d x %d network pixels of %d x %d (%s)", sorted(key), hw[1], hw[0],
                     self.detector.input_hw[1], self.detector.input_hw[0],  # type: ignore[union-attr]
                     ", ".join(f"{c} from ({w.x0}, {w.y0})" for c, w in sorted(windows.items())))  # fmt: skip
        self._plans[key] = (align, windows)
        return windows

    def _plan(self, present: frozenset[str], alignments: Mapping[str, object | None]) -> dict[str, DetectionWindow]:
        regions = self.regions.regions(sorted(present))
        bounds = {}
        for c in present:
            samples = self._samples.get((present, c))
            if samples is None:
                samples = ground_samples(self.cameras[c].localizer.camera, regions[c], grow_m=self.margin_m,
                                         disk_radius_m=self.fallback_range_m)  # fmt: skip
                self._samples[(present, c)] = samples
            bounds[c] = self._bounds(c, samples, alignments.get(c))
        windows = fit_windows(bounds, {c: self.cameras[c].frame_hw for c in present},
                              tuple(self.detector.input_hw), self.pad_px)  # type: ignore[union-attr]
        try:
            self.detector.check_windows(windows)  # type: ignore[union-attr]
        except ModelError as exc:
            log.warning("detection windows off, whole frames are detected: %s", exc)
            self.enabled = False
            return {}
        return windows

    def _bounds(self, cam: str, samples: FloatArray, alignment: object | None) -> tuple[float, float, float, float] | None:
        """The samples' pixel box in the live frame: through the turned camera of a ray-model
        alignment, or the inverse of a homography alignment (frame -> standard image)."""
        camera = self.cameras[cam].localizer.camera
        if alignment is None:
            return frame_bounds_px(camera, samples)
        if getattr(alignment, "is_ray_model", False):
            return frame_bounds_px(alignment.aligned_camera(camera), samples)  # type: ignore[attr-defined]
        h = np.asarray(getattr(alignment, "frame_to_standard", alignment), dtype=np.float64)
        try:
            return frame_bounds_px(camera, samples, np.linalg.inv(h))
        except np.linalg.LinAlgError:
            return None  # a broken transform: that camera is detected whole


def default_window_planner(cameras: Mapping[str, CameraModel], detector: object | None) -> WindowPlanner:
    """The planner of a pipeline with the service's default fusion band and fallback range, every
    camera of ``cameras`` configured (what the evaluation's capture and the benchmarks detect through)."""
    return WindowPlanner(cameras, RegionPlanner(cameras, list(cameras)), detector, FusionSettings().margin_m,
                         Pipeline.fallback_range_m)  # fmt: skip


# -- the cycle -------------------------------------------------------------------------------------


class TimedPredictor:
    """Wraps a ``MotionPredictor`` and adds up the time of its calls, so the predictor's share of
    the tracker's time is reported as its own stage."""

    def __init__(self, inner: object) -> None:
        self.inner = inner
        self.name = inner.name  # type: ignore[attr-defined]
        self.n_past = inner.n_past  # type: ignore[attr-defined]
        self.n_future = inner.n_future  # type: ignore[attr-defined]
        self.dt_s = inner.dt_s  # type: ignore[attr-defined]
        self.elapsed_ms = 0.0

    def predict(self, past_enu_m: FloatArray) -> tuple[FloatArray, FloatArray]:
        t0 = time.perf_counter()
        try:
            return self.inner.predict(past_enu_m)  # type: ignore[attr-defined]
        finally:
            self.elapsed_ms += (time.perf_counter() - t0) * 1e3


@dataclass(frozen=True)
class CycleOutput:
    """Everything one cycle produced; ``vehicle_list`` is what goes on the wire."""

    vehicle_list: VehicleList
    tracks: TrackSet
    fused: FusedDetections
    per_camera: dict[str, CameraDetections]
    detections: dict[str, FrameResult]
    stages_ms: dict[str, float]
    tracker_t_ns: int


@dataclass
class PipelineCounters:
    cycles: int = 0
    clock_bumps: int = 0  # cycles whose capture time did not increase (bumped by 1 ms)
    tracker_resets: int = 0
    objects_truncated: int = 0
    detections_excluded: int = 0  # dropped before fusion: on ground of an exclusion zone
    detections_on_clutter: int = 0  # boxes lying mostly on a camera's own pole / lamp head
    reports_excluded: int = 0  # tracks not reported because their position is in an exclusion zone


def _ms(t0: float, t1: float) -> float:
    return max(0.0, (t1 - t0) * 1e3)


@dataclass
class Pipeline:
    """See the module docstring. ``detector`` may be None (no model): frames are then not detected,
    the lists stay empty and the service says why in the camera status."""

    site_id: str
    enu: EnuFrame
    cameras: dict[str, CameraModel]
    detector: FrameDetector | None
    tracker: Tracker
    fusion: FusionSettings = field(default_factory=FusionSettings)
    all_camera_ids: Sequence[str] | None = None  # the site's full set (regions); default: ``cameras``
    reset_gap_s: float = 3.0
    # Detections of one camera closer than this on the ground are one road user (the detector's
    # duplicate boxes on a small, distant vehicle that image-space NMS lets through): keep the
    # best. Vehicles (car, truck) among themselves; VRUs at ``dedup_vru_m``. Larger merges real
    # neighbours (two cars side by side are >= 3 m apart), smaller lets duplicates spawn tracks.
    dedup_vehicle_m: float = 2.0
    dedup_vru_m: float = 0.6
    # A camera's detection outside its region (and its fusion band) still counts when no fused
    # object is near it and it is within this range of the camera: the region's owner missed the
    # road user (occlusion, a weak detector near its nadir or rim). 0 turns this off (the paper's
    # strict split). Larger recovers more misses, but far detections are poorly localized.
    fallback_range_m: float = 50.0
    # ... when no fused object (or earlier fallback) is within this distance of it (m). Wider
    # suppresses more doubles of a vehicle the owner did see (poorly localized far views of it),
    # but a neighbour in the next lane (4-5 m) then hides a vehicle the owner missed.
    fallback_clear_m: float = 5.0
    # A fallback refused for that clearance is still offered to the tracker's low-score stage: it
    # can continue a confirmed track the owner missed (the probe whose neighbour in the next lane
    # the owner did see), never start one or double a matched vehicle. False: refused is dropped.
    fallback_continues: bool = True
    # Detections at or above this score are the regular ones (fused, start tracks); those below
    # it (down to the detector's own threshold) are fused on their own and can only continue a
    # confirmed track (the tracker's low-score stage, as in ByteTrack). 0: every detection is
    # regular (no low-score stage). A gap in a weak, far vehicle's detections then need not end
    # its track (an ID switch when it is found again), at the price of the odd false alarm
    # extending a track that already left.
    high_confidence: float = 0.0
    # Low-score detections farther than this from every confirmed track (at its last position)
    # are dropped before fusion: they cannot match (the tracker's low_gate_m plus a fast road
    # user's move in one cycle, 20 m/s * 0.4 s), and a real frame has many weak boxes.
    low_reach_m: float = 12.0
    clock_ns: Callable[[], int] = time.time_ns
    # Detect only the part of each frame that holds usable ground (module docstring); False: whole frames.
    detection_windows: bool = True
    # Polygons (V, 2) in site ENU metres where no road user can be (module docstring).
    exclusion_zones: Sequence[FloatArray] = ()

    def __post_init__(self) -> None:
        self.regions = RegionPlanner(self.cameras, self.all_camera_ids or list(self.cameras))
        self.windows = WindowPlanner(self.cameras, self.regions, self.detector if self.detection_windows else None,
                                     self.fusion.margin_m, self.fallback_range_m)  # fmt: skip
        self.counters = PipelineCounters()
        self.exclusion_zones = [np.asarray(z, dtype=np.float64).reshape(-1, 2) for z in self.exclusion_zones]
        self._last_t_ns: int | None = None
        self._timed = self.tracker.predictor if isinstance(self.tracker.predictor, TimedPredictor) else None

    def step(self, frames: Mapping[str, Frame], seq: int, alignments: Mapping[str, object | None] | None = None) -> CycleOutput:
        """Detect on the frames of calibrated cameras, then ``step_detections``."""
        usable = {c: f for c, f in frames.items() if c in self.cameras}
        t0 = time.perf_counter()
        results: dict[str, FrameResult] = {}
        if self.detector is not None and usable:
            images = {c: f.image_bgr for c, f in usable.items()}
            windows = self.windows.windows(list(usable), alignments)
            results = self.detector.detect_frames(images, windows) if windows else self.detector.detect_frames(images)
        detect_ms = _ms(t0, time.perf_counter())
        return self.step_detections(usable, results, seq, detect_ms=detect_ms, alignments=alignments)

    def step_detections(self, frames: Mapping[str, Frame], results: Mapping[str, FrameResult], seq: int,
                        detect_ms: float = 0.0, alignments: Mapping[str, object | None] | None = None) -> CycleOutput:  # fmt: skip
        """The rest of the cycle from per-camera detections (the evaluation replays cached ones).

        ``frames`` give each camera's capture and arrival times; ``alignments`` each camera's
        frame -> standard-image alignment (None or absent: none).
        """
        stages = {"detect": detect_ms}
        t = time.perf_counter()
        per_camera, low = self._localize(results, alignments or {})
        if self.exclusion_zones:
            per_camera, low = self._outside_zones(per_camera), self._outside_zones(low)
        t_loc = time.perf_counter()
        present = sorted(per_camera)
        regions = self.regions.regions(present)
        fused = fuse(per_camera, regions, self.fusion) if per_camera else FusedDetections.empty()
        blocked: list[tuple[str, int]] = []
        if self.fallback_range_m > 0 and per_camera:
            fused = add_fallbacks(fused, per_camera, regions, {c: self.cameras[c].position_enu_m for c in per_camera},
                                  self.fusion, self.fallback_range_m, self.fallback_clear_m,
                                  blocked=blocked if self.fallback_continues else None)  # fmt: skip
        low_fused = self._low_candidates(low, regions, fused, per_camera, blocked) if low or blocked else None
        t_fuse = time.perf_counter()
        capture_ns = min((f.capture_ns for f in frames.values()), default=None)
        tracker_t = self._tracker_time(capture_ns)
        if self._timed is not None:
            self._timed.elapsed_ms = 0.0
        ground = GroundDetections.from_fused(fused) if len(fused) else GroundDetections.empty()
        low_ground = GroundDetections.from_fused(low_fused) if low_fused is not None and len(low_fused) else None
        tracks = self.tracker.update(ground, tracker_t, low=low_ground)
        t_track = time.perf_counter()
        predict_ms = self._timed.elapsed_ms if self._timed is not None else 0.0
        stages.update(localize=_ms(t, t_loc), fuse=_ms(t_loc, t_fuse), track=max(0.0, _ms(t_fuse, t_track) - predict_ms),
                      predict=predict_ms)  # fmt: skip
        vl = self._vehicle_list(tracks, frames, present, seq, capture_ns, stages, t_track)
        self.counters.cycles += 1
        return CycleOutput(vl, tracks, fused, per_camera, dict(results), vl.stages_ms or {}, tracker_t)

    # -- stages ----------------------------------------------------------------------------------

    def _low_candidates(self, low: Mapping[str, CameraDetections], regions: Mapping[str, FloatArray], fused: FusedDetections,
                        regular: Mapping[str, CameraDetections] | None = None,
                        blocked: Sequence[tuple[str, int]] = ()) -> FusedDetections | None:  # fmt: skip
        """The weak boxes near a confirmed track, fused like the regular ones (own regions, no
        fallback), plus the ``blocked`` fallbacks (camera, index into ``regular``) near one, less
        those within the fusion gate of a regular object (a weaker duplicate of it).
        (A cheaper greedy merge instead of ``fuse`` scored 0.005 MOTA lower on seeds 7-9.)"""
        anchors = self.tracker.confirmed_xy()
        if len(anchors) == 0:
            return None

        def reachable(points: FloatArray) -> np.ndarray:
            return np.linalg.norm(points[:, None, :] - anchors[None, :, :], axis=-1).min(axis=1) <= self.low_reach_m

        per_camera = {}
        for cam, dets in low.items():
            if cam not in regions or len(dets) == 0:
                continue
            keep = np.nonzero(reachable(dets.enu_m) & dets.valid_mask())[0]
            if len(keep):
                per_camera[cam] = dedup_ground(dets.take(keep), self.dedup_vehicle_m, self.dedup_vru_m)
        cand = fuse(per_camera, {c: regions[c] for c in per_camera}, self.fusion) if per_camera else FusedDetections.empty()
        if blocked and regular is not None:
            refused = FusedDetections.from_sources(regular, blocked)
            cand = cand.concat(refused.take(np.nonzero(reachable(refused.enu_m))[0]))
        if len(cand) == 0:
            return None
        if len(fused) == 0:
            return cand
        gap = np.linalg.norm(cand.enu_m[:, None, :] - fused.enu_m[None, :, :], axis=-1).min(axis=1)
        return cand.take(np.nonzero(gap >= self.fusion.gate_m)[0])

    def _localize(self, results: Mapping[str, FrameResult],
                  alignments: Mapping[str, object | None]) -> tuple[dict[str, CameraDetections], dict[str, CameraDetections]]:  # fmt: skip
        """Each camera's boxes on the ground, split at ``high_confidence``: (the regular ones after
        ground NMS, the low-score ones). One localization call per camera for both: most of its
        cost is per call, not per point."""
        regular, low = {}, {}
        for cam, res in results.items():
            if res.detections is None or cam not in self.cameras:
                continue
            model, boxes = self.cameras[cam], res.detections
            if model.clutter is not None and len(boxes):
                std = boxes_in_standard(boxes.xyxy, alignments.get(cam), model.localizer.camera)
                on = model.clutter.share(std) >= CLUTTER_MAX_SHARE
                if on.any():
                    self.counters.detections_on_clutter += int(on.sum())
                    boxes = boxes[~on]
            dets = localize_detections(model.localizer, boxes, alignments.get(cam))
            if self.high_confidence > 0.0 and len(dets):
                strong = boxes.confidence >= self.high_confidence
                if not strong.all():
                    low[cam] = dets.take(np.nonzero(~strong)[0])
                    dets = dets.take(np.nonzero(strong)[0])
            regular[cam] = dedup_ground(dets, self.dedup_vehicle_m, self.dedup_vru_m)
        return regular, low

    def _in_zones(self, xy: FloatArray) -> np.ndarray:
        inside = np.zeros(len(xy), dtype=bool)
        for zone in self.exclusion_zones:
            inside |= points_in_polygon(xy, zone)
        return inside

    def _outside_zones(self, per_camera: dict[str, CameraDetections]) -> dict[str, CameraDetections]:
        out = {}
        for cam, dets in per_camera.items():
            inside = self._in_zones(dets.enu_m) if len(dets) else np.zeros(0, dtype=bool)
            if inside.any():
                self.counters.detections_excluded += int(inside.sum())
                dets = dets.take(np.nonzero(~inside)[0])
            out[cam] = dets
        return out

    def _tracker_time(self, capture_ns: int | None) -> int:
        """The tracker's clock: the cycle's capture time, forced to increase; a long gap resets,
        also one back in time (a camera clock set back: 1 ms steps would freeze the tracker)."""
        t = capture_ns if capture_ns is not None else self.clock_ns()
        last = self._last_t_ns
        if last is not None and abs(t - last) > self.reset_gap_s * 1e9:
            self.counters.tracker_resets += 1
            log.info("tracker reset after a %+.1f s gap", (t - last) / 1e9)
            self.tracker.reset()
        elif last is not None and t <= last:
            self.counters.clock_bumps += 1
            t = last + NS_PER_MS
        self._last_t_ns = t
        return t

    def _vehicle_list(self, tracks: TrackSet, frames: Mapping[str, Frame], present: list[str], seq: int,
                      capture_ns: int | None, stages: dict[str, float], t_track: float) -> VehicleList:  # fmt: skip
        if self.exclusion_zones and len(tracks):
            inside = self._in_zones(tracks.xy_enu_m)
            if inside.any():
                self.counters.reports_excluded += int(inside.sum())
                tracks = tracks.take(np.nonzero(~inside)[0])
        if len(tracks) > MAX_OBJECTS:
            # Keep the tracks seen in this cycle before those coasting (fewest misses first, ties
            # in the tracker's order, oldest first): "the first N" kept stale positions and
            # dropped fresh ones. Before the conversion: the dropped ones cost nothing.
            self.counters.objects_truncated += len(tracks) - MAX_OBJECTS
            tracks = tracks.take(np.sort(np.argsort(tracks.misses, kind="stable")[:MAX_OBJECTS]))
        objects = tracks.to_detected_objects(self.enu)
        done_ns = self.clock_ns()
        publish_ns = max(self.clock_ns(), done_ns)  # a wall clock stepped back (NTP) must not break done <= publish
        stages["encode"] = _ms(t_track, time.perf_counter())
        newest_arrival = max((f.arrival_ns for f in frames.values()), default=None)
        oldest_arrival = min((f.arrival_ns for f in frames.values()), default=None)
        if newest_arrival is not None and oldest_arrival is not None:
            stages["latency"] = max(0.0, (publish_ns - newest_arrival) / NS_PER_MS)
            stages["frame_age"] = max(0.0, (publish_ns - oldest_arrival) / NS_PER_MS)
            caps = [f.capture_ns for f in frames.values()]
            stages["skew"] = (max(caps) - min(caps)) / NS_PER_MS  # capture-time spread of the cameras fused
        cap = capture_ns if capture_ns is not None else done_ns
        cap = min(cap, done_ns)  # a camera clock ahead of ours must not break capture <= done
        return VehicleList(site_id=self.site_id, seq=seq, capture_time_ns=max(cap, 0), perception_done_ns=done_ns,
                           publish_time_ns=publish_ns, cameras=present, objects=objects,
                           stages_ms={k: round(v, 3) for k, v in stages.items()})  # fmt: skip


def exclusion_polygons(site) -> list[FloatArray]:  # noqa: ANN001 - msight_shared.site.SiteConfig
    """The site's exclusion zones as (V, 2) arrays for ``Pipeline.exclusion_zones``."""
    return [np.asarray(z.polygon_enu_m, dtype=np.float64) for z in site.exclusion_zones]


def confidence_split(confidence: float, low_confidence: float) -> tuple[float, float]:
    """(the detector's own threshold, ``Pipeline.high_confidence``) for a regular threshold and
    the low-score stage's (0: off): the detector passes boxes down to the low one and the
    pipeline splits them at the regular one."""
    if not low_confidence:
        return confidence, 0.0
    if not 0.0 < low_confidence < confidence:
        raise ValueError(f"the low-score threshold ({low_confidence}) must be below the regular one ({confidence}), or 0 (off)")
    return low_confidence, confidence


def localize_detections(localizer: CameraLocalizer, dets: Detections, alignment: object | None) -> CameraDetections:
    """A camera's boxes -> ground points (box centre = bottom-face centre, the paper's convention)."""
    if len(dets) == 0:
        return CameraDetections.empty()
    pts = localizer.pixels_to_enu(dets.bottom_center_xy().astype(np.float64), alignment)
    return CameraDetections(pts.enu_m, pts.cov_enu_m2, dets.class_id.astype(np.int64), dets.confidence.astype(np.float64), pts.valid)


def dedup_ground(dets: CameraDetections, vehicle_m: float, vru_m: float, vru_class: int = 2) -> CameraDetections:
    """Ground-plane NMS within one camera: greedily, best score first, drop any detection closer
    than the radius to a kept one (vehicles across car/truck, VRUs among VRUs)."""
    ok = dets.valid_mask()
    if ok.sum() < 2 or (vehicle_m <= 0 and vru_m <= 0):
        return dets
    idx = np.nonzero(ok)[0]
    order = idx[np.argsort(-dets.confidence[idx], kind="stable")]
    # The pairs that exclude each other, as one matrix over the score order; the greedy pass is
    # then one row operation per kept detection (a pair loop in Python cost ~2 ms per camera for
    # the weak boxes of a frame).
    vru = np.asarray(dets.class_id)[order] == vru_class
    pts = dets.enu_m[order]
    dist = np.hypot(pts[:, None, 0] - pts[None, :, 0], pts[:, None, 1] - pts[None, :, 1])
    conflict = (vru[:, None] == vru[None, :]) & (dist < np.where(vru, vru_m, vehicle_m)[:, None])
    suppressed = np.zeros(len(order), dtype=bool)
    dropped = []
    for a in range(len(order)):
        if suppressed[a]:
            dropped.append(a)
        else:
            suppressed |= conflict[a]
    if not dropped:
        return dets
    keep = np.ones(len(dets), dtype=bool)
    keep[order[dropped]] = False
    return dets.take(keep)


def add_fallbacks(fused: FusedDetections, per_camera: Mapping[str, CameraDetections], regions: Mapping[str, FloatArray],
                  positions: Mapping[str, FloatArray], settings: FusionSettings, range_m: float,
                  clear_m: float, blocked: list[tuple[str, int]] | None = None) -> FusedDetections:  # fmt: skip
    """Detections outside their camera's region + band, within ``range_m`` of the camera and at
    least ``clear_m`` from every fused object (and from each other), appended as objects. Those
    refused for the clearance are appended to ``blocked`` (camera, index) when it is given."""
    from msight_edge_perception.geometry.fusion import distance_to_polygon, points_in_polygon

    cand = []
    for cam, det in per_camera.items():
        ok = det.valid_mask()
        if not ok.any():
            continue
        idx = np.nonzero(ok)[0]
        pts = det.enu_m[idx]
        poly = np.asarray(regions[cam], dtype=np.float64)
        outside = ~points_in_polygon(pts, poly) & (distance_to_polygon(pts, poly) > settings.margin_m)
        near = np.linalg.norm(pts - positions[cam], axis=1) <= range_m
        cand += [(float(det.confidence[i]), cam, int(i)) for i in idx[outside & near]]
    if not cand:
        return fused
    cand.sort(reverse=True)
    pts = np.array([per_camera[cam].enu_m[i] for _, cam, i in cand])
    # Clear of every fused object: one distance matrix; of the fallbacks added so far: few, a loop.
    base = fused.enu_m.reshape(-1, 2)
    clear = np.ones(len(cand), bool) if len(base) == 0 else \
        np.linalg.norm(pts[:, None, :] - base[None, :, :], axis=-1).min(axis=1) >= clear_m  # fmt: skip
    added: list[tuple[str, int]] = []
    added_xy: list[FloatArray] = []
    for (_, cam, i), p, ok in zip(cand, pts, clear, strict=True):
        if not ok or any(math.hypot(p[0] - q[0], p[1] - q[1]) < clear_m for q in added_xy):
            if blocked is not None:
                blocked.append((cam, i))
            continue
        added.append((cam, i))
        added_xy.append(p)
    return fused.concat(FusedDetections.from_sources(per_camera, added))


def build_predictor(kind: str, model_path: Path | None = None, num_threads: int = 1) -> tuple[object, str]:
    """The trajectory predictor by name, timed; falls back to CTRV (said in the second value) when
    the transformer's file is missing or unreadable."""
    from msight_edge_perception.tracking import (
        DEFAULT_MODEL,
        ConstantTurnRate,
        ConstantVelocity,
        OnnxPredictor,
        shipped_model,
    )

    if kind == "cv":
        return TimedPredictor(ConstantVelocity()), "cv"
    if kind == "ctrv":
        return TimedPredictor(ConstantTurnRate()), "ctrv"
    # The shipped int8 copy falls back to the float file it was made from, then to CTRV.
    candidates = [model_path] if model_path else list(dict.fromkeys([shipped_model(), DEFAULT_MODEL]))
    errors = []
    for path in candidates:
        try:
            return TimedPredictor(OnnxPredictor(path, intra_op_threads=num_threads)), f"transformer:{path.name}"
        except (FileNotFoundError, ValueError) as exc:  # OnnxPredictor turns load errors into ValueError
            log.error("predictor %s unusable (%s)", path, exc)
            errors.append(f"{path.name}: {exc}")
    log.error("no usable transformer file: falling back to constant turn rate")
    return TimedPredictor(ConstantTurnRate()), f"ctrv (transformer unusable: {'; '.join(errors)})"


def build_tracker(kind: str = "transformer", model_path: Path | None = None, num_threads: int = 1,
                  config: TrackerConfig | None = None) -> tuple[Tracker, str]:  # fmt: skip
    """SORT with the predictor in the association loop (the paper's tracker)."""
    predictor, name = build_predictor(kind, model_path, num_threads)
    return Tracker(config or TrackerConfig(association="predictor"), predictor=predictor, id_counter=IdCounter()), name  # type: ignore[arg-type]


def build_detector(model_path: Path | None, *, confidence: float = 0.3, nms_iou: float = 0.45,
                   num_threads: int = 2) -> tuple[FrameDetector | None, str]:  # fmt: skip
    """The ONNX detector, or (None, why) when the model is missing or does not fit the contract."""
    from msight_edge_perception.detection.detector import DetectorSettings, ModelError, OnnxDetector
    from msight_edge_perception.detection.evaluate import default_model_path

    path = model_path or default_model_path()
    try:
        det = OnnxDetector(DetectorSettings(model_path=path, confidence_threshold=confidence, nms_iou_threshold=nms_iou,
                                            num_threads=num_threads))  # fmt: skip
    except ModelError as exc:
        log.error("no detector: %s", exc)
        return None, f"no detector: {exc}"
    return det, f"onnx:{path.name}"


def camera_model(camera_id: str, geometry: CalibrationModel | FisheyeCamera, roi_enu_m: Sequence[Sequence[float]],
                 enu: EnuFrame, source: str = "", clutter: CameraClutter | None = None) -> CameraModel:  # fmt: skip
    """A camera for the pipeline from its calibration file (or the twin's camera model)."""
    return CameraModel(camera_id, CameraLocalizer(geometry, enu=enu), np.asarray(roi_enu_m, dtype=np.float64), source,
                       clutter)  # fmt: skip
