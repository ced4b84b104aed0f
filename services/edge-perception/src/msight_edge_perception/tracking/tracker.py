"""SORT in site ENU metres with the trajectory predictor in the association loop (paper, Object Tracking).

Contract of ``Tracker.update(detections, t_ns)``:

* Call it once per perception cycle, **also when there are no detections**
  (``GroundDetections.empty()``): misses are counted per call, and a target is deleted after
  ``max_misses`` consecutive calls without a detection (3, the paper's rule).
* ``t_ns`` is the capture time of the fused frame and must increase from call to call; a time
  that does not is refused with ``ValueError`` and the state is left untouched.
* It returns a ``TrackSet``: the confirmed tracks (``min_hits`` detections) that were detected
  in this call, plus, when ``report_coasting``, confirmed tracks coasting through a miss. Every
  track carries a prediction of ``n_future`` positions when a predictor is configured.
* ``reset()`` forgets every track; track ids come from the ``IdCounter`` passed in, so ids stay
  unique across resets and across tracker instances that share a counter.

Per call: every Kalman filter is advanced to ``t_ns``; each target's footprint is placed where
the predictor said it would be at ``t_ns`` (``association="predictor"``) or where its Kalman
filter says (``"kalman"``, plain SORT); the Hungarian algorithm matches detections to targets on
footprint IoU; targets too young to have a velocity get a second chance by centre distance;
matched filters are updated, unmatched detections start tentative targets; then the predictor
runs once over all targets (it attends across the scene) and its output is kept for the next
call's association and for the vehicle list.
"""

from __future__ import annotations

import logging
from collections import deque
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from filterpy.kalman import KalmanFilter
from numpy.typing import NDArray

from msight_edge_perception.tracking import kalman
from msight_edge_perception.tracking.association import associate_distance, associate_iou
from msight_edge_perception.tracking.baselines import MotionPredictor
from msight_edge_perception.tracking.detections import CLASSES, GroundDetections
from msight_edge_perception.tracking.footprint import iou_matrix
from msight_edge_perception.tracking.tracks import TrackSet

log = logging.getLogger(__name__)
FloatArray = NDArray[np.float64]
NS_PER_S = 1_000_000_000


class IdCounter:
    """Track id source, passed into trackers (never a class-level global). Ids wrap below 2^32."""

    def __init__(self, start: int = 1) -> None:
        self._next = start

    def __call__(self) -> int:
        value = self._next
        self._next = (self._next + 1) % 2**32
        return value


@dataclass(frozen=True)
class TrackerConfig:
    """Tunables, each with its unit and its trade-off."""

    # Where a target is expected in the new frame: the predictor's path or the Kalman prior.
    association: Literal["predictor", "kalman"] = "predictor"
    # Smallest IoU that counts as a match. Higher rejects more wrong pairs, drops more true ones.
    iou_min: float = 0.05
    # Footprints are grown to at least this size (m) for association only: lets a 0.8 m
    # pedestrian survive 0.5 m of localisation noise, but merges neighbours closer than this.
    min_assoc_size_m: float = 2.5
    # Consecutive missed calls before a confirmed target is deleted (the paper: 3).
    max_misses: int = 3
    # ... and before a tentative one is: 1 kills false positives fast, higher keeps slow starters.
    tentative_max_misses: int = 1
    # Detections before a target is reported. Higher suppresses false positives, delays new tracks.
    min_hits: int = 2
    # Second stage for targets without a velocity yet (one detection): max centre jump (m). It
    # should cover the fastest road user over one cycle (20 m/s * 0.4 s); larger risks stealing.
    young_gate_m: float = 8.0
    # Second stage for every other target the IoU stage left unmatched: max centre distance (m)
    # from its expected position. Recovers targets whose footprint drifted off under noise;
    # beyond the lane spacing (~4 m) the Hungarian step still prefers the nearer pair, but a
    # target whose own detection is missing may take its neighbour's.
    second_gate_m: float = 4.5
    # Detections a target needs before its predicted path replaces the Kalman prior in the
    # association: a path extrapolated from 2-3 noisy points is worse than the filter.
    min_hits_predictor: int = 4
    # Below this speed (m/s) the heading is kept, not taken from the (noise-dominated) motion.
    min_heading_speed_mps: float = 1.0
    # Report confirmed targets that coast through a miss (at their predicted position): fewer
    # gaps (false negatives) in the list, at the price of stale positions for up to 2 cycles.
    report_coasting: bool = True
    kalman: kalman.KalmanConfig = field(default_factory=kalman.KalmanConfig)

    def __post_init__(self) -> None:
        if self.association not in ("predictor", "kalman"):
            raise ValueError(f"association must be 'predictor' or 'kalman', got {self.association!r}")
        if self.max_misses < 1 or self.tentative_max_misses < 1 or self.min_hits < 1:
            raise ValueError("max_misses, tentative_max_misses and min_hits must be >= 1")
        if not 0.0 <= self.iou_min < 1.0:
            raise ValueError(f"iou_min must be in [0, 1), got {self.iou_min}")


