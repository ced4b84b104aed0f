"""Traffic for the twin: seeded Friday-afternoon demand, a libsumo run, a 10 Hz recorder, walkers.

Vehicles (cars, vans, trucks, semis, buses, motorcycles, bicycles) are driven by SUMO on the network
built from the map; pedestrians walk the map's crosswalk paths (SUMO's pedestrian model would need
sidewalk lanes on every edge and crossings at the leg nodes: a lot of network for a few walkers).
The eight probe trips of the paper are ordinary SUMO vehicles with a fixed lane (lane changes off):
four 270-degree turns in the inner lane, four 90-degree turns in the outer lane.

Field-notes pitfalls: ``vehicle.getPosition`` is the front bumper centre (the recorder moves it back
by half the length along the heading) and ``getAngle`` is degrees clockwise from north.
"""

from __future__ import annotations

import logging
import math
import tempfile
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from msight_sim.classes import BY_NAME, CLASS_NAMES, CLASSES, PEDESTRIANS_PER_HOUR, sample_colour, sample_size
from msight_sim.geometry import cumulative_length_m, point_at
from msight_sim.recording import DT_S, save_recording
from msight_sim.roadmap import RoadMap

log = logging.getLogger(__name__)

# Entering vehicles per hour on a busy Friday afternoon (State St is the major road).
ENTRY_VEH_PER_H = {"N": 1050, "S": 1000, "E": 760, "W": 700}
TURN_SHARES = {"right": 0.27, "through": 0.48, "left": 0.22, "uturn": 0.03}
TURN_ORDER = ("right", "through", "left", "uturn")  # exits met counter-clockwise after entering
WARMUP_S = 120.0
START_UTC = datetime(2022, 10, 21, 20, 0, 0, tzinfo=UTC)  # Friday 21 Oct 2022, 16:00 EDT
MAX_MINUTES = 120.0
MAX_SEED = 2**31 - 1


@dataclass(frozen=True)
class ProbeTrip:
    """One probe drive: enter at ``entry_leg`` in ``lane`` (0 outer/right, 1 inner/left), turn ``turn``."""

    name: str
    entry_leg: str
    turn: str
    lane: int
    depart_s: float  # after the warm-up

    @property
    def manoeuvre(self) -> str:
        return {"left": "270deg_inner_lane", "right": "90deg_outer_lane"}.get(self.turn, self.turn)


def probe_plan(duration_s: float) -> list[ProbeTrip]:
    """The paper's eight trips spread over the recording (1-4: 270 deg inner lane, 5-8: 90 deg outer)."""
    legs = ("S", "E", "N", "W")
    span = max(duration_s - 90.0, 8.0)
    trips = []
    for k in range(8):
        turn, lane = ("left", 1) if k < 4 else ("right", 0)
        trips.append(ProbeTrip(f"probe{k + 1}", legs[k % 4], turn, lane, 15.0 + k * span / 8))
    return trips


def check_ranges(seed: int, minutes: float) -> None:
    if not 0 <= seed <= MAX_SEED:
        raise ValueError(f"seed must be in 0..{MAX_SEED}, got {seed}")
    if not 0.5 <= minutes <= MAX_MINUTES:
        raise ValueError(f"minutes must be in 0.5..{MAX_MINUTES:g}, got {minutes}")


def ring_sequence(rm: RoadMap) -> list[str]:
    """Ring node ids counter-clockwise (as the ring edges chain)."""
    ring = {e.from_node: e for e in rm.edges.values() if e.role == "ring"}
    start = sorted(ring)[0]
    seq, n = [], start
    while True:
        seq.append(n)
        n = ring[n].to_node
        if n == start:
            return seq


def route_edges(rm: RoadMap, entry_leg: str, turn: str) -> list[str]:
    """Edge ids from ``entry_leg``'s entry through the ring to the exit that ``turn`` selects."""
    ring = {e.from_node: e for e in rm.edges.values() if e.role == "ring"}
    exits = {e.from_node: e for e in rm.edges.values() if e.role == "exit"}
    node = f"{entry_leg}_ring_in"
    want = TURN_ORDER.index(turn) + 1
    edges, seen = [f"{entry_leg}_in"], 0
    for _ in range(4 * len(ring)):
        e = ring[node]
        edges.append(e.id)
        node = e.to_node
        if node in exits:
            seen += 1
            if seen == want:
                edges.append(exits[node].id)
                return edges
    raise ValueError(f"no {turn} route from leg {entry_leg}")


@dataclass
class _Vehicle:
    vid: str
    cls: str
    depart_s: float
    route: list[str]
    lane: int
    size: tuple[float, float, float]
    colour: tuple[int, int, int]
    probe: ProbeTrip | None = None


