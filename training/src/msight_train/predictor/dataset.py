"""Predictor training data: scenes cut from 10 Hz trajectories (numpy only, no torch).

A *scene* is one instant t of the traffic: for every road user present at t, its positions at
t - 2.0, ..., t - 0.4, t (6 past, 0.4 s apart) and at t + 0.4, ..., t + 2.0 (5 future), with a
mask for the future steps it is still recorded at. A road user seen for less than 2 s gets the
missing early positions extrapolated backwards along its first observed velocity, exactly as
the tracker does for a young track at run time, so the model meets the same inputs in training
and in service.

Sources: the twin's traffic recording (``sites/<site>/twin/*.npz``, schema
``msight-twin-recording/1``: positions in cm, heading in centidegrees CCW from east, 10 Hz), or
``synthetic.simulate`` when no recording exists yet.
"""

from __future__ import annotations

import io
import json
import zipfile
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
SOURCE_DT_S = 0.1
TWIN_SCHEMA = "msight-twin-recording/1"


@dataclass(frozen=True)
class Trajectories:
    """Road users over a 10 Hz clock: object k occupies frames ``first[k] .. first[k]+len-1``.

    ``xy_m`` / ``heading_deg`` are concatenated per object (``offset[k]`` is where object k
    starts); ``heading_deg`` is clockwise from north; ``class_id`` follows ``ObjectClass``.
    """

    first: NDArray[np.int64]
    offset: NDArray[np.int64]
    length: NDArray[np.int64]
    xy_m: FloatArray
    heading_deg: FloatArray
    class_id: NDArray[np.int64]
    n_frames: int
    names: NDArray[np.str_] | None = None  # per object, when the source has ids

    @classmethod
    def from_samples(cls, frame: NDArray, obj: NDArray, xy_m: FloatArray, heading_deg: FloatArray,
                     obj_class: NDArray, n_frames: int, obj_names: NDArray | None = None) -> Trajectories:  # fmt: skip
        """From one row per (frame, object). Objects must be seen in consecutive frames."""
        order = np.lexsort((frame, obj))
        frame, obj = np.asarray(frame, np.int64)[order], np.asarray(obj, np.int64)[order]
        xy_m, heading_deg = np.asarray(xy_m, float)[order], np.asarray(heading_deg, float)[order]
        objs, offset, length = np.unique(obj, return_index=True, return_counts=True)
        first = frame[offset]
        gaps = frame[offset + length - 1] - first + 1 != length
        if gaps.any():
            raise ValueError(f"{int(gaps.sum())} objects are not recorded in consecutive frames")
        names = None if obj_names is None else np.asarray(obj_names).astype(str)[objs]
        return cls(first, offset.astype(np.int64), length.astype(np.int64), xy_m, heading_deg,
                   np.asarray(obj_class, np.int64)[objs], int(n_frames), names)  # fmt: skip

    def objects_named(self, prefix: str) -> NDArray[np.int64]:
        """Objects whose id starts with ``prefix`` (e.g. the twin's probes: ``probe``)."""
        if self.names is None:
            return np.zeros(0, np.int64)
        return np.nonzero(np.char.startswith(self.names, prefix))[0]

    def present(self, frame: int) -> NDArray[np.int64]:
        """Objects recorded at ``frame``."""
        return np.nonzero((self.first <= frame) & (frame < self.first + self.length))[0]


