"""The edge-perception service: cameras -> pipeline -> ``msight/<site>/vehicles`` (+ the cloud gateway).

Threads: one reader per camera (keeps its newest frames, checks its clock, feeds the aligner),
one alignment worker (all cameras, off the frame path), one status publisher (1 Hz), and the
cycle loop (this thread). Each cycle (``cycle_hz``, 2.5 Hz): wait for the next frame of every
live camera (at most ``clock.max_set_wait_s``), pick per camera the frame closest in capture
time to the newest one of the largest group of cameras that agree (``frame_set``), run the
pipeline, publish one ``VehicleList`` (with ``stages_ms``) and hand it to the uplink.

Contract: ``EdgeService.run(stop)`` blocks until ``stop`` is set. Nothing a camera does stops it:
a source that fails, stalls, sends corrupt frames or jumps in time is reported in that camera's
``CameraStatus`` and the lists go on with the cameras that deliver; a cycle that raises is
logged, counted, and the next one runs.
"""

from __future__ import annotations

import dataclasses
import logging
import threading
import time
from collections import deque
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from msight_edge_perception import __version__
from msight_edge_perception.detection.detector import FrameResult
from msight_edge_perception.detection.letterbox import DetectionWindow
from msight_edge_perception.geometry.clutter import load_clutter
from msight_edge_perception.geometry.fusion import FusionSettings
from msight_edge_perception.pipeline import (
    CameraModel,
    CycleOutput,
    Pipeline,
    build_detector,
    build_tracker,
    camera_model,
    confidence_split,
    exclusion_polygons,
)
from msight_edge_perception.settings import EdgeSettings
from msight_edge_perception.sources import ClockGuard, FolderSource, Frame, Source, SourceCounters, open_source
from msight_shared import keys
from msight_shared.camera import CalibrationModel, ImageCircle, load_calibration
from msight_shared.config_errors import ConfigError
from msight_shared.contracts import AlignmentStatus, CameraState, CameraStatus, VehicleList
from msight_shared.presence import declare_presence, declare_status
from msight_shared.site import CameraConfig, SiteConfig, load_site
from msight_shared.zenoh_config import open_session

log = logging.getLogger(__name__)
NS_PER_S = 1_000_000_000
RING_FRAMES = 4  # frames kept per camera to pick the one closest in time to the other cameras'


def default_data_root(site: SiteConfig) -> Path:
    """``<repo>/../shared/real-site`` as seen from the site file (``sites/<id>/``)."""
    return (site.root / ".." / ".." / ".." / "shared" / "real-site").resolve()


def window_phase_ns(arrival_ns: list[int], period_ns: int, margin_ns: int) -> int:
    """Where (mod one frame period) a cycle should open so that the frames it takes are closest in
    time: just before the frame that ends the largest gap between the cameras' arrival phases.

    Unsynchronised cameras at the same rate arrive at fixed phases; a window opening inside their
    spread takes some cameras' frames one period later (up to a period of skew between fused
    frames); opening after the largest gap leaves only ``period - largest gap``, the least possible.
    """
    phases = sorted(int(a) % period_ns for a in arrival_ns)
    gaps = [((phases[(i + 1) % len(phases)] - phases[i]) % period_ns) or period_ns for i in range(len(phases))]
    end = phases[(gaps.index(max(gaps)) + 1) % len(phases)]
    return (end - margin_ns) % period_ns


def _closest(ring: list[Frame], t_ns: int) -> Frame:
    return min(ring, key=lambda f: abs(f.capture_ns - t_ns))


def set_reference_ns(rings: Mapping[str, list[Frame]], max_skew_ns: int, previous_ns: int | None = None) -> int:
    """The capture time a cycle's frames are picked around: the newest frame of the largest group
    of cameras that agree within ``max_skew_ns``.

    Measuring against the newest frame of all let one camera whose clock jumped ahead (and was
    re-based onto, as ``ClockGuard`` does) push every healthy camera out. Candidates are each
    camera's newest frame; a group is the cameras with a frame within ``max_skew_ns`` of it.
    Equal groups (two cameras that disagree, or two against two) are decided by the group closest
    to ``previous_ns`` (the last cycle's reference: the list's timeline goes on), else the newest.
    """
    groups: dict[frozenset[str], int] = {}  # cameras that agree -> their newest candidate
    for t in sorted(r[-1].capture_ns for r in rings.values()):
        members = frozenset(c for c, r in rings.items() if abs(_closest(r, t).capture_ns - t) <= max_skew_ns)
        groups[members] = t
    most = max(len(m) for m in groups)
    refs = [t for m, t in groups.items() if len(m) == most]
    if previous_ns is None or len(refs) == 1:
        return max(refs)
    return min(refs, key=lambda t: (abs(t - previous_ns), -t))


