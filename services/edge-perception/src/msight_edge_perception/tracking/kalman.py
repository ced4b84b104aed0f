"""The SORT state in site ENU metres, as a filterpy Kalman filter.

State ``[x, y, s, r, vx, vy, vs, vr]``: centre (m), footprint area ``s = length * width`` (m^2),
aspect ratio ``r = length / width``, and their rates per second; measurement ``[x, y, s, r]``.
Motion is constant velocity in all four; the process noise is a piecewise-constant white
acceleration per component (filterpy's ``Q_discrete_white_noise``), rebuilt for each frame's dt
because the cycle is not guaranteed to be regular.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from filterpy.common import Q_discrete_white_noise
from filterpy.kalman import KalmanFilter
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
DIM_X, DIM_Z = 8, 4


@dataclass(frozen=True)
class KalmanConfig:
    """Noise model. Units per component: x, y in m; s in m^2; r unitless."""

    # Measurement std of a fused ground detection's centre. Larger smooths more but lags turns.
    meas_pos_std_m: float = 0.6
    meas_area_std_m2: float = 2.0
    meas_ratio_std: float = 0.5
    # White-acceleration std. Larger follows braking and turning faster but passes more noise.
    accel_std_mps2: float = 3.0
    area_rate_std: float = 0.5
    ratio_rate_std: float = 0.1
    # Std of the unknown initial velocity of a new track: covers the fastest expected road user.
    init_speed_std_mps: float = 10.0

    def process_std(self) -> FloatArray:
        return np.array([self.accel_std_mps2, self.accel_std_mps2, self.area_rate_std, self.ratio_rate_std])

    def meas_cov(self) -> FloatArray:
        std = np.array([self.meas_pos_std_m, self.meas_pos_std_m, self.meas_area_std_m2, self.meas_ratio_std])
        return np.diag(std**2)


def measurement(footprints: FloatArray) -> FloatArray:
    """(n, 5) footprints ``(cx, cy, length, width, yaw)`` -> (n, 4) ``[x, y, s, r]``."""
    fp = np.asarray(footprints, dtype=np.float64).reshape(-1, 5)
    return np.column_stack([fp[:, 0], fp[:, 1], fp[:, 2] * fp[:, 3], fp[:, 2] / fp[:, 3]])


def size_from_state(s_m2: float, r: float) -> tuple[float, float]:
    """(length_m, width_m) from area and aspect ratio, guarded against a filter drifting to <= 0."""
    s_m2, r = max(s_m2, 0.05), max(r, 0.1)
    return float(np.sqrt(s_m2 * r)), float(np.sqrt(s_m2 / r))


def transition(dt_s: float) -> FloatArray:
    f = np.eye(DIM_X)
    f[:4, 4:] = np.eye(4) * dt_s
    return f


def process_noise(dt_s: float, cfg: KalmanConfig) -> FloatArray:
    """Q for [x y s r vx vy vs vr] (filterpy orders by derivative when ``order_by_dim=False``)."""
    unit = Q_discrete_white_noise(dim=2, dt=dt_s, var=1.0, block_size=4, order_by_dim=False)
    std = np.tile(cfg.process_std(), 2)
    return unit * np.outer(std, std)


def new_filter(z: FloatArray, cfg: KalmanConfig) -> KalmanFilter:
    """A filter at measurement ``z`` = [x, y, s, r] with unknown rates."""
    kf = KalmanFilter(dim_x=DIM_X, dim_z=DIM_Z)
    kf.H = np.eye(DIM_Z, DIM_X)
    kf.R = cfg.meas_cov()
    kf.x = np.concatenate([np.asarray(z, dtype=np.float64), np.zeros(4)]).reshape(DIM_X, 1)
    rate_std = np.array([cfg.init_speed_std_mps, cfg.init_speed_std_mps, 1.0, 0.2])
    kf.P = np.diag(np.concatenate([np.diag(kf.R), rate_std**2]))
    return kf


def predict(kf: KalmanFilter, dt_s: float, cfg: KalmanConfig) -> None:
    """Advance the filter by ``dt_s`` (a zero or negative step leaves it as it is)."""
    if dt_s > 0.0:
        kf.predict(F=transition(dt_s), Q=process_noise(dt_s, cfg))
