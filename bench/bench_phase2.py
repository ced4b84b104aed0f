"""Phase-2 latency benchmark on loopback: rsu-bridge process -> RSU emulator process -> decoder.

Goal (issue #7): p50 <= 2 ms, p99 <= 5 ms, no loss at 10 Hz with 50 objects, software path only
(the paper's 40 ms includes the radio). Runs the same loop as ``msight eval latency``
(``msight_rsu_bridge.phase2``) ``--runs`` times for ``--duration-s`` each and reports the median
over runs of each percentile, the total loss, and the 1-minute load average before and after:
on a shared 2-core machine the neighbours' load is part of the result.

    .venv/bin/python bench/bench_phase2.py [--runs 3] [--duration-s 10] [--formats sdsm] [--json]
        [--compare-columns]

``--compare-columns`` alternates runs with the columnar SDSM path on and off
(``MSIGHT_SDSM_COLUMNS``, read by the bridge subprocess and by the listener here), so both are
measured side by side on the same machine state.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics

from msight_rsu_bridge import sdsm_columns
from msight_rsu_bridge.phase2 import run_phase2


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--duration-s", type=float, default=10.0)
    parser.add_argument("--rate-hz", type=float, default=10.0)
    parser.add_argument("--objects", type=int, default=50)
    parser.add_argument("--formats", default="sdsm")
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--compare-columns", action="store_true", help="alternate columnar SDSM path on / off")
    args = parser.parse_args()
    if args.compare_columns:
        variants = {}
        for run in range(2 * args.runs):
            on = run % 2 == 0
            os.environ["MSIGHT_SDSM_COLUMNS"] = "1" if on else "0"
            sdsm_columns.ENABLED = on
            result = run_phase2(duration_s=args.duration_s, rate_hz=args.rate_hz, n_objects=args.objects,
                                formats=tuple(args.formats.split(",")))  # fmt: skip
            variants.setdefault("columns" if on else "per-object", []).append(result.summary())
        for name, summaries in variants.items():
            print(f"{name}: p50 {statistics.median(s['p50_ms'] for s in summaries)} ms, "
                  f"p99 {statistics.median(s['p99_ms'] for s in summaries)} ms, "
                  f"lost {sum(s['lost'] for s in summaries)}; per run p50 {[s['p50_ms'] for s in summaries]}, "
                  f"breakdown {[s['breakdown_p50_ms'] for s in summaries]}")  # fmt: skip
        return
    formats = tuple(f for f in args.formats.split(",") if f)
    load_before = os.getloadavg()[0]
    summaries = []
    for _ in range(args.runs):
        result = run_phase2(duration_s=args.duration_s, rate_hz=args.rate_hz, n_objects=args.objects, formats=formats)
        summaries.append(result.summary())
    out = {
        "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs (shared)",
        "load_avg_1min_before": round(load_before, 2),
        "load_avg_1min_after": round(os.getloadavg()[0], 2),
        "runs": args.runs, "duration_s": args.duration_s, "rate_hz": args.rate_hz, "objects": args.objects, "formats": list(formats),
        "p50_ms": statistics.median(s["p50_ms"] for s in summaries),
        "p90_ms": statistics.median(s["p90_ms"] for s in summaries),
        "p99_ms": statistics.median(s["p99_ms"] for s in summaries),
        "per_run": [{k: s[k] for k in ("p50_ms", "p90_ms", "p99_ms", "max_ms", "messages_sent", "lost", "breakdown_p50_ms")} for s in summaries],
        "messages_sent": sum(s["messages_sent"] for s in summaries),
        "lost": sum(s["lost"] for s in summaries),
    }  # fmt: skip
    out["goals"] = {"p50_le_2ms": out["p50_ms"] <= 2.0, "p99_le_5ms": out["p99_ms"] <= 5.0, "no_loss": out["lost"] == 0}
    if args.json:
        print(json.dumps(out, indent=1))
    else:
        print(f"phase 2 ({'+'.join(formats)}, {args.objects} objects, {args.rate_hz:g} Hz): p50 {out['p50_ms']} ms, "
              f"p90 {out['p90_ms']} ms, p99 {out['p99_ms']} ms, lost {out['lost']}/{out['messages_sent']}, "
              f"load {out['load_avg_1min_before']} -> {out['load_avg_1min_after']}; goals {out['goals']}")  # fmt: skip
        for run in out["per_run"]:
            print("  run", run)


if __name__ == "__main__":
    main()
