"""``msight eval tracking|prediction|phase1``: the paper's tables and the phase-1 latency (light module).

    msight eval tracking --cameras NE,NW,SE,SW --seed 7 --json [--out DIR] [--detector onnx|truth]
    msight eval prediction --seed 7 --json [--out DIR] [--baselines ctrv,cv]
    msight eval phase1 --json [--runs 3] [--seconds 20]

Rendering and detection of a seed are cached (``--cache-dir``, default ``$XDG_CACHE_HOME/msight``),
so the camera setups and predictors after the first run only replay detections (seconds).
Bad input is one line on stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import sys
from pathlib import Path

from msight_edge_perception.settings import CONFIDENCE_THRESHOLD, LOW_CONFIDENCE_THRESHOLD
from msight_shared.cli_args import at_least, non_negative, output_dir


def _cache_default() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "msight" / "eval"


def _common(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--site", default="state-ellsworth", help="site id (sites/<id>/site.yaml) or a path to a site.yaml")
    parser.add_argument("--seed", type=at_least(0), required=True, help="twin render seed (held out from the detector's training seeds)")
    parser.add_argument("--detector", choices=("onnx", "truth"), default="onnx",
                        help="onnx: the YOLOX model (honest path); truth: ABLATION with the twin's truth boxes + noise")  # fmt: skip
    parser.add_argument("--model", type=Path, default=None, help="detector ONNX (default: the shipped model)")
    parser.add_argument("--confidence", type=float, default=CONFIDENCE_THRESHOLD,
                        help="detector operating threshold (applied to cached detections)")  # fmt: skip
    parser.add_argument("--low-confidence", type=float, default=LOW_CONFIDENCE_THRESHOLD,
                        help="detections from this score up to --confidence only continue confirmed tracks "
                             "(the tracker's low-score stage); 0: off")  # fmt: skip
    parser.add_argument("--predictor", choices=("transformer", "ctrv", "cv"), default="transformer")
    parser.add_argument("--predictor-model", type=Path, default=None, help="predictor ONNX (default: the shipped model)")
    parser.add_argument("--calibration", choices=("plausible", "auto"), default="plausible",
                        help="twin camera models: plausible stand-ins or the site's calibrations (auto); the detector must have been trained on the rig")  # fmt: skip
    parser.add_argument("--drift-days", type=non_negative, default=0.0, help="camera creep since calibration (days), on top of the daily sway")
    parser.add_argument("--trips", default=None, help="comma-separated trip names (default: all eight)")
    parser.add_argument("--no-align", action="store_true", help="skip run-time image alignment")
    parser.add_argument("--full-frames", action="store_true",
                        help="detect whole frames, not the service's detection windows (the regions' part of each frame)")  # fmt: skip
    parser.add_argument("--cache-dir", type=Path, default=_cache_default(), help="where rendered detections are cached")
    parser.add_argument("--no-cache", action="store_true")
    parser.add_argument("--out", type=output_dir, default=None, help="folder for the Markdown table and the trip figure")
    parser.add_argument("--json", action="store_true", help="print the result as one JSON line")


def register_tracking(parser: argparse.ArgumentParser) -> None:
    """The main-result table (FN/FP rate, lateral/longitudinal error, ID switches, longest track, MOTA) on the twin."""
    _common(parser)
    parser.add_argument("--cameras", default="NE,NW,SE,SW", help="camera setup, e.g. NE,NW,SE,SW or NE,SW or NE")
    parser.set_defaults(handler=_tracking)


def register_prediction(parser: argparse.ArgumentParser) -> None:
    """The prediction table (FP rate, FDE at 1.2 s lateral/longitudinal) on the twin, four cameras."""
    _common(parser)
    parser.add_argument("--baselines", default="", help="also run these predictors on the same detections, e.g. ctrv,cv")
    parser.set_defaults(handler=_prediction)


def register_phase1(parser: argparse.ArgumentParser) -> None:
    """Phase-1 latency: four cameras, frames in -> vehicle list published, p50 with the stage breakdown."""
    from msight_edge_perception.evaluation.phase1 import add_arguments

    add_arguments(parser)
    parser.set_defaults(handler=_phase1)


def _spec(args: argparse.Namespace):  # noqa: ANN202 - EvalSpec
    from msight_edge_perception.evaluation.run import CAPTURE_CONFIDENCE, EvalError, EvalSpec
    from msight_edge_perception.geometry.paths import repo_root
    from msight_shared.site import find_site

    if not 0.0 < args.confidence <= 1.0 or (args.low_confidence and not CAPTURE_CONFIDENCE <= args.low_confidence < args.confidence):
        raise EvalError(f"need 0 < --confidence <= 1 and --low-confidence 0 (off) or in [{CAPTURE_CONFIDENCE}, --confidence), "
                        f"got {args.confidence} and {args.low_confidence}")  # fmt: skip
    site_yaml = find_site(args.site, repo_root() / "sites").resolve()
    trips = tuple(t.strip() for t in args.trips.split(",") if t.strip()) if args.trips else None
    return EvalSpec(site_yaml=site_yaml, seed=args.seed, detector=args.detector, model=args.model, predictor=args.predictor,
                    predictor_model=args.predictor_model, calibration=args.calibration, drift_days=args.drift_days,
                    trips=trips, align=not args.no_align, cache_dir=None if args.no_cache else args.cache_dir,
                    confidence=args.confidence, low_confidence=args.low_confidence or None,
                    windows=not args.full_frames)  # fmt: skip


def _emit(result: dict, as_json: bool) -> None:
    sys.stdout.write(json.dumps(result, default=float) + "\n" if as_json else json.dumps(result, indent=1, default=float) + "\n")


def _guarded(fn):  # noqa: ANN001, ANN202
    def run(args: argparse.Namespace) -> int:
        from msight_edge_perception.evaluation.run import EvalError
        from msight_shared.config_errors import ConfigError

        logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s", stream=sys.stderr)
        try:
            return fn(args)
        except (EvalError, ConfigError, KeyError, FileNotFoundError) as exc:
            sys.stderr.write(f"msight eval: error: {exc}\n")
            return 2

    return run


@_guarded
def _tracking(args: argparse.Namespace) -> int:
    from msight_edge_perception.evaluation.run import parse_cameras, tracking_result

    result = tracking_result(_spec(args), parse_cameras(args.cameras), args.out)
    _emit(result, args.json)
    return 0


@_guarded
def _prediction(args: argparse.Namespace) -> int:
    from msight_edge_perception.evaluation.run import EvalError, prediction_result

    names = tuple(b.strip() for b in args.baselines.split(",") if b.strip())
    bad = [b for b in names if b not in ("transformer", "ctrv", "cv")]
    if bad:
        raise EvalError(f"--baselines must be among transformer, ctrv, cv, got {bad}")
    _emit(prediction_result(_spec(args), args.out, names), args.json)
    return 0


@_guarded
def _phase1(args: argparse.Namespace) -> int:
    from msight_edge_perception.evaluation.phase1 import run_phase1

    _emit(run_phase1(args), args.json)
    return 0