def frame_set(rings: Mapping[str, list[Frame]], max_skew_ns: int,
              previous_ns: int | None = None) -> tuple[dict[str, Frame], list[str]]:  # fmt: skip
    """Per camera the frame closest in capture time to ``set_reference_ns``; (chosen frames, the
    cameras left out because even their closest frame is more than ``max_skew_ns`` away)."""
    if not rings:
        return {}, []
    ref = set_reference_ns(rings, max_skew_ns, previous_ns)
    chosen, dropped = {}, []
    for cid, ring in rings.items():
        best = _closest(ring, ref)
        if abs(best.capture_ns - ref) <= max_skew_ns:
            chosen[cid] = best
        else:
            dropped.append(cid)
    return chosen, dropped


class CameraWorker:
    """Reads one camera in its own thread: newest frames, clock check, aligner feed, status."""

    restart_initial_s = 0.5  # back-off before a source that raised is restarted
    restart_max_s = 10.0

    def __init__(self, camera_id: str, source: Source | None, clock: ClockGuard, problem: str = "") -> None:
        self.camera_id = camera_id
        self.source = source
        self.counters: SourceCounters = source.counters if source is not None else SourceCounters()
        self.clock = clock
        self.problems: dict[str, str] = {"source": problem} if problem else {}
        self.aligner = None  # BackgroundAligner, set by the service when the camera has one
        self.detect_error = ""
        self.detect_error_ns: int | None = None
        self.last_used_index = -1
        self.reader_errors = 0  # frames whose handling raised + source restarts
        self.reader_error = ""
        self.reader_error_ns: int | None = None
        self._ring: deque[Frame] = deque(maxlen=RING_FRAMES)
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None
        self.on_frame: Callable[[Frame], None] = lambda frame: None

    def start(self, stop: threading.Event) -> None:
        if self.source is None:
            return
        self._thread = threading.Thread(target=self._loop, args=(stop,), name=f"camera-{self.camera_id}", daemon=True)
        self._thread.start()

    def _loop(self, stop: threading.Event) -> None:
        """Reads until ``stop`` (or a source without loop ends). What one frame's handling raises is
        counted and the next frame read; a source that raises is restarted after a back-off (it
        used to end this thread: the camera stayed down until the service restarted)."""
        backoff = self.restart_initial_s
        base, last = 0, -1  # a restarted source counts from 0 again: its frames go on after the last one
        while not stop.is_set():
            try:
                for frame in self.source.frames(stop):  # type: ignore[union-attr]
                    backoff = self.restart_initial_s
                    frame.index += base
                    last = frame.index
                    try:
                        self._take(frame)
                    except Exception as exc:  # one frame's problem, not the camera's
                        log.exception("camera %s: handling frame %d failed", self.camera_id, frame.index)
                        self._error(f"frame {frame.index} failed: {exc}")
                return  # the source ended (a folder or file without loop)
            except Exception as exc:  # a broken source must not end the camera for good
                log.exception("camera %s: source failed; restarting it in %.1f s", self.camera_id, backoff)
                self._error(f"source failed: {exc}; restarted")
                with self.counters.lock:
                    self.counters.reconnects += 1
            base = last + 1
            stop.wait(backoff)
            backoff = min(backoff * 2.0, self.restart_max_s)

    def _take(self, frame: Frame) -> None:
        frame.capture_ns = self.clock.correct(frame.capture_ns, frame.arrival_ns)
        with self._lock:
            self._ring.append(frame)
        if self.aligner is not None:
            self.aligner.submit(frame.image_bgr)
        self.on_frame(frame)

    def _error(self, message: str) -> None:
        self.reader_errors += 1
        self.reader_error, self.reader_error_ns = message[:300], time.time_ns()

    def frames(self) -> list[Frame]:
        with self._lock:
            return list(self._ring)

    def has_frame_after(self, arrival_ns: int) -> bool:
        with self._lock:
            return bool(self._ring) and self._ring[-1].arrival_ns >= arrival_ns

    def is_live(self, now_ns: int, timeout_s: float) -> bool:
        with self.counters.lock:
            last = self.counters.last_frame_ns
        return last is not None and now_ns - last <= timeout_s * NS_PER_S

    def note_detection(self, error: str, now_ns: int) -> None:
        if error:
            self.detect_error, self.detect_error_ns = error, now_ns

    def status(self, site_id: str, timeout_s: float, recent_s: float, now_ns: int | None = None) -> CameraStatus:
        """The camera's state: down (no frame within ``timeout_s``), degraded (a fault in the last
        ``recent_s``, a missing calibration, a failing alignment), else ok; the message says why."""
        now = now_ns if now_ns is not None else time.time_ns()
        with self.counters.lock:
            c = self.counters
            frames_in, skipped, last, last_error, err_ns = c.frames_in, c.frames_skipped, c.last_frame_ns, c.last_error, c.last_error_ns
        recent = lambda t: t is not None and now - t <= recent_s * NS_PER_S  # noqa: E731
        parts = [p for p in self.problems.values() if p]
        if recent(err_ns):
            parts.append(f"skipped: {last_error}")
        if recent(self.reader_error_ns):
            parts.append(f"reader: {self.reader_error}")
        if recent(self.detect_error_ns):
            parts.append(f"detector: {self.detect_error}")
        if recent(self.clock.message_ns):
            parts.append(self.clock.message)
        alignment = self._alignment_status()
        if alignment is not None and alignment.failures and not alignment.converged:
            parts.append(f"alignment: {alignment.message}")
        if last is None or now - last > timeout_s * NS_PER_S:
            state = CameraState.DOWN
            parts.insert(0, "no frame yet" if last is None else f"no frame for {(now - last) / NS_PER_S:.1f} s")
        elif parts:
            state = CameraState.DEGRADED
        else:
            state = CameraState.OK
        return CameraStatus(site_id=site_id, camera_id=self.camera_id, time_ns=now, state=state, frames_in=frames_in,
                            frames_skipped=skipped, last_frame_ns=last, alignment=alignment,
                            message="; ".join(parts)[:500])  # fmt: skip

    def _alignment_status(self) -> AlignmentStatus | None:
        if self.aligner is None:
            return None
        try:
            return self.aligner.status()
        except Exception as exc:  # status must never take the status thread down
            return AlignmentStatus(converged=False, message=f"status failed: {exc}"[:500])


