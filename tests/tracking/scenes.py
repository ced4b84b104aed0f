"""Hand-built ground truth for tracker tests: vehicles on circular lanes and straight legs.

Truth is analytic (constant speed on a circle or a line), so tests can ask where every vehicle
is at any time; detections are truth plus Gaussian noise, random drops and false alarms.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from msight_edge_perception.tracking import GroundDetections

NS = 1_000_000_000


@dataclass(frozen=True)
class Mover:
    """A vehicle on a circle (radius > 0, CCW, US roundabout) or a line (radius 0) at constant speed."""

    radius_m: float
    phase_deg: float  # circle: start angle CCW from east; line: course CCW from east
    speed_mps: float
    start_xy_m: tuple[float, float] = (0.0, 0.0)  # line only
    class_id: int = 0

    def xy(self, t_s: float) -> np.ndarray:
        if self.radius_m > 0:
            a = np.radians(self.phase_deg) + self.speed_mps * t_s / self.radius_m
            return self.radius_m * np.array([np.cos(a), np.sin(a)])
        c = np.radians(self.phase_deg)
        return np.asarray(self.start_xy_m) + self.speed_mps * t_s * np.array([np.cos(c), np.sin(c)])

    def heading_deg(self, t_s: float) -> float:
        """Clockwise from north."""
        if self.radius_m > 0:
            a = np.radians(self.phase_deg) + self.speed_mps * t_s / self.radius_m
            course = a + np.pi / 2  # CCW travel: tangent leads the radius by 90 deg
        else:
            course = np.radians(self.phase_deg)
        return float((90.0 - np.degrees(course)) % 360.0)


def roundabout(n: int, seed: int = 0) -> list[Mover]:
    """``n`` vehicles: 4 of 5 on the inner/outer ring (16 m, 20 m), the rest leaving on straight legs.

    Vehicles of one lane share a speed and legs start outside the rings, so no two vehicles
    ever overlap (the truth has no collisions for the tracker to be blamed for).
    """
    rng = np.random.default_rng(seed)
    lane_speed = {16.0: float(rng.uniform(5, 7)), 20.0: float(rng.uniform(6, 8))}
    n_ring = n - n // 5
    n_lane = {16.0: n_ring // 2, 20.0: n_ring - n_ring // 2}
    movers: list[Mover] = []
    for r, count in n_lane.items():
        offset = float(rng.uniform(0, 360))
        movers += [Mover(r, offset + k * 360.0 / max(count, 1), lane_speed[r]) for k in range(count)]
    for k in range(n // 5):
        course = 45.0 + 90.0 * (k % 4) + 8.0 * (k // 4)
        c = np.radians(course)
        start = (24.0 + 9.0 * (k // 4)) * np.array([np.cos(c), np.sin(c)])
        movers.append(Mover(0.0, course, float(rng.uniform(8, 12)), (float(start[0]), float(start[1]))))
    return movers


def detections_at(
    movers: list[Mover], t_s: float, rng: np.random.Generator, *, noise_m: float = 0.3,
    p_drop: float = 0.0, n_false: float = 0.0, with_size: bool = True,
) -> tuple[GroundDetections, np.ndarray]:  # fmt: skip
    """Noisy detections and, per detection, the index of the mover it came from (-1: false alarm)."""
    rows, src = [], []
    for i, m in enumerate(movers):
        if rng.random() < p_drop:
            continue
        rows.append((*(m.xy(t_s) + rng.normal(0, noise_m, 2)), m.heading_deg(t_s), m.class_id))
        src.append(i)
    for _ in range(rng.poisson(n_false)):
        rows.append((*rng.uniform(-45, 45, 2), np.nan, 0))
        src.append(-1)
    if not rows:
        return GroundDetections.empty(), np.zeros(0, dtype=int)
    arr = np.array(rows, dtype=float)
    size = {"length_m": 4.6, "width_m": 1.9, "yaw_deg": arr[:, 2]} if with_size else {}
    dets = GroundDetections.from_arrays(arr[:, :2], class_id=arr[:, 3].astype(int), score=0.9, **size)
    return dets, np.asarray(src)
