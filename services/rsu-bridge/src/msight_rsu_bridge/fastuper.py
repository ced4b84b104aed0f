"""A specialised UPER fast path for the messages MSight sends: bit-exact with asn1tools, 3-5x faster.

Why it exists: asn1tools is compiled once and reused (``codec.get_spec``), yet a 30-object SDSM
still costs ~0.55 ms to encode and ~0.65 ms to decode on one core, because its generic encoder
visits every member of every type through several Python calls (~1100 visits per message). This
module writes the same bits with straight-line code for the shapes of the project's messages:

* encode: the SDSM and Proxy-BSM dicts that ``sdsm.py`` / ``bsm.py`` build;
* decode: any SDSM or BSM whose extension bits are clear (the common case, and everything the
  project sends), including every optional field of the SDSM object types.

Anything else raises ``Unsupported`` and ``codec`` falls back to asn1tools, which also produces
every error message: an invalid value or a malformed, truncated buffer always ends up in the
reference implementation. Integer ranges and enumerations are read from the project's ASN.1
module (``codec.parsed_module``), not repeated here; tests check byte and value equality
with asn1tools on the public vectors and on random messages.
"""

from __future__ import annotations

import functools
from typing import Any

Value = dict[str, Any]


class Unsupported(Exception):
    """This message (or value) is outside the fast path: use asn1tools."""


# --- schema facts from the module ------------------------------------------------------------
class _Schema:
    """Integer ranges and enumerations of the module, as (offset, bits) and index tables."""

    def __init__(self, types: dict[str, Any]) -> None:
        self._types = types
        self.int: dict[str, tuple[int, int, int]] = {}  # name -> (lo, hi, bits)
        self.enum: dict[
            str, tuple[dict[str, int], list[str], int, bool]
        ] = {}  # name -> (index, names, bits, extensible)
        for name, t in types.items():
            if t["type"] == "INTEGER" and t.get("restricted-to"):
                lo, hi = t["restricted-to"][0]
                self.int[name] = (lo, hi, (hi - lo).bit_length())
            elif t["type"] == "ENUMERATED":
                extensible = None in t["values"]
                root = sorted((v for v in t["values"] if v is not None), key=lambda nv: nv[1])
                names = [n for n, _ in root]
                bits = (len(names) - 1).bit_length()
                self.enum[name] = ({n: i for i, n in enumerate(names)}, names, bits, extensible)

    def group(self, *specs: tuple[str, ...]) -> _Group:
        """Consecutive fields read or written with one bit operation: specs are (key, Type) or
        (parent, key, Type) for a field of a nested SEQUENCE (``out[parent][key]``)."""
        fields = []
        for spec in specs:
            parent, key, type_name = spec if len(spec) == 3 else (None, *spec)
            if type_name in self.int:
                lo, hi, bits = self.int[type_name]
                fields.append((key, parent, bits, lo, hi, None, None))
            else:
                index, names, bits, extensible = self.enum[type_name]
                fields.append((key, parent, bits + (1 if extensible else 0), 0, 0, names, index))
        return sum(f[2] for f in fields), tuple(fields)


# A group: (total bits, fields); a field: (key, parent, bits, lo, hi, enum names or None, enum index)
_Group = tuple[int, tuple[tuple[Any, ...], ...]]


@functools.cache
def schema() -> _Schema:
    from msight_rsu_bridge.codec import parsed_module

    return _Schema(parsed_module()["MSightV2X"]["types"])


# --- bit writer / reader -----------------------------------------------------------------------
class _Writer:
    """Bits accumulate in one Python int, most significant first; ``to_bytes`` pads to octets."""

    __slots__ = ("acc", "n")

    def __init__(self) -> None:
        self.acc = 0
        self.n = 0

    def put(self, value: int, bits: int) -> None:
        self.acc = (self.acc << bits) | value
        self.n += bits

    def octets(self, data: bytes) -> None:
        self.put(int.from_bytes(data, "big"), 8 * len(data))

    def length(self, n: int) -> None:
        """Unconstrained length determinant (X.691 10.9), without fragmentation."""
        if n < 128:
            self.put(n, 8)
        elif n < 16384:
            self.put(0x8000 | n, 16)
        else:
            raise Unsupported("fragmented length")

    def to_bytes(self) -> bytes:
        pad = (-self.n) % 8
        nbytes = (self.n + pad) // 8 or 1
        return (self.acc << pad).to_bytes(nbytes, "big")