class ArrivalDetector:
    """``detector.mode: on_arrival``: detects each camera's first frame of the open cycle as soon as
    it arrives, on one worker thread, so the detections of the early cameras are done while the
    cycle waits for the late ones."""

    def __init__(self, detector, cameras: set[str], notify: Callable[[], None]) -> None:  # noqa: ANN001
        import queue

        self.detector, self.cameras, self.notify = detector, cameras, notify
        self._queue: queue.Queue = queue.Queue()  # (cycle, frame, its detection window or None)
        self._lock = threading.Lock()
        self._cycle = -1
        self.picked: dict[str, Frame] = {}
        self.results: dict[str, tuple[FrameResult, float]] = {}
        self.windows: Mapping[str, DetectionWindow] = {}

    def open(self, cycle: int, windows: Mapping[str, DetectionWindow] | None = None) -> None:
        """Start picking frames for ``cycle``; ``windows``: the detection windows of its cameras."""
        with self._lock:
            self._cycle = cycle
            self.picked, self.results = {}, {}
            self.windows = windows or {}

    def close(self) -> tuple[dict[str, Frame], dict[str, tuple[FrameResult, float]]]:
        with self._lock:
            self._cycle = -1
            return dict(self.picked), dict(self.results)

    def offer(self, frame: Frame) -> None:
        with self._lock:
            if self._cycle < 0 or frame.camera_id not in self.cameras or frame.camera_id in self.picked:
                return
            self.picked[frame.camera_id] = frame
            self._queue.put((self._cycle, frame, self.windows.get(frame.camera_id)))

    def pending(self) -> set[str]:
        with self._lock:
            return set(self.picked) - set(self.results)

    def run(self, stop: threading.Event) -> None:
        import queue

        while not stop.is_set():
            try:
                cycle, frame, win = self._queue.get(timeout=0.2)
            except queue.Empty:
                continue
            if cycle != self._cycle:
                continue  # the cycle closed without it (too late)
            t0 = time.perf_counter()
            try:
                if win is None:
                    res = self.detector.detect_frames({frame.camera_id: frame.image_bgr})[frame.camera_id]
                else:
                    res = self.detector.detect_frames({frame.camera_id: frame.image_bgr}, {frame.camera_id: win})[frame.camera_id]
            except Exception as exc:  # a failing model call is that camera's problem this cycle
                log.exception("camera %s: detection failed", frame.camera_id)
                res = FrameResult(frame.camera_id, None, f"detection failed: {exc}")
            with self._lock:
                if cycle == self._cycle:
                    self.results[frame.camera_id] = (res, (time.perf_counter() - t0) * 1e3)
            self.notify()


