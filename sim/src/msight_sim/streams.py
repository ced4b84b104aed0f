"""``msight sim render``: per-camera frame folders (like recorded footage), truth, optional MP4 and preview.

Layout of ``--out DIR``: ``DIR/<CAM>/<capture time>.jpg`` (names as the real footage, read by the
edge service's folder source), ``DIR/truth.jsonl`` (one line per camera and frame), ``DIR/coco.json``,
``DIR/probe_trips.csv.gz`` (50 Hz truth of the probe trips inside the clip), ``DIR/manifest.json``.
Each camera's capture clock has a small fixed offset (real cameras are not synchronised).
"""

from __future__ import annotations

import hashlib
import json
import logging
import time
from dataclasses import dataclass
from datetime import timedelta
from pathlib import Path

import cv2
import numpy as np

from msight_sim.output import CocoWriter, OutputExists, draw_truth, encode_jpeg, frame_file_name, staged_dir, tile
from msight_sim.scene import Scene
from msight_sim.traffic import MAX_SEED
from msight_sim.trips import probe_truths, write_trips_csv

log = logging.getLogger(__name__)
CAMERA_CLOCK_OFFSET_MS = {"NE": 34.4, "NW": 12.9, "SE": 21.1, "SW": 5.7}


@dataclass(frozen=True)
class RenderRequest:
    site_yaml: Path
    seed: int
    seconds: float
    out: Path | None
    start_s: float = 0.0
    fps: float = 5.0
    cameras: list[str] | None = None
    recording: Path | None = None
    truth: bool = True
    mp4: bool = False
    preview: Path | None = None
    jpeg_quality: int = 90
    calibration: str = "auto"
    drift_scale: float = 1.0
    overwrite: bool = False
    drift_days: float = 0.0  # creep since calibration; the daily sway follows the clip's hour


def check_request(req: RenderRequest, duration_s: float) -> None:
    if not 0 <= req.seed <= MAX_SEED:
        raise ValueError(f"seed must be in 0..{MAX_SEED}, got {req.seed}")
    if not 0 < req.fps <= 10.0:
        raise ValueError(f"fps must be in (0, 10] (the recording is 10 Hz), got {req.fps}")
    if not 0 <= req.start_s < duration_s:
        raise ValueError(f"start must be in 0..{duration_s:.1f} s, got {req.start_s}")
    if not 0 < req.seconds <= min(duration_s - req.start_s + 1e-9, 7200.0):
        raise ValueError(f"seconds must be in (0, {duration_s - req.start_s:.1f}] for this recording, got {req.seconds}")
    if not 30 <= req.jpeg_quality <= 100:
        raise ValueError(f"jpeg quality must be in 30..100, got {req.jpeg_quality}")
    if not 0.0 <= req.drift_days <= 3650.0:
        raise ValueError(f"drift days must be in 0..3650, got {req.drift_days}")
    if req.out is None and req.preview is None:
        raise ValueError("give --out DIR and/or --preview OUT.png")