class Reader:
    """Reads bits MSB first. The data is one big int; ``get`` shifts a copy, which CPython does in
    C, so the cost per field is a few Python operations rather than a slice and a conversion."""

    __slots__ = ("data", "pos", "total", "value")

    def __init__(self, data: bytes) -> None:
        self.data = data
        self.pos = 0
        self.total = 8 * len(data)
        self.value = int.from_bytes(data, "big")

    def get(self, bits: int) -> int:
        end = self.pos + bits
        if end > self.total:
            raise Unsupported("out of data")
        self.pos = end
        return (self.value >> (self.total - end)) & ((1 << bits) - 1)

    def octets(self, n: int) -> bytes:
        if self.pos & 7 == 0:
            start = self.pos >> 3
            if start + n > len(self.data):
                raise Unsupported("out of data")
            self.pos += 8 * n
            return self.data[start : start + n]
        return self.get(8 * n).to_bytes(n, "big") if n else b""

    def length(self) -> int:
        first = self.get(8)
        if first < 128:
            return first
        if first < 192:
            return ((first & 0x3F) << 8) | self.get(8)
        raise Unsupported("fragmented length")


# --- leaf helpers ----------------------------------------------------------------------------
def _put_int(w: _Writer, s: _Schema, type_name: str, value: int) -> None:
    lo, hi, bits = s.int[type_name]
    if type(value) is not int or not lo <= value <= hi:
        raise Unsupported(f"{type_name} {value!r}")
    w.put(value - lo, bits)


def _get_int(r: Reader, s: _Schema, type_name: str) -> int:
    lo, hi, bits = s.int[type_name]
    value = r.get(bits) + lo
    if value > hi:
        raise Unsupported(f"{type_name} out of range")
    return value


def _put_enum(w: _Writer, s: _Schema, type_name: str, value: str) -> None:
    index, _, bits, extensible = s.enum[type_name]
    i = index.get(value)
    if i is None:
        raise Unsupported(f"{type_name} {value!r}")
    if extensible:
        w.put(i, bits + 1)  # extension bit 0, then the root index
    else:
        w.put(i, bits)


def _get_enum(r: Reader, s: _Schema, type_name: str) -> str:
    _, names, bits, extensible = s.enum[type_name]
    if extensible and r.get(1):
        raise Unsupported("enumeration extension")
    i = r.get(bits)
    if i >= len(names):
        raise Unsupported(f"{type_name} index")
    return names[i]


def _presence(w: _Writer, value: Value, keys: tuple[str, ...]) -> None:
    mask = 0
    for key in keys:
        mask = (mask << 1) | (key in value)
    w.put(mask, len(keys))


def _check_keys(value: Value, allowed: frozenset[str]) -> None:
    if not allowed.issuperset(value):
        raise Unsupported(f"unexpected keys {sorted(set(value) - allowed)}")


def _read_group(r: Reader, group: _Group, out: Value) -> None:
    """One ``get`` for all the group's fields, then split with shifts on a small int."""
    total, fields = group
    v = r.get(total)
    shift = total
    for key, parent, bits, lo, hi, names, _ in fields:
        shift -= bits
        x = (v >> shift) & ((1 << bits) - 1)
        if names is None:
            x += lo
            if x > hi:
                raise Unsupported(f"{key} out of range")
            value: Any = x
        else:
            if x >= len(names):  # also an extensible enumeration's extension bit
                raise Unsupported(f"{key} index")
            value = names[x]
        if parent is None:
            out[key] = value
        else:
            out.setdefault(parent, {})[key] = value


def _write_group(w: _Writer, group: _Group, src: Value) -> None:
    """All the group's fields into one int, then one ``put``."""
    total, fields = group
    acc = 0
    for key, parent, bits, lo, hi, names, index in fields:
        value = src[key] if parent is None else src[parent][key]
        if names is None:
            if type(value) is not int or not lo <= value <= hi:
                raise Unsupported(f"{key} {value!r}")
            x = value - lo
        else:
            x = index.get(value)
            if x is None:
                raise Unsupported(f"{key} {value!r}")
        acc = (acc << bits) | x
    w.put(acc, total)


