"""SDSM objects as columns: a list's objects quantised and bit-packed (or unpacked) with numpy.

Why: phase 2 (issue #7) is encode -> loopback -> decode, and on the per-object path (a dict per
object, then ``fastuper``) 50 objects cost ~0.7 ms to encode and ~0.85 ms to decode on a warm
core, 2-2.5x that on the cold vCPU of a 10 Hz loop. MSight sends three object shapes: a vehicle
with its size, a vehicle without, and a VRU (no optional data). Within one shape every field
sits at the same bit offset with the same width, so the objects of a message are a matrix of
integers, and packing or unpacking it is a handful of array operations whatever the count.

Both directions are exact copies of the per-object path: ``sdsm.SdsmEncoder`` produces the same
octets and ``decode_objects`` the same ``V2XObject`` values as ``decode_sdsm`` on the dict (the
tests compare them on random lists). Field widths and ranges come from the ASN.1 module through
``fastuper.schema()``. Anything outside these shapes, a non-finite value, or a field out of its
range raises ``fastuper.Unsupported``, and the caller takes the per-object path, which also
produces every error message.

``MSIGHT_SDSM_COLUMNS=0`` in the environment turns the path off (the per-object path is then
used everywhere): a safety valve, and how ``bench/bench_phase2.py`` compares the two.
"""

from __future__ import annotations

import functools
import itertools
import operator
import os
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from msight_rsu_bridge import fastuper
from msight_rsu_bridge.objects import V2XObject, object_class_from_vehicle_class
from msight_rsu_bridge.quantize import (
    CHI2_2DOF_95_SCALE,
    HEADING_STEP_DEG,
    HEADING_UNAVAILABLE,
    OBJECT_DISTANCE_MAX,
    POS_STEP_M,
    POSITION_CONFIDENCE_M,
    SPEED_MAX,
    SPEED_STEP_MPS,
    SPEED_UNAVAILABLE,
    ClampCounter,
    ddatetime_to_ns,
    position_confidence,
    units_to_latlon,
)
from msight_shared.contracts import DetectedObject, ObjectClass
from msight_shared.geodesy import EnuFrame

ENABLED = os.environ.get("MSIGHT_SDSM_COLUMNS", "1") != "0"
VEHICLE, VRU_SHAPE, VEHICLE_NO_SIZE = 0, 1, 2  # the shapes, as rows of ``_Layout.keep``
_VEHICLE_CLASS_CAR, _VEHICLE_CLASS_TRUCK = 10, 25  # as objects.py (BasicVehicleClass)
_SIZE_PRESENT, _CLASS_PRESENT, _CONF_PRESENT = 0x10, 0x02, 0x01  # DetectedVehicleData presence bits
_PRESENCE = {VEHICLE: _SIZE_PRESENT | _CLASS_PRESENT | _CONF_PRESENT, VEHICLE_NO_SIZE: _CLASS_PRESENT | _CONF_PRESENT}

# The value columns, in this order in the (n, KEYS + 1) matrix both directions work on; the last
# column is all zeros and feeds the constant fields (whose ``lo`` is minus the constant).
KEYS = ("optPresent", "objType", "objTypeCfd", "objectID", "measurementTime", "timeConfidence", "offsetX",
        "offsetY", "posConfidence", "elevationConfidence", "speed", "speedConfidence", "heading", "headingConf",
        "vehPresence", "width", "length", "vehicleClass", "classConf")  # fmt: skip
C = {key: i for i, key in enumerate(KEYS)}
_ZERO = len(KEYS)


@dataclass(frozen=True)
class _Column:
    """One field of the layout: a value column (``key``) or a constant (``key`` None)."""

    key: str | None
    bits: int
    lo: int = 0  # INTEGER lower bound, subtracted before packing
    hi: int = 0  # upper bound (enumerations: the last root index)
    const: int = 0


