"""The paper's perception metrics for probe trips (Experimental Evaluations, metrics subsection).

A probe trip is one vehicle with a truth trajectory (RTK at 50 Hz in the field, the twin's 50 Hz
truth in simulation) and the perception output of the whole system during the trip. Only the
probe is judged, because only the probe has truth. Definitions, as written and where the paper
leaves a choice, as decided here (also in docs/tracking.md):

* Expected timestamps: every ``1 / rate_hz`` (2.5 Hz) while the truth is inside the evaluation
  area (``eval_radius_m`` = 50 m around the site origin): these are the ``gtDets``.
* At each expected timestamp the perceived frame closest in time (within ``time_tol_s``) is
  used, with the truth interpolated at that frame's own time. The probe's detection is the
  perceived object nearest the truth within ``match_radius_m``; other objects belong to other
  road users and are not judged. No frame or no object in range: a false negative (FN).
* Errors are split along the *true* heading: longitudinal = along it, lateral = across it.
  A detection with lateral error < ``tp_lat_m`` (1.5 m) is a true positive (TP); otherwise it
  is a false positive (FP) and the timestamp is also an FN (the paper counts both).
* FN rate = FN / gtDets; FP rate = FP / Dets (Dets = TP + FP); lateral / longitudinal error:
  mean absolute error over TPs; ID switches: changes of track id between consecutive TPs;
  longest track % = 100 * (most TPs carried by one track id) / gtDets;
  MOTA = 1 - (FN + FP + IDSW) / gtDets.
* Prediction: for every TP with a prediction, its step ``fde_step`` (K = 3 -> 1.2 s ahead) is
  compared with the truth at that time, split along the true heading then. Lateral error >=
  ``tp_lat_m`` makes it a prediction FP; ``fde_lat_m`` / ``fde_lon_m`` are mean absolute errors
  over the prediction TPs (``fde_*_all_m`` over all predictions).
* Overall: the mean of the per-trip values, as the paper's tables report "the mean results of 8
  trips"; ``pooled`` gives the same metrics over the counts of all trips together.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from msight_shared.contracts import PREDICTION_DT_S, VehicleList

FloatArray = NDArray[np.float64]
NS_PER_S = 1_000_000_000


@dataclass(frozen=True)
class MetricsConfig:
    rate_hz: float = 2.5  # the paper's detection frequency
    tp_lat_m: float = 1.5  # lateral error under which a detection (or prediction) is a TP
    # Radius around the truth in which a perceived object is taken to be the probe. Larger
    # catches badly localised probes (as FPs) but starts to take a neighbour in the next lane.
    match_radius_m: float = 3.0
    eval_radius_m: float = 50.0  # the evaluation area around the site origin
    time_tol_s: float = 0.2  # a frame further than this from an expected timestamp is missing
    fde_step: int = 3  # K: the prediction step compared (3 * 0.4 s = 1.2 s)

    def __post_init__(self) -> None:
        if self.rate_hz <= 0 or self.tp_lat_m <= 0 or self.match_radius_m <= 0 or self.fde_step < 1:
            raise ValueError("rate_hz, tp_lat_m and match_radius_m must be > 0 and fde_step >= 1")


@dataclass(frozen=True)
class TruthTrajectory:
    """The probe's truth: ``t_ns`` (n,) increasing, ``xy_enu_m`` (n, 2), ``heading_deg`` (n,)
    clockwise from north. Interpolated linearly (headings through their unwrapped angle)."""

    t_ns: NDArray[np.int64]
    xy_enu_m: FloatArray
    heading_deg: FloatArray

    def __post_init__(self) -> None:
        t = np.asarray(self.t_ns, dtype=np.int64)
        xy = np.asarray(self.xy_enu_m, dtype=np.float64)
        hd = np.asarray(self.heading_deg, dtype=np.float64)
        if t.ndim != 1 or len(t) < 2:
            raise ValueError(f"t_ns: expected shape (n >= 2,), got {t.shape}")
        if xy.shape != (len(t), 2) or hd.shape != (len(t),):
            raise ValueError(f"xy_enu_m {xy.shape} / heading_deg {hd.shape} do not match t_ns ({len(t)},)")
        if np.any(np.diff(t) <= 0):
            raise ValueError("t_ns must be strictly increasing")
        if not (np.isfinite(xy).all() and np.isfinite(hd).all()):
            raise ValueError("truth positions and headings must be finite")
        object.__setattr__(self, "t_ns", t)
        object.__setattr__(self, "xy_enu_m", xy)
        object.__setattr__(self, "heading_deg", hd)

    def covers(self, t_ns: ArrayLike) -> NDArray[np.bool_]:
        t = np.asarray(t_ns)
        return (t >= self.t_ns[0]) & (t <= self.t_ns[-1])

    def at(self, t_ns: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Positions (m, 2) and headings (m,) at times inside the trajectory."""
        t = np.atleast_1d(np.asarray(t_ns, dtype=np.int64))
        rel = (t - self.t_ns[0]).astype(np.float64)
        base = (self.t_ns - self.t_ns[0]).astype(np.float64)
        xy = np.column_stack([np.interp(rel, base, self.xy_enu_m[:, i]) for i in range(2)])
        unwrapped = np.degrees(np.unwrap(np.radians(self.heading_deg)))
        return xy, np.interp(rel, base, unwrapped) % 360.0