class _Groups:
    """The groups of the hot paths (SDSM objects, BSM core data), built once from the schema."""

    def __init__(self, s: _Schema) -> None:
        self.head = s.group(
            ("objType", "ObjectType"),
            ("objTypeCfd", "ClassificationConfidence"),
            ("objectID", "ObjectID"),
            ("measurementTime", "MeasurementTimeOffset"),
            ("timeConfidence", "TimeConfidence"),
        )
        self.xy = s.group(("offsetX", "ObjectDistance"), ("offsetY", "ObjectDistance"))
        self.conf_speed = s.group(
            ("posConfidence", "pos", "PositionConfidence"),
            ("posConfidence", "elevation", "ElevationConfidence"),
            ("speed", "Speed"),
            ("speedConfidence", "SpeedConfidence"),
        )
        self.heading = s.group(("heading", "Heading"), ("headingConf", "HeadingConfidence"))
        self.size = s.group(("width", "VehicleWidth"), ("length", "VehicleLength"))
        self.core = s.group(
            ("secMark", "DSecond"),
            ("lat", "Latitude"),
            ("long", "Longitude"),
            ("elev", "Elevation"),
            ("accuracy", "semiMajor", "SemiMajorAxisAccuracy"),
            ("accuracy", "semiMinor", "SemiMinorAxisAccuracy"),
            ("accuracy", "orientation", "SemiMajorAxisOrientation"),
            ("transmission", "TransmissionState"),
            ("speed", "Speed"),
            ("heading", "Heading"),
            ("angle", "SteeringWheelAngle"),
            ("accelSet", "long", "Acceleration"),
            ("accelSet", "lat", "Acceleration"),
            ("accelSet", "vert", "VerticalAcceleration"),
            ("accelSet", "yaw", "YawRate"),
        )
        self.brakes = s.group(*_BRAKES)
        self.core_size = s.group(("size", "width", "VehicleWidth"), ("size", "length", "VehicleLength"))


@functools.cache
def groups() -> _Groups:
    return _Groups(schema())


# --- MessageFrame --------------------------------------------------------------------------
def encode_frame(message_id: int, inner: bytes) -> bytes:
    if type(message_id) is not int or not 0 <= message_id <= 32767:
        raise Unsupported(f"messageId {message_id!r}")
    w = _Writer()
    w.put(message_id, 16)  # extension bit 0, then 15 bits
    w.length(len(inner))
    w.octets(inner)
    return w.to_bytes()


def decode_frame(data: bytes) -> tuple[int, bytes]:
    r = Reader(data)
    head = r.get(16)
    if head & 0x8000:
        raise Unsupported("MessageFrame extension")
    n = r.length()
    return head, bytes(r.octets(n))


# --- shared SDSM / BSM frames ------------------------------------------------------------------
_DDATETIME = ("year", "month", "day", "hour", "minute", "second", "offset")
_DDATETIME_TYPES = ("DYear", "DMonth", "DDay", "DHour", "DMinute", "DSecond", "DOffset")


def _put_ddatetime(w: _Writer, s: _Schema, v: Value) -> None:
    _check_keys(v, frozenset(_DDATETIME))
    _presence(w, v, _DDATETIME)
    for key, t in zip(_DDATETIME, _DDATETIME_TYPES, strict=True):
        if key in v:
            _put_int(w, s, t, v[key])


def _get_ddatetime(r: Reader, s: _Schema) -> Value:
    present = r.get(7)
    out: Value = {}
    for i, (key, t) in enumerate(zip(_DDATETIME, _DDATETIME_TYPES, strict=True)):
        if present & (1 << (6 - i)):
            out[key] = _get_int(r, s, t)
    return out


def _put_accuracy(w: _Writer, s: _Schema, v: Value) -> None:
    _put_int(w, s, "SemiMajorAxisAccuracy", v["semiMajor"])
    _put_int(w, s, "SemiMinorAxisAccuracy", v["semiMinor"])
    _put_int(w, s, "SemiMajorAxisOrientation", v["orientation"])


def _get_accuracy(r: Reader, s: _Schema) -> Value:
    return {
        "semiMajor": _get_int(r, s, "SemiMajorAxisAccuracy"),
        "semiMinor": _get_int(r, s, "SemiMinorAxisAccuracy"),
        "orientation": _get_int(r, s, "SemiMajorAxisOrientation"),
    }


_ACCEL = (("long", "Acceleration"), ("lat", "Acceleration"), ("vert", "VerticalAcceleration"), ("yaw", "YawRate"))


def _put_accel(w: _Writer, s: _Schema, v: Value) -> None:
    for key, t in _ACCEL:
        _put_int(w, s, t, v[key])


