"""``msight bench contracts``: serialisation cost of the wire format (see bench/bench_contracts.py)."""

from __future__ import annotations

import argparse
import json
import sys

from msight_shared.cli_args import at_least


def register_contracts(parser: argparse.ArgumentParser) -> None:
    """Encode + decode time of a VehicleList (p50/p90 over many runs)."""
    parser.add_argument("--objects", type=at_least(0), default=50)
    parser.add_argument("--runs", type=at_least(2), default=3000, help="at least 2 (p90 needs two samples)")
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
