"""Geometry speed on this CPU: localization per frame, an alignment update, fusion, warp vs point path.

    .venv/bin/python bench/bench_geometry.py [--runs 200] [--align-runs 5] [--json]

* localize: ``CameraLocalizer.pixels_to_enu`` for 200 detection points of one frame, with the
  alignment applied to the points and covariances (goal <= 0.2 ms), and with WGS84 as well.
* align: one background update (temporal median of 9 frames + ECC from the previous transform),
  per camera on the real December 2023 frames against the June 2022 standard images when
  ../shared/real-site and the site's calibration files are there, else on a synthetic camera;
  homography and affine (goal <= 150 ms, off the frame path).
* point path vs warp path: mapping 200 points through the alignment vs ``warpPerspective`` of a
  whole 1280x960 frame (what the paper does before detection).
* fuse: four cameras x 50 detections.
Runs are interleaved per item and medians reported; bounded to a few seconds of CPU.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

import cv2
import numpy as np

from msight_edge_perception.geometry.align import (
    Alignment,
    load_alignment_config,
    make_aligner,
    temporal_median,
    warp_frame,
)
from msight_edge_perception.geometry.fusion import CameraDetections, fuse
from msight_edge_perception.geometry.localize import CameraLocalizer
from msight_edge_perception.geometry.synthetic import synthetic_camera
from msight_shared.camera import load_calibration
from msight_shared.geodesy import EnuFrame

REPO = Path(__file__).resolve().parents[1]
REAL = REPO.parent / "shared" / "real-site"
SITE = REPO / "sites" / "state-ellsworth"


CPU_MS: dict[str, float] = {}


def _median_ms(fn, runs: int, name: str | None = None) -> float:  # type: ignore[no-untyped-def]
    """Median wall time (ms); the median process CPU time goes to ``CPU_MS[name]``.

    On a shared 2-core box wall time includes waiting for other processes; CPU time does not
    (with OpenCV on 2 threads it counts both threads' work).
    """
    times, cpu = [], []
    for _ in range(runs):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        times.append((time.perf_counter() - t0) * 1e3)
        cpu.append((time.process_time() - c0) * 1e3)
    if name:
        CPU_MS[name] = round(statistics.median(cpu), 3)
    return statistics.median(times)


def bench_localize(runs: int) -> dict[str, float]:
    cam = synthetic_camera()
    loc = CameraLocalizer(cam, enu=EnuFrame(42.22941, -83.73897))
    g = cam.centre_enu_m[:2] + np.random.default_rng(0).uniform(-50, 50, (400, 2))
    uv, ok = cam.project_enu(g)
    uv = uv[ok][:200]
    t = np.eye(3)
    t[:2, 2] = (3.0, -2.0)
    a = Alignment(t)
    loc.pixels_to_enu(uv, t)
    out = {
        "points": len(uv),
        "localize_200_ms": _median_ms(lambda: loc.pixels_to_enu(uv, t), runs, "localize_200"),
        "localize_200_with_wgs84_ms": _median_ms(lambda: loc.enu_to_wgs84(loc.pixels_to_enu(uv, t).enu_m), runs, "localize_200_with_wgs84"),
        "point_path_map_200_ms": _median_ms(lambda: a.map_points(uv), runs),
    }
    frame = np.random.default_rng(1).integers(0, 255, (960, 1280, 3), dtype=np.uint8)
    out["warp_path_frame_ms"] = _median_ms(lambda: warp_frame(frame, a), max(5, runs // 20), "warp_path_frame")
    return out


def _real_cases() -> list[tuple[str, np.ndarray, list[np.ndarray], object]]:
    """(camera, standard image, 9 December frames, calibration) for cameras calibrated on disk."""
    import yaml

    cases = []
    site = yaml.safe_load((SITE / "site.yaml").read_text())
    for cam in site["cameras"]:
        cal_path = SITE / "calibration" / f"{cam['id']}.json"
        if not cal_path.exists() or not REAL.is_dir():
            continue
        cal = load_calibration(cal_path)
        folder = (SITE / cam["source"]["uri"]).resolve()
        frames = sorted(folder.glob("*.jpg"))[:45:5]
        cases.append((cam["id"], cv2.imread(str(REAL / cal.reference_image)), [cv2.imread(str(f)) for f in frames], cal))
    return cases


def bench_align(runs: int) -> dict[str, object]:
    cases = _real_cases()
    source = "real (Dec 2023 frames vs Jun 2022 standard)"
    if not cases:
        from msight_edge_perception.geometry.synthetic import render_fisheye, synthetic_georef, synthetic_texture

        cam = synthetic_camera()
        georef = synthetic_georef()
        std = render_fisheye(cam, synthetic_texture(georef.width), georef, EnuFrame(42.2294, -83.739))
        h = np.vstack([cv2.getRotationMatrix2D((630.0, 480.0), 1.0, 1.0), [0, 0, 1]])
        frames = [cv2.warpPerspective(std, h, (1280, 960))] * 9
        cases = [("synthetic", std, frames, None)]
        source = "synthetic"
    out: dict[str, object] = {"source": source, "cameras": {}}
    for cam_id, std, frames, cal in cases:
        row: dict[str, float | str] = {}
        row["median_of_9_ms"] = _median_ms(lambda fr=frames: temporal_median([cv2.resize(cv2.cvtColor(f, cv2.COLOR_BGR2GRAY), (640, 480), interpolation=cv2.INTER_AREA) for f in fr]), runs, f"{cam_id}_median_of_9")
        gray = temporal_median(frames)
        for motion in ("homography", "affine", "rotation", "rotation+centre"):
            cfg = load_alignment_config(SITE / "calibration" / f"{cam_id}.alignment.yaml").model_copy(update={"motion": motion})
            camera = cal.camera() if cal is not None else synthetic_camera()
            aligner = make_aligner(std, cfg, camera.circle, camera)
            cold = aligner.align(gray, None)
            row[f"{motion}_cold_ms"] = round(cold.elapsed_ms, 1)
            if cold.alignment is None:
                row[f"{motion}_update_ms"] = f"failed: {cold.message}"
                continue
            row[f"{motion}_update_ms"] = _median_ms(lambda a=aligner, c=cold.alignment, g=gray: a.align(g, c), runs, f"{cam_id}_{motion}_update")
            row[f"{motion}_update_with_median_ms"] = row[f"{motion}_update_ms"] + row["median_of_9_ms"]  # type: ignore[operator]
        out["cameras"][cam_id] = row  # type: ignore[index]
    return out


def bench_fuse(runs: int) -> dict[str, float]:
    rng = np.random.default_rng(2)
    rois = {
        "NE": np.array([[0, 0], [90, 0], [90, 90], [0, 90]], float),
        "NW": np.array([[0, 0], [0, 90], [-90, 90], [-90, 0]], float),
        "SE": np.array([[0, 0], [0, -90], [90, -90], [90, 0]], float),
        "SW": np.array([[0, 0], [-90, 0], [-90, -90], [0, -90]], float),
    }
    truth = rng.uniform(-40, 40, (50, 2))
    per = {c: CameraDetections(truth + rng.normal(0, 0.3, truth.shape), np.tile([0.1, 0.0, 0.1], (50, 1)), np.zeros(50, int), np.ones(50)) for c in rois}
    return {"fuse_4x50_ms": _median_ms(lambda: fuse(per, rois), runs)}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--runs", type=int, default=300)
    p.add_argument("--align-runs", type=int, default=5)
    p.add_argument("--threads", type=int, default=2, help="OpenCV threads")
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    cv2.setNumThreads(args.threads)
    result = {"cv2_threads": cv2.getNumThreads(), "load_avg_1min": round(os.getloadavg()[0], 2), **bench_localize(args.runs), **bench_fuse(args.runs // 3), "align": bench_align(args.align_runs)}
    result["cpu_ms"] = dict(CPU_MS)
    if args.json:
        sys.stdout.write(json.dumps(result, indent=1) + "\n")
    else:
        for k, v in result.items():
            if k not in ("align", "cpu_ms"):
                sys.stdout.write(f"{k}: {v:.4f}\n" if isinstance(v, float) else f"{k}: {v}\n")
        sys.stdout.write(f"align ({result['align']['source']}):\n")
        for cam, row in result["align"]["cameras"].items():
            sys.stdout.write(f"  {cam}: " + ", ".join(f"{k} {v:.1f}" if isinstance(v, float) else f"{k} {v}" for k, v in row.items()) + "\n")
        sys.stdout.write("process CPU ms (median): " + ", ".join(f"{k} {v}" for k, v in result["cpu_ms"].items()) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
