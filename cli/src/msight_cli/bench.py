"""``msight bench contracts``: serialisation cost of the wire format (see bench/bench_contracts.py)."""

from __future__ import annotations

import argparse
import json
import sys


def _at_least(minimum: int):  # noqa: ANN202
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a whole number: {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"must be at least {minimum}, not {value}")
        return value

    return parse


def register_contracts(parser: argparse.ArgumentParser) -> None:
    """Encode + decode time of a VehicleList (p50/p90 over many runs)."""
    parser.add_argument("--objects", type=_at_least(0), default=50)
    parser.add_argument("--runs", type=_at_least(2), default=3000, help="at least 2 (p90 needs two samples)")
    parser.add_argument("--json", action="store_true")
    parser.set_defaults(handler=_run_contracts)


def _run_contracts(args: argparse.Namespace) -> int:
    from msight_cli.bench_contracts import measure

    result = measure(args.objects, args.runs)
    if args.json:
        sys.stdout.write(json.dumps(result) + "\n")
    else:
        sys.stdout.write(
            f"VehicleList with {result['objects']} objects ({result['bytes']} B JSON): "
            f"encode+decode p50 {result['roundtrip_p50_ms']:.3f} ms, p90 {result['roundtrip_p90_ms']:.3f} ms "
            f"(encode p50 {result['encode_p50_ms']:.3f} ms, decode p50 {result['decode_p50_ms']:.3f} ms)\n"
        )
    return 0
