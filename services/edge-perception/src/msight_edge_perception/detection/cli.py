"""``msight eval detection``: COCO AP of the detector on a held-out twin set, or counts on real frames."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from msight_shared.cli_args import at_least, output_dir, output_file, probability


def register(parser: argparse.ArgumentParser) -> None:
    """Detector AP50 / AP50:95 per class on a COCO set (--data), or detections on real frames (--frames)."""
    src = parser.add_mutually_exclusive_group(required=True)
    src.add_argument("--data", type=Path, help="COCO set: a folder with one annotation JSON, or the JSON")
    src.add_argument("--frames", type=Path, help="unlabelled real footage: FOLDER/<camera>/*.jpg")
    parser.add_argument("--model", type=Path, default=None, help="ONNX model (default: the shipped one)")
    parser.add_argument("--max-images", type=at_least(1), default=None, help="evaluate only the first N images / frame sets")
    parser.add_argument("--threads", type=at_least(1), default=2, help="onnxruntime intra-op threads")
    parser.add_argument("--preview", type=lambda t: output_file(t, (".png", ".jpg", ".jpeg")), default=None, help="PNG with detections drawn (--data)")
    parser.add_argument("--preview-dir", type=output_dir, default=None, help="folder for frame-set previews (--frames)")
    parser.add_argument("--confidence", type=probability, default=0.3, help="operating threshold for --frames counts")
    parser.add_argument("--json", action="store_true", help="print the result as one JSON line")
    parser.set_defaults(handler=_run)


def _run(args: argparse.Namespace) -> int:
    from msight_edge_perception.detection.dataset import DatasetError
    from msight_edge_perception.detection.detector import ModelError
    from msight_edge_perception.detection.evaluate import default_model_path, evaluate_model, run_on_frames

    model = args.model or default_model_path()
    try:
        if args.data is not None:
            result = evaluate_model(model, args.data, max_images=args.max_images, num_threads=args.threads,
                                    preview=args.preview)  # fmt: skip
        else:
            result = run_on_frames(model, args.frames, args.preview_dir, confidence=args.confidence,
                                   max_sets=args.max_images, num_threads=args.threads)  # fmt: skip
    except (ModelError, DatasetError, FileNotFoundError, ValueError) as exc:
        sys.stderr.write(f"msight eval detection: error: {exc}\n")
        return 2
    if args.json:
        sys.stdout.write(json.dumps(result) + "\n")
    else:
        sys.stdout.write(json.dumps(result, indent=2) + "\n")
    return 0