def _get_accel(r: Reader, s: _Schema) -> Value:
    return {key: _get_int(r, s, t) for key, t in _ACCEL}


def _put_octets_fixed(w: _Writer, value: bytes, n: int) -> None:
    if not isinstance(value, bytes | bytearray) or len(value) != n:
        raise Unsupported("fixed-size OCTET STRING")
    w.octets(bytes(value))


def _put_bits_fixed(w: _Writer, value: tuple[bytes, int], n: int) -> None:
    data, nbits = value
    if nbits != n or len(data) * 8 < n:
        raise Unsupported("BIT STRING size")
    w.put(int.from_bytes(data, "big") >> (8 * len(data) - n), n)


def _get_bits_fixed(r: Reader, n: int) -> tuple[bytes, int]:
    bits = r.get(n)
    nbytes = (n + 7) // 8
    return (bits << (8 * nbytes - n)).to_bytes(nbytes, "big"), n


# --- SensorDataSharingMessage ----------------------------------------------------------------
_SDSM_KEYS = frozenset(
    {"msgCnt", "sourceID", "equipmentType", "sDSMTimeStamp", "refPos", "refPosXYConf", "refPosElConf", "objects"}
)
_COMMON_OPT = ("speedZ", "speedConfidenceZ", "accel4way", "accCfdX", "accCfdY", "accCfdZ", "accCfdYaw")
_COMMON_KEYS = frozenset({"objType", "objTypeCfd", "objectID", "measurementTime", "timeConfidence", "pos",
                          "posConfidence", "speed", "speedConfidence", "heading", "headingConf", *_COMMON_OPT})  # fmt: skip
_VEH_OPT = ("lights", "vehAttitude", "vehAttitudeConfidence", "vehAngVel", "vehAngVelConfidence", "size", "height",
            "vehicleSizeConfidence", "vehicleClass", "classConf")  # fmt: skip
_VRU_OPT = ("basicType", "propulsion", "attachment", "radius")
_PROPULSION = (("human", "HumanPropelledType"), ("animal", "AnimalPropelledType"), ("motor", "MotorizedPropelledType"))
_OPT_DATA = ("detVeh", "detVRU", "detObst")


def encode_sdsm(v: Value) -> bytes:
    """SensorDataSharingMessage -> UPER octets; ``Unsupported`` outside the fast path."""
    s = schema()
    objects = v["objects"]
    w = put_sdsm_header(v, len(objects))
    for obj in objects:
        # Each object is written into its own small accumulator and appended once: shifting a
        # ~170-bit int a few hundred times is much cheaper than shifting the whole message's.
        sub = _Writer()
        _put_object(sub, s, obj)
        w.put(sub.acc, sub.n)
    return w.to_bytes()


def encode_sdsm_packed(header: Value, n_objects: int, object_bits: int, n_bits: int) -> bytes:
    """An SDSM whose objects are already packed (``sdsm_columns``): the header, then the bits."""
    w = put_sdsm_header(header, n_objects)
    w.put(object_bits, n_bits)
    return w.to_bytes()


def put_sdsm_header(v: Value, n_objects: int) -> _Writer:
    """Everything of an SDSM before its first object (the object count included)."""
    s = schema()
    _check_keys(v, _SDSM_KEYS)
    w = _Writer()
    w.put(1 if "refPosElConf" in v else 0, 1)
    _put_int(w, s, "MsgCount", v["msgCnt"])
    _put_octets_fixed(w, v["sourceID"], 4)
    _put_enum(w, s, "EquipmentType", v["equipmentType"])
    _put_ddatetime(w, s, v["sDSMTimeStamp"])
    ref = v["refPos"]
    _check_keys(ref, frozenset({"lat", "long", "elevation"}))
    w.put(0, 1)  # Position3D extension bit
    w.put(1 if "elevation" in ref else 0, 1)
    w.put(0, 1)  # regional absent
    _put_int(w, s, "Latitude", ref["lat"])
    _put_int(w, s, "Longitude", ref["long"])
    if "elevation" in ref:
        _put_int(w, s, "Elevation", ref["elevation"])
    _put_accuracy(w, s, v["refPosXYConf"])
    if "refPosElConf" in v:
        _put_enum(w, s, "ElevationConfidence", v["refPosElConf"])
    if not 1 <= n_objects <= 256:
        raise Unsupported("object count")
    w.put(n_objects - 1, 8)
    return w