@dataclass
class ServiceCounters:
    cycles: int = 0
    published: int = 0
    cycle_errors: int = 0
    overruns: int = 0
    frames_dropped_skew: int = 0
    last_error: str = ""
    stage_totals_ms: dict[str, float] = field(default_factory=dict)


def resolve_calibration(site: SiteConfig, cam: CameraConfig) -> Path | None:
    if cam.calibration is not None:
        return site.resolve(cam.calibration)
    p = site.root / "calibration" / f"{cam.id}.json"
    return p if p.is_file() else None


def _geometry(site: SiteConfig, cam: CameraConfig, source: Source | None) -> tuple[CalibrationModel | object | None, str]:
    """The camera's geometry: the twin's own camera model for a twin source, else the calibration file."""
    geometry_of = getattr(source, "geometry", None)
    if callable(geometry_of):
        return geometry_of(), "twin rig"
    path = resolve_calibration(site, cam)
    if path is None:
        return None, "no calibration (run `msight calibrate`): frames are read but not detected"
    try:
        return load_calibration(path), f"calibration:{path.name}"
    except ConfigError as exc:
        return None, f"calibration unusable: {exc}"


def _standard_image(site: SiteConfig, cam: CameraConfig, calib: object, source: Source | None, data_root: Path):  # noqa: ANN202
    import cv2

    make = getattr(source, "standard_image", None)
    if callable(make):
        return make()
    if cam.standard_image is not None:
        path = site.resolve(cam.standard_image)
    elif isinstance(calib, CalibrationModel):
        path = data_root / calib.reference_image
    else:
        return None
    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if img is None:
        raise FileNotFoundError(f"standard image {path} not found or unreadable")
    return img


def build_aligner(site: SiteConfig, cam: CameraConfig, calib: object, source: Source | None, data_root: Path,
                  interval_s: float | None):  # noqa: ANN201 - BackgroundAligner | None
    """The camera's background aligner (ECC to its standard image), or None without a standard image."""
    from msight_edge_perception.geometry.align import BackgroundAligner, load_alignment_config, make_aligner

    standard = _standard_image(site, cam, calib, source, data_root)
    if standard is None:
        return None
    cfg = load_alignment_config(site.root / "calibration" / f"{cam.id}.alignment.yaml")
    if interval_s is not None:
        cfg = cfg.model_copy(update={"interval_s": interval_s})
    geom = calib.camera() if isinstance(calib, CalibrationModel) else calib
    circle = geom.circle if geom is not None else ImageCircle(standard.shape[1] / 2, standard.shape[0] / 2, min(standard.shape[:2]) / 2)
    return BackgroundAligner(make_aligner(standard, cfg, circle, geom))


