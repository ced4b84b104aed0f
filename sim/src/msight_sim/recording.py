"""The compact traffic recording: every road user's geometric centre, heading, speed and size at 10 Hz.

Stored as one ``.npz`` (zip of numpy arrays, no pickles) with integer units so it compresses well and
is byte-for-byte repeatable: positions in centimetres, heading in centidegrees (counter-clockwise from
east, site ENU), speed in cm/s, sizes in centimetres. Per object: id, class index, size, colour.
Per sample (one row per object and frame, sorted by frame then object): frame, object, x, y,
heading, speed. ``load_recording`` validates everything and raises ``RecordingError`` with the reason.
"""

from __future__ import annotations

import io
import json
import math
import zipfile
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from msight_sim.classes import CLASS_NAMES

SCHEMA = "msight-twin-recording/1"
DT_S = 0.1

_OBJ = {"obj_id": "U", "obj_class": np.uint8, "obj_length_cm": np.uint16, "obj_width_cm": np.uint16,
        "obj_height_cm": np.uint16, "obj_colour_rgb": np.uint8}  # fmt: skip
_SAMPLE = {"s_frame": np.uint32, "s_obj": np.uint32, "s_x_cm": np.int32, "s_y_cm": np.int32,
           "s_heading_cdeg": np.uint16, "s_speed_cms": np.uint16}  # fmt: skip


class RecordingError(ValueError):
    """A recording that does not match its schema."""


@dataclass(frozen=True)
class State:
    """All road users at one instant (parallel arrays, site ENU metres, radians, m/s)."""

    t_s: float
    obj: np.ndarray  # (n,) object index
    ids: np.ndarray  # (n,) str
    cls: np.ndarray  # (n,) class index into CLASS_NAMES
    xy_m: np.ndarray  # (n, 2) geometric centre
    heading_rad: np.ndarray  # (n,)
    speed_mps: np.ndarray
    size_m: np.ndarray  # (n, 3) length, width, height
    colour_rgb: np.ndarray  # (n, 3) uint8

    def __len__(self) -> int:
        return len(self.obj)


