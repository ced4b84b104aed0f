"""Twin rendering speed on this CPU: four 1280x960 fisheye cameras, with and without ground truth.

    .venv/bin/python bench/bench_render.py [--instants 12] [--json]

For each of ``--instants`` traffic instants of the shipped recording (spread over the 10 minutes),
every camera renders one frame: ``frames`` (image only), ``frames+truth`` (image, boxes, visible
fractions) and ``+jpeg`` (encoding at quality 90, what ``msight sim render`` also does). Reported:
the median time of one four-camera set and frames per second over all four cameras together
(goal: >= 20 frames/s, i.e. a 4-camera set in <= 200 ms, so the 2.5 Hz demo runs faster than real
time), by wall clock and by this process's CPU time (the honest number when other jobs share the
two cores). One-off costs (ground remap per camera, scene load) are reported apart. Bounded: a few
seconds of CPU.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from msight_sim.output import encode_jpeg
from msight_sim.scene import Scene

REPO = Path(__file__).resolve().parents[1]
SITE = REPO / "sites" / "state-ellsworth" / "site.yaml"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--instants", type=int, default=12)
    ap.add_argument("--calibration", choices=("auto", "plausible"), default="auto")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    scene = Scene.open(SITE, 1, calibration=args.calibration)
    t_open = time.perf_counter() - t0
    cams = list(scene.rig)
    when = scene.clock(0.0)
    t0 = time.perf_counter()
    renderers = {c: scene.renderer(c, when) for c in cams}
    t_setup = time.perf_counter() - t0
    times = np.linspace(5.0, scene.recording.duration_s - 5.0, args.instants)
    sets: dict[str, list[float]] = {"frames": [], "frames+truth": [], "frames+truth+jpeg": []}
    cpu: dict[str, list[float]] = {m: [] for m in sets}
    n_objects = []
    for k, t in enumerate(times):
        st = scene.recording.state_at(float(t))
        # Warm the per-object caches (body quads, palettes) as a stream does after an object's first frame.
        for ci, c in enumerate(cams):
            renderers[c].render(st, np.random.default_rng([0, ci, k]), truth=False)
        for mode in sets:  # interleaved, so load changes on this shared box hit every mode alike
            start, start_cpu = time.perf_counter(), time.process_time()
            for ci, c in enumerate(cams):
                img, objs = renderers[c].render(st, np.random.default_rng([1, ci, k]), truth=mode != "frames")
                if mode.endswith("jpeg"):
                    encode_jpeg(img, 90)
                if mode == "frames+truth":
                    n_objects.append(len(objs))
            sets[mode].append(time.perf_counter() - start)
            cpu[mode].append(time.process_time() - start_cpu)
    result = {
        "cameras": {c: scene.rig[c].source for c in cams},
        "instants": args.instants,
        "scene_open_s": round(t_open, 3),
        "ground_remap_setup_s_per_camera": round(t_setup / len(cams), 3),
        "objects_in_view_per_camera_median": statistics.median(n_objects),
    }
    for mode, vals in sets.items():
        med, med_cpu = statistics.median(vals), statistics.median(cpu[mode])
        # Wall time suffers when other jobs share the two cores; CPU time of this process does not.
        result[mode] = {"median_set_ms": round(med * 1000, 1), "fps_all_cameras": round(len(cams) / med, 1),
                        "p90_set_ms": round(sorted(vals)[int(0.9 * (len(vals) - 1))] * 1000, 1),
                        "median_set_cpu_ms": round(med_cpu * 1000, 1),
                        "fps_all_cameras_cpu": round(len(cams) / med_cpu, 1)}  # fmt: skip
    if args.json:
        sys.stdout.write(json.dumps(result, indent=1) + "\n")
    else:
        for k, v in result.items():
            sys.stdout.write(f"{k}: {v}\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