def load_twin_recording(path: Path) -> Trajectories:
    """Read the twin's traffic recording (zip of .npy arrays + meta.json)."""
    path = Path(path)
    try:
        with zipfile.ZipFile(path) as zf:
            if "meta.json" not in zf.namelist():
                raise ValueError(f"{path}: no meta.json: not a twin recording")
            meta = json.loads(zf.read("meta.json"))
            if not isinstance(meta, dict):
                raise ValueError(f"{path}: meta.json is not a JSON object: not a twin recording")
            if meta.get("schema") != TWIN_SCHEMA:
                raise ValueError(f"{path}: schema {meta.get('schema')!r}, expected {TWIN_SCHEMA!r}")
            if abs(float(meta.get("dt_s", 0.0)) - SOURCE_DT_S) > 1e-9:
                raise ValueError(f"{path}: dt_s {meta.get('dt_s')} is not {SOURCE_DT_S}")
            a = {n.removesuffix(".npy"): np.load(io.BytesIO(zf.read(n)), allow_pickle=False)
                 for n in zf.namelist() if n.endswith(".npy")}  # fmt: skip
    except FileNotFoundError:
        raise ValueError(f"{path}: recording not found") from None
    except (zipfile.BadZipFile, zlib.error, EOFError, OSError) as exc:  # cut off, damaged, a folder
        raise ValueError(f"{path}: unreadable recording: {exc}") from None
    except ValueError as exc:  # bad JSON, a pickled array, the checks above
        raise ValueError(str(exc) if str(exc).startswith(f"{path}: ") else f"{path}: unreadable recording: {exc}") from None
    need = ("s_frame", "s_obj", "s_x_cm", "s_y_cm", "s_heading_cdeg", "obj_class")
    missing = [k for k in need if k not in a]
    if missing:
        raise ValueError(f"{path}: arrays missing: {missing}")
    xy = np.column_stack([a["s_x_cm"], a["s_y_cm"]]).astype(np.float64) / 100.0
    heading_ccw_east = a["s_heading_cdeg"].astype(np.float64) / 100.0
    heading_cw_north = (90.0 - heading_ccw_east) % 360.0
    obj_class = twin_class_to_object_class(a["obj_class"], list(meta.get("classes", [])))
    names = a.get("obj_id")
    return Trajectories.from_samples(a["s_frame"], a["s_obj"], xy, heading_cw_north, obj_class, int(meta["n_frames"]), names)


def twin_class_to_object_class(cls: NDArray, names: list[str]) -> NDArray[np.int64]:
    """The twin's class names -> ObjectClass index (0 car, 1 truck/bus/trailer, 2 VRU)."""
    table = []
    for name in names:
        low = name.lower()
        if any(w in low for w in ("truck", "bus", "trailer")):
            table.append(1)
        elif any(w in low for w in ("pedestrian", "cycl", "motor", "bike", "walk", "person")):
            table.append(2)
        else:
            table.append(0)
    if not table:
        return np.zeros(len(cls), np.int64)
    return np.asarray(table, np.int64)[np.asarray(cls, np.int64)]


@dataclass(frozen=True)
class Scenes:
    """Objects of all scenes, concatenated; scene s holds rows ``start[s] : start[s+1]``.

    ``past`` (M, n_past, 2), ``future`` (M, n_future, 2) m; ``future_valid`` (M, n_future);
    ``future_heading_deg`` (M, n_future) true heading (clockwise from north) for lat/lon errors;
    ``n_real_past`` (M,) how many past positions are recorded (the rest are extrapolated);
    ``class_id`` (M,); ``anchor_frame`` (S,) the 10 Hz frame of each scene's "now".
    """

    past: FloatArray
    future: FloatArray
    future_valid: NDArray[np.bool_]
    future_heading_deg: FloatArray
    n_real_past: NDArray[np.int64]
    class_id: NDArray[np.int64]
    start: NDArray[np.int64]
    anchor_frame: NDArray[np.int64]

    @property
    def n_scenes(self) -> int:
        return len(self.anchor_frame)

    def subset(self, scene_idx: NDArray[np.int64]) -> Scenes:
        rows = [np.arange(self.start[s], self.start[s + 1]) for s in scene_idx]
        sizes = np.array([len(r) for r in rows], dtype=np.int64)
        r = np.concatenate(rows) if rows else np.zeros(0, np.int64)
        start = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        return Scenes(self.past[r], self.future[r], self.future_valid[r], self.future_heading_deg[r],
                      self.n_real_past[r], self.class_id[r], start, self.anchor_frame[scene_idx])  # fmt: skip


