"""Markdown tables and the trip figure of the paper (ground truth line, detections coloured by track id)."""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from msight_edge_perception.metrics import MetricsConfig, PerceivedFrame, TruthTrajectory

log = logging.getLogger(__name__)

TRACKING_KEYS = ("fn_rate", "fp_rate", "lat_error_m", "lon_error_m", "id_switches", "longest_track_pct", "mota")
PREDICTION_KEYS = ("fp_rate", "fde_lat_m", "fde_lon_m")
# The paper's main-result table (four cameras, NE + SW, NE) and prediction table, for comparison.
PAPER_TRACKING = {
    "NE + NW + SE + SW": (11.83, 4.51, 0.63, 0.90, 0.38, 90.25, 0.82),
    "NE + SW": (22.26, 9.69, 0.63, 1.03, 0.00, 100.00, 0.66),
    "NE": (37.04, 30.48, 0.74, 1.13, 0.13, 97.50, 0.42),
}
PAPER_PREDICTION_OVERALL = (16.01, 0.69, 1.25)


def _fmt(value: object, pct: bool = False, digits: int = 2) -> str:
    if value is None:
        return "-"
    v = float(value) * (100.0 if pct else 1.0)  # type: ignore[arg-type]
    return f"{v:.{digits}f}"


def tracking_row(name: str, setup: str, m: dict) -> str:
    return (f"| {name} | {setup} | {_fmt(m['fn_rate'], True)} | {_fmt(m['fp_rate'], True)} | {_fmt(m['lat_error_m'])} | "
            f"{_fmt(m['lon_error_m'])} | {_fmt(m['id_switches'])} | {_fmt(m['longest_track_pct'])} | {_fmt(m['mota'])} |")  # fmt: skip


TRACKING_HEADER = ("| Method | Camera setup | FN rate (%) | FP rate (%) | Lat. error (m) | Lon. error (m) | #ID switch | "
                   "Longest track (%) | MOTA |\n|---|---|---|---|---|---|---|---|---|")  # fmt: skip


