"""The twin's side of the evaluation: render the four cameras around each probe trip, detect, cache.

The honest path is frames -> detector -> localization -> fusion -> tracker -> metrics against the
probe trips' truth. Rendering and detection are the expensive part (2 shared cores), so they are
done once per (seed, clip settings, model) and cached; each camera setup (4 cameras, NE + SW,
NE alone) and each predictor then only replays the cached detections through the rest of the
pipeline (``replay.py``), in seconds.

What is rendered: for each trip, the cycles at ``rate_hz`` (2.5 Hz, the paper's) from
``pre_roll_s`` before the probe enters the 50 m evaluation area to ``post_roll_s`` after it
leaves; every camera's frame as ``msight sim render`` makes it (same seed-derived appearance and
noise, the camera's clock offset, daily sway of the hour plus ``drift_days`` of creep), JPEG
encoded and decoded at the stream quality, then detected by the ONNX model in one batched call per
cycle. The truth boxes of the same frames are kept too, for the labelled truth-box ablation.

Alignment: each clip's first ``align_frames`` frames per camera go to the camera's aligner (the
twin's standard image = the view at the calibration instant, no drift), and its result is used for
the whole clip, as the service does after its first update (the twin's drift is constant within
a clip). Ray model ("rotation"): the twin's drift is a turn of the camera about its centre.
"""

from __future__ import annotations

import hashlib
import json
import logging
import pickle
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from msight_edge_perception.detection.detections import Detections
from msight_edge_perception.metrics import TruthTrajectory
from msight_shared.camera import FisheyeCamera

log = logging.getLogger(__name__)
CAMERAS = ("NE", "NW", "SE", "SW")
NS_PER_S = 1_000_000_000
CACHE_VERSION = 3


class EvalError(ValueError):
    """Bad evaluation input (unknown camera, missing model, ...): one line for the user."""


@dataclass(frozen=True)
class CaptureConfig:
    """What is rendered (everything that changes pixels or timing is in the cache key)."""

    seed: int
    site_yaml: Path
    calibration: str = "plausible"  # twin rig: "plausible" stand-ins or "auto" (the site's calibrations); see docs/edge-perception.md
    drift_days: float = 0.0
    drift: bool = True  # False: cameras exactly as calibrated (tests; no alignment needed)
    rate_hz: float = 2.5
    pre_roll_s: float = 4.0
    post_roll_s: float = 1.2
    jpeg_quality: int = 90
    trips: tuple[str, ...] | None = None  # None: every probe trip of the recording
    recording: Path | None = None
    align: bool = True
    align_frames: int = 5

    def key(self) -> str:
        doc = {k: (str(v) if isinstance(v, Path) else v) for k, v in asdict(self).items()}
        doc["version"] = CACHE_VERSION
        return hashlib.sha256(json.dumps(doc, sort_keys=True, default=str).encode()).hexdigest()[:16]


@dataclass
class TruthBoxes:
    """One camera's truth in one frame: the paper's boxes of the objects in view."""

    xyxy: NDArray[np.float32]  # (n, 4) bottom-face rectangle, px
    class_id: NDArray[np.int64]  # (n,) 0 car, 1 truck/bus/trailer, 2 VRU
    visible: NDArray[np.float32]  # (n,) visible fraction after occlusion
    obj_id: NDArray[np.str_]


@dataclass
class CameraClip:
    capture_ns: list[int] = field(default_factory=list)
    truth: list[TruthBoxes] = field(default_factory=list)
    alignment: object | None = None  # geometry.align.Alignment


@dataclass
class Window:
    """Consecutive cycles around one trip (or overlapping trips)."""

    trips: list[str]
    times_s: NDArray[np.float64]  # cycle instants, seconds from the recording start
    cameras: dict[str, CameraClip]


@dataclass
class Capture:
    config: dict
    start_utc_ns: int
    centre_m: NDArray[np.float64]
    geometry: dict[str, FisheyeCamera]  # the rig's nominal cameras (what localization uses)
    geometry_source: dict[str, str]
    truths: dict[str, TruthTrajectory]  # per trip, MSight convention (heading cw from north)
    manoeuvres: dict[str, str]
    windows: list[Window]
    detections: dict[str, list[dict[str, list[Detections]]]] = field(default_factory=dict)  # model -> window -> cam
    timing_s: dict[str, float] = field(default_factory=dict)
    alignment_report: dict[str, dict] = field(default_factory=dict)