def make_demand(rm: RoadMap, seed: int, total_s: float, probes: list[ProbeTrip]) -> list[_Vehicle]:
    """Poisson arrivals per leg, turn and class by share; sizes and colours sampled per vehicle."""
    rng = np.random.default_rng([seed, 1])
    vcls = [c for c in CLASSES if c.share > 0]
    p_cls = np.array([c.share for c in vcls])
    p_cls /= p_cls.sum()
    p_turn = np.array([TURN_SHARES[t] for t in TURN_ORDER])
    out: list[_Vehicle] = []
    for leg in sorted(ENTRY_VEH_PER_H):
        rate = ENTRY_VEH_PER_H[leg] / 3600.0
        t = float(rng.exponential(1 / rate))
        while t < total_s:
            cls = vcls[int(rng.choice(len(vcls), p=p_cls))]
            turn = TURN_ORDER[int(rng.choice(4, p=p_turn))]
            if cls.name in ("bicycle", "motorcycle", "semi", "bus") and turn == "uturn":
                turn = "through"
            lane = 0 if turn == "right" or cls.name == "bicycle" else 1 if turn in ("left", "uturn") else int(rng.integers(0, 2))
            out.append(_Vehicle("", cls.name, t, route_edges(rm, leg, turn), lane, sample_size(cls, rng), sample_colour(cls, rng)))
            t += float(rng.exponential(1 / rate))
    for p in probes:
        c = BY_NAME["probe"]
        out.append(_Vehicle(p.name, "probe", WARMUP_S + p.depart_s, route_edges(rm, p.entry_leg, p.turn), p.lane,
                            sample_size(c, rng), (20, 20, 24), p))  # fmt: skip
    out.sort(key=lambda v: (v.depart_s, v.vid))
    n = 0
    for v in out:
        if not v.vid:
            n += 1
            v.vid = f"{v.cls}_{n:05d}"
    return out


def routes_xml(vehicles: list[_Vehicle]) -> str:
    """SUMO route file: one vType per vehicle (its own sampled size), vehicles sorted by departure."""
    lines = ["<routes>"]
    for v in vehicles:
        c = BY_NAME[v.cls]
        length, width, height = v.size
        gap = 2.5 if c.category == "truck" else 2.0
        sigma = 0.3 if v.probe is None else 0.2
        lines.append(
            f'  <vType id="t_{v.vid}" vClass="{c.vclass}" length="{length:.2f}" width="{width:.2f}" height="{height:.2f}" '
            f'minGap="{gap}" maxSpeed="{c.max_speed_mps}" accel="{c.accel_mps2}" decel="{c.decel_mps2}" sigma="{sigma}" '
            f'lcKeepRight="0" lcSpeedGain="0.05" lcCooperative="0.3" lcStrategic="1.0" jmTimegapMinor="1.2" impatience="0.2" '
            f'color="{v.colour[0] / 255:.3f},{v.colour[1] / 255:.3f},{v.colour[2] / 255:.3f}"/>'
        )
    for v in vehicles:
        lines.append(f'  <vehicle id={quoteattr(v.vid)} type="t_{v.vid}" depart="{v.depart_s:.2f}" departLane="{v.lane}" '
                     f'departSpeed="max" departPos="base"><route edges="{" ".join(v.route)}"/></vehicle>')  # fmt: skip
    lines.append("</routes>")
    return "\n".join(lines) + "\n"


def _walkers(rm: RoadMap, seed: int, duration_s: float) -> list[tuple[str, np.ndarray, float, float, float, tuple, tuple]]:
    """Pedestrians on the crosswalk paths: (id, path, t0, speed, lateral offset, size, colour)."""
    rng = np.random.default_rng([seed, 2])
    rate = PEDESTRIANS_PER_HOUR / 3600.0 / max(len(rm.ped_paths), 1)
    c = BY_NAME["pedestrian"]
    out, n = [], 0
    for pid in sorted(rm.ped_paths):
        path = rm.ped_paths[pid]
        length = cumulative_length_m(path)[-1]
        t = -length / 1.2 + float(rng.exponential(1 / rate))
        while t < duration_s:
            n += 1
            p = path if rng.random() < 0.5 else path[::-1].copy()
            out.append((f"pedestrian_{n:05d}", p, t, float(np.clip(rng.normal(1.35, 0.18), 0.9, 1.8)),
                        float(rng.uniform(-0.6, 0.6)), sample_size(c, rng), sample_colour(c, rng)))  # fmt: skip
            t += float(rng.exponential(1 / rate))
    return out