class _Layout:
    """Every field an MSight object can have, in wire order (a vehicle with its size), and per
    shape a mask of the bits it keeps: a VRU stops after the common part, a vehicle without a
    size skips width and length. One pack (or one gather) then serves a list of mixed shapes."""

    def __init__(self) -> None:
        s = fastuper.schema()
        self.enum_index = {name: s.enum[name][0] for name in s.enum}
        self.enum_names = {name: s.enum[name][1] for name in s.enum}

        def num(key: str, type_name: str) -> _Column:
            lo, hi, bits = s.int[type_name]
            return _Column(key, bits, lo, hi)

        def enum(key: str, type_name: str) -> _Column:
            _, names, bits, extensible = s.enum[type_name]
            return _Column(key, bits + (1 if extensible else 0), 0, len(names) - 1)  # extension bit 0 on top

        def const(value: int, bits: int) -> _Column:
            return _Column(None, bits, const=value)

        common = (
            _Column("optPresent", 1, 0, 1),  # detObjOptData present (vehicles)
            const(0, 1),  # DetectedObjectCommonData extension bit
            const(0, 7),  # none of its optional members (speedZ ... accCfdYaw)
            enum("objType", "ObjectType"),
            num("objTypeCfd", "ClassificationConfidence"),
            num("objectID", "ObjectID"),
            num("measurementTime", "MeasurementTimeOffset"),
            enum("timeConfidence", "TimeConfidence"),
            const(0, 1),  # no offsetZ
            num("offsetX", "ObjectDistance"),
            num("offsetY", "ObjectDistance"),
            enum("posConfidence", "PositionConfidence"),
            enum("elevationConfidence", "ElevationConfidence"),
            num("speed", "Speed"),
            enum("speedConfidence", "SpeedConfidence"),
            num("heading", "Heading"),
            enum("headingConf", "HeadingConfidence"),
        )
        tail = (
            const(0, 2),  # CHOICE detVeh
            const(0, 1),  # DetectedVehicleData extension bit
            _Column("vehPresence", 10, 0, 1023),
        )
        size = (num("width", "VehicleWidth"), num("length", "VehicleLength"))
        classes = (num("vehicleClass", "BasicVehicleClass"), num("classConf", "ClassificationConfidence"))
        columns = (*common, *tail, *size, *classes)
        widths = np.array([c.bits for c in columns])
        self.n_bits_all = int(widths.sum())
        col_of_bit = np.repeat(np.arange(len(columns)), widths)
        self.shift_of_bit = np.concatenate([np.arange(w - 1, -1, -1) for w in widths]).astype(np.int64)
        lo = np.array([-c.const if c.key is None else c.lo for c in columns], dtype=np.int64)
        self.source_of_bit = np.array([_ZERO if c.key is None else C[c.key] for c in columns])[col_of_bit]
        self.lo_of_bit = lo[col_of_bit]
        self.col_start = np.concatenate([[0], np.cumsum(widths)[:-1]])
        self.weight = np.left_shift(np.int64(1), self.shift_of_bit)
        self.lo = lo
        self.floor = np.array([0 if c.key is None else c.lo for c in columns], dtype=np.int64)
        self.hi = np.array([0 if c.key is None else c.hi for c in columns], dtype=np.int64)
        self.column_of_key = {c.key: i for i, c in enumerate(columns) if c.key is not None}

        common_bits = sum(c.bits for c in common)
        size_at = common_bits + sum(c.bits for c in tail)
        size_bits = sum(c.bits for c in size)
        keep = np.ones((3, self.n_bits_all), dtype=bool)
        keep[VRU_SHAPE, common_bits:] = False
        keep[VEHICLE_NO_SIZE, size_at : size_at + size_bits] = False
        self.keep = keep
        self.n_bits = keep.sum(axis=1).astype(np.int64)
        # Decoding: where each layout bit lies from the object's start, and which are absent.
        self.bit_offset = np.cumsum(keep, axis=1) - 1
        self.absent = ~keep
        self.tail_at = common_bits  # CHOICE, extension bit and presence: 13 bits
        self.vehicle_tails = {_PRESENCE[VEHICLE]: VEHICLE, _PRESENCE[VEHICLE_NO_SIZE]: VEHICLE_NO_SIZE}

        bounds = dict(POSITION_CONFIDENCE_M)
        self.pos_conf_m = [bounds.get(name) for name in self.enum_names["PositionConfidence"]]  # None: unavailable
        self.pos_conf_bounds = np.array([b for _, b in POSITION_CONFIDENCE_M])  # finest first
        self.pos_conf_by_rank = np.array(
            [self.enum_index["PositionConfidence"][n] for n, _ in POSITION_CONFIDENCE_M]
            + [self.enum_index["PositionConfidence"]["unavailable"]]
        )
        object_types = self.enum_names["ObjectType"]
        self.object_type_vehicle = object_types.index("vehicle")
        self.object_type_vru = object_types.index("vru")
        self.class_by_vehicle_class = [object_class_from_vehicle_class(v) for v in range(256)]
        self.unavailable = {key: self.enum_index[key]["unavailable"] for key in
                            ("ElevationConfidence", "SpeedConfidence", "HeadingConfidence")}  # fmt: skip

    def pack(self, matrix: np.ndarray, shape_of: np.ndarray) -> np.ndarray:
        """(n, KEYS + 1) values and each object's shape -> the objects' bits, one after the other."""
        bits = ((matrix[:, self.source_of_bit] - self.lo_of_bit) >> self.shift_of_bit) & 1
        return bits.astype(np.uint8)[self.keep[shape_of]]

    def unpack(self, bits: np.ndarray, starts: np.ndarray, shape_of: np.ndarray) -> np.ndarray:
        """The message's bits, each object's first bit and shape -> (n, fields) values.

        Absent fields read 0 (then +lo). ``Unsupported`` when a field is out of its range or a
        constant is not what MSight writes."""
        index = np.where(self.absent[shape_of], len(bits) - 1, starts[:, None] + self.bit_offset[shape_of])
        values = np.add.reduceat(bits[index] * self.weight, self.col_start, axis=1) + self.lo
        if np.any((values > self.hi) | (values < self.floor)):
            raise fastuper.Unsupported("field out of range, or not one of MSight's object shapes")
        return values


