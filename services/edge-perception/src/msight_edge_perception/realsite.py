"""``msight edge realsite``: the pipeline on the real footage (../shared/real-site), tracks over the basemap.

The four cameras' recorded frames (150 per camera, about 5 Hz, 19 Dec 2023) are grouped into
cycles at ``--rate`` (2.5 Hz, the service's): per cycle and camera the frame closest in capture
time, within ``--max-skew``. Each camera is aligned to its standard image first (the calibration's
reference view; the same ``BackgroundAligner`` as the service, one update from the clip's sampled
frames), then every cycle runs the service's ``Pipeline`` (detector, localization, fusion, tracker,
predictor). Out: the tracks drawn over the georeferenced satellite basemap (one colour per track
id), the vehicle lists as JSON lines, and a summary (detections per camera, tracks, stage times,
alignment state). Cameras without a calibration file are listed and left out.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

log = logging.getLogger(__name__)
NS_PER_S = 1_000_000_000


def register(parser: argparse.ArgumentParser) -> None:
    """Run the edge pipeline on the real-site frames and draw the tracks over the basemap."""
    parser.add_argument("--site", default="state-ellsworth", help="site id or path to a site.yaml")
    parser.add_argument("--model", type=Path, default=None, help="detector ONNX (default: the shipped model)")
    parser.add_argument("--out", type=Path, required=True, help="output folder (tracks.png, vehicle_lists.jsonl, summary.json)")
    parser.add_argument("--rate", type=float, default=2.5, help="cycles per second")
    parser.add_argument("--max-skew", type=float, default=0.25, help="largest capture-time gap between cameras of a cycle (s)")
    from msight_edge_perception.settings import CONFIDENCE_THRESHOLD, LOW_CONFIDENCE_THRESHOLD

    parser.add_argument("--confidence", type=float, default=CONFIDENCE_THRESHOLD, help="detector operating threshold")
    parser.add_argument("--low-confidence", type=float, default=LOW_CONFIDENCE_THRESHOLD,
                        help="weak boxes from here up to --confidence only continue tracks (0: off)")  # fmt: skip
    parser.add_argument("--no-align", action="store_true")
    parser.add_argument("--data-root", type=Path, default=None, help="real-site folder (default ../shared/real-site)")
    parser.add_argument("--json", action="store_true", help="print the summary as one JSON line")
    parser.set_defaults(handler=_run)


@dataclass(frozen=True)
class CameraFrames:
    camera_id: str
    files: list[Path]
    capture_ns: np.ndarray


def camera_frames(site, camera_ids: list[str]) -> dict[str, CameraFrames]:  # noqa: ANN001 - SiteConfig
    """Each camera's frame files and their capture stamps (from the site's folder sources)."""
    from msight_edge_perception.sources import IMAGE_SUFFIXES, capture_time_from_name

    out = {}
    for cam in site.cameras:
        if cam.id not in camera_ids or cam.source is None or cam.source.kind != "folder":
            continue
        folder = site.resolve(cam.source.uri)
        files = sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES) if folder.is_dir() else []
        stamps = [capture_time_from_name(p.name) for p in files]
        keep = [(p, s) for p, s in zip(files, stamps, strict=True) if s is not None]
        if keep:
            out[cam.id] = CameraFrames(cam.id, [p for p, _ in keep], np.array([s for _, s in keep], dtype=np.int64))
    return out


def cycle_plan(frames: dict[str, CameraFrames], rate_hz: float, max_skew_s: float) -> list[dict[str, int]]:
    """Per cycle, the frame index of each camera closest to the cycle instant (within ``max_skew_s``)."""
    start = max(int(f.capture_ns[0]) for f in frames.values())
    end = min(int(f.capture_ns[-1]) for f in frames.values())
    step = int(NS_PER_S / rate_hz)
    plan = []
    for t in range(start, end + 1, step):
        picks = {}
        for cam, f in frames.items():
            i = int(np.argmin(np.abs(f.capture_ns - t)))
            if abs(int(f.capture_ns[i]) - t) <= max_skew_s * NS_PER_S:
                picks[cam] = i
        plan.append(picks)
    return plan


def _read(path: Path) -> np.ndarray | None:
    from msight_edge_perception.sources import decode_frame

    try:
        return decode_frame(path.read_bytes(), None)
    except (OSError, ValueError) as exc:
        log.warning("skipped %s: %s", path, exc)
        return None


def run_realsite(args: argparse.Namespace) -> dict:
    from msight_edge_perception.geometry.clutter import load_clutter
    from msight_edge_perception.geometry.fusion import FusionSettings
    from msight_edge_perception.geometry.paths import resolve_site
    from msight_edge_perception.pipeline import (
        Pipeline,
        build_detector,
        build_tracker,
        camera_model,
        confidence_split,
        exclusion_polygons,
    )
    from msight_edge_perception.service import build_aligner, default_data_root, resolve_calibration
    from msight_edge_perception.sources import Frame
    from msight_shared.camera import load_calibration

    site = resolve_site(args.site)
    data_root = args.data_root or default_data_root(site)
    floor, high = confidence_split(args.confidence, args.low_confidence)
    detector, det_name = build_detector(args.model, confidence=floor)
    if detector is None:
        raise FileNotFoundError(det_name)
    models, calibs, missing = {}, {}, {}
    for cam in site.cameras:
        path = resolve_calibration(site, cam)
        if path is None:
            missing[cam.id] = "no calibration file"
            continue
        calibs[cam.id] = load_calibration(path)
        models[cam.id] = camera_model(cam.id, calibs[cam.id], cam.roi_enu_m, site.enu, f"calibration:{path.name}")
        clutter = load_clutter(site.root / "calibration" / f"{cam.id}.alignment.yaml", models[cam.id].frame_hw)
        models[cam.id] = dataclasses.replace(models[cam.id], clutter=clutter)
    if not models:
        raise FileNotFoundError(f"no camera of site {site.id} has a calibration yet (run `msight calibrate`)")
    frames = camera_frames(site, list(models))
    plan = cycle_plan(frames, args.rate, args.max_skew)
    alignments, align_report = {}, {}
    if not args.no_align:
        for cam_id in frames:
            cam = site.camera(cam_id)
            try:
                ba = build_aligner(site, cam, calibs[cam_id], None, data_root, None)
            except (OSError, ValueError) as exc:
                align_report[cam_id] = {"converged": False, "message": str(exc)}
                continue
            if ba is None:
                continue
            for p in frames[cam_id].files:
                img = _read(p)
                if img is not None:
                    ba.submit(img)
            ba.update_now()
            st = ba.status()
            align_report[cam_id] = st.model_dump(mode="json")
            alignments[cam_id] = ba.current() if st.converged else None
    tracker, pred_name = build_tracker()
    pipe = Pipeline(site.id, site.enu, models, detector, tracker, FusionSettings(), all_camera_ids=[c.id for c in site.cameras],
                    high_confidence=high, exclusion_zones=exclusion_polygons(site))  # fmt: skip
    args.out.mkdir(parents=True, exist_ok=True)
    per_cam = {c: [] for c in frames}
    tracks: dict[int, list[tuple[float, float]]] = {}
    stage: dict[str, list[float]] = {}
    with open(args.out / "vehicle_lists.jsonl", "wb") as jl:
        for seq, picks in enumerate(plan):
            fs = {}
            for cam, i in picks.items():
                img = _read(frames[cam].files[i])
                if img is not None:
                    t = int(frames[cam].capture_ns[i])
                    fs[cam] = Frame(cam, img, t, t, i)
            out = pipe.step(fs, seq, alignments)
            jl.write(out.vehicle_list.to_wire() + b"\n")
            for cam, res in out.detections.items():
                # boxes at the regular threshold (the weak ones below it only continue tracks)
                per_cam[cam].append(0 if res.detections is None else int((res.detections.confidence >= args.confidence).sum()))
            for o in out.vehicle_list.objects:
                tracks.setdefault(o.track_id, []).append((o.x_m, o.y_m))
            for k, v in out.stages_ms.items():
                stage.setdefault(k, []).append(v)
    figure = draw_tracks(site, data_root, tracks, models, args.out / "tracks.png")
    windows_figure = draw_windows(fs, pipe.windows.windows(list(fs), alignments), out.detections, args.confidence,
                                  args.out / "detection_windows.png", models, alignments) if plan else None  # fmt: skip
    lengths = sorted((len(v) for v in tracks.values()), reverse=True)
    return {
        "site": site.id, "cycles": len(plan), "rate_hz": args.rate, "detector": det_name, "predictor": pred_name,
        "cameras_localized": sorted(models), "cameras_missing": missing, "alignment": align_report,
        "detections_per_frame": {c: float(np.mean(v)) if v else None for c, v in per_cam.items()},
        "tracks": len(tracks), "track_lengths_cycles": lengths[:20], "pipeline_counters": vars(pipe.counters).copy(),
        "stage_ms_median": {k: float(np.median(v)) for k, v in stage.items() if k not in ("latency", "frame_age")},
        "figure": str(figure) if figure else None, "vehicle_lists": str(args.out / "vehicle_lists.jsonl"),
        "windows_figure": str(windows_figure) if windows_figure else None,
    }  # fmt: skip


def draw_windows(frames: dict, windows: dict, detections: dict, confidence: float, path: Path,  # noqa: ANN001
                 models: dict | None = None, alignments: dict | None = None) -> Path | None:  # fmt: skip
    """The last frame set, 2 x 2 at half size: what lies outside each camera's detection window
    dimmed, the window in yellow, that frame's boxes at the regular threshold in green, those the
    pipeline drops as the camera's own clutter (its lamp head, ``geometry/clutter.py``) in grey,
    and the clutter polygons outlined in grey."""
    import cv2

    from msight_edge_perception.geometry.clutter import MAX_SHARE, boxes_in_standard

    tiles = []
    for cam in sorted(frames)[:4]:
        img = frames[cam].image_bgr.copy()
        win = windows.get(cam)
        if win is not None:
            fh, fw = win.span_hw
            inside = img[win.y0:win.y0 + fh, win.x0:win.x0 + fw].copy()
            img = (img * 0.35).astype(np.uint8)
            img[win.y0:win.y0 + fh, win.x0:win.x0 + fw] = inside
            cv2.rectangle(img, (win.x0, win.y0), (win.x0 + fw - 1, win.y0 + fh - 1), (0, 220, 255), 3)
        model = (models or {}).get(cam)
        clutter = None if model is None else model.clutter
        if clutter is not None:
            outline = (clutter.mask.astype(np.uint8) * 255)
            contours, _ = cv2.findContours(outline, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
            cv2.drawContours(img, contours, -1, (150, 150, 150), 2)  # standard-image pixels: the frame's within the alignment's shift
        res = detections.get(cam)
        if res is not None and res.detections is not None:
            d = res.detections
            dropped = np.zeros(len(d), bool)
            if clutter is not None and len(d):
                std = boxes_in_standard(d.xyxy, (alignments or {}).get(cam), model.localizer.camera)
                dropped = clutter.share(std) >= MAX_SHARE
            for b, c, gone in zip(d.xyxy, d.confidence, dropped, strict=True):
                if c >= confidence:
                    colour = (150, 150, 150) if gone else (60, 220, 60)
                    cv2.rectangle(img, (int(b[0]), int(b[1])), (int(b[2]), int(b[3])), colour, 2)
        label = f"{cam}: " + (f"window {win.input_hw[1]} x {win.input_hw[0]} from ({win.x0}, {win.y0})" if win else "whole frame")
        cv2.putText(img, label, (20, 50), cv2.FONT_HERSHEY_SIMPLEX, 1.3, (255, 255, 255), 3, cv2.LINE_AA)
        tiles.append(cv2.resize(img, (img.shape[1] // 2, img.shape[0] // 2), interpolation=cv2.INTER_AREA))
    if not tiles:
        return None
    while len(tiles) < 4:
        tiles.append(np.zeros_like(tiles[0]))
    if len({t.shape for t in tiles}) != 1:
        return None  # cameras of different frame sizes: no grid
    grid = np.vstack([np.hstack(tiles[:2]), np.hstack(tiles[2:])])
    return path if cv2.imwrite(str(path), grid) else None


def draw_tracks(site, data_root: Path, tracks: dict[int, list[tuple[float, float]]], models: dict, path: Path) -> Path | None:  # noqa: ANN001
    """Tracks (one colour per id, dot at the last position), camera positions and the site's
    exclusion zones (dashed grey outline) over the basemap."""
    import cv2

    from msight_edge_perception.geometry.landmarks import load_basemap_georef
    from msight_edge_perception.geometry.overlay import enu_to_basemap

    basemap_path = data_root / "basemap" / "roundabout_large.jpg"
    img = cv2.imread(str(basemap_path), cv2.IMREAD_COLOR)
    if img is None:
        log.warning("no basemap at %s: no figure", basemap_path)
        return None
    georef = load_basemap_georef(basemap_path)
    img = cv2.addWeighted(img, 0.75, np.full_like(img, 255), 0.25, 0)
    for zone in site.exclusion_zones:
        ring = enu_to_basemap(georef, site.enu, np.asarray(zone.polygon_enu_m + zone.polygon_enu_m[:1], dtype=np.float64))
        for k in range(0, len(ring) - 1, 2):  # every other edge: a dashed outline
            cv2.line(img, tuple(int(v) for v in np.round(ring[k])), tuple(int(v) for v in np.round(ring[k + 1])),
                     (90, 90, 90), 1, cv2.LINE_AA)  # fmt: skip
    rng = np.random.default_rng(3)
    for _tid, pts in sorted(tracks.items()):
        if len(pts) < 2:
            continue
        px = enu_to_basemap(georef, site.enu, np.asarray(pts, dtype=np.float64))
        colour = tuple(int(c) for c in rng.integers(40, 230, 3))
        cv2.polylines(img, [np.round(px).astype(np.int32)], False, colour, 2, cv2.LINE_AA)
        cv2.circle(img, tuple(int(v) for v in np.round(px[-1])), 4, colour, -1, cv2.LINE_AA)
    for cid, m in models.items():
        c = enu_to_basemap(georef, site.enu, m.position_enu_m[None, :])[0]
        cv2.drawMarker(img, tuple(int(v) for v in c), (0, 0, 255), cv2.MARKER_TRIANGLE_UP, 14, 2)
        cv2.putText(img, cid, (int(c[0]) + 8, int(c[1]) - 6), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 255), 1, cv2.LINE_AA)
    cv2.putText(img, f"{site.id}: {sum(1 for p in tracks.values() if len(p) >= 2)} tracks", (10, 22),
                cv2.FONT_HERSHEY_SIMPLEX, 0.6, (0, 0, 0), 2, cv2.LINE_AA)  # fmt: skip
    if not cv2.imwrite(str(path), img):
        raise OSError(f"could not write {path}")
    return path


def _run(args: argparse.Namespace) -> int:
    from msight_shared.config_errors import ConfigError

    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s", stream=sys.stderr)
    try:
        summary = run_realsite(args)
    except (ConfigError, FileNotFoundError, ValueError) as exc:
        sys.stderr.write(f"msight edge realsite: error: {exc}\n")
        return 2
    (args.out / "summary.json").write_text(json.dumps(summary, indent=1) + "\n", encoding="utf-8")
    sys.stdout.write(json.dumps(summary) + "\n" if args.json else json.dumps(summary, indent=1) + "\n")
    return 0
