"""Tracking settings over several twin seeds: how the operating thresholds were chosen.

Each seed's capture (render + detection, ~3 min on 2 cores) is cached like ``msight eval
tracking`` caches it; then every setting is only a replay (~20 s). A setting is
``confidence:low_confidence:low_gate_m:low_max_run:fallback_clear_m[:fallback_continues]``
(low_confidence 0: the low-score stage off; fallback_continues 0/1, default 1). Prints one JSON line per seed and setting, then the mean over seeds.
``--kalman accel:meas[,accel:meas...]`` crosses the settings with the filter's white-acceleration
std (m/s^2) and measurement position std (m) (``KalmanConfig``; default 3.0:0.6).
``--tracker 'name=value,...;...'`` crosses them with ``TrackerConfig`` variants (e.g.
``max_misses=4;second_gate_m=5``).

    .venv/bin/python bench/sweep_tracking.py --seeds 8,9 0.25:0:2.5:0:5 0.3:0.05:3.5:6:5
    .venv/bin/python bench/sweep_tracking.py --seeds 8,9 --kalman 3:0.6,1.5:0.6 0.3:0.05:3.5:6:5:1
"""

from __future__ import annotations

import argparse
import functools
import json
import statistics
from pathlib import Path

import msight_edge_perception.evaluation.replay as replay_mod
import msight_edge_perception.pipeline as pipeline_mod
from msight_edge_perception.evaluation.capture import CAMERAS
from msight_edge_perception.evaluation.cli import _cache_default
from msight_edge_perception.evaluation.run import EvalSpec, capture_for
from msight_edge_perception.tracking.kalman import KalmanConfig
from msight_edge_perception.tracking.tracker import TrackerConfig

KEYS = ("mota", "fn_rate", "fp_rate", "id_switches", "lat_error_m", "longest_track_pct", "fde_lat_m", "fde_lon_m")
SITE = Path(__file__).resolve().parents[1] / "sites" / "state-ellsworth" / "site.yaml"


def tracker_overrides(text: str) -> dict[str, float | int]:
    """``name=value,name=value`` -> TrackerConfig keywords (ints stay ints)."""
    out: dict[str, float | int] = {}
    for item in filter(None, text.split(",")):
        name, _, value = item.partition("=")
        out[name.strip()] = int(value) if value.strip().lstrip("-").isdigit() else float(value)
    return out


def run_setting(cap, key: str, setting: str, association: str = "predictor", kalman: str = "",  # noqa: ANN001
                tracker: str = "") -> dict:  # fmt: skip
    values = [float(x) for x in setting.split(":")]
    filter_cfg = KalmanConfig()
    if kalman:
        accel, meas = (float(x) for x in kalman.split(":"))
        filter_cfg = KalmanConfig(accel_std_mps2=accel, meas_pos_std_m=meas)
    conf, low, gate, run, clear = values[:5]
    continues = bool(values[5]) if len(values) > 5 else True
    # The replay builds its tracker and pipeline itself: give them this setting's values.
    def config(**kw) -> TrackerConfig:  # noqa: ANN003 - build_tracker's own keywords, overridden here
        return TrackerConfig(**{**kw, "association": association, "low_gate_m": gate, "low_max_run": int(run),
                                "kalman": filter_cfg, **tracker_overrides(tracker)})  # fmt: skip

    pipeline_mod.TrackerConfig = config
    replay_mod.Pipeline = functools.partial(pipeline_mod.Pipeline, fallback_clear_m=clear, fallback_continues=continues)
    result = replay_mod.replay(cap, list(CAMERAS), key, confidence=conf, low_confidence=low or None)
    overall = replay_mod.score(cap, result)["overall"]
    return {k: round(float(overall[k]), 4) for k in KEYS}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", required=True, help="comma-separated twin seeds")
    parser.add_argument("--cache-dir", type=Path, default=_cache_default())
    parser.add_argument("--association", choices=["predictor", "kalman"], default="predictor",
                        help="where the tracker expects a target: the predictor's position (the paper) or the Kalman filter's")
    parser.add_argument("--kalman", default="", help="accel:meas pairs, comma-separated (default: the shipped filter)")
    parser.add_argument("--tracker", default="", help="TrackerConfig variants 'name=value,...', separated by ';'")
    parser.add_argument("settings", nargs="+")
    args = parser.parse_args()
    kalmans = [k for k in args.kalman.split(",") if k] or [""]
    trackers = args.tracker.split(";") if args.tracker else [""]
    settings = [f"{s}@{k}@{t}".rstrip("@") for s in args.settings for k in kalmans for t in trackers]
    rows: dict[str, list[dict]] = {s: [] for s in settings}
    for seed in (int(s) for s in args.seeds.split(",")):
        cap, key = capture_for(EvalSpec(site_yaml=SITE, seed=seed, cache_dir=args.cache_dir))
        for setting in settings:
            base, kalman, tracker = (setting.split("@") + ["", ""])[:3]
            row = run_setting(cap, key, base, args.association, kalman, tracker)
            rows[setting].append(row)
            print(json.dumps({"seed": seed, "setting": setting, "association": args.association, **row}), flush=True)
    for setting, per_seed in rows.items():
        mean = {k: round(statistics.fmean(r[k] for r in per_seed), 4) for k in KEYS}
        print(json.dumps({"seeds": args.seeds, "setting": setting, "association": args.association, "mean": mean}))


if __name__ == "__main__":
    main()