@functools.cache
def layout() -> _Layout:
    return _Layout()


# --- encoding ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class PackedObjects:
    """The bits of a list's objects, one after the other; ``starts[i]:starts[i+1]`` is object i."""

    bits: np.ndarray  # (total,) uint8, one bit per element
    starts: np.ndarray  # (n + 1,) int64

    def span(self, first: int, stop: int) -> tuple[int, int]:
        """Objects ``first:stop`` as (an int of their bits, their bit count)."""
        chunk = self.bits[self.starts[first] : self.starts[stop]]
        n = len(chunk)
        pad = (-n) % 8
        return int.from_bytes(np.packbits(chunk).tobytes(), "big") >> pad, n


def _position_confidence(cov: np.ndarray, clamps: ClampCounter) -> np.ndarray:
    """``quantize.position_confidence`` on an (n, 3) array -> PositionConfidence enum indices."""
    lay = layout()
    var_e, cov_en, var_n = cov[:, 0], cov[:, 1], cov[:, 2]
    major = np.sqrt(np.maximum(0.5 * (var_e + var_n) + np.hypot(0.5 * (var_e - var_n), cov_en), 0.0))
    radius = CHI2_2DOF_95_SCALE * major
    index = lay.pos_conf_by_rank[np.searchsorted(lay.pos_conf_bounds, radius, side="left")]  # first bound >= r
    # np.hypot and math.hypot may differ in the last bit: decide the values at a bound the scalar way.
    near = np.flatnonzero(np.min(np.abs(radius[:, None] - lay.pos_conf_bounds), axis=1) <= 1e-9 * (1.0 + radius))
    if near.size:
        scratch = ClampCounter()
        for i in near.tolist():
            index[i] = lay.enum_index["PositionConfidence"][position_confidence(tuple(cov[i]), scratch)]
    hits = int(np.count_nonzero(index == lay.enum_index["PositionConfidence"]["unavailable"]))
    if hits:
        clamps.hit("posConfidence", hits)
    return index