def _put_object(w: _Writer, s: _Schema, obj: Value) -> None:
    _check_keys(obj, frozenset({"detObjCommon", "detObjOptData"}))
    opt = obj.get("detObjOptData")
    w.put(0 if opt is None else 1, 1)
    c = obj["detObjCommon"]
    _check_keys(c, _COMMON_KEYS)
    w.put(0, 1)  # extension bit
    _presence(w, c, _COMMON_OPT)
    g = groups()
    _write_group(w, g.head, c)
    pos = c["pos"]
    _check_keys(pos, frozenset({"offsetX", "offsetY", "offsetZ"}))
    w.put(1 if "offsetZ" in pos else 0, 1)
    _write_group(w, g.xy, pos)
    if "offsetZ" in pos:
        _put_int(w, s, "ObjectDistance", pos["offsetZ"])
    _write_group(w, g.conf_speed, c)
    if "speedZ" in c:
        _put_int(w, s, "Speed", c["speedZ"])
    if "speedConfidenceZ" in c:
        _put_enum(w, s, "SpeedConfidence", c["speedConfidenceZ"])
    _write_group(w, g.heading, c)
    if "accel4way" in c:
        _put_accel(w, s, c["accel4way"])
    for key in ("accCfdX", "accCfdY", "accCfdZ"):
        if key in c:
            _put_enum(w, s, "AccelerationConfidence", c[key])
    if "accCfdYaw" in c:
        _put_enum(w, s, "YawRateConfidence", c["accCfdYaw"])
    if opt is not None:
        name, data = opt
        if name == "detVeh":
            w.put(0, 2)
            _put_veh(w, s, data)
        elif name == "detVRU":
            w.put(1, 2)
            _put_vru(w, s, data)
        elif name == "detObst":
            w.put(2, 2)
            _put_obst(w, s, data)
        else:
            raise Unsupported(f"detObjOptData {name!r}")


def _put_veh(w: _Writer, s: _Schema, v: Value) -> None:
    _check_keys(v, frozenset(_VEH_OPT))
    w.put(0, 1)  # extension bit
    _presence(w, v, _VEH_OPT)
    if "lights" in v:
        w.put(0, 1)  # SIZE(9, ...) within the root
        _put_bits_fixed(w, v["lights"], 9)
    if "vehAttitude" in v:
        a = v["vehAttitude"]
        _put_int(w, s, "PitchDetected", a["pitch"])
        _put_int(w, s, "RollDetected", a["roll"])
        _put_int(w, s, "YawDetected", a["yaw"])
    if "vehAttitudeConfidence" in v:
        a = v["vehAttitudeConfidence"]
        for key in ("pitchConfidence", "rollConfidence", "yawConfidence"):
            _put_enum(w, s, "HeadingConfidence", a[key])
    if "vehAngVel" in v:
        _put_int(w, s, "PitchRate", v["vehAngVel"]["pitchRate"])
        _put_int(w, s, "RollRate", v["vehAngVel"]["rollRate"])
    if "vehAngVelConfidence" in v:
        a = v["vehAngVelConfidence"]
        _presence(w, a, ("pitchRateConfidence", "rollRateConfidence"))
        if "pitchRateConfidence" in a:
            _put_enum(w, s, "PitchRateConfidence", a["pitchRateConfidence"])
        if "rollRateConfidence" in a:
            _put_enum(w, s, "RollRateConfidence", a["rollRateConfidence"])
    if "size" in v:
        _write_group(w, groups().size, v["size"])
    if "height" in v:
        _put_int(w, s, "VehicleHeight", v["height"])
    if "vehicleSizeConfidence" in v:
        a = v["vehicleSizeConfidence"]
        w.put(1 if "vehicleHeightConfidence" in a else 0, 1)
        _put_enum(w, s, "SizeValueConfidence", a["vehicleWidthConfidence"])
        _put_enum(w, s, "SizeValueConfidence", a["vehicleLengthConfidence"])
        if "vehicleHeightConfidence" in a:
            _put_enum(w, s, "SizeValueConfidence", a["vehicleHeightConfidence"])
    if "vehicleClass" in v:
        _put_int(w, s, "BasicVehicleClass", v["vehicleClass"])
    if "classConf" in v:
        _put_int(w, s, "ClassificationConfidence", v["classConf"])