class _Target:
    """One target's mutable state (internal to the tracker)."""

    __slots__ = ("track_id", "kf", "hits", "misses", "confirmed", "votes", "heading_deg",
                 "hist_t_s", "hist_xy", "pred_t_s", "pred_mean", "pred_var")  # fmt: skip

    def __init__(self, track_id: int, kf: KalmanFilter, t_s: float, class_id: int, score: float, yaw_deg: float) -> None:
        self.track_id = track_id
        self.kf = kf
        self.hits = 1
        self.misses = 0
        self.confirmed = False
        self.votes = np.zeros(len(CLASSES))
        self.votes[class_id] += max(score, 1e-3)
        self.heading_deg = float(yaw_deg) % 360.0 if np.isfinite(yaw_deg) else np.nan
        self.hist_t_s: deque[float] = deque([t_s], maxlen=32)
        self.hist_xy: deque[tuple[float, float]] = deque([self.xy()], maxlen=32)
        self.pred_t_s = np.nan
        self.pred_mean: FloatArray | None = None
        self.pred_var: FloatArray | None = None

    def xy(self) -> tuple[float, float]:
        return float(self.kf.x[0, 0]), float(self.kf.x[1, 0])

    def velocity(self) -> tuple[float, float]:
        return float(self.kf.x[4, 0]), float(self.kf.x[5, 0])

    def size_m(self) -> tuple[float, float]:
        return kalman.size_from_state(float(self.kf.x[2, 0]), float(self.kf.x[3, 0]))

    def expected_xy(self, t_s: float, dt_pred_s: float, use_prediction: bool) -> tuple[float, float]:
        """Where the target should be at ``t_s``: on its predicted path, or the Kalman prior."""
        if not use_prediction or self.pred_mean is None:
            return self.xy()
        origin = np.asarray(self.hist_xy[-1])
        path = np.vstack([origin, self.pred_mean])
        times = np.arange(len(path)) * dt_pred_s
        tau = t_s - self.pred_t_s
        return float(np.interp(tau, times, path[:, 0])), float(np.interp(tau, times, path[:, 1]))

    def past(self, t_s: float, n_past: int, dt_s: float) -> FloatArray:
        """The last ``n_past`` positions ``dt_s`` apart ending at ``t_s``, (n_past, 2).

        Interpolated in the track's history; before its first point, extrapolated backwards
        along the current velocity, so a young track gets a history that moves like it does.
        """
        times = t_s - dt_s * np.arange(n_past - 1, -1, -1)
        ht = np.asarray(self.hist_t_s)
        hxy = np.asarray(self.hist_xy)
        out = np.column_stack([np.interp(times, ht, hxy[:, 0]), np.interp(times, ht, hxy[:, 1])])
        early = times < ht[0]
        if early.any():
            out[early] = hxy[0] + np.outer(times[early] - ht[0], self.velocity())
        return out

    def update_heading(self, min_speed_mps: float) -> None:
        vx, vy = self.velocity()
        if np.hypot(vx, vy) >= min_speed_mps:
            self.heading_deg = float(np.degrees(np.arctan2(vx, vy)) % 360.0)