class _Collector:
    """Samples and objects as they are recorded, in integer units."""

    def __init__(self) -> None:
        self.index: dict[str, int] = {}
        self.obj: list[tuple[str, int, tuple, tuple]] = []
        self.rows: list[tuple[int, int, int, int, int, int]] = []

    def add_object(self, oid: str, cls: str, size: tuple, colour: tuple) -> int:
        if oid not in self.index:
            self.index[oid] = len(self.obj)
            self.obj.append((oid, CLASS_NAMES.index(cls), size, colour))
        return self.index[oid]

    def add(self, frame: int, oi: int, x: float, y: float, heading_rad: float, speed: float) -> None:
        cdeg = int(round(math.degrees(heading_rad) * 100)) % 36000
        self.rows.append((frame, oi, int(round(x * 100)), int(round(y * 100)), cdeg, int(round(max(speed, 0) * 100))))

    def arrays(self) -> dict[str, np.ndarray]:
        rows = np.array(sorted(self.rows), dtype=np.int64).reshape(-1, 6)
        return {
            "obj_id": np.array([o[0] for o in self.obj], dtype="U32"),
            "obj_class": np.array([o[1] for o in self.obj], np.uint8),
            "obj_length_cm": np.array([round(o[2][0] * 100) for o in self.obj], np.uint16),
            "obj_width_cm": np.array([round(o[2][1] * 100) for o in self.obj], np.uint16),
            "obj_height_cm": np.array([round(o[2][2] * 100) for o in self.obj], np.uint16),
            "obj_colour_rgb": np.array([o[3] for o in self.obj], np.uint8).reshape(-1, 3),
            "s_frame": rows[:, 0].astype(np.uint32), "s_obj": rows[:, 1].astype(np.uint32),
            "s_x_cm": rows[:, 2].astype(np.int32), "s_y_cm": rows[:, 3].astype(np.int32),
            "s_heading_cdeg": rows[:, 4].astype(np.uint16), "s_speed_cms": np.clip(rows[:, 5], 0, 65535).astype(np.uint16),
        }  # fmt: skip


def _run_sumo(net: Path, routes: Path, seed: int, n_steps: int, vehicles: dict[str, _Vehicle]) -> tuple[dict, dict]:
    """Run SUMO for ``n_steps``; per vehicle the raw (step, front x, front y, speed) rows, and stats."""
    try:
        import libsumo  # type: ignore[import-not-found]
    except ImportError:
        from msight_sim.network import SumoUnavailable

        raise SumoUnavailable("libsumo is not installed: pip install 'msight-sim[sumo]'") from None
    from msight_sim.network import sumo_binary

    libsumo.start([str(sumo_binary("sumo")), "-n", str(net), "-r", str(routes), "--step-length", str(DT_S),
                   "--seed", str(seed), "--no-step-log", "true", "--no-warnings", "true", "--time-to-teleport", "-1",
                   "--collision.action", "warn", "--collision.check-junctions", "false",
                   "--default.speeddev", "0.1", "--lanechange.duration", "3"])  # fmt: skip
    stats = {"teleports": 0, "max_vehicles": 0}
    raw: dict[str, list[tuple[int, float, float, float]]] = {}
    try:
        for step in range(n_steps):
            libsumo.simulationStep()
            for vid in libsumo.simulation.getDepartedIDList():
                if vehicles[vid].probe is not None:
                    libsumo.vehicle.setLaneChangeMode(vid, 0)
            ids = libsumo.vehicle.getIDList()
            stats["max_vehicles"] = max(stats["max_vehicles"], len(ids))
            for vid in ids:
                fx, fy = libsumo.vehicle.getPosition(vid)
                raw.setdefault(vid, []).append((step, fx, fy, libsumo.vehicle.getSpeed(vid)))
            stats["teleports"] += libsumo.simulation.getStartingTeleportNumber()
        stats["waiting_to_depart"] = int(libsumo.simulation.getMinExpectedNumber() - len(libsumo.vehicle.getIDList()))
    finally:
        libsumo.close()
    return {k: np.array(v) for k, v in raw.items()}, stats