def _put_vru(w: _Writer, s: _Schema, v: Value) -> None:
    _check_keys(v, frozenset(_VRU_OPT))
    _presence(w, v, _VRU_OPT)
    if "basicType" in v:
        _put_enum(w, s, "PersonalDeviceUserType", v["basicType"])
    if "propulsion" in v:
        name, value = v["propulsion"]
        for i, (alt, type_name) in enumerate(_PROPULSION):
            if alt == name:
                w.put(i, 3)  # extension bit 0 + 2-bit index
                _put_enum(w, s, type_name, value)
                break
        else:
            raise Unsupported(f"propulsion {name!r}")
    if "attachment" in v:
        _put_enum(w, s, "Attachment", v["attachment"])
    if "radius" in v:
        _put_int(w, s, "AttachmentRadius", v["radius"])


def _put_obst(w: _Writer, s: _Schema, v: Value) -> None:
    size, conf = v["obstSize"], v["obstSizeConfidence"]
    w.put(1 if "height" in size else 0, 1)
    _put_int(w, s, "SizeValue", size["width"])
    _put_int(w, s, "SizeValue", size["length"])
    if "height" in size:
        _put_int(w, s, "SizeValue", size["height"])
    w.put(1 if "heightConfidence" in conf else 0, 1)
    _put_enum(w, s, "SizeValueConfidence", conf["widthConfidence"])
    _put_enum(w, s, "SizeValueConfidence", conf["lengthConfidence"])
    if "heightConfidence" in conf:
        _put_enum(w, s, "SizeValueConfidence", conf["heightConfidence"])


def decode_sdsm(data: bytes) -> Value:
    """UPER octets -> SensorDataSharingMessage dict (asn1tools layout); ``Unsupported`` if not fast."""
    s = schema()
    r = Reader(data)
    out, n = get_sdsm_header(r)
    out["objects"] = [_get_object(r, s) for _ in range(n)]
    return out


def get_sdsm_header(r: Reader) -> tuple[Value, int]:
    """Everything of an SDSM before its first object -> (the header fields, the object count)."""
    s = schema()
    has_el_conf = r.get(1)
    out: Value = {"msgCnt": _get_int(r, s, "MsgCount"), "sourceID": r.get(32).to_bytes(4, "big")}
    out["equipmentType"] = _get_enum(r, s, "EquipmentType")
    out["sDSMTimeStamp"] = _get_ddatetime(r, s)
    if r.get(1):
        raise Unsupported("Position3D extension")
    has_elev, has_regional = r.get(1), r.get(1)
    if has_regional:
        raise Unsupported("Position3D regional")
    ref: Value = {"lat": _get_int(r, s, "Latitude"), "long": _get_int(r, s, "Longitude")}
    if has_elev:
        ref["elevation"] = _get_int(r, s, "Elevation")
    out["refPos"] = ref
    out["refPosXYConf"] = _get_accuracy(r, s)
    if has_el_conf:
        out["refPosElConf"] = _get_enum(r, s, "ElevationConfidence")
    return out, r.get(8) + 1


def _get_object(r: Reader, s: _Schema) -> Value:
    has_opt = r.get(1)
    if r.get(1):
        raise Unsupported("DetectedObjectCommonData extension")
    present = r.get(7)
    g = groups()
    c: Value = {}
    _read_group(r, g.head, c)
    has_z = r.get(1)
    pos: Value = {}
    _read_group(r, g.xy, pos)
    if has_z:
        pos["offsetZ"] = _get_int(r, s, "ObjectDistance")
    c["pos"] = pos
    _read_group(r, g.conf_speed, c)
    if present & 0x40:
        c["speedZ"] = _get_int(r, s, "Speed")
    if present & 0x20:
        c["speedConfidenceZ"] = _get_enum(r, s, "SpeedConfidence")
    _read_group(r, g.heading, c)
    if present & 0x10:
        c["accel4way"] = _get_accel(r, s)
    for bit, key in ((0x08, "accCfdX"), (0x04, "accCfdY"), (0x02, "accCfdZ")):
        if present & bit:
            c[key] = _get_enum(r, s, "AccelerationConfidence")
    if present & 0x01:
        c["accCfdYaw"] = _get_enum(r, s, "YawRateConfidence")
    obj: Value = {"detObjCommon": c}
    if has_opt:
        choice = r.get(2)
        if choice == 0:
            obj["detObjOptData"] = ("detVeh", _get_veh(r, s))
        elif choice == 1:
            obj["detObjOptData"] = ("detVRU", _get_vru(r, s))
        elif choice == 2:
            obj["detObjOptData"] = ("detObst", _get_obst(r, s))
        else:
            raise Unsupported("detObjOptData index")
    return obj