def render_clip(req: RenderRequest) -> dict:
    """Render the clip the request describes; returns the manifest (also written as manifest.json)."""
    check_request(req, float("inf"))  # what needs no scene first: bad input fails fast
    if req.out is not None and req.out.exists() and any(req.out.iterdir()) and not req.overwrite:
        raise OutputExists(f"{req.out} exists and is not empty (use --overwrite to replace it)")
    scene = Scene.open(req.site_yaml, req.seed, req.recording, req.cameras, req.calibration, req.drift_scale)
    check_request(req, scene.recording.duration_s)
    cams = list(scene.rig)
    n_frames = max(1, int(np.floor(req.seconds * req.fps + 1e-9)))
    times = [req.start_s + k / req.fps for k in range(n_frames)]
    t0 = scene.clock(req.start_s)
    renderers = {c: scene.renderer(c, t0, drift_days_override=req.drift_days) for c in cams}
    if req.out is None:
        _preview(scene, renderers, req, times[0])
        return {"preview": str(req.preview)}
    stats = {"frames": 0, "render_s": 0.0}
    with staged_dir(req.out, req.overwrite) as stage:
        coco = CocoWriter(f"MSight twin clip, seed {req.seed}")
        writers = _video_writers(stage, cams, req) if req.mp4 else {}
        with open(stage / "truth.jsonl", "w", encoding="utf-8") as tl:
            for c in cams:
                (stage / c).mkdir()
            for k, t in enumerate(times):
                st = scene.recording.state_at(t)
                for ci, c in enumerate(cams):
                    rng = np.random.default_rng([req.seed, ci, k])
                    t_start = time.perf_counter()
                    img, objs = renderers[c].render(st, rng, truth=req.truth)
                    stats["render_s"] += time.perf_counter() - t_start
                    when = scene.clock(t) + timedelta(milliseconds=CAMERA_CLOCK_OFFSET_MS.get(c, 0.0))
                    name = frame_file_name(when)
                    (stage / c / name).write_bytes(encode_jpeg(img, req.jpeg_quality))
                    if c in writers:
                        writers[c].write(img)
                    if req.truth:
                        rel = f"{c}/{name}"
                        tl.write(json.dumps({"camera": c, "file": rel, "frame": k, "t_s": round(t, 3),
                                             "capture_utc": when.strftime("%Y-%m-%dT%H:%M:%S.%fZ"),
                                             "objects": [o.to_json() for o in objs]}, separators=(",", ":")) + "\n")  # fmt: skip
                        coco.add(rel, img.shape[1], img.shape[0], {"camera": c, "t_s": round(t, 3)}, objs)
                    stats["frames"] += 1
        for w in writers.values():
            w.release()
        if req.truth:
            coco.write(stage / "coco.json")
            trips = [tr for tr in probe_truths(scene.recording, scene.roadmap.centre_m)]
            window = [_clip_trip(tr, req.start_s, times[-1]) for tr in trips]
            write_trips_csv([w for w in window if w is not None], scene.recording, _enu(scene), stage / "probe_trips.csv.gz")
        manifest = _manifest(scene, req, cams, n_frames, times, stats)
        (stage / "manifest.json").write_text(json.dumps(manifest, indent=1, sort_keys=True) + "\n", encoding="utf-8")
        if req.preview is not None:
            _preview(scene, renderers, req, times[0])
    return manifest


def _enu(scene: Scene):  # noqa: ANN202
    from msight_shared.site import load_site

    return load_site(scene.site_yaml).enu


def _clip_trip(tr, t0: float, t1: float):  # noqa: ANN001, ANN202
    from dataclasses import replace

    sel = (tr.t_s >= t0 - 1e-9) & (tr.t_s <= t1 + 1e-9)
    if not sel.any():
        return None
    return replace(tr, t_s=tr.t_s[sel], xy_m=tr.xy_m[sel], heading_rad=tr.heading_rad[sel],
                   speed_mps=tr.speed_mps[sel], in_eval_area=tr.in_eval_area[sel])  # fmt: skip


def _video_writers(stage: Path, cams: list[str], req: RenderRequest) -> dict:
    out = {}
    for c in cams:
        w = cv2.VideoWriter(str(stage / f"{c}.mp4"), cv2.VideoWriter_fourcc(*"mp4v"), req.fps, (1280, 960))
        if not w.isOpened():
            raise RuntimeError("this OpenCV build cannot write MP4 (mp4v); render without --mp4")
        out[c] = w
    return out


def _preview(scene: Scene, renderers: dict, req: RenderRequest, t: float) -> None:
    st = scene.recording.state_at(t)
    tiles = []
    for ci, c in enumerate(renderers):
        img, objs = renderers[c].render(st, np.random.default_rng([req.seed, ci, 0]), truth=True)
        tiles.append(draw_truth(img, objs, f"{c} ({scene.rig[c].source})  t={t:.1f}s"))
    req.preview.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(req.preview), tile(tiles)):
        raise OSError(f"could not write {req.preview}")


def _manifest(scene: Scene, req: RenderRequest, cams: list[str], n_frames: int, times: list[float], stats: dict) -> dict:
    rec_meta = scene.recording.meta
    digest = hashlib.sha256(json.dumps(rec_meta, sort_keys=True).encode()).hexdigest()[:16]
    return {
        "kind": "msight-twin-clip", "seed": req.seed, "fps": req.fps, "frames_per_camera": n_frames,
        "start_s": req.start_s, "end_s": times[-1], "start_utc": scene.clock(req.start_s).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "cameras": {c: scene.rig[c].source for c in cams}, "recording_meta_sha256_16": digest,
        "recording_seed": rec_meta.get("seed"), "drift_scale": req.drift_scale, "drift_days": req.drift_days, "jpeg_quality": req.jpeg_quality,
        "site": scene.site_id,
    }  # fmt: skip