_GATHER = operator.attrgetter("object_class", "class_confidence", "x_m", "y_m", "speed_mps", "heading_deg",
                              "length_m", "width_m", "track_id", "cov_enu_m2")  # fmt: skip
# The clamped fields (``quantize.clamp_int`` in the per-object path): name, lo, hi, matrix column.
# A size saturates at 1 cm: VehicleWidth / VehicleLength 0 is "unavailable".
_CLAMPED = (("objTypeCfd", 0, 100), ("offsetX", -OBJECT_DISTANCE_MAX, OBJECT_DISTANCE_MAX),
            ("offsetY", -OBJECT_DISTANCE_MAX, OBJECT_DISTANCE_MAX), ("speed", 0, SPEED_MAX),
            ("width", 1, 1023), ("length", 1, 4095))  # fmt: skip
_CLAMP_LO = np.array([[lo] for _, lo, _ in _CLAMPED], dtype=np.float64)
_CLAMP_HI = np.array([[hi] for _, _, hi in _CLAMPED], dtype=np.float64)
_CLAMP_COLS = [C[name] for name, _, _ in _CLAMPED]


def _none_mask(values: Sequence[float | None]) -> np.ndarray | None:
    return None if None not in values else np.array([v is None for v in values])


def _zero_for_none(values: Sequence[float | None]) -> Sequence[float]:
    return values if None not in values else [0.0 if v is None else v for v in values]  # type: ignore[return-value]


def pack_objects(
    objects: Sequence[DetectedObject], measurement_time_ms: int, time_confidence: str, clamps: ClampCounter
) -> PackedObjects:
    """The DetectedObjectData of ``sdsm.SdsmEncoder._object`` for every object, as bits.

    Counts the same clamps as the per-object path. ``Unsupported`` (nothing counted) when a value
    is too large for exact integer arithmetic.
    """
    if not ENABLED:
        raise fastuper.Unsupported("columnar path turned off (MSIGHT_SDSM_COLUMNS=0)")
    lay = layout()
    n = len(objects)
    if n == 0:
        raise fastuper.Unsupported("no objects")
    time_confidence_index = lay.enum_index["TimeConfidence"].get(time_confidence)
    if time_confidence_index is None:  # before any clamp is counted: the per-object path reports it
        raise fastuper.Unsupported(f"timeConfidence {time_confidence!r}")
    cls, cfd, x, y, speed, heading, length, width, track, cov = zip(*map(_GATHER, objects), strict=True)
    vru = np.array([c is ObjectClass.MOTORCYCLIST_CYCLIST_PEDESTRIAN for c in cls])
    truck = np.array([c is ObjectClass.TRUCK_BUS_TRAILER for c in cls])
    speed_none, heading_none = _none_mask(speed), _none_mask(heading)
    length_none, width_none = _none_mask(length), _none_mask(width)
    raw = np.array([cfd, x, y, *map(_zero_for_none, (speed, width, length, heading))], dtype=np.float64)
    # The same IEEE operations as the per-object path: confidence * 100.0, x / 0.1, ...
    scaled = np.empty((6, n))
    np.multiply(raw[0], 100.0, out=scaled[0])
    np.divide(raw[1:3], POS_STEP_M, out=scaled[1:3])
    np.divide(raw[3], SPEED_STEP_MPS, out=scaled[3])
    np.multiply(raw[4:6], 100.0, out=scaled[4:6])
    if not np.all(np.abs(scaled[1:3]) < 2.0**52):  # only x and y are unbounded in the contract
        raise fastuper.Unsupported("a value too large for the columnar path")
    has_size = np.ones(n, dtype=bool)
    for missing in (length_none, width_none):
        if missing is not None:
            has_size &= ~missing
    sized = has_size & ~vru
    # Clamps are counted, as in the per-object path, only for the objects that carry the field.
    carried = np.ones((6, n), dtype=bool)
    if speed_none is not None:
        carried[3] = ~speed_none
    carried[4] = carried[5] = sized
    q = np.rint(scaled)
    out = ((q < _CLAMP_LO) | (q > _CLAMP_HI)) & carried
    if out.any():
        for (name, _, _), hits in zip(_CLAMPED, np.count_nonzero(out, axis=1).tolist(), strict=True):
            if hits:
                clamps.hit(name, hits)
        np.clip(q, _CLAMP_LO, _CLAMP_HI, out=q)

    matrix = np.zeros((n, len(KEYS) + 1), dtype=np.int64)
    matrix[:, _CLAMP_COLS] = q.T
    if speed_none is not None:
        matrix[speed_none, C["speed"]] = SPEED_UNAVAILABLE
    heading_units = np.mod(np.rint(raw[6] / HEADING_STEP_DEG).astype(np.int64), 28800)  # angles wrap
    if heading_none is not None:
        heading_units[heading_none] = HEADING_UNAVAILABLE
    matrix[:, C["heading"]] = heading_units
    matrix[:, C["optPresent"]] = ~vru
    matrix[:, C["objType"]] = np.where(vru, lay.object_type_vru, lay.object_type_vehicle)
    matrix[:, C["objectID"]] = np.array(track, dtype=np.int64) & 0xFFFF
    matrix[:, C["measurementTime"]] = measurement_time_ms
    matrix[:, C["timeConfidence"]] = time_confidence_index
    matrix[:, C["posConfidence"]] = _position_confidence(np.array(cov, dtype=np.float64).reshape(n, 3), clamps)
    matrix[:, C["elevationConfidence"]] = lay.unavailable["ElevationConfidence"]
    matrix[:, C["speedConfidence"]] = lay.unavailable["SpeedConfidence"]
    matrix[:, C["headingConf"]] = lay.unavailable["HeadingConfidence"]
    matrix[:, C["vehPresence"]] = np.where(has_size, _PRESENCE[VEHICLE], _PRESENCE[VEHICLE_NO_SIZE])
    matrix[:, C["vehicleClass"]] = np.where(truck, _VEHICLE_CLASS_TRUCK, _VEHICLE_CLASS_CAR)
    matrix[:, C["classConf"]] = matrix[:, C["objTypeCfd"]]

    shape_of = np.where(vru, VRU_SHAPE, np.where(has_size, VEHICLE, VEHICLE_NO_SIZE))
    starts = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(lay.n_bits[shape_of], out=starts[1:])
    return PackedObjects(lay.pack(matrix, shape_of), starts)