def tracking_markdown(result: dict) -> str:
    setup = " + ".join(result["cameras"])
    lines = [f"## Detection and tracking, twin seed {result['seed']}, {setup}", "",
             f"Detector: {result['detector']}; predictor: {result['predictor']}; cameras: {result['geometry']}.", "",
             TRACKING_HEADER, tracking_row("MSight (this, mean of trips)", setup, result)]  # fmt: skip
    if setup in PAPER_TRACKING:
        p = PAPER_TRACKING[setup]
        lines.append(f"| MSight (paper, field test) | {setup} | " + " | ".join(f"{v:.2f}" for v in p) + " |")
    lines += ["", "Per trip:", "", "| Trip | Manoeuvre | gtDets | FN rate (%) | FP rate (%) | Lat. (m) | Lon. (m) | #ID switch | "
              "Longest (%) | MOTA |", "|---|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for trip, m in result["per_trip"].items():
        lines.append(f"| {trip} | {m.get('manoeuvre', '')} | {m['gt_dets']} | {_fmt(m['fn_rate'], True)} | {_fmt(m['fp_rate'], True)} | "
                     f"{_fmt(m['lat_error_m'])} | {_fmt(m['lon_error_m'])} | {m['id_switches']} | {_fmt(m['longest_track_pct'])} | "
                     f"{_fmt(m['mota'])} |")  # fmt: skip
    return "\n".join(lines) + "\n"


def prediction_markdown(result: dict) -> str:
    lines = [f"## Trajectory prediction (FDE at 1.2 s), twin seed {result['seed']}, four cameras", "",
             f"Detector: {result['detector']}; predictor: {result['predictor']}.", "",
             "| # Trip | FP rate (%) | FDE 1.2 s lat. (m) | FDE 1.2 s lon. (m) |", "|---|---|---|---|"]  # fmt: skip
    for trip, m in result["per_trip"].items():
        lines.append(f"| {trip} | {_fmt(m['fp_rate'], True)} | {_fmt(m['fde_lat_m'])} | {_fmt(m['fde_lon_m'])} |")
    lines.append(f"| Overall | {_fmt(result['fp_rate'], True)} | {_fmt(result['fde_lat_m'])} | {_fmt(result['fde_lon_m'])} |")
    p = PAPER_PREDICTION_OVERALL
    lines.append(f"| Paper overall | {p[0]:.2f} | {p[1]:.2f} | {p[2]:.2f} |")
    baselines = result.get("baselines") or {}
    if baselines:
        lines += ["", "Same detections, other predictors in the tracker (overall):", "",
                  "| Predictor | FP rate (%) | FDE lat. (m) | FDE lon. (m) | MOTA |", "|---|---|---|---|---|"]  # fmt: skip
        for name, m in baselines.items():
            lines.append(f"| {name} | {_fmt(m['fp_rate'], True)} | {_fmt(m['fde_lat_m'])} | {_fmt(m['fde_lon_m'])} | {_fmt(m.get('mota'))} |")
    return "\n".join(lines) + "\n"


def probe_points(truth: TruthTrajectory, frames: list[PerceivedFrame], cfg: MetricsConfig) -> tuple[np.ndarray, np.ndarray]:
    """The perceived object taken as the probe at each frame (nearest within the match radius,
    inside the evaluation area): positions (n, 2) and track ids (n,)."""
    pts, ids = [], []
    for f in frames:
        if len(f.track_id) == 0 or not truth.covers(f.t_ns):
            continue
        xy, _ = truth.at(f.t_ns)
        if np.linalg.norm(xy[0]) > cfg.eval_radius_m:
            continue
        d = np.linalg.norm(f.xy_enu_m - xy, axis=1)
        i = int(np.argmin(d))
        if d[i] <= cfg.match_radius_m:
            pts.append(f.xy_enu_m[i])
            ids.append(int(f.track_id[i]))
    return np.array(pts).reshape(-1, 2), np.array(ids, dtype=np.int64)


def trip_figure(trips: dict[str, tuple[TruthTrajectory, list[PerceivedFrame]]], path: Path, title: str,
                cfg: MetricsConfig | None = None) -> Path | None:  # fmt: skip
    """The paper's Fig. (trips): per trip the truth (blue line) and the probe's detections coloured
    by track id, about the roundabout centre, with the 50 m evaluation circle."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        log.warning("matplotlib is not installed: no figure (pip install matplotlib)")
        return None
    cfg = cfg or MetricsConfig()
    names = list(trips)
    cols = min(4, max(1, len(names)))
    rows = -(-len(names) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.2 * cols, 3.4 * rows), squeeze=False)
    palette = plt.get_cmap("tab10")
    circle = np.linspace(0, 2 * np.pi, 181)
    for ax, name in zip(axes.ravel(), names, strict=False):
        truth, frames = trips[name]
        ax.plot(cfg.eval_radius_m * np.cos(circle), cfg.eval_radius_m * np.sin(circle), color="0.85", lw=0.8)
        inside = np.linalg.norm(truth.xy_enu_m, axis=1) <= cfg.eval_radius_m + 5
        ax.plot(truth.xy_enu_m[inside, 0], truth.xy_enu_m[inside, 1], color="tab:blue", lw=1.2, label="truth")
        pts, ids = probe_points(truth, frames, cfg)
        for j, tid in enumerate(dict.fromkeys(ids.tolist())):
            sel = ids == tid
            ax.scatter(pts[sel, 0], pts[sel, 1], s=7, color=palette((j + 1) % 10), zorder=3, label=f"id {tid}")
        ax.set_title(name, fontsize=9)
        ax.set_aspect("equal")
        ax.set_xlim(-55, 55)
        ax.set_ylim(-55, 55)
        ax.tick_params(labelsize=6)
    for ax in axes.ravel()[len(names):]:
        ax.axis("off")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
