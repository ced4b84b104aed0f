"""``msight train predictor``: scenes from the twin's traffic -> train (bounded) -> compare -> ONNX.

Light at import (argparse only); torch and the data code load inside the handler.
"""

from __future__ import annotations

import argparse
import json
import logging
from pathlib import Path

from msight_shared.cli_args import at_least, non_negative, number, output_file, positive

log = logging.getLogger(__name__)
fraction = number("a fraction in (0, 1)", lambda v: 0 < v < 1)


def register(parser: argparse.ArgumentParser) -> None:
    src = parser.add_mutually_exclusive_group(required=True)
    src.add_argument("--recording", type=Path, action="append",
                     help="twin traffic recording (.npz, msight-twin-recording/1); repeat for several")  # fmt: skip
    src.add_argument("--synthetic-minutes", type=positive, help="simulate this much synthetic roundabout traffic instead")
    parser.add_argument("--out", type=lambda t: output_file(t, (".onnx",)), help="ONNX file to write (default: the edge's models/predictor.onnx)")
    parser.add_argument("--report", type=output_file, default=Path(".msight/train/predictor-report.json"),
                        help="JSON report: data, training log, held-out comparison (default: %(default)s, git-ignored)")  # fmt: skip
    parser.add_argument("--minutes", type=positive, default=12.0, help="training wall-time budget (default: 12)")
    parser.add_argument("--held-out", type=fraction, default=0.2, help="last fraction of the traffic held out for the test")
    parser.add_argument("--noise-max-m", type=non_negative, default=0.3, help="history noise std upper bound in training")
    parser.add_argument("--offset-noise-max-m", type=non_negative, default=0.0,
                        help="std upper bound of one offset per object over its whole history (a tracker's bias)")
    parser.add_argument("--d-ff", type=at_least(1), default=512, help="MLP width of each encoder layer")
    parser.add_argument("--n-freq", type=at_least(1), default=6, help="positional-mapping frequencies L")
    parser.add_argument("--tracked-seeds", type=at_least(0), default=0,
                        help="also train on the tracker's histories of simulated detections (this many noise seeds x 4 phases)")  # fmt: skip
    parser.add_argument("--tracked-phases", type=at_least(1), default=4, help="replays per seed (phases of the 10 Hz clock)")
    parser.add_argument("--init-from", type=Path, help="fine-tune an exported predictor.onnx instead of starting afresh")
    parser.add_argument("--lr", type=positive, default=4e-4, help="peak learning rate (fine-tuning: lower, e.g. 1.5e-4)")
    parser.add_argument("--batch-scenes", type=at_least(1), default=8, help="scenes per optimiser step")
    parser.add_argument("--threads", type=at_least(1), default=1, help="torch threads (1: the CPU is shared)")
    parser.add_argument("--seed", type=at_least(0), default=0)
    parser.add_argument("--no-int8", action="store_true",
                        help="do not write the int8 copy (<out>_int8.onnx) that the edge runs by default")
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    try:
        import torch  # noqa: F401
    except ImportError:
        log.error("torch is not installed: `.venv/bin/pip install torch==2.13.0` (CPU wheel), or `make train-deps`")
        return 2
    from msight_edge_perception.tracking.predictor import DEFAULT_MODEL
    from msight_train.predictor.pipeline import PipelineOptions, run_pipeline

    out = args.out or DEFAULT_MODEL

    try:
        report = run_pipeline(PipelineOptions(
            recordings=args.recording or [], synthetic_minutes=args.synthetic_minutes, out=out,
            minutes=args.minutes, held_out=args.held_out, noise_max_m=args.noise_max_m, d_ff=args.d_ff,
            offset_noise_max_m=args.offset_noise_max_m,
            n_freq=args.n_freq, threads=args.threads, seed=args.seed, batch_scenes=args.batch_scenes, tracked_seeds=args.tracked_seeds,
            tracked_phases=tuple(range(args.tracked_phases)), init_from=args.init_from, lr=args.lr, int8=not args.no_int8))  # fmt: skip
    except (ValueError, FileNotFoundError) as exc:
        log.error("%s", exc)
        return 2
    report_path = args.report
    report_path.parent.mkdir(parents=True, exist_ok=True)
    report_path.write_text(json.dumps(report, indent=1) + "\n")
    log.info("wrote %s and %s", out, report_path)
    log.info("held-out FDE@1.2s: %s", json.dumps(report["test"], indent=1))
    return 0