# --- decoding ---------------------------------------------------------------------------------
def decode_objects(inner: bytes, frame: EnuFrame | None = None) -> list[V2XObject]:
    """The UPER octets of an SDSM (inside its MessageFrame) -> ``sdsm.decode_sdsm``'s objects.

    ``Unsupported`` for anything but MSight's object shapes or an invalid field: decode the dict.
    """
    if not ENABLED:
        raise fastuper.Unsupported("columnar path turned off (MSIGHT_SDSM_COLUMNS=0)")
    lay = layout()
    reader = fastuper.Reader(inner)
    header, n = fastuper.get_sdsm_header(reader)
    # Walk the objects: an object's shape follows from its first bit and, for a vehicle, the 13
    # bits after the common part; with the shape comes the position of the next object.
    shape_ids = [VRU_SHAPE] * n
    starts = [0] * n
    pos, total = reader.pos, reader.total
    n_bits = lay.n_bits.tolist()
    vru_bits, tails, tail_at = n_bits[VRU_SHAPE], lay.vehicle_tails, lay.tail_at
    data = inner + b"\0\0\0"  # lets the 13-bit read take 3 octets at the very end
    for i in range(n):
        if pos >= total:
            raise fastuper.Unsupported("out of data")
        starts[i] = pos
        if (data[pos >> 3] >> (7 - (pos & 7))) & 1:
            at = pos + tail_at
            word = int.from_bytes(data[at >> 3 : (at >> 3) + 3], "big")
            shape_id = tails.get((word >> (11 - (at & 7))) & 0x1FFF)  # CHOICE, extension bit, presence
            if shape_id is None:
                raise fastuper.Unsupported("detObjOptData other than MSight's detVeh")
            shape_ids[i] = shape_id
            pos += n_bits[shape_id]
        else:
            pos += vru_bits
    if pos > total:
        raise fastuper.Unsupported("out of data")
    bits = np.unpackbits(np.frombuffer(inner + b"\0", dtype=np.uint8))  # the last octet: a zero for absent fields
    shape_of = np.array(shape_ids, dtype=np.int64)
    values = lay.unpack(bits, np.array(starts, dtype=np.int64), shape_of)
    return _to_objects(header, values, shape_of, frame)