class Tracker:
    """The MSight tracker. See the module docstring for the contract."""

    def __init__(self, config: TrackerConfig | None = None, *, predictor: MotionPredictor | None = None,
                 id_counter: IdCounter | None = None) -> None:  # fmt: skip
        self.config = config or TrackerConfig()
        if self.config.association == "predictor" and predictor is None:
            raise ValueError("association='predictor' needs a predictor (or use association='kalman')")
        self.predictor = predictor
        self._ids = id_counter or IdCounter()
        self._targets: list[_Target] = []
        self._t_ns: int | None = None
        self._t0_ns: int | None = None

    def reset(self) -> None:
        """Forget every target and the clock (ids keep counting)."""
        self._targets = []
        self._t_ns = self._t0_ns = None

    @property
    def n_targets(self) -> int:
        """Targets alive, tentative ones included."""
        return len(self._targets)

    def update(self, detections: GroundDetections, t_ns: int) -> TrackSet:
        """Advance to ``t_ns`` with this frame's detections (possibly none); see the contract."""
        if not isinstance(detections, GroundDetections):
            raise TypeError(f"detections must be GroundDetections, got {type(detections).__name__}")
        if self._t_ns is not None and t_ns <= self._t_ns:
            raise ValueError(f"t_ns must increase: got {t_ns} after {self._t_ns}")
        if self._t0_ns is None:
            self._t0_ns = t_ns
        dt_s = 0.0 if self._t_ns is None else (t_ns - self._t_ns) / NS_PER_S
        t_s = (t_ns - self._t0_ns) / NS_PER_S
        self._t_ns = t_ns
        cfg = self.config
        for tgt in self._targets:
            kalman.predict(tgt.kf, dt_s, cfg.kalman)
        det_fp = detections.footprints()
        matches, unmatched_dets = self._associate(det_fp, t_s)
        matched_targets = set()
        for d, k in matches:
            self._update_target(self._targets[k], det_fp[d], detections, int(d), t_s)
            matched_targets.add(int(k))
        self._age_unmatched(matched_targets, t_s)
        for d in unmatched_dets:
            self._birth(det_fp[d], detections, int(d), t_s)
        self._predict_all(t_s)
        return self._report(t_ns, matched_targets)

    # -- steps -------------------------------------------------------------------------------

    def _uses_prediction(self, tgt: _Target) -> bool:
        return self.config.association == "predictor" and tgt.hits >= self.config.min_hits_predictor

    def _target_footprints(self, t_s: float) -> FloatArray:
        dt_pred = self._pred_dt()
        rows = []
        for tgt in self._targets:
            x, y = tgt.expected_xy(t_s, dt_pred, self._uses_prediction(tgt))
            length, width = tgt.size_m()
            rows.append((x, y, length, width, tgt.heading_deg))
        return np.asarray(rows, dtype=np.float64).reshape(-1, 5)

    def _associate(self, det_fp: FloatArray, t_s: float) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """Stage 1: IoU Hungarian over everything (the paper). Stage 2: centre distance for what is
        left, gated per target (``young_gate_m`` without a velocity yet, else ``second_gate_m``)."""
        cfg = self.config
        trk_fp = self._target_footprints(t_s)
        grown_d, grown_t = det_fp.copy(), trk_fp.copy()
        for fp in (grown_d, grown_t):
            fp[:, 2:4] = np.maximum(fp[:, 2:4], cfg.min_assoc_size_m)
        matches, u_det, u_trk = associate_iou(iou_matrix(grown_d, grown_t), cfg.iou_min)
        if len(u_det) and len(u_trk):
            gate = np.array([cfg.young_gate_m if self._targets[k].hits == 1 else cfg.second_gate_m for k in u_trk])
            dist = np.linalg.norm(det_fp[u_det, None, 0:2] - trk_fp[None, u_trk, 0:2], axis=-1)
            m2, u_det2, _ = associate_distance(dist / gate[None, :], 1.0)
            if len(m2):
                matches = np.vstack([matches, np.column_stack([u_det[m2[:, 0]], u_trk[m2[:, 1]]])])
            u_det = u_det[u_det2]
        return matches, u_det

    def _update_target(self, tgt: _Target, fp: FloatArray, dets: GroundDetections, d: int, t_s: float) -> None:
        tgt.kf.update(kalman.measurement(fp[None, :])[0].reshape(kalman.DIM_Z, 1))
        tgt.hits += 1
        tgt.misses = 0
        tgt.votes[dets.class_id[d]] += max(float(dets.score[d]), 1e-3)
        if tgt.hits >= self.config.min_hits:
            tgt.confirmed = True
        tgt.update_heading(self.config.min_heading_speed_mps)
        if np.isnan(tgt.heading_deg) and np.isfinite(fp[4]):
            tgt.heading_deg = float(fp[4]) % 360.0
        tgt.hist_t_s.append(t_s)
        tgt.hist_xy.append(tgt.xy())

    def _age_unmatched(self, matched: set[int], t_s: float) -> None:
        cfg = self.config
        alive = []
        for k, tgt in enumerate(self._targets):
            if k not in matched:
                tgt.misses += 1
                limit = cfg.max_misses if tgt.confirmed else cfg.tentative_max_misses
                if tgt.misses >= limit:
                    continue
                tgt.hist_t_s.append(t_s)
                tgt.hist_xy.append(tgt.expected_xy(t_s, self._pred_dt(), self._uses_prediction(tgt)))
            alive.append(tgt)
        self._targets = alive

    def _pred_dt(self) -> float:
        return self.predictor.dt_s if self.predictor is not None else 0.0

    def _birth(self, fp: FloatArray, dets: GroundDetections, d: int, t_s: float) -> None:
        kf = kalman.new_filter(kalman.measurement(fp[None, :])[0], self.config.kalman)
        tgt = _Target(self._ids(), kf, t_s, int(dets.class_id[d]), float(dets.score[d]), float(fp[4]))
        tgt.confirmed = self.config.min_hits <= 1
        self._targets.append(tgt)

    def _predict_all(self, t_s: float) -> None:
        """One predictor call over every target (the scene), kept for association and output."""
        if self.predictor is None or not self._targets:
            return
        p = self.predictor
        past = np.stack([tgt.past(t_s, p.n_past, p.dt_s) for tgt in self._targets])
        mean, var = p.predict(past)
        for tgt, m, v in zip(self._targets, mean, var, strict=True):
            tgt.pred_t_s, tgt.pred_mean, tgt.pred_var = t_s, m, v

    def _report(self, t_ns: int, matched: set[int]) -> TrackSet:
        keep = [k for k, tgt in enumerate(self._targets)
                if tgt.confirmed and (k in matched or self.config.report_coasting)]  # fmt: skip
        return TrackSet.from_targets([self._targets[k] for k in keep], t_ns, self.predictor)