@dataclass(frozen=True)
class PerceivedFrame:
    """One perception output: ``track_id`` (n,), ``xy_enu_m`` (n, 2) and optionally
    ``pred_enu_m`` (n, K, 2), the predicted positions ``pred_dt_s`` apart after ``t_ns``."""

    t_ns: int
    track_id: NDArray[np.int64]
    xy_enu_m: FloatArray
    pred_enu_m: FloatArray | None = None
    pred_dt_s: float = PREDICTION_DT_S

    def __post_init__(self) -> None:
        ids = np.asarray(self.track_id, dtype=np.int64).reshape(-1)
        xy = np.asarray(self.xy_enu_m, dtype=np.float64).reshape(-1, 2)
        if len(ids) != len(xy):
            raise ValueError(f"track_id ({len(ids)}) and xy_enu_m ({len(xy)}) differ in length")
        object.__setattr__(self, "track_id", ids)
        object.__setattr__(self, "xy_enu_m", xy)
        if self.pred_enu_m is not None:
            pred = np.asarray(self.pred_enu_m, dtype=np.float64)
            if pred.ndim != 3 or pred.shape[0] != len(ids) or pred.shape[2] != 2:
                raise ValueError(f"pred_enu_m: expected shape ({len(ids)}, K, 2), got {pred.shape}")
            object.__setattr__(self, "pred_enu_m", pred)


def frames_from_vehicle_lists(lists: Iterable[VehicleList]) -> list[PerceivedFrame]:
    """Perceived frames from the wire messages (objects without a prediction get NaN paths)."""
    frames = []
    for vl in lists:
        ids = np.array([o.track_id for o in vl.objects], dtype=np.int64)
        xy = np.array([(o.x_m, o.y_m) for o in vl.objects], dtype=np.float64).reshape(-1, 2)
        k = max((len(o.prediction.mean_enu_m) for o in vl.objects if o.prediction), default=0)
        pred = np.full((len(ids), k, 2), np.nan)
        dt = PREDICTION_DT_S
        for i, o in enumerate(vl.objects):
            if o.prediction is not None:
                pred[i, : len(o.prediction.mean_enu_m)] = o.prediction.mean_enu_m
                dt = o.prediction.dt_s
        frames.append(PerceivedFrame(vl.capture_time_ns, ids, xy, pred if k else None, dt))
    return frames


