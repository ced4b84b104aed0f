"""SORT in site ENU metres with the trajectory predictor in the association loop (paper, Object Tracking).

Contract of ``Tracker.update(detections, t_ns)``:

* Call it once per perception cycle, **also when there are no detections**
  (``GroundDetections.empty()``): misses are counted per call, and a target is deleted after
  ``max_misses`` consecutive calls without a detection (3, the paper's rule).
* ``t_ns`` is the capture time of the fused frame and must increase from call to call; a time
  that does not is refused with ``ValueError`` and the state is left untouched.
* It returns a ``TrackSet``: the confirmed tracks (``min_hits`` detections) that were detected
  in this call, plus, when ``report_coasting``, confirmed tracks coasting through a miss (at their
  expected position: on the predicted path, or the Kalman prior). Every track carries a
  prediction of ``n_future`` positions when a predictor is configured.
* ``low`` (optional): this frame's low-score detections (ByteTrack's second association: a
  detector's weak boxes are mostly real road users it is unsure of). They can only continue a
  confirmed target that the regular detections left unmatched, never start one, and carry it
  for at most ``low_max_run`` consecutive calls; the unmatched ones are dropped.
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
from dataclasses import dataclass, field, fields
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from msight_edge_perception.tracking import kalman
from msight_edge_perception.tracking.association import associate_distance, associate_iou
from msight_edge_perception.tracking.baselines import MotionPredictor
from msight_edge_perception.tracking.detections import CLASSES, GroundDetections
from msight_edge_perception.tracking.footprint import iou_matrix
from msight_edge_perception.tracking.tracks import TrackSet
from msight_shared.contracts import PREDICTION_DT_S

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
    # Low-score stage (``update(..., low=...)``): max centre distance (m) from a confirmed,
    # still unmatched target's expected position. Tighter than ``second_gate_m``: a weak box
    # is more often a false alarm, so only one right where the target should be counts.
    # Twin MOTA, seeds 8 + 9, thresholds 0.3 / 0.05: 0.947 at 2.5 m, 0.950 at 3.5 m.
    low_gate_m: float = 3.5
    # Consecutive cycles a target may be carried by low-score detections alone; then it must be
    # seen by a regular one again (or coast and die). Stops a track that left from being held
    # by a steady weak false alarm (a lamp head, a rim reflection) near where it was. 0: no limit.
    low_max_run: int = 6  # 2.4 s at 2.5 Hz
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
        if self.low_max_run < 0 or self.low_gate_m <= 0:
            raise ValueError("low_max_run must be >= 0 and low_gate_m > 0")
        if self.max_misses < 1 or self.tentative_max_misses < 1 or self.min_hits < 1:
            raise ValueError("max_misses, tentative_max_misses and min_hits must be >= 1")
        if not 0.0 <= self.iou_min < 1.0:
            raise ValueError(f"iou_min must be in [0, 1), got {self.iou_min}")


HISTORY_LEN = 32  # positions kept per target: 2 s of history even at 10 Hz cycles, with margin
_OLD_S = -1e12  # time of unused history slots (older than anything)


@dataclass
class _Targets:
    """All targets as parallel arrays (struct of arrays): one row per target.

    ``x`` (T, 8) / ``p`` (T, 8, 8) Kalman state and covariance; ``hist_t`` (T, H) / ``hist_xy``
    (T, H, 2) the last H positions, newest in the last column, unused slots at ``_OLD_S``;
    ``pred_*`` the last prediction (made at ``pred_t``) of the n_future positions.
    """

    ids: NDArray[np.int64]
    x: FloatArray
    p: FloatArray
    hits: NDArray[np.int64]
    misses: NDArray[np.int64]
    confirmed: NDArray[np.bool_]
    votes: FloatArray
    heading_deg: FloatArray
    hist_t: FloatArray
    hist_xy: FloatArray
    pred_t: FloatArray
    pred_mean: FloatArray
    pred_var: FloatArray
    low_run: NDArray[np.int64]  # consecutive cycles continued by low-score detections only

    @classmethod
    def empty(cls, n_future: int) -> _Targets:
        return cls(np.zeros(0, np.int64), np.zeros((0, 8)), np.zeros((0, 8, 8)), np.zeros(0, np.int64),
                   np.zeros(0, np.int64), np.zeros(0, bool), np.zeros((0, len(CLASSES))), np.zeros(0),
                   np.zeros((0, HISTORY_LEN)), np.zeros((0, HISTORY_LEN, 2)), np.zeros(0),
                   np.zeros((0, n_future, 2)), np.zeros((0, n_future, 2)), np.zeros(0, np.int64))  # fmt: skip

    def __len__(self) -> int:
        return len(self.ids)

    def select(self, rows: NDArray) -> _Targets:
        return _Targets(*(getattr(self, f.name)[rows] for f in fields(self)))

    def extend(self, other: _Targets) -> _Targets:
        return _Targets(*(np.concatenate([getattr(self, f.name), getattr(other, f.name)]) for f in fields(self)))

    def push_history(self, t_s: float, xy: FloatArray) -> None:
        """Append one position per target (every target gets one per frame, detected or not)."""
        self.hist_t = np.concatenate([self.hist_t[:, 1:], np.full((len(self), 1), t_s)], axis=1)
        self.hist_xy = np.concatenate([self.hist_xy[:, 1:], xy[:, None, :]], axis=1)


def interp_rows(hist_t: FloatArray, hist_xy: FloatArray, query_t: FloatArray) -> FloatArray:
    """Per-row linear interpolation: times (T, H) ascending, positions (T, H, 2), queries (T, M)
    -> (T, M, 2), clamped to the first / last position outside the recorded span."""
    n_hist = hist_t.shape[1]
    hi = np.clip((hist_t[:, None, :] <= query_t[:, :, None]).sum(axis=-1), 1, n_hist - 1)  # (T, M)
    lo = hi - 1
    t_lo = np.take_along_axis(hist_t, lo, axis=1)
    t_hi = np.take_along_axis(hist_t, hi, axis=1)
    frac = np.clip((query_t - t_lo) / np.maximum(t_hi - t_lo, 1e-9), 0.0, 1.0)[..., None]
    xy_lo = np.take_along_axis(hist_xy, lo[..., None], axis=1)
    xy_hi = np.take_along_axis(hist_xy, hi[..., None], axis=1)
    return xy_lo + frac * (xy_hi - xy_lo)


class Tracker:
    """The MSight tracker. See the module docstring for the contract."""

    def __init__(self, config: TrackerConfig | None = None, *, predictor: MotionPredictor | None = None,
                 id_counter: IdCounter | None = None) -> None:  # fmt: skip
        self.config = config or TrackerConfig()
        if self.config.association == "predictor" and predictor is None:
            raise ValueError("association='predictor' needs a predictor (or use association='kalman')")
        self.predictor = predictor
        self._ids = id_counter or IdCounter()
        self._n_future = predictor.n_future if predictor is not None else 0
        self._tg = _Targets.empty(self._n_future)
        self._t_ns: int | None = None
        self._t0_ns: int | None = None
        self._warned_non_finite = False

    def reset(self) -> None:
        """Forget every target and the clock (ids keep counting)."""
        self._tg = _Targets.empty(self._n_future)
        self._t_ns = self._t0_ns = None

    @property
    def n_targets(self) -> int:
        """Targets alive, tentative ones included."""
        return len(self._tg)

    @property
    def t_s(self) -> float:
        """Seconds from the first call to the last (the clock of ``past_positions``)."""
        return 0.0 if self._t_ns is None or self._t0_ns is None else (self._t_ns - self._t0_ns) / NS_PER_S

    def target_xy(self) -> FloatArray:
        """(T, 2) filtered positions of every target, tentative ones included (the rows of
        ``past_positions``)."""
        return self._tg.x[:, 0:2].copy()

    def confirmed_xy(self) -> FloatArray:
        """(C, 2) filtered positions of the confirmed targets: the only ones low-score detections
        can continue (callers use it to skip weak boxes far from every one)."""
        return self._tg.x[self._tg.confirmed, 0:2].copy()

    def n_positions(self) -> NDArray[np.int64]:
        """(T,) how many positions each target has in its history (capped at ``HISTORY_LEN``)."""
        return (self._tg.hist_t > _OLD_S / 2).sum(axis=1)

    def update(self, detections: GroundDetections, t_ns: int, low: GroundDetections | None = None) -> TrackSet:
        """Advance to ``t_ns`` with this frame's detections (possibly none); see the contract."""
        if not isinstance(detections, GroundDetections):
            raise TypeError(f"detections must be GroundDetections, got {type(detections).__name__}")
        if low is not None and not isinstance(low, GroundDetections):
            raise TypeError(f"low must be GroundDetections or None, got {type(low).__name__}")
        if self._t_ns is not None and t_ns <= self._t_ns:
            raise ValueError(f"t_ns must increase: got {t_ns} after {self._t_ns}")
        if self._t0_ns is None:
            self._t0_ns = t_ns
        dt_s = 0.0 if self._t_ns is None else (t_ns - self._t_ns) / NS_PER_S
        t_s = (t_ns - self._t0_ns) / NS_PER_S
        self._t_ns = t_ns
        cfg, tg = self.config, self._tg
        tg.x, tg.p = kalman.batch_predict(tg.x, tg.p, dt_s, cfg.kalman)
        expected = self._expected_xy(t_s)
        det_fp = detections.footprints()
        matches, unmatched_dets = self._associate(det_fp, expected)
        tg.low_run[matches[:, 1]] = 0
        if low is not None and len(low):
            low_matches = self._associate_low(low.footprints(), expected, matches[:, 1])
            tg.low_run[low_matches[:, 1]] += 1
            low_matches[:, 0] += len(detections)  # rows of the concatenation below
            detections = GroundDetections.concatenate([detections, low])
            det_fp = detections.footprints()
            matches = np.vstack([matches, low_matches])
        matched = np.zeros(len(tg), dtype=bool)
        matched[matches[:, 1]] = True
        self._update_matched(matches, det_fp, detections)
        tg.misses[~matched] += 1
        tg.push_history(t_s, np.where(matched[:, None], tg.x[:, 0:2], expected))
        limit = np.where(tg.confirmed, cfg.max_misses, cfg.tentative_max_misses)
        alive = tg.misses < limit
        self._tg = tg = tg.select(alive)
        matched = matched[alive]
        if len(unmatched_dets):
            self._tg = tg = tg.extend(self._births(det_fp[unmatched_dets], detections.select(unmatched_dets), t_s))
            matched = np.concatenate([matched, np.ones(len(unmatched_dets), dtype=bool)])
        self._predict_all(t_s)
        report = tg.confirmed & (matched | cfg.report_coasting)
        return self._report(t_ns, np.nonzero(report)[0])

    # -- steps -------------------------------------------------------------------------------

    def _uses_prediction(self) -> NDArray[np.bool_]:
        tg = self._tg
        if self.config.association != "predictor" or self._n_future == 0:
            return np.zeros(len(tg), dtype=bool)
        return (tg.hits >= self.config.min_hits_predictor) & np.isfinite(tg.pred_t)

    def _expected_xy(self, t_s: float) -> FloatArray:
        """Where each target should be at ``t_s``: on its predicted path, or the Kalman prior.

        The path starts at the position the target had when the prediction was made (the newest
        history point) and runs through the predicted means ``dt_s`` apart.
        """
        tg = self._tg
        out = tg.x[:, 0:2].copy()
        use = self._uses_prediction()
        if use.any():
            dt_pred = self.predictor.dt_s  # type: ignore[union-attr]
            path = np.concatenate([tg.hist_xy[use, -1:, :], tg.pred_mean[use]], axis=1)  # (U, K+1, 2)
            steps = np.clip((t_s - tg.pred_t[use]) / dt_pred, 0.0, self._n_future)
            lo = np.minimum(np.floor(steps).astype(np.int64), self._n_future - 1)
            frac = (steps - lo)[:, None]
            rows = np.arange(len(lo))
            out[use] = path[rows, lo] + frac * (path[rows, lo + 1] - path[rows, lo])
        return out

    def _associate(self, det_fp: FloatArray, expected: FloatArray) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """Stage 1: IoU Hungarian over everything (the paper). Stage 2: centre distance for what is
        left, gated per target (``young_gate_m`` without a velocity yet, else ``second_gate_m``)."""
        cfg, tg = self.config, self._tg
        length, width = kalman.sizes_from_states(tg.x)
        trk_fp = np.column_stack([expected, length, width, tg.heading_deg])
        grown_d, grown_t = det_fp.copy(), trk_fp.copy()
        for fp in (grown_d, grown_t):
            fp[:, 2:4] = np.maximum(fp[:, 2:4], cfg.min_assoc_size_m)
        matches, u_det, u_trk = associate_iou(iou_matrix(grown_d, grown_t), cfg.iou_min)
        if len(u_det) and len(u_trk):
            gate = np.where(tg.hits[u_trk] == 1, cfg.young_gate_m, cfg.second_gate_m)
            dist = np.linalg.norm(det_fp[u_det, None, 0:2] - expected[None, u_trk, :], axis=-1)
            m2, u_det2, _ = associate_distance(dist / gate[None, :], 1.0)
            if len(m2):
                matches = np.vstack([matches, np.column_stack([u_det[m2[:, 0]], u_trk[m2[:, 1]]])])
            u_det = u_det[u_det2]
        return matches.astype(np.int64).reshape(-1, 2), u_det

    def _associate_low(self, low_fp: FloatArray, expected: FloatArray, taken: NDArray[np.int64]) -> NDArray[np.int64]:
        """Stage 3: low-score detections to the confirmed targets stages 1-2 left unmatched, on
        centre distance within ``low_gate_m``. Returns (M, 2) [low row, target row]."""
        free = np.ones(len(self._tg), dtype=bool)
        free[taken] = False
        if self.config.low_max_run > 0:
            free &= self._tg.low_run < self.config.low_max_run
        cand = np.nonzero(free & self._tg.confirmed)[0]
        if len(cand) == 0:
            return np.zeros((0, 2), np.int64)
        dist = np.linalg.norm(low_fp[:, None, 0:2] - expected[None, cand, :], axis=-1)
        m, _, _ = associate_distance(dist, self.config.low_gate_m)
        return np.column_stack([m[:, 0], cand[m[:, 1]]]).astype(np.int64).reshape(-1, 2)

    def _update_matched(self, matches: NDArray[np.int64], det_fp: FloatArray, dets: GroundDetections) -> None:
        if len(matches) == 0:
            return
        cfg, tg = self.config, self._tg
        d, k = matches[:, 0], matches[:, 1]
        tg.x[k], tg.p[k] = kalman.batch_update(tg.x[k], tg.p[k], kalman.measurement(det_fp[d]), cfg.kalman)
        tg.hits[k] += 1
        tg.misses[k] = 0
        np.add.at(tg.votes, (k, dets.class_id[d]), np.maximum(dets.score[d], 1e-3))
        tg.confirmed[k] |= tg.hits[k] >= cfg.min_hits
        vx, vy = tg.x[k, 4], tg.x[k, 5]
        moving = np.hypot(vx, vy) >= cfg.min_heading_speed_mps
        heading = np.where(moving, np.degrees(np.arctan2(vx, vy)) % 360.0, tg.heading_deg[k])
        from_det = np.isnan(heading) & np.isfinite(det_fp[d, 4])
        tg.heading_deg[k] = np.where(from_det, det_fp[d, 4] % 360.0, heading)

    def _births(self, fp: FloatArray, dets: GroundDetections, t_s: float) -> _Targets:
        n = len(fp)
        x, p = kalman.initial_state(kalman.measurement(fp), self.config.kalman)
        votes = np.zeros((n, len(CLASSES)))
        votes[np.arange(n), dets.class_id] = np.maximum(dets.score, 1e-3)
        hist_t = np.full((n, HISTORY_LEN), _OLD_S)
        hist_t[:, -1] = t_s
        hist_xy = np.repeat(fp[:, None, 0:2], HISTORY_LEN, axis=1)
        yaw = np.where(np.isfinite(fp[:, 4]), fp[:, 4] % 360.0, np.nan)
        k = self._n_future
        return _Targets(np.array([self._ids() for _ in range(n)], dtype=np.int64), x, p, np.ones(n, np.int64),
                        np.zeros(n, np.int64), np.full(n, self.config.min_hits <= 1), votes, yaw, hist_t, hist_xy,
                        np.full(n, np.nan), np.zeros((n, k, 2)), np.zeros((n, k, 2)), np.zeros(n, np.int64))  # fmt: skip

    def past_positions(self, t_s: float, n_past: int, dt_s: float) -> FloatArray:
        """Every target's last ``n_past`` positions ``dt_s`` apart ending at ``t_s``: (T, n_past, 2).

        Interpolated in the history; before a target's first position, extrapolated backwards
        along its current velocity, so a young target's history moves the way it does.
        """
        tg = self._tg
        query = t_s - dt_s * np.arange(n_past - 1, -1, -1)[None, :].repeat(len(tg), axis=0)
        out = interp_rows(tg.hist_t, tg.hist_xy, query)
        first_slot = np.argmax(tg.hist_t > _OLD_S / 2, axis=1)
        rows = np.arange(len(tg))
        t_first = tg.hist_t[rows, first_slot]
        xy_first = tg.hist_xy[rows, first_slot]
        early = query < t_first[:, None]
        back = xy_first[:, None, :] + (query - t_first[:, None])[..., None] * tg.x[:, None, 4:6]
        return np.where(early[..., None], back, out)

    def _predict_all(self, t_s: float) -> None:
        """One predictor call over every target (the scene), kept for association and output."""
        tg, p = self._tg, self.predictor
        if p is None or len(tg) == 0:
            return
        mean, var = p.predict(self.past_positions(t_s, p.n_past, p.dt_s))
        # A row with a NaN / inf (a broken model file) is no prediction: its path would put the
        # target at NaN, lose it every cycle and poison the history (the next call refuses it).
        ok = np.isfinite(mean).all(axis=(1, 2)) & np.isfinite(var).all(axis=(1, 2))
        if not ok.all() and not self._warned_non_finite:
            self._warned_non_finite = True  # once: a broken file would say it 2.5 times a second
            log.warning("predictor gave non-finite output (%d of %d targets): their Kalman prior is used", int((~ok).sum()), len(ok))
        tg.pred_mean, tg.pred_var = np.asarray(mean, dtype=np.float64), np.asarray(var, dtype=np.float64)
        tg.pred_t = np.where(ok, t_s, np.nan)

    def _report(self, t_ns: int, rows: NDArray[np.int64]) -> TrackSet:
        tg = self._tg
        length, width = kalman.sizes_from_states(tg.x[rows])
        votes = tg.votes[rows]
        total = votes.sum(axis=1)
        return TrackSet(
            t_ns=t_ns,
            track_id=tg.ids[rows].copy(),
            xy_enu_m=tg.hist_xy[rows, -1].copy(),  # filtered when detected, expected when coasting
            velocity_enu_mps=tg.x[rows, 4:6].copy(),
            heading_deg=tg.heading_deg[rows].copy(),
            length_m=length,
            width_m=width,
            class_id=votes.argmax(axis=1).astype(np.int64) if len(rows) else np.zeros(0, np.int64),
            class_confidence=votes.max(axis=1) / total if len(rows) else np.zeros(0),
            cov_enu_m2=np.column_stack([tg.p[rows, 0, 0], tg.p[rows, 0, 1], tg.p[rows, 1, 1]]),
            misses=tg.misses[rows].copy(),
            pred_mean_enu_m=tg.pred_mean[rows].copy(),
            pred_var_enu_m2=tg.pred_var[rows].copy(),
            pred_dt_s=self.predictor.dt_s if self.predictor is not None else PREDICTION_DT_S,
        )