def file_sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()[:16]


def trip_truths(recording, centre_m: NDArray[np.float64], start_utc_ns: int) -> tuple[dict[str, TruthTrajectory], dict[str, str], dict[str, tuple[float, float]]]:  # noqa: ANN001
    """Every probe's 50 Hz truth (heading converted from ccw-from-east to cw-from-north) and the
    span (s) during which it is inside the evaluation area."""
    from msight_sim.trips import probe_truths

    truths, manoeuvres, spans = {}, {}, {}
    for tr in probe_truths(recording, centre_m):
        t_ns = start_utc_ns + np.round(tr.t_s * NS_PER_S).astype(np.int64)
        heading_cw = (90.0 - np.degrees(tr.heading_rad)) % 360.0
        truths[tr.name] = TruthTrajectory(t_ns, tr.xy_m, heading_cw)
        manoeuvres[tr.name] = tr.manoeuvre
        inside = np.nonzero(tr.in_eval_area)[0]
        if len(inside):
            spans[tr.name] = (float(tr.t_s[inside[0]]), float(tr.t_s[inside[-1]]))
    return truths, manoeuvres, spans


def plan_windows(spans: dict[str, tuple[float, float]], cfg: CaptureConfig, duration_s: float) -> list[tuple[list[str], NDArray[np.float64]]]:
    """Cycle instants per window: each trip's area span with pre/post roll, overlapping ones merged."""
    spans = {k: v for k, v in spans.items() if cfg.trips is None or k in cfg.trips}
    raw = sorted((max(0.0, a - cfg.pre_roll_s), min(duration_s, b + cfg.post_roll_s), k) for k, (a, b) in spans.items())
    merged: list[list] = []
    for a, b, k in raw:
        if merged and a <= merged[-1][1]:
            merged[-1][1] = max(merged[-1][1], b)
            merged[-1][2].append(k)
        else:
            merged.append([a, b, [k]])
    step = 1.0 / cfg.rate_hz
    return [(names, np.round(a + step * np.arange(int(np.floor((b - a) / step + 1e-9)) + 1), 6)) for a, b, names in merged]


def _truth_boxes(objs: list) -> TruthBoxes:  # list[msight_sim.render.ObjectTruth]
    if not objs:
        return TruthBoxes(np.zeros((0, 4), np.float32), np.zeros(0, np.int64), np.zeros(0, np.float32), np.zeros(0, dtype=np.str_))
    return TruthBoxes(np.array([o.bbox_xyxy for o in objs], np.float32), np.array([o.category_id - 1 for o in objs], np.int64),
                      np.array([o.visible_fraction for o in objs], np.float32), np.array([o.obj_id for o in objs]))  # fmt: skip


def _empty_state(recording):  # noqa: ANN001, ANN202 - msight_sim State with nobody on the road
    from msight_sim.recording import State

    st = recording.state_at(0.0)
    none = np.zeros(0, dtype=np.int64)
    return State(0.0, none, st.ids[:0], none, np.zeros((0, 2)), np.zeros(0), np.zeros(0), np.zeros((0, 3)), st.colour_rgb[:0])


def _make_aligner(scene, cam: str, seed: int, n_frames: int):  # noqa: ANN001, ANN202
    """The camera's aligner against the twin's standard image (the camera at its calibration, no traffic)."""
    from msight_edge_perception.geometry.align import AlignmentConfig, BackgroundAligner, make_aligner
    from msight_sim.cameras import CALIBRATION_UTC

    std_r = scene.renderer(cam, CALIBRATION_UTC, drift_days_override=0.0)
    standard, _ = std_r.render(_empty_state(scene.recording), np.random.default_rng([seed, 7, 7]), truth=False)
    geom = scene.rig[cam].geometry
    cfg = AlignmentConfig(motion="rotation", sample_every=1, median_frames=n_frames)
    return BackgroundAligner(make_aligner(standard, cfg, geom.circle, geom))


