"""A small roundabout traffic simulator: stand-in data until (and beside) the twin's recording.

Two-lane ring (radii 15.5 m and 19.5 m, counter-clockwise as in the US) with four legs; vehicles
arrive by Poisson per leg, turn right (outer lane), go straight (either lane) or turn left (inner
lane), slow from their leg speed to their ring speed before the entry, *yield* to vehicles on the
ring upstream of their entry, and follow the vehicle ahead. 10 Hz, numpy only, deterministic per
seed. It is deliberately simple: it exists so the predictor pipeline can be built and tested
without the twin, and so the tests have traffic with yielding in it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from msight_train.predictor.dataset import SOURCE_DT_S, Trajectories

FloatArray = NDArray[np.float64]
RING_RADII_M = (15.5, 19.5)
LEG_ANGLES_DEG = (0.0, 90.0, 180.0, 270.0)
LANE_OFFSET_M = 2.5
LEG_LENGTH_M = 70.0


@dataclass
class _Route:
    points: FloatArray  # (P, 2) every ~0.25 m
    s: FloatArray  # arc length at each point
    s_entry: float
    s_exit: float
    entry_angle: float  # rad, CCW from east, on the ring
    ring_radius: float


def _smooth(points: FloatArray, window: int) -> FloatArray:
    pad = np.pad(points, ((window, window), (0, 0)), mode="edge")
    kernel = np.ones(2 * window + 1) / (2 * window + 1)
    return np.column_stack([np.convolve(pad[:, i], kernel, mode="valid") for i in range(2)])


def make_route(entry_leg: int, turns: int, lane: int) -> _Route:
    """Inbound leg -> ``turns`` quarter turns CCW on ring ``lane`` (0 inner, 1 outer) -> outbound leg."""
    a = np.radians(LEG_ANGLES_DEG[entry_leg])
    b = a + turns * np.pi / 2
    r = RING_RADII_M[lane]
    u_a, n_a = np.array([np.cos(a), np.sin(a)]), np.array([-np.sin(a), np.cos(a)])
    u_b, n_b = np.array([np.cos(b), np.sin(b)]), np.array([-np.sin(b), np.cos(b)])
    d_in = np.arcsin(LANE_OFFSET_M / r)
    inbound = [u_a * d + n_a * LANE_OFFSET_M for d in np.arange(LEG_LENGTH_M, r + 4.0, -0.25)]
    angles = np.arange(a + d_in, b - d_in, 0.25 / r)
    ring = [r * np.array([np.cos(t), np.sin(t)]) for t in angles]
    outbound = [u_b * d - n_b * LANE_OFFSET_M for d in np.arange(r + 4.0, LEG_LENGTH_M, 0.25)]
    pts = _smooth(np.array(inbound + ring + outbound), window=16)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    s_entry = float(s[len(inbound)])
    s_exit = float(s[len(inbound) + len(ring) - 1])
    return _Route(pts, s, s_entry, s_exit, float(a + d_in), r)


@dataclass
class _Car:
    route: _Route
    s: float
    v: float
    v_leg: float
    v_ring: float
    obj: int
    is_truck: bool


def _heading_cw_north(route: _Route, s: float) -> float:
    i = int(np.clip(np.searchsorted(route.s, s), 1, len(route.s) - 1))
    d = route.points[i] - route.points[i - 1]
    return float(np.degrees(np.arctan2(d[0], d[1])) % 360.0)


def _position(route: _Route, s: float) -> FloatArray:
    return np.array([np.interp(s, route.s, route.points[:, 0]), np.interp(s, route.s, route.points[:, 1])])


def _target_speed(car: _Car, cars: list[_Car], xy: dict[int, FloatArray], hd: dict[int, float]) -> float:
    rt = car.route
    on_ring = rt.s_entry <= car.s <= rt.s_exit
    if on_ring:
        v = car.v_ring
    else:
        to_entry = rt.s_entry - car.s
        v = min(car.v_leg, np.sqrt(car.v_ring**2 + 2 * 2.0 * max(to_entry, 0.0))) if to_entry > 0 else car.v_leg
        if 0.0 < to_entry < 30.0 and _ring_conflict(car, cars, xy):
            v = min(v, np.sqrt(2 * 3.0 * max(to_entry - 3.0, 0.0)))
    me, my_h = xy[car.obj], np.radians(hd[car.obj])
    fwd = np.array([np.sin(my_h), np.cos(my_h)])
    right = np.array([fwd[1], -fwd[0]])
    for other in cars:
        if other is car:
            continue
        rel = xy[other.obj] - me
        ahead, across = float(rel @ fwd), abs(float(rel @ right))
        turn = abs((hd[other.obj] - hd[car.obj] + 180.0) % 360.0 - 180.0)
        if 0.0 < ahead < 30.0 and across < 2.2 and turn < 60.0:  # in my lane, ahead, same way
            gap = ahead - (8.0 if other.is_truck or car.is_truck else 6.5)
            v = min(v, np.sqrt(2 * 3.0 * max(gap, 0.0)), other.v + max(gap, 0.0) * 0.5)
    return max(v, 0.0)


def _ring_conflict(car: _Car, cars: list[_Car], xy: dict[int, FloatArray]) -> bool:
    """A vehicle on the ring within 55 deg upstream of this car's entry (or just past it)."""
    for other in cars:
        rt = other.route
        if other is car or not (rt.s_entry <= other.s <= rt.s_exit):
            continue
        ang = np.arctan2(xy[other.obj][1], xy[other.obj][0])
        upstream = (car.route.entry_angle - ang) % (2 * np.pi)
        if upstream < np.radians(55.0) or upstream > 2 * np.pi - np.radians(8.0):
            return True
    return False