def build_scenes(traj: Trajectories, *, step_frames: int = 4, n_past: int = 6, n_future: int = 5,
                 anchor_stride: int = 2, min_real_past: int = 2, max_objects: int = 96,
                 scene_radius_m: float = 90.0, context_only: NDArray | None = None) -> Scenes:  # fmt: skip
    """Cut scenes every ``anchor_stride`` frames (0.2 s: neighbouring scenes overlap, which is
    augmentation, so split train / held-out by time, never by scene).

    Objects in ``context_only`` (e.g. the probe vehicles, kept for the probe-trip evaluation)
    are in the scenes as context but never targets: their future is marked invalid.
    """
    context = set(np.asarray(context_only if context_only is not None else [], np.int64).tolist())
    past_l, fut_l, fval_l, fhd_l, nreal_l, cls_l, sizes, anchors = [], [], [], [], [], [], [], []
    back = step_frames * np.arange(n_past - 1, -1, -1)
    ahead = step_frames * np.arange(1, n_future + 1)
    for f in range(step_frames * (min_real_past - 1), traj.n_frames, anchor_stride):
        objs = traj.present(f)
        rows = []
        for k in objs:
            local = f - traj.first[k]
            real = local - back >= 0
            if real.sum() < min_real_past:
                continue
            base = traj.offset[k]
            xy_now = traj.xy_m[base + local]
            if np.hypot(*xy_now) > scene_radius_m:
                continue
            past = np.empty((n_past, 2))
            past[real] = traj.xy_m[base + (local - back)[real]]
            if not real.all():
                past = _extrapolate_back(past, real, step_frames * SOURCE_DT_S)
            fut_local = local + ahead
            valid = (fut_local < traj.length[k]) & (int(k) not in context)
            fut = np.zeros((n_future, 2))
            fut[valid] = traj.xy_m[base + fut_local[valid]]
            hd = np.zeros(n_future)
            hd[valid] = traj.heading_deg[base + fut_local[valid]]
            rows.append((past, fut, valid, hd, int(real.sum()), int(traj.class_id[k])))
        if not rows or not any(r[2].any() for r in rows):
            continue
        rows = rows[:max_objects]
        for past, fut, valid, hd, nreal, cid in rows:
            past_l.append(past), fut_l.append(fut), fval_l.append(valid), fhd_l.append(hd)
            nreal_l.append(nreal), cls_l.append(cid)
        sizes.append(len(rows))
        anchors.append(f)
    start = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    return Scenes(np.array(past_l).reshape(-1, n_past, 2), np.array(fut_l).reshape(-1, n_future, 2),
                  np.array(fval_l, dtype=bool).reshape(-1, n_future), np.array(fhd_l).reshape(-1, n_future),
                  np.array(nreal_l, np.int64), np.array(cls_l, np.int64), start, np.array(anchors, np.int64))  # fmt: skip


def _extrapolate_back(past: FloatArray, real: NDArray[np.bool_], dt_s: float) -> FloatArray:
    """Fill unrecorded early positions along the velocity of the first two recorded ones."""
    idx = np.nonzero(real)[0]
    first, second = idx[0], idx[1]
    vel = (past[second] - past[first]) / ((second - first) * dt_s)
    out = past.copy()
    for j in range(first):
        out[j] = past[first] - vel * (first - j) * dt_s
    return out


def time_cut(scenes: Scenes, held_out_fraction: float) -> float:
    """The anchor frame before which the first ``1 - held_out_fraction`` of the scenes lie."""
    if not 0.0 < held_out_fraction < 1.0:
        raise ValueError(f"held_out_fraction must be in (0, 1), got {held_out_fraction}")
    return float(np.quantile(scenes.anchor_frame, 1.0 - held_out_fraction))


def split_at(scenes: Scenes, cut_frame: float, gap_frames: int = 60) -> tuple[Scenes, Scenes]:
    """Scenes before ``cut_frame - gap_frames`` and scenes from ``cut_frame`` on.

    The ``gap_frames`` (6 s) between are dropped so no 4 s window spans both sides.
    """
    before = np.nonzero(scenes.anchor_frame < cut_frame - gap_frames)[0]
    after = np.nonzero(scenes.anchor_frame >= cut_frame)[0]
    return scenes.subset(before), scenes.subset(after)


def split_by_time(scenes: Scenes, held_out_fraction: float = 0.2, gap_frames: int = 60) -> tuple[Scenes, Scenes]:
    """Train on the first part of the recording, hold out the last ``held_out_fraction``."""
    return split_at(scenes, time_cut(scenes, held_out_fraction), gap_frames)


@dataclass(frozen=True)
class DetectionNoise:
    """How simulated ground detections differ from the truth (see ``tracked_scenes``)."""

    sigma_lat_m: float = 0.5
    sigma_lon_m: float = 0.7
    p_drop: float = 0.1
    false_per_frame: float = 1.0
    range_m: float = 90.0