class EdgeService:
    """See the module docstring."""

    def __init__(self, settings: EdgeSettings, clock_ns: Callable[[], int] = time.time_ns) -> None:
        self.settings = settings
        self.site = load_site(settings.site)
        self.data_root = settings.data_root or default_data_root(self.site)
        self.clock_ns = clock_ns
        self.counters = ServiceCounters()
        self.workers: dict[str, CameraWorker] = {}
        cams: dict[str, CameraModel] = {}
        for cam in self.site.cameras:
            worker, model = self._build_camera(cam)
            self.workers[cam.id] = worker
            if model is not None:
                cams[cam.id] = model
        d = settings.detector
        floor, high = confidence_split(d.confidence_threshold, d.low_confidence_threshold)
        self.detector, self.detector_name = build_detector(d.model_path, confidence=floor,
                                                           nms_iou=d.nms_iou_threshold, num_threads=d.num_threads)  # fmt: skip
        p = settings.predictor
        tracker, self.predictor_name = build_tracker(p.kind, p.model_path, p.num_threads)
        self.pipeline = Pipeline(self.site.id, self.site.enu, cams, self.detector, tracker,
                                 FusionSettings(settings.fusion.margin_m, settings.fusion.gate_m),
                                 all_camera_ids=[c.id for c in self.site.cameras],
                                 reset_gap_s=settings.clock.tracker_reset_gap_s, clock_ns=clock_ns,
                                 fallback_range_m=settings.fusion.fallback_range_m,
                                 high_confidence=high, detection_windows=d.windows,
                                 exclusion_zones=exclusion_polygons(self.site))  # fmt: skip
        if self.detector is None:
            for cid in cams:
                self.workers[cid].problems["detector"] = self.detector_name
        self._cond = threading.Condition()
        self._seq = 0
        self.arrival: ArrivalDetector | None = None
        self._delivered: set[str] = set()  # cameras localized in the last cycle
        self._set_ref_ns: int | None = None  # the last frame set's reference time (see set_reference_ns)
        if self.detector is not None and settings.detector.mode == "on_arrival":
            self.arrival = ArrivalDetector(self.detector, set(cams), self._notify)
        log.info("edge-perception for site %s: cameras %s, localized %s, detector %s, predictor %s",
                 self.site.id, list(self.workers), list(cams), self.detector_name, self.predictor_name)  # fmt: skip

    # -- construction ----------------------------------------------------------------------------

    def _build_camera(self, cam: CameraConfig) -> tuple[CameraWorker, CameraModel | None]:
        clock = ClockGuard(tolerance_s=self.settings.clock.jump_tolerance_s, name=f"camera {cam.id}: ")
        source, problem = None, "no source configured" if cam.source is None else ""
        if cam.source is not None:
            try:
                source = open_source(cam.id, cam.source, self.site.resolve, None, self.site.root / "site.yaml")
            except (OSError, ValueError) as exc:
                log.error("%s", exc)
                problem = str(exc)
        worker = CameraWorker(cam.id, source, clock, problem)
        geom, where = _geometry(self.site, cam, source)
        if geom is None:
            worker.problems["calibration"] = where
            return worker, None
        model = camera_model(cam.id, geom, cam.roi_enu_m, self.site.enu, where)  # type: ignore[arg-type]
        try:
            clutter = load_clutter(self.site.root / "calibration" / f"{cam.id}.alignment.yaml", model.frame_hw)
            model = dataclasses.replace(model, clutter=clutter)
        except (OSError, ValueError, ConfigError) as exc:  # the camera still works, with its lamp head's boxes
            worker.problems["clutter"] = f"clutter mask off: {exc}"
            log.error("camera %s: clutter mask off: %s", cam.id, exc)
        if source is not None and getattr(source, "expected_hw", ()) is None:
            source.expected_hw = model.frame_hw  # type: ignore[attr-defined]  # frames of another size break the calibration
        if self.settings.alignment.enabled:
            try:
                worker.aligner = build_aligner(self.site, cam, geom, source, self.data_root, self.settings.alignment.interval_s)
            except (OSError, ValueError, ConfigError) as exc:
                worker.problems["alignment"] = f"alignment off: {exc}"
                log.error("camera %s: alignment off: %s", cam.id, exc)
        return worker, model

    # -- running ---------------------------------------------------------------------------------

    def run(self, stop: threading.Event) -> None:
        from msight_edge_perception.uplink import Uplink, UplinkSettings

        with open_session(self.settings.zenoh) as session:
            vehicles = session.declare_publisher(keys.vehicles(self.site.id), express=True)
            status_pubs = {cid: session.declare_publisher(keys.camera_status(self.site.id, cid)) for cid in self.workers}
            uplink = None
            if self.settings.gateway is not None:
                g = self.settings.gateway
                uplink = Uplink(UplinkSettings(url=g.url, api_key=g.api_key, spool_dir=g.spool_dir,
                                               max_queue_bytes=max(64 * 1024, int(g.spool_max_mb * 2**20))), site=self.site.id)  # fmt: skip
                uplink.start()
            self._replay_origin()
            for w in self.workers.values():
                w.on_frame = self._on_frame
                w.start(stop)
            threads = [threading.Thread(target=self._status_loop, args=(stop, status_pubs), name="status", daemon=True),
                       threading.Thread(target=self._alignment_loop, args=(stop,), name="alignment", daemon=True)]  # fmt: skip
            if self.arrival is not None:
                threads.append(threading.Thread(target=self.arrival.run, args=(stop,), name="detect", daemon=True))
            for t in threads:
                t.start()
            presence = declare_presence(session, scope=self.site.id, service="edge-perception", version=__version__)
            skey = keys.service_status(self.site.id, "edge-perception")
            queryable = declare_status(session, skey, self.status)
            log.info("edge-perception running: %s at %.2f Hz", keys.vehicles(self.site.id), self.settings.cycle_hz)
            try:
                self._cycle_loop(stop, lambda vl: self._publish(vehicles, uplink, vl))
            finally:
                queryable.undeclare()
                presence.undeclare()
                stop.set()
                with self._cond:
                    self._cond.notify_all()
                for t in threads:
                    t.join(timeout=2.0)
                if uplink is not None:
                    uplink.close()

    def status(self) -> dict:
        """The service's counters, the answer on ``msight/<site>/status/edge-perception``: cycles,
        lists published, failed and overrun cycles, what the pipeline dropped (skewed frames, boxes
        on a camera's own clutter, detections in exclusion zones, truncated lists), the mean time of
        each stage, and per camera its source's counters (reconnects included)."""
        c = self.counters
        totals = dict(c.stage_totals_ms)  # one copy (atomic): the cycle thread adds a stage's key when it first runs
        cameras = {}
        for cid, w in self.workers.items():
            with w.counters.lock:
                sc = w.counters
                cameras[cid] = {"frames_in": sc.frames_in, "frames_skipped": sc.frames_skipped,
                                "reconnects": sc.reconnects, "last_error": sc.last_error,
                                "reader_errors": w.reader_errors}  # fmt: skip
        return {"site": self.site.id, "detector": self.detector_name, "predictor": self.predictor_name,
                "cycles": c.cycles, "published": c.published, "cycle_errors": c.cycle_errors, "overruns": c.overruns,
                "frames_dropped_skew": c.frames_dropped_skew, "last_error": c.last_error,
                "stage_mean_ms": {k: round(v / max(c.cycles, 1), 3) for k, v in totals.items()},
                "pipeline": dataclasses.asdict(self.pipeline.counters), "cameras": cameras}  # fmt: skip

    def _notify(self) -> None:
        with self._cond:
            self._cond.notify_all()

    def _on_frame(self, frame: Frame) -> None:
        if self.arrival is not None:
            self.arrival.offer(frame)
        self._notify()

    def _replay_origin(self) -> None:
        """Recorded folders replay on one shared clock, so the cameras keep their recorded phases;
        with ``replay_clock: wall`` their stamps move by one offset so that the replay starts now.
        (Only when paced by the stamps: at each source's fps a stamp could run ahead of now.)"""
        if self.settings.replay != "recorded":
            return
        folders = [w.source for w in self.workers.values() if isinstance(w.source, FolderSource) and w.source.first_stamp_ns is not None]
        if not folders:
            return
        lead_s = 0.2
        origin = min(f.first_stamp_ns for f in folders)  # type: ignore[type-var]
        if self.settings.replay_clock == "wall":
            offset = time.time_ns() + int(lead_s * NS_PER_S) - origin
            for f in folders:
                f.shift_stamps(offset)
            origin += offset
        start = time.monotonic() + lead_s
        for f in folders:
            f.replay_at_recorded_times(origin, start)

    def _publish(self, publisher, uplink, vl: VehicleList) -> None:  # noqa: ANN001
        publisher.put(vl.to_wire())
        self.counters.published += 1
        if uplink is not None:
            uplink.submit(vl)

    def _cycle_loop(self, stop: threading.Event, publish: Callable[[VehicleList], None]) -> None:
        period = 1.0 / self.settings.cycle_hz
        next_due = time.monotonic()
        while not stop.is_set():
            stop.wait(max(0.0, next_due - time.monotonic()))
            if stop.is_set():
                return
            try:
                out = self.cycle(stop)
                publish(out.vehicle_list)
            except Exception as exc:  # one bad cycle must not end the service: log, count, go on
                self.counters.cycle_errors += 1
                self.counters.last_error = str(exc)[:300]
                log.exception("cycle failed")
            next_due += period
            if next_due < time.monotonic() - period:
                self.counters.overruns += 1
                next_due = time.monotonic()
            next_due = self._phase_locked(next_due)

    def _phase_locked(self, due_monotonic: float) -> float:
        """Shift the next tick (by less than half a frame period) to the cameras' best window phase."""
        arrivals, periods = [], []
        now_ns = self.clock_ns()
        for w in self.workers.values():
            ring = w.frames()
            if len(ring) >= 3 and w.is_live(now_ns, self.settings.camera_timeout_s):
                arrivals.append(ring[-1].arrival_ns)
                periods.append(float(np.median(np.diff([f.arrival_ns for f in ring]))))
        if len(arrivals) < 2 or min(periods) <= 0 or max(periods) > 1.15 * min(periods):
            return due_monotonic  # one camera, or cameras at different rates: nothing to lock to
        period_ns = int(np.median(periods))
        phase = window_phase_ns(arrivals, period_ns, max(int(0.1 * period_ns), 5_000_000))
        mono, wall = time.monotonic(), time.time_ns()
        target = wall + int((due_monotonic - mono) * NS_PER_S)
        shift = ((target - phase) % period_ns)
        if shift > period_ns // 2:
            shift -= period_ns
        return due_monotonic - shift / NS_PER_S

    def cycle(self, stop: threading.Event | None = None) -> CycleOutput:
        """One cycle: gather a frame set, run the pipeline, note per-camera detector faults."""
        if self.arrival is not None:
            frames, results, detect_ms = self.gather_detected(stop)
            out = self.pipeline.step_detections(frames, results, self._seq, detect_ms=detect_ms, alignments=self._alignments(frames))
        else:
            frames = self.gather(self.clock_ns(), stop)
            out = self.pipeline.step(frames, self._seq, self._alignments(frames))
        self._seq += 1
        self._delivered = set(out.per_camera)
        now = self.clock_ns()
        for cam, res in out.detections.items():
            self.workers[cam].note_detection(res.error, now)
        for cam, f in frames.items():
            self.workers[cam].last_used_index = f.index
        self.counters.cycles += 1
        for k, v in out.stages_ms.items():
            self.counters.stage_totals_ms[k] = self.counters.stage_totals_ms.get(k, 0.0) + v
        return out

    def _alignments(self, cameras: Iterable[str]) -> dict[str, object | None]:
        return {c: self.workers[c].aligner.current() for c in cameras if self.workers[c].aligner is not None}

    def gather(self, tick_ns: int, stop: threading.Event | None = None) -> dict[str, Frame]:
        """Each live camera's frame for this cycle: wait (bounded) for frames arriving after the tick,
        then per camera the frame closest in capture time to the time most cameras agree on
        (``frame_set``); stale or skewed ones drop out."""
        c = self.settings.clock
        live = [w for w in self.workers.values() if w.is_live(tick_ns, self.settings.camera_timeout_s)]
        deadline = time.monotonic() + c.max_set_wait_s
        with self._cond:
            while not all(w.has_frame_after(tick_ns) for w in live) and not (stop is not None and stop.is_set()):
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    break
                self._cond.wait(remaining)
        rings = {w.camera_id: [f for f in w.frames() if f.index > w.last_used_index] for w in live}
        rings = {cid: r for cid, r in rings.items() if r}
        if not rings:
            return {}
        chosen, dropped = frame_set(rings, int(c.max_skew_s * NS_PER_S), self._set_ref_ns)
        self.counters.frames_dropped_skew += len(dropped)
        if chosen:
            self._set_ref_ns = max(f.capture_ns for f in chosen.values())
        return chosen

    def gather_detected(self, stop: threading.Event | None = None) -> tuple[dict[str, Frame], dict[str, FrameResult], float]:
        """On-arrival mode: open the cycle, wait (bounded) until every live calibrated camera's first
        frame after the tick is in and detected, close it. ``detect_ms``: the model time of the
        frames (they overlapped the wait, so it is not all latency)."""
        arrival = self.arrival
        if arrival is None:
            raise RuntimeError("gather_detected needs detector.mode on_arrival and a detector")
        tick = self.clock_ns()
        live = {c for c, w in self.workers.items() if c in arrival.cameras and w.is_live(tick, self.settings.camera_timeout_s)}
        # windows for the cameras expected to deliver: live ones that did last cycle (one that came
        # back is detected whole this once; one that misses now is covered only by the fallbacks)
        expected = live & self._delivered if self._delivered else live
        arrival.open(self._seq, self.pipeline.windows.windows(sorted(expected), self._alignments(expected)))
        t0 = time.monotonic()
        pick_deadline = t0 + self.settings.clock.max_set_wait_s
        hard_deadline = pick_deadline + 2.0  # a detection already running is waited for, within reason
        with self._cond:
            while not (stop is not None and stop.is_set()):
                now = time.monotonic()
                picked = set(arrival.picked)
                if (live <= picked or now >= pick_deadline) and not arrival.pending():
                    break
                if now >= hard_deadline:
                    break
                self._cond.wait(min(0.05, max(0.001, (pick_deadline if now < pick_deadline else hard_deadline) - now)))
        frames, done = arrival.close()
        frames = {c: f for c, f in frames.items() if c in done}
        # The same skew rule as ``gather``: a camera whose first frame of the cycle was captured
        # far from the others' (a lagging stream, a jumped clock) is left out, not fused with them.
        frames, dropped = frame_set({c: [f] for c, f in frames.items()}, int(self.settings.clock.max_skew_s * NS_PER_S),
                                    self._set_ref_ns)  # fmt: skip
        self.counters.frames_dropped_skew += len(dropped)
        if frames:
            self._set_ref_ns = max(f.capture_ns for f in frames.values())
        return frames, {c: done[c][0] for c in frames}, sum(ms for _, ms in done.values())

    def _status_loop(self, stop: threading.Event, pubs: dict) -> None:
        recent_s = max(10.0, 5 * self.settings.status_period_s)
        while not stop.wait(self.settings.status_period_s):
            for cid, w in self.workers.items():
                try:
                    pubs[cid].put(w.status(self.site.id, self.settings.camera_timeout_s, recent_s).to_wire())
                except Exception:  # a status that fails to build or send is logged, the loop goes on
                    log.exception("camera %s: status failed", cid)

    def _alignment_loop(self, stop: threading.Event) -> None:
        """Updates every camera's alignment in turn: first soon after start, then every interval_s."""
        started = time.monotonic()
        last: dict[str, float] = {}
        first_after = self.settings.alignment.first_update_after_s
        while not stop.wait(1.0):
            for cid, w in self.workers.items():
                if w.aligner is None or stop.is_set():
                    continue
                now = time.monotonic()
                due = (cid not in last and now - started >= first_after and w.counters.frames_in > 0) or (
                    cid in last and now - last[cid] >= w.aligner.cfg.interval_s)
                if not due:
                    continue
                last[cid] = now
                try:
                    w.aligner.update_now()
                except Exception:  # the aligner keeps its previous transform; the thread goes on
                    log.exception("camera %s: alignment update failed", cid)