def body_from_front(front_xy: np.ndarray, length_m: float, smooth_taps: int = 5) -> tuple[np.ndarray, np.ndarray]:
    """Geometric centres and headings of a vehicle whose front bumper drove ``front_xy`` (10 Hz).

    Why not ``front - L/2 * heading(now)``: SUMO's heading jumps at junction corners and its
    positions jump a little between a lane and a junction's internal lane, which would make the
    centre jump by metres. Instead the front path is smoothed (moving average over ``smooth_taps``
    samples, at most a few centimetres of sag on the ring), the rear bumper follows the same path one
    body length behind (as a rigid body's rear does), and centre and heading come from that chord.
    """
    n = len(front_xy)
    k = min(smooth_taps, n if n % 2 else n - 1)
    if k >= 3:
        pad = k // 2
        padded = np.vstack([np.repeat(front_xy[:1], pad, 0), front_xy, np.repeat(front_xy[-1:], pad, 0)])
        kernel = np.ones(k) / k
        sm = np.column_stack([np.convolve(padded[:, i], kernel, mode="valid") for i in (0, 1)])
    else:
        sm = front_xy.astype(float).copy()
    s = cumulative_length_m(sm) if n > 1 else np.zeros(1)
    moved = np.nonzero(s > 0.05)[0]
    if moved.size:
        d0 = sm[moved[0]] - sm[0]
    else:
        d0 = np.array([1.0, 0.0])
    d0 = d0 / max(np.hypot(*d0), 1e-9)
    back = s - length_m
    rear = np.column_stack([np.interp(back, s, sm[:, 0]), np.interp(back, s, sm[:, 1])])
    before = back < 0  # the rear has not yet driven any recorded path: extend it straight back
    rear[before] = sm[0] + d0 * back[before, None]
    chord = sm - rear
    heading = np.arctan2(chord[:, 1], chord[:, 0])
    return (sm + rear) / 2.0, heading


def simulate(rm: RoadMap, seed: int, minutes: float, out: Path, net: Path | None = None) -> dict:
    """Build the network, run SUMO, add walkers, and write the recording to ``out`` (atomically)."""
    from msight_sim.network import build_network

    check_ranges(seed, minutes)
    n_frames = int(round(minutes * 60 / DT_S)) + 1
    duration_s = (n_frames - 1) * DT_S
    probes = probe_plan(duration_s)
    with tempfile.TemporaryDirectory(prefix="msight-traffic-") as tmp:
        t = Path(tmp)
        net_path = net or build_network(rm, t / "twin.net.xml")
        vehicles = make_demand(rm, seed, WARMUP_S + duration_s, probes)
        (t / "twin.rou.xml").write_text(routes_xml(vehicles), encoding="utf-8")
        by_id = {v.vid: v for v in vehicles}
        warm = int(round(WARMUP_S / DT_S))
        raw, stats = _run_sumo(net_path, t / "twin.rou.xml", seed, warm + n_frames, by_id)
    col = _Collector()
    for vid in sorted(raw, key=lambda i: (raw[i][0, 0], i)):
        rows, v = raw[vid], by_id[vid]
        centre, heading = body_from_front(rows[:, 1:3], v.size[0])
        keep = rows[:, 0] >= warm
        if not keep.any():
            continue
        oi = col.add_object(vid, v.cls, v.size, v.colour)
        # Speed from the recorded centre's motion, so positions and speeds agree exactly.
        speed = np.hypot(*np.gradient(centre, DT_S, axis=0).T) if len(centre) > 1 else rows[:, 3]
        for step, c, h, sp in zip(rows[keep, 0], centre[keep], heading[keep], speed[keep], strict=True):
            col.add(int(step) - warm, oi, float(c[0]), float(c[1]), float(h), float(sp))
    for wid, path, t0, speed, lat, size, colour in _walkers(rm, seed, duration_s):
        s_total = cumulative_length_m(path)[-1]
        k0 = max(0, int(math.ceil(t0 / DT_S)))
        k1 = min(n_frames - 1, int(math.floor((t0 + s_total / speed) / DT_S)))
        if k1 < k0:
            continue
        oi = col.add_object(wid, "pedestrian", size, colour)
        ks = np.arange(k0, k1 + 1)
        pos, hd = point_at(path, (ks * DT_S - t0) * speed)
        pos = pos + lat * np.column_stack([-np.sin(hd), np.cos(hd)])
        for k, p, h in zip(ks, pos, hd, strict=True):
            col.add(int(k), oi, float(p[0]), float(p[1]), float(h), speed)
    meta = {
        "seed": seed, "minutes": minutes, "n_frames": n_frames, "warmup_s": WARMUP_S,
        "start_utc": (START_UTC + timedelta(seconds=0)).strftime("%Y-%m-%dT%H:%M:%SZ"), "utc_offset_h": -4,
        "entry_veh_per_h": ENTRY_VEH_PER_H, "turn_shares": TURN_SHARES,
        "probes": [{"name": p.name, "entry_leg": p.entry_leg, "turn": p.turn, "lane": p.lane,
                    "manoeuvre": p.manoeuvre} for p in probes],
        "sumo": stats,
    }  # fmt: skip
    save_recording(out, col.arrays(), meta)
    log.info("recorded %d objects, %d samples -> %s", len(col.obj), len(col.rows), out)
    return meta