def simulated_detections(traj: Trajectories, frame: int, rng: np.random.Generator, noise: DetectionNoise):
    """Ground detections of every road user at ``frame``: truth + error along / across its heading,
    random misses and false alarms. Returns (GroundDetections, xy of the truth of each object)."""
    from msight_edge_perception.tracking import GroundDetections

    objs = traj.present(frame)
    idx = traj.offset[objs] + frame - traj.first[objs]
    xy, hd = traj.xy_m[idx], np.radians(traj.heading_deg[idx])
    keep = (np.linalg.norm(xy, axis=1) <= noise.range_m) & (rng.random(len(xy)) > noise.p_drop)
    xyk, hdk, cls = xy[keep], hd[keep], traj.class_id[objs][keep]
    fwd = np.column_stack([np.sin(hdk), np.cos(hdk)])
    right = np.column_stack([fwd[:, 1], -fwd[:, 0]])
    noisy = xyk + fwd * rng.normal(0, noise.sigma_lon_m, (len(xyk), 1)) + right * rng.normal(0, noise.sigma_lat_m, (len(xyk), 1))
    n_false = rng.poisson(noise.false_per_frame)
    fake = rng.uniform(-0.7, 0.7, (n_false, 2)) * noise.range_m
    dets = GroundDetections.from_arrays(np.vstack([noisy, fake]), class_id=np.concatenate([cls, np.zeros(n_false, int)]),
                                        score=0.9)  # fmt: skip
    return dets, objs, xy


def tracked_scenes(traj: Trajectories, *, seeds: tuple[int, ...] = (0,), phases: tuple[int, ...] = (0, 1, 2, 3),
                   noise: DetectionNoise | None = None, step_frames: int = 4, n_past: int = 6, n_future: int = 5,
                   match_m: float = 2.5, context_only: NDArray | None = None) -> Scenes:  # fmt: skip
    """Scenes whose histories are what the tracker makes of noisy detections (the run-time input).

    The recording is replayed at 2.5 Hz (starting at each of ``phases`` of the 10 Hz clock, with
    each seed's detection noise) through a Kalman-association ``Tracker``; at every frame each
    target's last 6 positions come from ``Tracker.past_positions`` and, when the target is
    within ``match_m`` of a road user (Hungarian on distance), its future is that road user's
    recorded future. Unmatched targets (false tracks) and targets on ``context_only`` road
    users stay in the scene as context only.
    """
    context = set(np.asarray(context_only if context_only is not None else [], np.int64).tolist())
    from scipy.optimize import linear_sum_assignment

    from msight_edge_perception.tracking import Tracker, TrackerConfig

    noise = noise or DetectionNoise()
    ahead = step_frames * np.arange(1, n_future + 1)
    cols: dict[str, list] = {k: [] for k in ("past", "future", "valid", "hd", "nreal", "cls")}
    sizes, anchors = [], []
    for seed in seeds:
        for phase in phases:
            rng = np.random.default_rng(1000 * seed + phase)
            tracker = Tracker(TrackerConfig(association="kalman"))
            for frame in range(phase, traj.n_frames, step_frames):
                dets, objs, truth_xy = simulated_detections(traj, frame, rng, noise)
                tracker.update(dets, frame * 100_000_000 + 1)
                if tracker.n_targets == 0:
                    continue
                past = tracker.past_positions(tracker.t_s, n_past, step_frames * SOURCE_DT_S)
                n = len(past)
                future, valid, hd = np.zeros((n, n_future, 2)), np.zeros((n, n_future), bool), np.zeros((n, n_future))
                cls = np.zeros(n, np.int64)
                if len(objs):
                    dist = np.linalg.norm(tracker.target_xy()[:, None, :] - truth_xy[None, :, :], axis=-1)
                    rows, cands = linear_sum_assignment(np.where(dist < match_m, dist, 1e6))
                    ok = dist[rows, cands] < match_m
                    for r, c in zip(rows[ok], cands[ok], strict=True):
                        k = objs[c]
                        if int(k) in context:
                            continue
                        local = frame - traj.first[k] + ahead
                        v = local < traj.length[k]
                        future[r, v] = traj.xy_m[traj.offset[k] + local[v]]
                        hd[r, v] = traj.heading_deg[traj.offset[k] + local[v]]
                        valid[r] = v
                        cls[r] = traj.class_id[k]
                if not valid.any():
                    continue
                nreal = np.minimum(tracker.n_positions(), n_past)
                for key, val in (("past", past), ("future", future), ("valid", valid), ("hd", hd), ("nreal", nreal), ("cls", cls)):
                    cols[key].append(val)
                sizes.append(n)
                anchors.append(frame)
    start = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    cat = {k: np.concatenate(v) for k, v in cols.items()}
    return Scenes(cat["past"], cat["future"], cat["valid"], cat["hd"], cat["nreal"].astype(np.int64), cat["cls"],
                  start, np.array(anchors, np.int64))  # fmt: skip
