"""The SORT state in site ENU metres: a filterpy Kalman filter, batched over targets.

State ``[x, y, s, r, vx, vy, vs, vr]``: centre (m), footprint area ``s = length * width`` (m^2),
aspect ratio ``r = length / width``, and their rates per second; measurement ``[x, y, s, r]``.
Motion is constant velocity in all four; the process noise is a piecewise-constant white
acceleration per component (filterpy's ``Q_discrete_white_noise``), built once per frame for that
frame's dt because the cycle is not guaranteed to be regular.

``new_filter`` builds filterpy's ``KalmanFilter`` for one target: it is the reference model.
The tracker runs the very same equations (filterpy's ``predict`` and its Joseph-form ``update``)
on all targets at once with ``batch_predict`` / ``batch_update``, because 50 filterpy objects
stepped one by one cost more than the whole 5 ms frame budget in Python overhead; the tests
check that the batched step equals filterpy's, target by target.
"""

from __future__ import annotations

import functools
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
    x, p = initial_state(np.asarray(z)[None, :], cfg)
    kf.x = x[0].reshape(DIM_X, 1)
    kf.P = p[0]
    return kf


def predict(kf: KalmanFilter, dt_s: float, cfg: KalmanConfig) -> None:
    """Advance one filterpy filter by ``dt_s`` (a zero or negative step leaves it as it is)."""
    if dt_s > 0.0:
        kf.predict(F=transition(dt_s), Q=process_noise(dt_s, cfg))


@functools.lru_cache(maxsize=32)
def _motion_model(dt_s: float, cfg: KalmanConfig) -> tuple[FloatArray, FloatArray]:
    """(F, Q) for one dt, read-only: the cycle repeats a few dts, and rebuilding them each frame
    (filterpy's Q included) cost ~0.1 ms."""
    f, q = transition(dt_s), process_noise(dt_s, cfg)
    f.flags.writeable = q.flags.writeable = False
    return f, q


def batch_predict(x: FloatArray, p: FloatArray, dt_s: float, cfg: KalmanConfig) -> tuple[FloatArray, FloatArray]:
    """filterpy's predict for T targets at once: x (T, 8), P (T, 8, 8) -> x = F x, P = F P F' + Q."""
    if dt_s <= 0.0 or len(x) == 0:
        return x, p
    f, q = _motion_model(float(dt_s), cfg)
    return x @ f.T, f @ p @ f.T + q


def batch_update(x: FloatArray, p: FloatArray, z: FloatArray, cfg: KalmanConfig) -> tuple[FloatArray, FloatArray]:
    """filterpy's update (Joseph form) for T targets with measurements z (T, 4)."""
    if len(x) == 0:
        return x, p
    r = cfg.meas_cov()
    y = z - x[:, :DIM_Z]
    pht = p[:, :, :DIM_Z]  # P H' with H = [I 0]
    s = pht[:, :DIM_Z, :] + r
    k = pht @ np.linalg.inv(s)
    x_new = x + np.einsum("tij,tj->ti", k, y)
    i_kh = np.broadcast_to(np.eye(DIM_X), p.shape).copy()
    i_kh[:, :, :DIM_Z] -= k
    p_new = i_kh @ p @ i_kh.transpose(0, 2, 1) + k @ r @ k.transpose(0, 2, 1)
    return x_new, p_new


def initial_state(z: FloatArray, cfg: KalmanConfig) -> tuple[FloatArray, FloatArray]:
    """x (T, 8), P (T, 8, 8) of new targets at measurements z (T, 4), as ``new_filter`` sets them."""
    z = np.asarray(z, dtype=np.float64).reshape(-1, DIM_Z)
    x = np.concatenate([z, np.zeros((len(z), 4))], axis=1)
    rate_std = np.array([cfg.init_speed_std_mps, cfg.init_speed_std_mps, 1.0, 0.2])
    p0 = np.diag(np.concatenate([np.diag(cfg.meas_cov()), rate_std**2]))
    return x, np.broadcast_to(p0, (len(z), DIM_X, DIM_X)).copy()


def sizes_from_states(x: FloatArray) -> tuple[FloatArray, FloatArray]:
    """(length_m, width_m) arrays from states (T, 8); see ``size_from_state``."""
    s_m2 = np.maximum(x[:, 2], 0.05)
    r = np.maximum(x[:, 3], 0.1)
    return np.sqrt(s_m2 * r), np.sqrt(s_m2 / r)
