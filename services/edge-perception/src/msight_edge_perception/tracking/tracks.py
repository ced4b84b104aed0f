"""The tracker's output: one frame of tracks as parallel arrays, convertible to ``DetectedObject``.

Arrays have one row per track: ``track_id`` (n,), ``xy_enu_m`` (n, 2), ``velocity_enu_mps``
(n, 2), ``heading_deg`` (n,) clockwise from north or NaN (never moved), ``length_m`` /
``width_m`` (n,), ``class_id`` (n,) into ``CLASSES`` and ``class_confidence`` (n,) (share of the
score-weighted votes), ``cov_enu_m2`` (n, 3) as (var_e, cov_en, var_n), ``misses`` (n,) (0 =
detected in this frame), and, with a predictor, ``pred_mean_enu_m`` / ``pred_var_enu_m2``
(n, K, 2) at ``pred_dt_s`` steps (else (n, 0, 2)).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

import numpy as np
from numpy.typing import NDArray

from msight_edge_perception.tracking.detections import CLASSES
from msight_shared.contracts import PREDICTION_DT_S, PREDICTION_STEPS, DetectedObject, Prediction
from msight_shared.geodesy import EnuFrame

FloatArray = NDArray[np.float64]
_MAX_SPEED_MPS, _MAX_LENGTH_M, _MAX_WIDTH_M = 163.8, 40.0, 10.0
_MAX_SITE_M, _MAX_VAR_M2 = 1e7, 1e12  # the contract's SiteMetres and Variance bounds


def _wrap_deg(deg: float) -> float:
    """Into [0, 360): a tiny negative angle (arctan2 of a -1e-17 m/s east velocity) wraps to exactly
    360.0 in floating point, which the contract (and every decoder) refuses."""
    wrapped = deg % 360.0
    return 0.0 if wrapped >= 360.0 else wrapped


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

    def take(self, rows: NDArray) -> TrackSet:
        """The tracks ``rows`` (indices or a boolean mask)."""
        return replace(self, **{f.name: getattr(self, f.name)[rows] for f in fields(self) if isinstance(getattr(self, f.name), np.ndarray)})

    @property
    def speed_mps(self) -> FloatArray:
        return np.linalg.norm(self.velocity_enu_mps, axis=1)

    def to_detected_objects(self, enu: EnuFrame) -> list[DetectedObject]:
        """Wire objects (``msight_shared.contracts.DetectedObject``) with WGS84 positions."""
        if len(self) == 0:
            return []
        lat, lon, _ = enu.to_wgs84(self.xy_enu_m)
        with_pred = self.pred_mean_enu_m.shape[1] == PREDICTION_STEPS and abs(self.pred_dt_s - PREDICTION_DT_S) < 1e-6
        # The clamps as whole columns (numpy on one scalar at a time was most of this loop).
        cov = np.asarray(self.cov_enu_m2, dtype=np.float64)
        ve, vn = np.maximum(cov[:, 0], 0.0), np.maximum(cov[:, 2], 0.0)
        # The bound from the clipped variances: from the raw ones, a variance a rounding below 0
        # gave sqrt(< 0) = NaN, and the contract refused the object and the whole list with it.
        bound = np.sqrt(ve * vn)
        cov_en = np.clip(cov[:, 1], -bound, bound).tolist()
        var_e, var_n = ve.tolist(), vn.tolist()
        class_conf = np.clip(self.class_confidence, 0.0, 1.0).tolist()
        length = np.clip(self.length_m, 0.01, _MAX_LENGTH_M).tolist()
        width = np.clip(self.width_m, 0.01, _MAX_WIDTH_M).tolist()
        speed = np.minimum(np.asarray(self.speed_mps, dtype=np.float64), _MAX_SPEED_MPS).tolist()
        headings = np.asarray(self.heading_deg, dtype=np.float64).tolist()
        ids = (np.asarray(self.track_id, dtype=np.int64) % 2**32).tolist()
        classes = np.asarray(self.class_id).tolist()
        lat, lon = lat.tolist(), lon.tolist()
        xy = self.xy_enu_m.tolist()
        if with_pred:
            # A row the contract would refuse (non-finite, beyond its bounds) is sent without a
            # prediction: it would cost the whole list otherwise.
            pm, pv = self.pred_mean_enu_m, self.pred_var_enu_m2
            pred_ok = (np.isfinite(pm).all(axis=(1, 2)) & np.isfinite(pv).all(axis=(1, 2))
                       & (np.abs(pm) <= _MAX_SITE_M).all(axis=(1, 2)) & (pv <= _MAX_VAR_M2).all(axis=(1, 2))).tolist()  # fmt: skip
        out = []
        for i in range(len(self)):
            heading = headings[i]
            pred = None
            if with_pred and pred_ok[i]:
                pred = Prediction(mean_enu_m=[tuple(p) for p in self.pred_mean_enu_m[i].tolist()],
                                  var_enu_m2=[tuple(v) for v in np.maximum(self.pred_var_enu_m2[i], 0.0).tolist()])  # fmt: skip
            out.append(DetectedObject(
                track_id=ids[i],
                object_class=CLASSES[classes[i]],
                class_confidence=class_conf[i],
                lat_deg=lat[i], lon_deg=lon[i],
                x_m=xy[i][0], y_m=xy[i][1],
                heading_deg=_wrap_deg(heading) if math.isfinite(heading) else None,
                speed_mps=speed[i],
                length_m=length[i],
                width_m=width[i],
                cov_enu_m2=(var_e[i], cov_en[i], var_n[i]),
                prediction=pred,
            ))  # fmt: skip
        return out
