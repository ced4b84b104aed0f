"""``msight train detector``: train YOLOX-nano on a COCO set (the twin's), export ONNX."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from msight_shared.cli_args import at_least, positive


def register(parser: argparse.ArgumentParser) -> None:
    """Train the YOLOX-nano detector on a COCO data set (CPU or CUDA), resumable; exports ONNX."""
    parser.add_argument("--data", type=Path, nargs="+", default=None,
                        help="COCO training set(s) (folder with one JSON, or the JSON); several are concatenated")  # fmt: skip
    parser.add_argument("--val-data", type=Path, default=None, help="COCO set evaluated after training")
    parser.add_argument("--out", type=Path, default=None, help="run folder (default: DATA/../detector-train)")
    parser.add_argument("--img-size", type=int, default=640, help="square input size, a multiple of 32")
    parser.add_argument("--epochs", type=int, default=150)
    parser.add_argument("--batch", type=int, default=8)
    parser.add_argument("--lr", type=positive, default=1e-3)
    parser.add_argument("--max-images", type=at_least(1), default=None, help="use only the first N training images")
    parser.add_argument("--device", default="auto", help="auto (CUDA when present), cpu, cuda, cuda:1 ...")
    parser.add_argument("--threads", type=at_least(1), default=None, help="torch CPU threads")
    parser.add_argument("--max-minutes", type=positive, default=None, help="stop after the epoch past this wall time")
    parser.add_argument("--cache", action="store_true", help="keep letterboxed images in memory")
    parser.add_argument("--crop", type=int, default=None, help="train on random CROP x CROP parts of the letterboxed image")
    parser.add_argument("--resume", action="store_true", help="continue from OUT/last.pt")
    parser.add_argument("--init-onnx", type=Path, default=None,
                        help="start from an exported model (e.g. the shipped ONNX) instead of from scratch")  # fmt: skip
    parser.add_argument("--seed", type=at_least(0), default=0)
    parser.add_argument("--export-from", type=Path, default=None, help="only export this checkpoint to ONNX (--out FILE)")
    parser.add_argument("--export-hw", default=None, help="export input size HxW, e.g. 480x640 (default: IMG_SIZE square)")
    parser.set_defaults(handler=_run)


def parse_hw(text: str | None, img_size: int) -> tuple[int, int]:
    if text is None:
        return img_size, img_size
    try:
        h, w = (int(v) for v in text.lower().split("x"))
    except ValueError as exc:
        raise ValueError(f"--export-hw must look like 480x640, got {text!r}") from exc
    return h, w


def config_from_args(args: argparse.Namespace):  # noqa: ANN201 - TrainConfig, imported lazily (torch)
    from msight_train.detector.trainer import TrainConfig

    if args.img_size % 32 or args.img_size < 64:
        raise ValueError(f"--img-size must be a multiple of 32 and >= 64, got {args.img_size}")
    if args.crop is not None and (args.crop % 32 or not 64 <= args.crop <= args.img_size):
        raise ValueError(f"--crop must be a multiple of 32 in 64..--img-size, got {args.crop}")
    if args.epochs < 1 or args.batch < 1:
        raise ValueError("--epochs and --batch must be >= 1")
    data = args.data[0] if args.data and len(args.data) == 1 else args.data
    out = args.out or Path(args.data[0]).resolve().parent / "detector-train"
    return TrainConfig(data=data, out_dir=out, val_data=args.val_data, img_size=args.img_size,
                       epochs=args.epochs, batch_size=args.batch, lr=args.lr, max_images=args.max_images,
                       seed=args.seed, device=args.device, threads=args.threads, cache=args.cache,
                       max_minutes=args.max_minutes, resume=args.resume, crop=args.crop,
                       init_onnx=args.init_onnx)  # fmt: skip


def _run(args: argparse.Namespace) -> int:
    try:
        import torch  # noqa: F401
    except ImportError:
        sys.stderr.write("msight train detector: torch is not installed: pip install torch==2.13.0 (train extra)\n")
        return 2
    from msight_edge_perception.detection.dataset import DatasetError
    from msight_train.detector.trainer import train

    try:
        if args.export_from is not None:
            from msight_train.detector.export import export_checkpoint

            out = args.out or args.export_from.with_suffix(".onnx")
            path = export_checkpoint(args.export_from, out, parse_hw(args.export_hw, args.img_size))
            sys.stdout.write(json.dumps({"onnx": str(path)}) + "\n")
            return 0
        if args.data is None:
            raise ValueError("--data is required to train")
        summary = train(config_from_args(args))
    except (DatasetError, ValueError, OSError) as exc:
        sys.stderr.write(f"msight train detector: error: {exc}\n")
        return 2
    sys.stdout.write(json.dumps({k: v for k, v in summary.items() if k != "history"}) + "\n")
    return 0