def _get_veh(r: Reader, s: _Schema) -> Value:
    if r.get(1):
        raise Unsupported("DetectedVehicleData extension")
    present = r.get(10)
    v: Value = {}
    if present & 0x200:
        if r.get(1):
            raise Unsupported("ExteriorLights extension size")
        v["lights"] = _get_bits_fixed(r, 9)
    if present & 0x100:
        v["vehAttitude"] = {"pitch": _get_int(r, s, "PitchDetected"), "roll": _get_int(r, s, "RollDetected"),
                            "yaw": _get_int(r, s, "YawDetected")}  # fmt: skip
    if present & 0x80:
        v["vehAttitudeConfidence"] = {
            k: _get_enum(r, s, "HeadingConfidence") for k in ("pitchConfidence", "rollConfidence", "yawConfidence")
        }
    if present & 0x40:
        v["vehAngVel"] = {"pitchRate": _get_int(r, s, "PitchRate"), "rollRate": _get_int(r, s, "RollRate")}
    if present & 0x20:
        p = r.get(2)
        a: Value = {}
        if p & 2:
            a["pitchRateConfidence"] = _get_enum(r, s, "PitchRateConfidence")
        if p & 1:
            a["rollRateConfidence"] = _get_enum(r, s, "RollRateConfidence")
        v["vehAngVelConfidence"] = a
    if present & 0x10:
        size: Value = {}
        _read_group(r, groups().size, size)
        v["size"] = size
    if present & 0x08:
        v["height"] = _get_int(r, s, "VehicleHeight")
    if present & 0x04:
        has_h = r.get(1)
        a = {"vehicleWidthConfidence": _get_enum(r, s, "SizeValueConfidence"),
             "vehicleLengthConfidence": _get_enum(r, s, "SizeValueConfidence")}  # fmt: skip
        if has_h:
            a["vehicleHeightConfidence"] = _get_enum(r, s, "SizeValueConfidence")
        v["vehicleSizeConfidence"] = a
    if present & 0x02:
        v["vehicleClass"] = _get_int(r, s, "BasicVehicleClass")
    if present & 0x01:
        v["classConf"] = _get_int(r, s, "ClassificationConfidence")
    return v


def _get_vru(r: Reader, s: _Schema) -> Value:
    present = r.get(4)
    v: Value = {}
    if present & 8:
        v["basicType"] = _get_enum(r, s, "PersonalDeviceUserType")
    if present & 4:
        if r.get(1):
            raise Unsupported("PropelledInformation extension")
        i = r.get(2)
        if i >= len(_PROPULSION):
            raise Unsupported("PropelledInformation index")
        alt, type_name = _PROPULSION[i]
        v["propulsion"] = (alt, _get_enum(r, s, type_name))
    if present & 2:
        v["attachment"] = _get_enum(r, s, "Attachment")
    if present & 1:
        v["radius"] = _get_int(r, s, "AttachmentRadius")
    return v


def _get_obst(r: Reader, s: _Schema) -> Value:
    has_h = r.get(1)
    size: Value = {"width": _get_int(r, s, "SizeValue"), "length": _get_int(r, s, "SizeValue")}
    if has_h:
        size["height"] = _get_int(r, s, "SizeValue")
    has_hc = r.get(1)
    conf: Value = {
        "widthConfidence": _get_enum(r, s, "SizeValueConfidence"),
        "lengthConfidence": _get_enum(r, s, "SizeValueConfidence"),
    }
    if has_hc:
        conf["heightConfidence"] = _get_enum(r, s, "SizeValueConfidence")
    return {"obstSize": size, "obstSizeConfidence": conf}


# --- BasicSafetyMessage ------------------------------------------------------------------------
_CORE_KEYS = frozenset({"msgCnt", "id", "secMark", "lat", "long", "elev", "accuracy", "transmission", "speed",
                        "heading", "angle", "accelSet", "brakes", "size"})  # fmt: skip
_BRAKES = (("traction", "TractionControlStatus"), ("abs", "AntiLockBrakeStatus"), ("scs", "StabilityControlStatus"),
           ("brakeBoost", "BrakeBoostApplied"), ("auxBrakes", "AuxiliaryBrakeStatus"))  # fmt: skip
