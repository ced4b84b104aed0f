"""The tracker's output: one frame of tracks as parallel arrays, convertible to ``DetectedObject``.

Arrays have one row per track: ``track_id`` (n,), ``xy_enu_m`` (n, 2), ``velocity_enu_mps``
(n, 2), ``heading_deg`` (n,) clockwise from north or NaN (never moved), ``length_m`` /
``width_m`` (n,), ``class_id`` (n,) into ``CLASSES`` and ``class_confidence`` (n,) (share of the
score-weighted votes), ``cov_enu_m2`` (n, 3) as (var_e, cov_en, var_n), ``misses`` (n,) (0 =
detected in this frame), and, with a predictor, ``pred_mean_enu_m`` / ``pred_var_enu_m2``
(n, K, 2) at ``pred_dt_s`` steps (else (n, 0, 2)).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from msight_shared.contracts import PREDICTION_DT_S, PREDICTION_STEPS, DetectedObject, Prediction
from msight_shared.geodesy import EnuFrame

from msight_edge_perception.tracking.detections import CLASSES

if TYPE_CHECKING:
    from msight_edge_perception.tracking.baselines import MotionPredictor

FloatArray = NDArray[np.float64]
_MAX_SPEED_MPS, _MAX_LENGTH_M, _MAX_WIDTH_M = 163.8, 40.0, 10.0


@dataclass(frozen=True)
class TrackSet:
    t_ns: int
    track_id: NDArray[np.int64]
    xy_enu_m: FloatArray
    velocity_enu_mps: FloatArray
    heading_deg: FloatArray
    length_m: FloatArray
    width_m: FloatArray
    class_id: NDArray[np.int64]
    class_confidence: FloatArray
    cov_enu_m2: FloatArray
    misses: NDArray[np.int64]
    pred_mean_enu_m: FloatArray
    pred_var_enu_m2: FloatArray
    pred_dt_s: float = PREDICTION_DT_S

    def __len__(self) -> int:
        return len(self.track_id)

    @property
    def speed_mps(self) -> FloatArray:
        return np.linalg.norm(self.velocity_enu_mps, axis=1)

    @classmethod
    def from_targets(cls, targets: Sequence[Any], t_ns: int, predictor: MotionPredictor | None) -> TrackSet:
        """Snapshot of the tracker's internal targets (``_Target``)."""
        n = len(targets)
        k = predictor.n_future if predictor is not None else 0
        state = np.array([t.kf.x[:, 0] for t in targets]).reshape(n, 8)
        cov = np.array([[t.kf.P[0, 0], t.kf.P[0, 1], t.kf.P[1, 1]] for t in targets]).reshape(n, 3)
        sizes = np.array([t.size_m() for t in targets]).reshape(n, 2)
        votes = np.array([t.votes for t in targets]).reshape(n, len(CLASSES))
        has_pred = k > 0 and all(t.pred_mean is not None for t in targets)
        mean = np.array([t.pred_mean for t in targets]).reshape(n, k, 2) if has_pred else np.zeros((n, 0, 2))
        var = np.array([t.pred_var for t in targets]).reshape(n, k, 2) if has_pred else np.zeros((n, 0, 2))
        return cls(
            t_ns=t_ns,
            track_id=np.array([t.track_id for t in targets], dtype=np.int64),
            xy_enu_m=state[:, 0:2].copy(),
            velocity_enu_mps=state[:, 4:6].copy(),
            heading_deg=np.array([t.heading_deg for t in targets], dtype=np.float64),
            length_m=sizes[:, 0].copy(),
            width_m=sizes[:, 1].copy(),
            class_id=votes.argmax(axis=1).astype(np.int64) if n else np.zeros(0, np.int64),
            class_confidence=(votes.max(axis=1) / votes.sum(axis=1)) if n else np.zeros(0),
            cov_enu_m2=cov,
            misses=np.array([t.misses for t in targets], dtype=np.int64),
            pred_mean_enu_m=mean,
            pred_var_enu_m2=var,
            pred_dt_s=predictor.dt_s if predictor is not None else PREDICTION_DT_S,
        )

    def to_detected_objects(self, enu: EnuFrame) -> list[DetectedObject]:
        """Wire objects (``msight_shared.contracts.DetectedObject``) with WGS84 positions."""
        if len(self) == 0:
            return []
        lat, lon, _ = enu.to_wgs84(self.xy_enu_m)
        with_pred = self.pred_mean_enu_m.shape[1] == PREDICTION_STEPS and abs(self.pred_dt_s - PREDICTION_DT_S) < 1e-6
        speed = self.speed_mps
        out = []
        for i in range(len(self)):
            heading = float(self.heading_deg[i])
            var_e, cov_en, var_n = (float(v) for v in self.cov_enu_m2[i])
            cov_en = float(np.clip(cov_en, -np.sqrt(var_e * var_n), np.sqrt(var_e * var_n)))
            pred = None
            if with_pred:
                pred = Prediction(mean_enu_m=[tuple(p) for p in self.pred_mean_enu_m[i].tolist()],
                                  var_enu_m2=[tuple(v) for v in np.maximum(self.pred_var_enu_m2[i], 0.0).tolist()])  # fmt: skip
            out.append(DetectedObject(
                track_id=int(self.track_id[i]) % 2**32,
                object_class=CLASSES[int(self.class_id[i])],
                class_confidence=float(np.clip(self.class_confidence[i], 0.0, 1.0)),
                lat_deg=float(lat[i]), lon_deg=float(lon[i]),
                x_m=float(self.xy_enu_m[i, 0]), y_m=float(self.xy_enu_m[i, 1]),
                heading_deg=(heading % 360.0) if np.isfinite(heading) else None,
                speed_mps=float(min(speed[i], _MAX_SPEED_MPS)),
                length_m=float(np.clip(self.length_m[i], 0.01, _MAX_LENGTH_M)),
                width_m=float(np.clip(self.width_m[i], 0.01, _MAX_WIDTH_M)),
                cov_enu_m2=(max(var_e, 0.0), cov_en, max(var_n, 0.0)),
                prediction=pred,
            ))  # fmt: skip
        return out