def simulate(duration_s: float, seed: int = 0, arrivals_per_leg_s: float = 1 / 9.0) -> Trajectories:
    """Simulate ``duration_s`` of traffic; returns every vehicle's 10 Hz trajectory."""
    rng = np.random.default_rng(seed)
    routes = {(leg, turns, lane): make_route(leg, turns, lane) for leg in range(4) for turns in (1, 2, 3) for lane in (0, 1)}
    cars: list[_Car] = []
    rows: list[tuple[int, int, float, float, float]] = []
    classes: list[int] = []
    n_frames = int(round(duration_s / SOURCE_DT_S))
    for frame in range(n_frames):
        for leg in range(4):
            if rng.random() < arrivals_per_leg_s * SOURCE_DT_S:
                _spawn(cars, routes, leg, rng, len(classes))
                if cars and cars[-1].obj == len(classes):
                    classes.append(1 if cars[-1].is_truck else 0)
        xy = {c.obj: _position(c.route, c.s) for c in cars}
        hd = {c.obj: _heading_cw_north(c.route, c.s) for c in cars}
        for c in cars:
            rows.append((frame, c.obj, float(xy[c.obj][0]), float(xy[c.obj][1]), hd[c.obj]))
        targets = [_target_speed(c, cars, xy, hd) for c in cars]
        for c, vt in zip(cars, targets, strict=True):
            acc = float(np.clip((vt - c.v) / 0.6, -5.0, 2.0))
            c.v = max(0.0, c.v + acc * SOURCE_DT_S)
            c.s += c.v * SOURCE_DT_S
        cars = [c for c in cars if c.s < c.route.s[-1] - 0.5]
    arr = np.array(rows, dtype=np.float64).reshape(-1, 5)
    return Trajectories.from_samples(arr[:, 0].astype(np.int64), arr[:, 1].astype(np.int64), arr[:, 2:4],
                                     arr[:, 4], np.array(classes, np.int64), n_frames)  # fmt: skip


def _spawn(cars: list[_Car], routes: dict, leg: int, rng: np.random.Generator, obj: int) -> None:
    turns = int(rng.choice([1, 2, 3], p=[0.35, 0.4, 0.25]))
    lane = 1 if turns == 1 else 0 if turns == 3 else int(rng.integers(2))
    route = routes[(leg, turns, lane)]
    start = route.points[0]
    for c in cars:
        if np.hypot(*(_position(c.route, c.s) - start)) < 14.0:
            return  # the leg's entrance is occupied: the arrival is lost
    v_leg = float(rng.uniform(9.0, 14.0))
    cars.append(_Car(route, 0.0, v_leg, v_leg, float(rng.uniform(5.5, 8.0)), obj, bool(rng.random() < 0.08)))