_SUPPLEMENTAL_OPT = 10  # optional components of SupplementalVehicleExtensions; classification is the first


def encode_bsm(v: Value) -> bytes:
    """BasicSafetyMessage -> UPER octets. Part II content may be octets or a classification-only
    SupplementalVehicleExtensions; anything else is ``Unsupported``."""
    s = schema()
    _check_keys(v, frozenset({"coreData", "partII"}))
    w = _Writer()
    part_ii = v.get("partII")
    w.put(0, 1)  # extension bit
    w.put(1 if part_ii else 0, 1)
    w.put(0, 1)  # regional absent
    c = v["coreData"]
    _check_keys(c, _CORE_KEYS)
    _put_int(w, s, "MsgCount", c["msgCnt"])
    _put_octets_fixed(w, c["id"], 4)
    g = groups()
    _write_group(w, g.core, c)
    b = c["brakes"]
    _put_bits_fixed(w, b["wheelBrakes"], 5)
    _write_group(w, g.brakes, b)
    _write_group(w, g.core_size, c)
    if part_ii:
        if len(part_ii) > 8:
            raise Unsupported("partII count")
        w.put(len(part_ii) - 1, 3)
        for item in part_ii:
            _put_int(w, s, "PartII-Id", item["partII-Id"])
            content = item["partII-Value"]
            if isinstance(content, tuple):
                content = _encode_supplemental(s, content)
            elif not isinstance(content, bytes | bytearray):
                raise Unsupported("partII-Value")
            w.length(len(content))
            w.octets(bytes(content))
    return w.to_bytes()


def _encode_supplemental(s: _Schema, content: tuple[str, Value]) -> bytes:
    name, value = content
    if name != "SupplementalVehicleExtensions" or set(value) != {"classification"}:
        raise Unsupported("Part II content other than a classification")
    w = _Writer()
    w.put(0, 1)  # extension bit
    w.put(1 << (_SUPPLEMENTAL_OPT - 1), _SUPPLEMENTAL_OPT)
    _put_int(w, s, "BasicVehicleClass", value["classification"])
    return w.to_bytes()


def decode_bsm(data: bytes) -> Value:
    """UPER octets -> BasicSafetyMessage dict with Part II content still as octets (as asn1tools gives)."""
    s = schema()
    r = Reader(data)
    if r.get(1):
        raise Unsupported("BasicSafetyMessage extension")
    has_part_ii, has_regional = r.get(1), r.get(1)
    c: Value = {"msgCnt": _get_int(r, s, "MsgCount"), "id": r.get(32).to_bytes(4, "big")}
    g = groups()
    _read_group(r, g.core, c)
    brakes: Value = {"wheelBrakes": _get_bits_fixed(r, 5)}
    _read_group(r, g.brakes, brakes)
    c["brakes"] = brakes
    _read_group(r, g.core_size, c)
    out: Value = {"coreData": c}
    if has_part_ii:
        n = r.get(3) + 1
        items = []
        for _ in range(n):
            pid = _get_int(r, s, "PartII-Id")
            items.append({"partII-Id": pid, "partII-Value": bytes(r.octets(r.length()))})
        out["partII"] = items
    if has_regional:
        n = r.get(2) + 1
        out["regional"] = [
            {"regionId": _get_int(r, s, "RegionId"), "regExtValue": bytes(r.octets(r.length()))} for _ in range(n)
        ]
    return out


def decode_supplemental(data: bytes) -> Value:
    """A classification-only SupplementalVehicleExtensions (what Proxy-BSMs carry); else ``Unsupported``."""
    s = schema()
    r = Reader(data)
    if r.get(1) or r.get(_SUPPLEMENTAL_OPT) != 1 << (_SUPPLEMENTAL_OPT - 1):
        raise Unsupported("SupplementalVehicleExtensions other than a classification")
    return {"classification": _get_int(r, s, "BasicVehicleClass")}


def encode_supplemental(value: Value) -> bytes:
    return _encode_supplemental(schema(), ("SupplementalVehicleExtensions", value))


ENCODERS = {"SensorDataSharingMessage": encode_sdsm, "BasicSafetyMessage": encode_bsm,
            "SupplementalVehicleExtensions": encode_supplemental}  # fmt: skip
DECODERS = {"SensorDataSharingMessage": decode_sdsm, "BasicSafetyMessage": decode_bsm,
            "SupplementalVehicleExtensions": decode_supplemental}  # fmt: skip
