"""``msight v2x encode|decode|listen|emulate`` and ``msight eval latency`` (entry points of msight.commands).

Register functions import nothing heavy; each handler imports what it needs when it runs.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from msight_shared.cli_args import non_negative, output_file, positive, probability


def register_encode(parser: argparse.ArgumentParser) -> None:
    """Encode a VehicleList (JSON on stdin) as SDSM or Proxy-BSM MessageFrames, one hex per line."""
    parser.add_argument("--format", choices=("sdsm", "bsm"), required=True)
    parser.add_argument("--site", help="site YAML (its origin is the SDSM refPos); default: --ref-lat/--ref-lon")
    parser.add_argument("--ref-lat", type=float, help="refPos latitude (degrees) when no --site is given")
    parser.add_argument("--ref-lon", type=float, help="refPos longitude (degrees) when no --site is given")
    parser.add_argument("--source-id", default="4d534954", help="SDSM sourceID, 8 hex digits")
    parser.add_argument("--max-objects", type=int, default=64)
    parser.add_argument("--max-bytes", type=int, default=1200)
    parser.set_defaults(handler=_encode)


def _encode(args: argparse.Namespace) -> int:
    from pydantic import ValidationError

    from msight_rsu_bridge.bsm import ProxyBsmEncoder
    from msight_rsu_bridge.sdsm import SdsmEncoder
    from msight_shared.contracts import VehicleList

    try:
        vehicles = VehicleList.from_wire(sys.stdin.buffer.read())
    except ValidationError as exc:
        err = exc.errors()[0]
        sys.stderr.write(
            f"msight v2x encode: error: not a valid VehicleList: {err['msg']} at {'.'.join(map(str, err['loc']))}\n"
        )
        return 2
    if args.format == "sdsm":
        if args.site:
            from msight_shared.site import load_site

            origin = load_site(args.site).origin
            ref = (origin.lat_deg, origin.lon_deg)
        elif args.ref_lat is not None and args.ref_lon is not None:
            ref = (args.ref_lat, args.ref_lon)
        else:
            sys.stderr.write("msight v2x encode: error: --format sdsm needs --site or --ref-lat and --ref-lon\n")
            return 2
        try:
            encoder: Any = SdsmEncoder(source_id=bytes.fromhex(args.source_id), ref_lat_deg=ref[0], ref_lon_deg=ref[1],
                                       max_objects=args.max_objects, max_bytes=args.max_bytes)  # fmt: skip
        except ValueError as exc:
            sys.stderr.write(f"msight v2x encode: error: {exc}\n")
            return 2
    else:
        encoder = ProxyBsmEncoder(confirm_after=1)
    for frame in encoder.encode(vehicles):
        sys.stdout.write(frame.hex() + "\n")
    clamps = encoder.clamps.snapshot()
    if clamps:
        sys.stderr.write(f"msight v2x encode: clamped or sent unavailable: {json.dumps(clamps, sort_keys=True)}\n")
    return 0


def register_decode(parser: argparse.ArgumentParser) -> None:
    """Decode one UPER MessageFrame (hex) to JSON; --objects prints the road users instead."""
    parser.add_argument("hex", help="UPER MessageFrame as hex ('-' reads one per line from stdin)")
    parser.add_argument("--objects", action="store_true", help="print decoded objects (vehicle-side view)")
    parser.set_defaults(handler=_decode)


def _decode(args: argparse.Namespace) -> int:
    import time

    from msight_rsu_bridge import codec
    from msight_rsu_bridge.listener import decode_objects

    lines = sys.stdin.read().split() if args.hex == "-" else [args.hex]
    status = 0
    for text in lines:
        try:
            payload = bytes.fromhex(text.strip())
            if args.objects:
                frame, objects = decode_objects(payload, now_ns=time.time_ns())
                out: Any = {
                    "messageId": frame.message_id,
                    "type": frame.type_name,
                    "objects": [o.to_json() for o in objects],
                }
            else:
                frame = codec.decode_message(payload)
                out = {"messageId": frame.message_id, "type": frame.type_name, "value": codec.to_jsonable(frame.value)}
        except (ValueError, codec.V2XCodecError) as exc:
            sys.stderr.write(f"msight v2x decode: error: {exc}\n")
            status = 1
            continue
        sys.stdout.write(json.dumps(out) + "\n")
    return status


def register_listen(parser: argparse.ArgumentParser) -> None:
    """Vehicle side: decode MessageFrames arriving over UDP; measure phase-2 latency with --measure."""
    parser.add_argument(
        "--listen", default="127.0.0.1:46801", help="HOST:PORT where the RSU (emulator) forwards payloads"
    )
    parser.add_argument("--measure", help="HOST:PORT for the bridge's latency records (its measurement: setting)")
    parser.add_argument("--duration-s", type=float, default=None, help="stop after this long (default: until Ctrl-C)")
    parser.add_argument("--print", dest="print_objects", action="store_true", help="print every decoded object as JSON")
    parser.set_defaults(handler=_listen)


def _listen(args: argparse.Namespace) -> int:
    import signal
    import threading

    import numpy as np

    from msight_rsu_bridge.emulator import parse_address
    from msight_rsu_bridge.listener import V2XListener

    try:
        listen = parse_address(args.listen)
        measure = parse_address(args.measure) if args.measure else None
    except ValueError as exc:
        sys.stderr.write(f"msight v2x listen: error: {exc}\n")
        return 2

    def show(frame: Any, objects: list[Any]) -> None:
        for obj in objects:
            sys.stdout.write(json.dumps(obj.to_json()) + "\n")

    stop = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.set())
    with V2XListener(listen, measure_listen=measure, on_objects=show if args.print_objects else None) as listener:
        stop.wait(args.duration_s)
        lat = np.asarray(listener.matcher.latencies_ns, dtype=float) / 1e6
        summary: dict[str, Any] = {"stats": listener.stats.to_json()}
        if lat.size:
            summary.update({f"p{q}_ms": round(float(np.percentile(lat, q)), 3) for q in (50, 90, 99)})
            summary["matched"] = int(lat.size)
    sys.stderr.write(json.dumps(summary) + "\n")
    return 0


def register_emulate(parser: argparse.ArgumentParser) -> None:
    """Run an RSU emulator: accept Immediate Forward datagrams, rebroadcast payloads to listeners."""
    from msight_rsu_bridge.emulator import add_arguments

    add_arguments(parser)
    parser.set_defaults(handler=_emulate)


def _emulate(args: argparse.Namespace) -> int:
    from msight_rsu_bridge.emulator import run_from_args

    return run_from_args(args)


def register_latency(parser: argparse.ArgumentParser) -> None:
    """Phase-2 latency on loopback (bridge -> RSU emulator -> decoder): p50/p90/p99 and a histogram."""
    parser.add_argument("--duration-s", type=positive, default=20.0)
    parser.add_argument("--rate-hz", type=positive, default=10.0)
    parser.add_argument("--objects", type=int, choices=range(0, 1025), metavar="0..1024", default=50)
    parser.add_argument("--formats", default="sdsm", help="comma-separated: sdsm, bsm or sdsm,bsm")
    parser.add_argument("--delay-ms", type=non_negative, default=0.0,
                        help="emulated radio delay")  # fmt: skip
    parser.add_argument("--loss", type=probability, default=0.0,
                        help="emulated radio loss probability")  # fmt: skip
    parser.add_argument("--out", type=output_file, default="phase2-latency.png", help="histogram PNG path")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON (default: a short table)")
    parser.set_defaults(handler=_latency)


def _latency(args: argparse.Namespace) -> int:
    from pathlib import Path

    from msight_rsu_bridge.phase2 import histogram, run_phase2

    formats = tuple(f.strip() for f in args.formats.split(",") if f.strip())
    if (
        not formats
        or any(f not in ("sdsm", "bsm") for f in formats)
        or not 0 < args.duration_s <= 600
        or args.objects < 1
    ):
        sys.stderr.write(
            "msight eval latency: error: --formats from sdsm,bsm; 0 < --duration-s <= 600; --objects >= 1\n"
        )
        return 2
    result = run_phase2(duration_s=args.duration_s, rate_hz=args.rate_hz, n_objects=args.objects, formats=formats,
                        delay_ms=args.delay_ms, loss=args.loss)  # fmt: skip
    summary = result.summary()
    out = Path(args.out)
    title = f"Phase 2 on loopback: {'+'.join(formats).upper()}, {args.objects} objects at {args.rate_hz:g} Hz"
    try:
        histogram(result.latencies_ms, out, title)
        summary["histogram"] = str(out.resolve())
    except ImportError:
        sys.stderr.write(
            "msight eval latency: histogram skipped: matplotlib missing (pip install 'msight-rsu-bridge[eval]')\n"
        )
        summary["histogram"] = None
    if args.json:
        sys.stdout.write(json.dumps(summary, indent=1) + "\n")
    else:
        sys.stdout.write(f"phase-2 p50 {summary['p50_ms']} ms, p90 {summary['p90_ms']} ms, p99 {summary['p99_ms']} ms, "
                         f"loss {summary['loss']} ({summary['lost']}/{summary['messages_sent']}); histogram {out}\n")  # fmt: skip
    return 0
