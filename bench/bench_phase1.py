"""Phase-1 latency on this box: four cameras, frames in -> vehicle list published (issue #6 goal: p50 <= 60 ms).

    .venv/bin/python bench/bench_phase1.py [--runs 3] [--seconds 20] [--model M.onnx ...] [--json]

The real service process on a rendered four-camera twin clip (folder sources, 5 fps, the twin rig's
calibration files, alignment on) through a real zenoh router; a subscriber reads each list's
``stages_ms`` (detect, localize, fuse, track, predict, encode, latency = publish - arrival of the
newest frame of the cycle). Median over runs of each run's p50; variants (``--model`` repeated) run
interleaved. Also: tracker + predictor for 50 objects. Same as ``msight eval phase1``; see
``msight_edge_perception.evaluation.phase1`` for the details. Bounded: runs x seconds plus ~30 s set-up.
"""

from __future__ import annotations

import argparse
import json
import sys

from msight_edge_perception.evaluation.phase1 import add_arguments, run_phase1


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_arguments(parser)
    args = parser.parse_args()
    result = run_phase1(args)
    sys.stdout.write(json.dumps(result, indent=None if args.json else 1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
