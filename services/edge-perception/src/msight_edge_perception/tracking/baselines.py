"""Kinematic trajectory predictors: constant velocity (CV) and constant turn rate and velocity (CTRV).

They share the learned predictor's interface (``MotionPredictor``): past positions 0.4 s apart in,
Gaussian future positions out. They are the bar the transformer must clear (field notes: on real
intersection traffic, 1.2 s ahead, CV ~0.8 m and CTRV ~0.66 m FDE) and the fallback when no
model file is configured. Their variances are a simple growth model, not learned.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


class MotionPredictor(Protocol):
    """Past positions ``(N, n_past, 2)`` (site ENU m, oldest first, ``dt_s`` apart) ->
    ``(mean (N, n_future, 2) m, var (N, n_future, 2) m^2)`` at ``dt_s, 2 dt_s, ...`` after the last.

    All objects of one scene come in one call (the learned predictor attends across them).
    """

    name: str
    n_past: int
    n_future: int
    dt_s: float

    def predict(self, past_enu_m: FloatArray) -> tuple[FloatArray, FloatArray]: ...


def check_past(past_enu_m: FloatArray, n_past: int) -> FloatArray:
    """Validate a history batch: (N, n_past, 2), finite. Returns it as float64."""
    past = np.asarray(past_enu_m, dtype=np.float64)
    if past.ndim != 3 or past.shape[1:] != (n_past, 2):
        raise ValueError(f"past_enu_m: expected shape (N, {n_past}, 2), got {past.shape}")
    if not np.isfinite(past).all():
        raise ValueError("past_enu_m: every position must be finite")
    return past


def fit_velocity(past: FloatArray, n_fit: int, dt_s: float) -> FloatArray:
    """Least-squares velocity (N, 2) m/s through the last ``n_fit`` positions."""
    pts = past[:, -n_fit:, :]
    t = (np.arange(n_fit) - (n_fit - 1) / 2.0) * dt_s
    return np.einsum("t,ntk->nk", t / (t * t).sum(), pts)


@dataclass(frozen=True)
class GrowthVariance:
    """var(t) = base^2 + (accel * t^2 / 2)^2 per axis: a position error plus an unknown acceleration."""

    base_std_m: float = 0.3
    accel_std_mps2: float = 1.5

    def __call__(self, n: int, t_s: FloatArray) -> FloatArray:
        var = self.base_std_m**2 + (0.5 * self.accel_std_mps2 * t_s**2) ** 2
        return np.broadcast_to(var[None, :, None], (n, len(t_s), 2)).copy()


@dataclass(frozen=True)
class ConstantVelocity:
    """Straight-line extrapolation of a least-squares velocity over the last ``n_fit`` positions.

    ``n_fit`` = 2 is the last step's velocity (quickest to follow braking, noisiest); more points
    average out position noise but lag any acceleration.
    """

    n_fit: int = 2
    n_past: int = 6
    n_future: int = 5
    dt_s: float = 0.4
    variance: GrowthVariance = GrowthVariance()
    name: str = "cv"

    def __post_init__(self) -> None:
        if not 2 <= self.n_fit <= self.n_past:
            raise ValueError(f"n_fit must be in 2..{self.n_past}, got {self.n_fit}")

    def predict(self, past_enu_m: FloatArray) -> tuple[FloatArray, FloatArray]:
        past = check_past(past_enu_m, self.n_past)
        t = np.arange(1, self.n_future + 1) * self.dt_s
        vel = fit_velocity(past, self.n_fit, self.dt_s)
        mean = past[:, -1:, :] + vel[:, None, :] * t[None, :, None]
        return mean, self.variance(len(past), t)


@dataclass(frozen=True)
class ConstantTurnRate:
    """CTRV: speed and course from the last ``n_fit`` positions, course rate by least squares.

    The course of each step is the direction of its displacement (its mid-time); the rate is the
    slope of the unwrapped courses. Below ``min_speed_mps`` the course is noise, so the rate is 0;
    ``max_rate_dps`` caps what noise can make of it (a 15 m circle at 5 m/s is ~19 deg/s).
    """

    n_fit: int = 4
    min_speed_mps: float = 1.5
    max_rate_dps: float = 45.0
    n_past: int = 6
    n_future: int = 5
    dt_s: float = 0.4
    variance: GrowthVariance = GrowthVariance()
    name: str = "ctrv"

    def __post_init__(self) -> None:
        if not 3 <= self.n_fit <= self.n_past:
            raise ValueError(f"n_fit must be in 3..{self.n_past}, got {self.n_fit}")

    def predict(self, past_enu_m: FloatArray) -> tuple[FloatArray, FloatArray]:
        past = check_past(past_enu_m, self.n_past)
        steps = np.diff(past[:, -self.n_fit :, :], axis=1)  # (N, m, 2)
        m = steps.shape[1]
        speed = np.linalg.norm(steps, axis=-1).mean(axis=1) / self.dt_s
        course = np.unwrap(np.arctan2(steps[..., 1], steps[..., 0]), axis=1)  # CCW from east
        t_mid = (np.arange(m) - (m - 1) / 2.0) * self.dt_s
        rate = np.einsum("m,nm->n", t_mid / (t_mid * t_mid).sum(), course)
        rate = np.clip(rate, -np.radians(self.max_rate_dps), np.radians(self.max_rate_dps))
        rate = np.where(speed < self.min_speed_mps, 0.0, rate)
        # Course at the last position: the mean course is at the middle of the fitted steps.
        course_end = course.mean(axis=1) + rate * (m * self.dt_s / 2.0)
        t = np.arange(1, self.n_future + 1) * self.dt_s
        mean = past[:, -1:, :] + ctrv_displacement(speed, course_end, rate, t)
        return mean, self.variance(len(past), t)


def ctrv_displacement(speed: FloatArray, course: FloatArray, rate: FloatArray, t_s: FloatArray) -> FloatArray:
    """Displacement (N, T, 2) after times ``t_s`` at constant speed and course rate (CCW from east)."""
    v, c, w = speed[:, None], course[:, None], rate[:, None]
    tt = t_s[None, :]
    small = np.abs(w) < 1e-4
    w_safe = np.where(small, 1.0, w)
    dx_turn = v / w_safe * (np.sin(c + w * tt) - np.sin(c))
    dy_turn = v / w_safe * (np.cos(c) - np.cos(c + w * tt))
    dx = np.where(small, v * tt * np.cos(c + w * tt / 2.0), dx_turn)
    dy = np.where(small, v * tt * np.sin(c + w * tt / 2.0), dy_turn)
    return np.stack([dx, dy], axis=-1)