def lat_lon_errors(est_xy_m: ArrayLike, true_xy_m: ArrayLike, true_heading_deg: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Absolute (lateral, longitudinal) errors (m) of estimates against the truth, split along
    the true heading (clockwise from north): longitudinal along it, lateral across it."""
    err = np.asarray(est_xy_m, dtype=np.float64).reshape(-1, 2) - np.asarray(true_xy_m, dtype=np.float64).reshape(-1, 2)
    h = np.radians(np.asarray(true_heading_deg, dtype=np.float64).reshape(-1))
    forward = np.column_stack([np.sin(h), np.cos(h)])
    lon = np.abs((err * forward).sum(axis=1))
    lat = np.abs(err[:, 0] * forward[:, 1] - err[:, 1] * forward[:, 0])
    return lat, lon


@dataclass
class TripCounts:
    """Raw counts of one trip (summed for pooled metrics)."""

    gt: int = 0
    tp: int = 0
    fp: int = 0
    fn: int = 0
    id_switches: int = 0
    longest_track: int = 0
    tp_lat_m: list[float] = field(default_factory=list)
    tp_lon_m: list[float] = field(default_factory=list)
    pred_lat_m: list[float] = field(default_factory=list)
    pred_lon_m: list[float] = field(default_factory=list)

    def metrics(self, tp_lat_m: float) -> dict[str, float | int | None]:
        dets = self.tp + self.fp
        pred_lat = np.asarray(self.pred_lat_m)
        pred_lon = np.asarray(self.pred_lon_m)
        pred_tp = pred_lat < tp_lat_m
        return {
            "gt_dets": self.gt,
            "dets": dets,
            "fn_rate": _ratio(self.fn, self.gt),
            "fp_rate": _ratio(self.fp, dets),
            "lat_error_m": _mean(self.tp_lat_m),
            "lon_error_m": _mean(self.tp_lon_m),
            "id_switches": self.id_switches,
            "longest_track_pct": None if self.gt == 0 else 100.0 * self.longest_track / self.gt,
            "mota": None if self.gt == 0 else 1.0 - (self.fn + self.fp + self.id_switches) / self.gt,
            "predictions": len(pred_lat),
            "pred_fp_rate": _ratio(int((~pred_tp).sum()), len(pred_lat)),
            "fde_lat_m": _mean(pred_lat[pred_tp]),
            "fde_lon_m": _mean(pred_lon[pred_tp]),
            "fde_lat_all_m": _mean(pred_lat),
            "fde_lon_all_m": _mean(pred_lon),
        }


def _ratio(num: int, den: int) -> float | None:
    return None if den == 0 else num / den


def _mean(values: Sequence[float] | FloatArray) -> float | None:
    return None if len(values) == 0 else float(np.mean(values))


def expected_timestamps(truth: TruthTrajectory, cfg: MetricsConfig) -> NDArray[np.int64]:
    """Times every 1 / rate_hz over the truth at which the probe is inside the evaluation area."""
    step_ns = int(round(NS_PER_S / cfg.rate_hz))
    t = np.arange(truth.t_ns[0], truth.t_ns[-1] + 1, step_ns, dtype=np.int64)
    xy, _ = truth.at(t)
    return t[np.linalg.norm(xy, axis=1) <= cfg.eval_radius_m]


def count_trip(truth: TruthTrajectory, frames: Sequence[PerceivedFrame], cfg: MetricsConfig) -> TripCounts:
    """Walk the expected timestamps of one trip and count TP / FP / FN / switches / errors."""
    counts = TripCounts()
    frame_t = np.array([f.t_ns for f in frames], dtype=np.int64)
    order = np.argsort(frame_t)
    frame_t = frame_t[order]
    tol_ns = cfg.time_tol_s * NS_PER_S
    tp_ids: list[int] = []
    for t_exp in expected_timestamps(truth, cfg):
        counts.gt += 1
        frame = _nearest_frame(frames, order, frame_t, int(t_exp), tol_ns)
        if frame is None or not truth.covers(frame.t_ns) or len(frame.track_id) == 0:
            counts.fn += 1
            continue
        true_xy, true_hd = truth.at(frame.t_ns)
        dist = np.linalg.norm(frame.xy_enu_m - true_xy, axis=1)
        i = int(np.argmin(dist))
        if dist[i] > cfg.match_radius_m:
            counts.fn += 1
            continue
        lat, lon = lat_lon_errors(frame.xy_enu_m[i], true_xy, true_hd)
        if lat[0] >= cfg.tp_lat_m:
            counts.fp += 1
            counts.fn += 1
            continue
        counts.tp += 1
        counts.tp_lat_m.append(float(lat[0]))
        counts.tp_lon_m.append(float(lon[0]))
        tp_ids.append(int(frame.track_id[i]))
        _count_prediction(counts, truth, frame, i, cfg)
    counts.id_switches = sum(1 for a, b in zip(tp_ids, tp_ids[1:], strict=False) if a != b)
    counts.longest_track = max(Counter(tp_ids).values(), default=0)
    return counts


def _nearest_frame(frames: Sequence[PerceivedFrame], order: NDArray[np.int64], frame_t: NDArray[np.int64],
                   t_ns: int, tol_ns: float) -> PerceivedFrame | None:  # fmt: skip
    if len(frame_t) == 0:
        return None
    j = int(np.searchsorted(frame_t, t_ns))
    best = min((k for k in (j - 1, j) if 0 <= k < len(frame_t)), key=lambda k: abs(int(frame_t[k]) - t_ns))
    return frames[int(order[best])] if abs(int(frame_t[best]) - t_ns) <= tol_ns else None


def _count_prediction(counts: TripCounts, truth: TruthTrajectory, frame: PerceivedFrame, i: int, cfg: MetricsConfig) -> None:
    if frame.pred_enu_m is None or frame.pred_enu_m.shape[1] < cfg.fde_step:
        return
    pred = frame.pred_enu_m[i, cfg.fde_step - 1]
    t_future = frame.t_ns + int(round(cfg.fde_step * frame.pred_dt_s * NS_PER_S))
    if not np.isfinite(pred).all() or not truth.covers(t_future):
        return
    true_xy, true_hd = truth.at(t_future)
    lat, lon = lat_lon_errors(pred, true_xy, true_hd)
    counts.pred_lat_m.append(float(lat[0]))
    counts.pred_lon_m.append(float(lon[0]))


_MEAN_KEYS = ("fn_rate", "fp_rate", "lat_error_m", "lon_error_m", "id_switches", "longest_track_pct", "mota",
              "pred_fp_rate", "fde_lat_m", "fde_lon_m", "fde_lat_all_m", "fde_lon_all_m")  # fmt: skip


def evaluate_trips(
    trips: Mapping[str, tuple[TruthTrajectory, Sequence[PerceivedFrame]]], cfg: MetricsConfig | None = None
) -> dict[str, object]:
    """Metrics per trip, their mean over trips (``overall``) and over pooled counts (``pooled``).

    Values are JSON-ready: rates are fractions in [0, 1], ``longest_track_pct`` is a percentage,
    errors are metres, and a metric with nothing to average over is ``None``.
    """
    cfg = cfg or MetricsConfig()
    per_trip = {}
    pooled = TripCounts()
    for name, (truth, frames) in trips.items():
        counts = count_trip(truth, frames, cfg)
        per_trip[name] = counts.metrics(cfg.tp_lat_m)
        for attr in ("gt", "tp", "fp", "fn", "id_switches", "longest_track"):
            setattr(pooled, attr, getattr(pooled, attr) + getattr(counts, attr))
        for attr in ("tp_lat_m", "tp_lon_m", "pred_lat_m", "pred_lon_m"):
            getattr(pooled, attr).extend(getattr(counts, attr))
    overall: dict[str, float | None] = {}
    for key in _MEAN_KEYS:
        values = [m[key] for m in per_trip.values() if m[key] is not None]
        overall[key] = float(np.mean(values)) if values else None
    pooled_metrics = pooled.metrics(cfg.tp_lat_m)
    pooled_metrics.pop("longest_track_pct")  # a per-trip notion: max over one trip's ids
    return {"config": cfg.__dict__.copy(), "overall": overall, "pooled": pooled_metrics, "per_trip": per_trip}
