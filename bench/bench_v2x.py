"""V2X codec benchmark: a 30-object SDSM and Proxy-BSMs for 30 vehicles, on one core.

Goals (issue #7): SDSM encode + decode <= 1 ms p50; Proxy-BSMs for 30 vehicles <= 2 ms.
Each case is timed ``--repeat`` times per run, ``--runs`` runs; the report gives the median of
the runs' p50 (and their p90), so a noisy neighbour on a shared machine shows as spread, not as
the result. The 50-object list of phase 2 is timed on the columnar SDSM path (``sdsm_columns``) and on the
per-object path, case after case in each run. The asn1tools-only path (no fast path) is measured too: it is the reference the
fast path is tested against, and the reason the fast path exists.

    .venv/bin/python bench/bench_v2x.py [--json] [--runs 5] [--repeat 300]
    .venv/bin/python bench/bench_v2x.py --after-idle 30   # first call after 100 ms idle vs the next
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time
from collections.abc import Callable
from typing import Any

from msight_rsu_bridge import codec, sdsm_columns
from msight_rsu_bridge.bsm import ProxyBsmEncoder
from msight_rsu_bridge.listener import decode_objects
from msight_rsu_bridge.phase2 import ORIGIN, synthetic_list
from msight_rsu_bridge.sdsm import SdsmEncoder
from msight_shared.contracts import ObjectClass
from msight_shared.geodesy import EnuFrame


def timed(fn: Callable[[], Any], repeat: int) -> list[float]:
    fn()  # warm
    return timed_cold(fn, repeat)


def timed_cold(fn: Callable[[], Any], calls: int) -> list[float]:
    """``calls`` calls in a row, no warm-up call first."""
    out = []
    for _ in range(calls):
        t = time.perf_counter_ns()
        fn()
        out.append((time.perf_counter_ns() - t) / 1e6)
    return out


def pct(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(round(q / 100 * (len(ordered) - 1))))]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--repeat", type=int, default=300)
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--after-idle", type=int, default=0, metavar="ROUNDS",
                        help="instead: ROUNDS times, sleep 100 ms (the 10 Hz cadence) and time 8 calls in a row")  # fmt: skip
    args = parser.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})  # one core
    codec.warm_up()
    frame = EnuFrame(*ORIGIN)
    now = time.time_ns()
    sdsm_list = synthetic_list(1, 30, now, frame)
    cars = synthetic_list(1, 30, now, frame)
    cars = cars.model_copy(
        update={"objects": [o.model_copy(update={"object_class": ObjectClass.CAR}) for o in cars.objects]}
    )
    sdsm_enc = SdsmEncoder(
        source_id=b"MSIT", ref_lat_deg=ORIGIN[0], ref_lon_deg=ORIGIN[1], max_bytes=2302, clock=lambda: now
    )
    bsm_enc = ProxyBsmEncoder(confirm_after=1)
    sdsm_frame = sdsm_enc.encode(sdsm_list)
    assert len(sdsm_frame) == 1, "30 objects must fit one SDSM for this benchmark"
    sdsm_frame_bytes = sdsm_frame[0]
    bsm_frames = bsm_enc.encode(cars)
    assert len(bsm_frames) == 30
    sdsm_value = codec.decode_message(sdsm_frame_bytes).value
    spec = codec.get_spec()
    inner = spec.encode("SensorDataSharingMessage", sdsm_value)

    # Phase 2's list (50 objects, a quarter VRUs), on the columnar and on the per-object path.
    list50 = synthetic_list(1, 50, now, frame)
    enc50 = SdsmEncoder(source_id=b"MSIT", ref_lat_deg=ORIGIN[0], ref_lon_deg=ORIGIN[1], clock=lambda: now)
    frames50 = enc50.encode(list50)

    def path(columnar: bool, fn: Callable[[], Any]) -> Callable[[], Any]:
        def run() -> Any:
            sdsm_columns.ENABLED = columnar
            try:
                return fn()
            finally:
                sdsm_columns.ENABLED = True

        return run

    cases: dict[str, Callable[[], Any]] = {
        "sdsm50_encode_columnar": path(True, lambda: enc50.encode(list50)),
        "sdsm50_encode_per_object": path(False, lambda: enc50.encode(list50)),
        "sdsm50_decode_to_objects_columnar": path(True, lambda: [decode_objects(f, frame=frame) for f in frames50]),
        "sdsm50_decode_to_objects_per_object": path(False, lambda: [decode_objects(f, frame=frame) for f in frames50]),
        "sdsm30_encode": lambda: sdsm_enc.encode(sdsm_list),
        "sdsm30_decode": lambda: codec.decode_message(sdsm_frame_bytes),
        "sdsm30_encode_decode": lambda: codec.decode_message(sdsm_enc.encode(sdsm_list)[0]),
        "sdsm30_encode_decode_to_objects": lambda: decode_objects(sdsm_enc.encode(sdsm_list)[0]),
        "bsm30_encode": lambda: bsm_enc.encode(cars),
        "bsm30_decode": lambda: [codec.decode_message(f) for f in bsm_frames],
        "bsm30_encode_decode": lambda: [codec.decode_message(f) for f in bsm_enc.encode(cars)],
        "asn1tools_only_sdsm30_encode_decode": lambda: spec.decode(
            "SensorDataSharingMessage",
            spec.encode("SensorDataSharingMessage", sdsm_value, check_constraints=True),
            check_constraints=True,
        ),
        "asn1tools_only_sdsm30_decode_unchecked": lambda: spec.decode("SensorDataSharingMessage", inner),
    }
    if args.after_idle:
        # The cost of running cold: the first call after an idle period against the next ones.
        for name in ("sdsm50_encode_columnar", "sdsm50_decode_to_objects_columnar"):
            rows = []
            for _ in range(args.after_idle):
                time.sleep(0.1)
                rows.append(timed_cold(cases[name], 8))
            print(f"{name:36s} after 100 ms idle, calls 1..8 (median ms):",
                  [round(statistics.median(col), 3) for col in zip(*rows, strict=True)])  # fmt: skip
        return
    runs: dict[str, list[list[float]]] = {name: [] for name in cases}
    for _ in range(args.runs):
        for name, fn in cases.items():
            runs[name].append(timed(fn, args.repeat))
    result: dict[str, Any] = {
        "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, pinned to 1 core",
        "load_avg_1min": round(os.getloadavg()[0], 2),
        "python": platform.python_version(),
        "runs": args.runs,
        "repeat": args.repeat,
        "sdsm30_bytes": len(sdsm_frame_bytes),
        "bsm_bytes": len(bsm_frames[0]),
        "cases_ms": {
            name: {
                "p50": round(statistics.median(pct(r, 50) for r in rs), 4),
                "p90": round(statistics.median(pct(r, 90) for r in rs), 4),
                "p50_runs": [round(pct(r, 50), 4) for r in rs],
            }
            for name, rs in runs.items()
        },
    }
    c = result["cases_ms"]
    result["goals"] = {
        "sdsm30_encode_decode_p50_le_1ms": c["sdsm30_encode_decode"]["p50"] <= 1.0,
        "bsm30_encode_p50_le_2ms": c["bsm30_encode"]["p50"] <= 2.0,
    }
    if args.json:
        print(json.dumps(result, indent=1))
    else:
        for name, v in c.items():
            print(f"{name:42s} p50 {v['p50']:7.3f} ms   p90 {v['p90']:7.3f} ms   runs {v['p50_runs']}")
        print(
            f"SDSM {result['sdsm30_bytes']} B, BSM {result['bsm_bytes']} B; load {result['load_avg_1min']}; goals {result['goals']}"
        )


if __name__ == "__main__":
    main()