def _align(aligner, frames: list[np.ndarray]) -> tuple[object | None, dict]:  # noqa: ANN001
    """One update from the clip's first frames (warm from the previous clip's result, as in service)."""
    for f in frames:
        aligner.submit(f)
    aligner.update_now()
    st = aligner.status()
    return (aligner.current() if st.converged else None), {"converged": st.converged, "correlation": st.correlation,
                                                            "shift_px": st.shift_px, "message": st.message}  # fmt: skip


def _jpeg_roundtrip(img: np.ndarray, quality: int) -> np.ndarray:
    import cv2

    ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:
        raise RuntimeError("JPEG encoding failed")
    return cv2.imdecode(buf, cv2.IMREAD_COLOR)


class CaptureBuilder:
    """Renders (and detects) what ``CaptureConfig`` asks for; ``detector`` None = truth only.

    ``window_cameras``: detect through the detection windows the service would use with these
    cameras present (``pipeline.WindowPlanner``, after each clip's alignment); None: whole frames.
    """

    def __init__(self, cfg: CaptureConfig, detector: object | None = None, model_key: str = "",
                 window_cameras: tuple[str, ...] | None = None) -> None:  # fmt: skip
        self.cfg, self.detector, self.model_key, self.window_cameras = cfg, detector, model_key, window_cameras

    def build(self) -> Capture:
        from msight_edge_perception.sources import utc_ns
        from msight_sim.scene import Scene
        from msight_sim.streams import CAMERA_CLOCK_OFFSET_MS

        cfg = self.cfg
        t_open = time.perf_counter()
        scene = Scene.open(cfg.site_yaml, cfg.seed, cfg.recording, list(CAMERAS), cfg.calibration, 1.0 if cfg.drift else 0.0)
        start_ns = utc_ns(scene.clock(0.0))
        truths, manoeuvres, spans = trip_truths(scene.recording, scene.roadmap.centre_m, start_ns)
        # A misspelt or empty --trips would render nothing and score all nulls with exit status 0.
        unknown = [t for t in cfg.trips or () if t not in truths]
        if cfg.trips is not None and (not cfg.trips or unknown):
            raise EvalError(f"--trips must name trips among {','.join(truths)}, got {','.join(cfg.trips)!r}")
        cap = Capture(asdict(cfg), start_ns, np.asarray(scene.roadmap.centre_m, float),
                      {c: scene.rig[c].geometry for c in CAMERAS}, {c: scene.rig[c].source for c in CAMERAS},
                      truths, manoeuvres, [])  # fmt: skip
        timing = {"open_s": time.perf_counter() - t_open, "render_s": 0.0, "detect_s": 0.0, "align_s": 0.0}
        self._aligners = {c: _make_aligner(scene, c, cfg.seed, cfg.align_frames) for c in CAMERAS} if cfg.align else {}
        self._planner = self._window_planner(cap) if self.detector is not None and self.window_cameras else None
        dets_by_window: list[dict[str, list[Detections]]] = []
        for w_i, (names, times) in enumerate(plan_windows(spans, cfg, scene.recording.duration_s)):
            log.info("window %d: trips %s, %d cycles from %.1f s", w_i, names, len(times), times[0])
            window, dets = self._window(scene, w_i, names, times, CAMERA_CLOCK_OFFSET_MS, start_ns, timing, cap)
            cap.windows.append(window)
            dets_by_window.append(dets)
        if self.detector is not None:
            cap.detections[self.model_key] = dets_by_window
        cap.timing_s = timing
        return cap

    def _window_planner(self, cap: Capture):  # noqa: ANN202 - pipeline.WindowPlanner
        from msight_edge_perception.pipeline import camera_model, default_window_planner
        from msight_shared.site import load_site

        site = load_site(self.cfg.site_yaml)
        rois = {c.id: c.roi_enu_m for c in site.cameras}
        return default_window_planner({c: camera_model(c, cap.geometry[c], rois[c], site.enu) for c in CAMERAS}, self.detector)

    def _detect(self, images: dict[str, np.ndarray], clips: dict[str, CameraClip]) -> dict:
        windows = self._planner.windows(self.window_cameras, {c: clips[c].alignment for c in CAMERAS}) if self._planner else None  # type: ignore[union-attr]
        return self.detector.detect_frames(images, windows)  # type: ignore[union-attr]

    def _window(self, scene, w_i: int, names: list[str], times: NDArray[np.float64], offsets: dict[str, float],
                start_ns: int, timing: dict[str, float], cap: Capture) -> tuple[Window, dict[str, list[Detections]]]:  # noqa: ANN001  # fmt: skip
        cfg = self.cfg
        when0 = scene.clock(float(times[0]))
        renderers = {c: scene.renderer(c, when0, drift_days_override=cfg.drift_days) for c in CAMERAS}
        clips = {c: CameraClip() for c in CAMERAS}
        dets: dict[str, list[Detections]] = {c: [] for c in CAMERAS}
        first: dict[str, list[np.ndarray]] = {c: [] for c in CAMERAS}
        # The clip's alignment comes from its first frames; the frames before it wait for it, so that
        # detection windows (planned from the alignment, as in the service) apply to every frame.
        aligned = not cfg.align
        pending: list[dict[str, np.ndarray]] = []
        for k, t in enumerate(times):
            st = scene.recording.state_at(float(t))
            images = {}
            t0 = time.perf_counter()
            for ci, c in enumerate(CAMERAS):
                img, objs = renderers[c].render(st, np.random.default_rng([cfg.seed, ci, w_i, k]), truth=True)
                img = _jpeg_roundtrip(img, cfg.jpeg_quality)
                images[c] = img
                clips[c].truth.append(_truth_boxes(objs))
                clips[c].capture_ns.append(start_ns + int(round((float(t) + offsets.get(c, 0.0) / 1e3) * NS_PER_S)))
                if cfg.align and len(first[c]) < cfg.align_frames:
                    first[c].append(img)
            timing["render_s"] += time.perf_counter() - t0
            if not aligned and (k + 1 >= cfg.align_frames or k == len(times) - 1):
                t0 = time.perf_counter()
                for c in CAMERAS:
                    clips[c].alignment, report = _align(self._aligners[c], first[c])
                    cap.alignment_report[f"window{w_i}:{c}"] = report
                timing["align_s"] += time.perf_counter() - t0
                aligned = True
            if self.detector is not None:
                pending.append(images)
                if aligned:
                    t1 = time.perf_counter()
                    for imgs in pending:
                        res = self._detect(imgs, clips)
                        for c in CAMERAS:
                            dets[c].append(res[c].detections if res[c].detections is not None else Detections.empty())
                    pending = []
                    timing["detect_s"] += time.perf_counter() - t1
        return Window(names, np.asarray(times, float), clips), dets


def load_or_build(cfg: CaptureConfig, cache_dir: Path | None, detector: object | None, model_key: str,
                  window_cameras: tuple[str, ...] | None = None) -> Capture:  # fmt: skip
    """The cached capture when it holds what is asked (truth, and the model's detections), else a
    fresh render (which then replaces the cache file)."""
    path = cache_dir / f"twin-capture-{cfg.key()}.pkl" if cache_dir is not None else None
    old: Capture | None = None
    if path is not None and path.is_file():
        try:
            with open(path, "rb") as f:
                cap = pickle.load(f)  # our own cache file, written below
            if detector is None or model_key in cap.detections:
                log.info("using cached capture %s", path)
                return cap
            old = cap
        except (OSError, pickle.UnpicklingError, EOFError, AttributeError) as exc:
            log.warning("cache %s unreadable (%s): rendering again", path, exc)
    cap = CaptureBuilder(cfg, detector, model_key, window_cameras).build()
    if old is not None:  # keep the other models' detections of the same frames
        cap.detections = {**old.detections, **cap.detections}
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp")
        with open(tmp, "wb") as f:
            pickle.dump(cap, f, protocol=pickle.HIGHEST_PROTOCOL)
        tmp.replace(path)
    return cap