class Recording:
    """A validated recording; ``state_at(t)`` interpolates linearly between the 10 Hz frames."""

    def __init__(self, arrays: dict[str, np.ndarray], meta: dict) -> None:
        self.meta = meta
        self.a = arrays
        self.n_frames = int(meta["n_frames"])
        self.frame_start = np.searchsorted(arrays["s_frame"], np.arange(self.n_frames + 1))

    @property
    def duration_s(self) -> float:
        return (self.n_frames - 1) * DT_S

    @property
    def start_utc(self) -> str:
        return str(self.meta["start_utc"])

    def frame(self, k: int) -> State:
        if not 0 <= k < self.n_frames:
            raise IndexError(f"frame {k} outside the recording (0..{self.n_frames - 1})")
        sl = slice(self.frame_start[k], self.frame_start[k + 1])
        return self._state(k * DT_S, sl, None)

    def _state(self, t: float, sl: slice, override: tuple[np.ndarray, np.ndarray] | None) -> State:
        a = self.a
        obj = a["s_obj"][sl].astype(np.int64)
        xy = np.column_stack([a["s_x_cm"][sl], a["s_y_cm"][sl]]) / 100.0
        hd = np.radians(a["s_heading_cdeg"][sl] / 100.0)
        if override is not None:
            xy, hd = override
        size = np.column_stack([a["obj_length_cm"][obj], a["obj_width_cm"][obj], a["obj_height_cm"][obj]]) / 100.0
        return State(t, obj, a["obj_id"][obj], a["obj_class"][obj].astype(np.int64), xy, hd,
                     a["s_speed_cms"][sl] / 100.0, size, a["obj_colour_rgb"][obj])  # fmt: skip

    def state_at(self, t_s: float) -> State:
        """Road users at ``t_s`` (seconds from the start); those present at both neighbouring frames."""
        if not 0.0 <= t_s <= self.duration_s + 1e-9:
            raise ValueError(f"t = {t_s:.3f} s outside the recording (0..{self.duration_s:.1f} s)")
        k = min(int(math.floor(t_s / DT_S + 1e-9)), self.n_frames - 1)
        f = t_s / DT_S - k
        if f < 1e-6 or k == self.n_frames - 1:
            return self.frame(k)
        s0 = slice(self.frame_start[k], self.frame_start[k + 1])
        s1 = slice(self.frame_start[k + 1], self.frame_start[k + 2])
        o0, o1 = self.a["s_obj"][s0], self.a["s_obj"][s1]
        common, i0, i1 = np.intersect1d(o0, o1, assume_unique=True, return_indices=True)
        idx0 = np.arange(s0.start, s0.stop)[i0]
        idx1 = np.arange(s1.start, s1.stop)[i1]
        a = self.a
        xy0 = np.column_stack([a["s_x_cm"][idx0], a["s_y_cm"][idx0]]) / 100.0
        xy1 = np.column_stack([a["s_x_cm"][idx1], a["s_y_cm"][idx1]]) / 100.0
        h0 = np.radians(a["s_heading_cdeg"][idx0] / 100.0)
        h1 = np.radians(a["s_heading_cdeg"][idx1] / 100.0)
        dh = (h1 - h0 + np.pi) % (2 * np.pi) - np.pi
        st = self._state(t_s, idx0, (xy0 + f * (xy1 - xy0), h0 + f * dh))
        return st

    def track(self, obj_id: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """One object's (t_s, xy_m, heading_rad, speed_mps) over the frames it is in."""
        hits = np.nonzero(self.a["obj_id"] == obj_id)[0]
        if hits.size == 0:
            raise KeyError(f"no object {obj_id!r} in the recording")
        rows = np.nonzero(self.a["s_obj"] == hits[0])[0]
        a = self.a
        return (a["s_frame"][rows] * DT_S, np.column_stack([a["s_x_cm"][rows], a["s_y_cm"][rows]]) / 100.0,
                np.radians(a["s_heading_cdeg"][rows] / 100.0), a["s_speed_cms"][rows] / 100.0)  # fmt: skip

    def class_counts(self) -> dict[str, int]:
        names = np.array(CLASS_NAMES)[self.a["obj_class"]]
        u, c = np.unique(names, return_counts=True)
        return {str(k): int(v) for k, v in zip(u, c, strict=True)}


def _zip_bytes(arrays: dict[str, np.ndarray], meta: dict) -> bytes:
    """A deterministic zip (fixed timestamps, sorted names) of .npy members + meta.json."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=9) as zf:
        info = zipfile.ZipInfo("meta.json", date_time=(2020, 1, 1, 0, 0, 0))
        info.compress_type = zipfile.ZIP_DEFLATED
        zf.writestr(info, json.dumps(meta, sort_keys=True, indent=1))
        for name in sorted(arrays):
            member = io.BytesIO()
            np.save(member, arrays[name], allow_pickle=False)
            info = zipfile.ZipInfo(f"{name}.npy", date_time=(2020, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            zf.writestr(info, member.getvalue())
    return buf.getvalue()


def save_recording(path: Path, arrays: dict[str, np.ndarray], meta: dict) -> None:
    """Validate, then write atomically (a temp file renamed into place: nothing half-written)."""
    meta = {**meta, "schema": SCHEMA, "dt_s": DT_S, "classes": list(CLASS_NAMES)}
    arrays = {k: np.ascontiguousarray(v) for k, v in arrays.items()}
    validate(arrays, meta, str(path))
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    try:
        tmp.write_bytes(_zip_bytes(arrays, meta))
        tmp.replace(path)
    finally:
        tmp.unlink(missing_ok=True)


def validate(a: dict[str, np.ndarray], meta: dict, where: str) -> None:
    """Raise RecordingError unless arrays and meta match the schema."""

    def bad(msg: str) -> RecordingError:
        return RecordingError(f"{where}: {msg}")

    if meta.get("schema") != SCHEMA:
        raise bad(f"schema is {meta.get('schema')!r}, expected {SCHEMA!r}")
    for key in ("n_frames", "start_utc", "seed"):
        if key not in meta:
            raise bad(f"meta lacks {key!r}")
    if abs(float(meta.get("dt_s", 0)) - DT_S) > 1e-9:
        raise bad(f"dt_s must be {DT_S}")
    if list(meta.get("classes", [])) != list(CLASS_NAMES):
        raise bad(f"class list {meta.get('classes')} differs from this version's {list(CLASS_NAMES)}")
    for name, dt in {**_OBJ, **_SAMPLE}.items():
        if name not in a:
            raise bad(f"array {name!r} is missing")
        arr = a[name]
        if dt == "U":
            if arr.dtype.kind != "U":
                raise bad(f"{name} must be strings, got {arr.dtype}")
        elif arr.dtype != np.dtype(dt):
            raise bad(f"{name} must be {np.dtype(dt)}, got {arr.dtype}")
    n_obj, n_s = len(a["obj_id"]), len(a["s_frame"])
    for name in _OBJ:
        if len(a[name]) != n_obj:
            raise bad(f"{name} has {len(a[name])} rows, obj_id has {n_obj}")
    if a["obj_colour_rgb"].shape != (n_obj, 3):
        raise bad(f"obj_colour_rgb must be ({n_obj}, 3), got {a['obj_colour_rgb'].shape}")
    for name in _SAMPLE:
        if a[name].shape != (n_s,):
            raise bad(f"{name} must have shape ({n_s},), got {a[name].shape}")
    if n_s and (a["s_obj"].max() >= n_obj or a["s_frame"].max() >= int(meta["n_frames"])):
        raise bad("samples refer to objects or frames that do not exist")
    if n_s and np.any(np.diff(a["s_frame"].astype(np.int64)) < 0):
        raise bad("samples are not sorted by frame")
    if n_obj and a["obj_class"].max() >= len(CLASS_NAMES):
        raise bad("an object has an unknown class index")
    if np.any(a["s_heading_cdeg"] >= 36000):
        raise bad("heading must be in [0, 36000) centidegrees")
    if len(np.unique(a["obj_id"])) != n_obj:
        raise bad("object ids are not unique")


def load_recording(path: Path) -> Recording:
    """Read and validate a recording; any problem is a RecordingError naming the file and the reason."""
    path = Path(path)
    try:
        with zipfile.ZipFile(path) as zf:
            names = set(zf.namelist())
            if "meta.json" not in names:
                raise RecordingError(f"{path}: no meta.json: not a twin recording")
            meta = json.loads(zf.read("meta.json"))
            if not isinstance(meta, dict):
                raise RecordingError(f"{path}: meta.json is not a JSON object: not a twin recording")
            arrays = {}
            for n in names - {"meta.json"}:
                arrays[n.removesuffix(".npy")] = np.load(io.BytesIO(zf.read(n)), allow_pickle=False)
    except FileNotFoundError:
        raise RecordingError(f"{path}: recording not found") from None
    except (zipfile.BadZipFile, zlib.error, EOFError, json.JSONDecodeError, ValueError, OSError) as exc:
        if isinstance(exc, RecordingError):
            raise
        raise RecordingError(f"{path}: unreadable recording: {exc}") from None
    validate(arrays, meta, str(path))
    return Recording(arrays, meta)