@functools.lru_cache(maxsize=16)
def _frame_at(lat_deg: float, lon_deg: float) -> EnuFrame:
    return EnuFrame(lat_deg, lon_deg, 0.0)


def _to_objects(
    header: dict[str, Any], values: np.ndarray, shape: np.ndarray, frame: EnuFrame | None
) -> list[V2XObject]:
    """As ``sdsm._object`` for each object, from the decoded columns."""
    lay = layout()
    ref_lat, ref_lon = units_to_latlon(header["refPos"]["lat"], header["refPos"]["long"])
    if ref_lat is None or ref_lon is None:
        raise fastuper.Unsupported("refPos unavailable")  # the dict path raises the codec error
    ref = _frame_at(ref_lat, ref_lon)
    stamp_ns = ddatetime_to_ns(header["sDSMTimeStamp"])
    n = len(shape)
    col = lay.column_of_key
    f = {key: values[:, col[key]] for key in ("objType", "objTypeCfd", "objectID", "measurementTime", "offsetX",
         "offsetY", "posConfidence", "speed", "heading", "width", "length", "vehicleClass")}  # fmt: skip
    offsets = np.stack([f["offsetX"] * POS_STEP_M, f["offsetY"] * POS_STEP_M], axis=-1)
    lats, lons, _ = ref.to_wgs84(offsets)
    xy = frame.to_enu(lats, lons)[..., :2] if frame is not None and frame != ref else offsets

    def floats_or_none(floats: np.ndarray, missing: np.ndarray) -> list[float | None]:
        out: list[float | None] = floats.tolist()
        if missing.any():
            for i in np.flatnonzero(missing).tolist():
                out[i] = None
        return out

    speed = floats_or_none(f["speed"] * SPEED_STEP_MPS, f["speed"] == SPEED_UNAVAILABLE)
    heading = floats_or_none(f["heading"] * HEADING_STEP_DEG, f["heading"] >= HEADING_UNAVAILABLE)
    sized = (shape == VEHICLE) & (f["width"] > 0) & (f["length"] > 0)
    length = floats_or_none(f["length"] / 100.0, ~sized)
    width = floats_or_none(f["width"] / 100.0, ~sized)
    cfd = floats_or_none(f["objTypeCfd"] / 100.0, f["objTypeCfd"] > 100)
    by_vehicle_class = lay.class_by_vehicle_class
    no_opt_vehicle = object_class_from_vehicle_class(None)
    vehicle, vru = lay.object_type_vehicle, lay.object_type_vru
    classes = [
        (no_opt_vehicle if s == VRU_SHAPE else by_vehicle_class[vc]) if t == vehicle
        else ObjectClass.MOTORCYCLIST_CYCLIST_PEDESTRIAN if t == vru else None
        for t, vc, s in zip(f["objType"].tolist(), f["vehicleClass"].tolist(), shape.tolist(), strict=True)
    ]  # fmt: skip
    times: list[int | None]
    if stamp_ns is None:
        times = [None] * n
    else:
        times = [stamp_ns + mt * 1_000_000 for mt in f["measurementTime"].tolist()]
    pos_conf = [lay.pos_conf_m[i] for i in f["posConfidence"].tolist()]
    none = itertools.repeat(None, n)
    return list(map(
        V2XObject, itertools.repeat("sdsm", n), classes, lats.tolist(), lons.tolist(), xy[:, 0].tolist(),
        xy[:, 1].tolist(), speed, heading, length, width, cfd, f["objectID"].tolist(), none, times, pos_conf,
        itertools.repeat(None, n), itertools.repeat(None, n), itertools.repeat(None, n),
        itertools.repeat(header["msgCnt"], n),
    ))  # fmt: skip
