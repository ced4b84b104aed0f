"""SensorDataSharingMessage (J3224) from a VehicleList, and back to objects on the vehicle side.

Mapping (perception -> SDSM), one DetectedObjectData per DetectedObject:
  refPos            the site origin (the reference point of the site's ENU frame)
  pos.offsetX/Y     x_m / y_m (east / north of the origin) in 0.1 m
  speed / heading   0.02 m/s / 0.0125 degree; "unavailable" (8191 / 28800) when perception has none
  posConfidence     the finest PositionConfidence class that bounds the 95 % ellipse of cov_enu_m2
  objType/objTypeCfd  car, truck_bus_trailer -> vehicle; motorcyclist_cyclist_pedestrian -> vru;
                    class_confidence in percent
  detVeh            size (cm, 1 at least) when length and width are known, vehicleClass 10 (car) or 25 (truck)
  measurementTime   capture_time_ns relative to sDSMTimeStamp, ms (the stamp is the encode time)
  objectID          track_id modulo 65536
The list is split across messages when it has more than ``max_objects`` objects or a message
would exceed ``max_bytes`` octets; each message gets the next msgCnt (mod 128) and all share
the same sDSMTimeStamp.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from msight_rsu_bridge import codec, fastuper, sdsm_columns
from msight_rsu_bridge.objects import (
    VEHICLE_CLASS_CAR,
    VEHICLE_CLASS_TRUCK,
    V2XObject,
    object_class_from_vehicle_class,
)
from msight_rsu_bridge.quantize import (
    MEASUREMENT_TIME_MAX_MS,
    POS_STEP_M,
    POSITION_CONFIDENCE_M,
    ClampCounter,
    clamp_int,
    ddatetime_from_ns,
    ddatetime_to_ns,
    elevation_to_units,
    heading_to_units,
    latlon_to_units,
    offset_to_units,
    position_confidence,
    position_confidence_m,
    speed_to_units,
    units_to_heading,
    units_to_latlon,
    units_to_speed,
)
from msight_shared.contracts import DetectedObject, ObjectClass, VehicleList
from msight_shared.geodesy import EnuFrame

MAX_OBJECTS_PER_SDSM = 256  # DetectedObjectList SIZE(1..256)
MIN_MESSAGE_BYTES = 200  # smallest max_bytes: a header and one object fit well within it
# posConfidence values, one shared (read-only) dict per class: no elevation is perceived.
_POS_CONFIDENCE = {
    name: {"pos": name, "elevation": "unavailable"} for name in ("unavailable", *(n for n, _ in POSITION_CONFIDENCE_M))
}
_UNAVAILABLE_ACCURACY = {"semiMajor": 255, "semiMinor": 255, "orientation": 65535}


class SdsmEncoder:
    """Encodes VehicleLists into SDSM MessageFrames. Call ``encode`` once per list, in order.

    State: the msgCnt sequence (mod 128), shared by every message this encoder produces.
    Thread-safe (one lock around the sequence). ``clock`` gives the sDSMTimeStamp (UTC ns).
    """

    def __init__(
        self,
        *,
        source_id: bytes,
        ref_lat_deg: float,
        ref_lon_deg: float,
        ref_elevation_m: float | None = None,
        ref_accuracy: dict[str, int] | None = None,
        max_objects: int = 64,
        max_bytes: int = 1200,
        time_confidence: str = "unavailable",
        clock: Callable[[], int] = time.time_ns,
        clamps: ClampCounter | None = None,
    ) -> None:
        if len(source_id) != 4:
            raise ValueError(f"sourceID must be 4 octets, got {len(source_id)}")
        if not 1 <= max_objects <= MAX_OBJECTS_PER_SDSM:
            raise ValueError(f"max_objects must be in 1..{MAX_OBJECTS_PER_SDSM}, got {max_objects}")
        if max_bytes < MIN_MESSAGE_BYTES:
            raise ValueError(f"max_bytes must be at least {MIN_MESSAGE_BYTES}, got {max_bytes}")
        if not (math.isfinite(ref_lat_deg) and math.isfinite(ref_lon_deg) and abs(ref_lat_deg) <= 90
                and abs(ref_lon_deg) <= 180):  # fmt: skip
            raise ValueError(f"refPos must be finite degrees within range, got ({ref_lat_deg}, {ref_lon_deg})")
        if ref_elevation_m is not None and not math.isfinite(ref_elevation_m):
            raise ValueError(f"refPos elevation must be finite, got {ref_elevation_m}")
        self.clamps = clamps if clamps is not None else ClampCounter()
        self._source_id = bytes(source_id)
        lat, lon = latlon_to_units(ref_lat_deg, ref_lon_deg, self.clamps)
        self._ref_pos: dict[str, Any] = {"lat": lat, "long": lon}
        if ref_elevation_m is not None:
            self._ref_pos["elevation"] = elevation_to_units(ref_elevation_m, self.clamps)
        self._ref_accuracy = dict(ref_accuracy) if ref_accuracy is not None else dict(_UNAVAILABLE_ACCURACY)
        self._max_objects = max_objects
        self._max_bytes = max_bytes
        self._time_confidence = time_confidence
        self._clock = clock
        self._msg_cnt = 0
        self._lock = threading.Lock()
        self.oversize_objects = 0  # objects that alone exceed max_bytes (sent anyway, counted)
        try:  # the columnar path needs a header the fast path can write (not, e.g., a bad accuracy)
            fastuper.put_sdsm_header(self._message([], ddatetime_from_ns(0)[0], 0), 1)
            self._columnar = True
        except (fastuper.Unsupported, KeyError, TypeError, ValueError):
            self._columnar = False

    def encode(self, vehicles: VehicleList) -> list[bytes]:
        """All SDSM MessageFrames for one list (none for an empty list: SDSM needs >= 1 object)."""
        return list(self.iter_encode(vehicles))

    def iter_encode(self, vehicles: VehicleList) -> Iterator[bytes]:
        """The frames of ``encode`` one by one, so the first can be sent while the rest are encoded."""
        if not vehicles.objects:
            return
        with self._lock:
            stamp, stamp_ns = ddatetime_from_ns(self._clock())
            parts = math.ceil(len(vehicles.objects) / self._max_objects)  # balanced chunks, not 48 + 2
            size = math.ceil(len(vehicles.objects) / parts)
            # One capture time per list, so one measurementTime for all its objects.
            offset_ms = (vehicles.capture_time_ns - stamp_ns) / 1e6
            mt = clamp_int(offset_ms, -MEASUREMENT_TIME_MAX_MS, MEASUREMENT_TIME_MAX_MS, "measurementTime", self.clamps)
            packed = None
            if self._columnar:  # the usual case; the per-object path for values it does not take
                try:
                    packed = sdsm_columns.pack_objects(vehicles.objects, mt, self._time_confidence, self.clamps)
                except (fastuper.Unsupported, KeyError, TypeError, ValueError):
                    packed = None
            if packed is not None:

                def encode_part(first: int, stop: int) -> bytes:
                    bits, n_bits = packed.span(first, stop)
                    header = self._message([], stamp, self._msg_cnt)
                    return fastuper.encode_frame(
                        codec.SDSM_ID, fastuper.encode_sdsm_packed(header, stop - first, bits, n_bits)
                    )
            else:
                dicts = [self._object(obj, mt) for obj in vehicles.objects]

                def encode_part(first: int, stop: int) -> bytes:
                    return codec.encode_message(codec.SDSM_ID, self._message(dicts[first:stop], stamp, self._msg_cnt))

            n = len(vehicles.objects)
            for start in range(0, n, size):
                yield from self._encode_fitting(encode_part, start, min(start + size, n))

    def _encode_fitting(self, encode_part: Callable[[int, int], bytes], first: int, stop: int) -> Iterator[bytes]:
        """Objects ``first:stop`` as one message, or split until every part fits ``max_bytes``.

        The size does not depend on the msgCnt value, so msgCnt is committed only for a part that fits.
        """
        frame = encode_part(first, stop)
        if len(frame) <= self._max_bytes or stop - first == 1:
            if len(frame) > self._max_bytes:
                self.oversize_objects += 1
            self._msg_cnt = (self._msg_cnt + 1) % 128
            yield frame
            return
        parts = max(2, math.ceil(len(frame) / (0.95 * self._max_bytes)))
        size = math.ceil((stop - first) / parts)
        for start in range(first, stop, size):
            yield from self._encode_fitting(encode_part, start, min(start + size, stop))

    def _message(self, objects: list[dict[str, Any]], stamp: dict[str, int], msg_cnt: int) -> dict[str, Any]:
        return {
            "msgCnt": msg_cnt,
            "sourceID": self._source_id,
            "equipmentType": "rsu",
            "sDSMTimeStamp": stamp,
            "refPos": self._ref_pos,
            "refPosXYConf": self._ref_accuracy,
            "objects": objects,
        }

    def _object(self, obj: DetectedObject, measurement_time_ms: int) -> dict[str, Any]:
        c = self.clamps
        vru = obj.object_class is ObjectClass.MOTORCYCLIST_CYCLIST_PEDESTRIAN
        confidence = clamp_int(obj.class_confidence * 100.0, 0, 100, "objTypeCfd", c)
        common = {
            "objType": "vru" if vru else "vehicle",
            "objTypeCfd": confidence,
            "objectID": obj.track_id & 0xFFFF,
            "measurementTime": measurement_time_ms,
            "timeConfidence": self._time_confidence,
            "pos": {
                "offsetX": offset_to_units(obj.x_m, "offsetX", c),
                "offsetY": offset_to_units(obj.y_m, "offsetY", c),
            },
            "posConfidence": _POS_CONFIDENCE[position_confidence(obj.cov_enu_m2, c)],
            "speed": speed_to_units(obj.speed_mps, c),
            "speedConfidence": "unavailable",
            "heading": heading_to_units(obj.heading_deg, c),
            "headingConf": "unavailable",
        }
        if vru:
            return {"detObjCommon": common}
        veh: dict[str, Any] = {
            "vehicleClass": VEHICLE_CLASS_TRUCK
            if obj.object_class is ObjectClass.TRUCK_BUS_TRAILER
            else VEHICLE_CLASS_CAR,
            "classConf": confidence,
        }
        if obj.length_m is not None and obj.width_m is not None:  # 1 cm at least: 0 is "unavailable"
            veh["size"] = {
                "width": clamp_int(obj.width_m * 100.0, 1, 1023, "width", c),
                "length": clamp_int(obj.length_m * 100.0, 1, 4095, "length", c),
            }
        return {"detObjCommon": common, "detObjOptData": ("detVeh", veh)}


def decode_sdsm(value: dict[str, Any], frame: EnuFrame | None = None) -> list[V2XObject]:
    """Objects of a decoded SDSM. Positions: refPos + offsets (0.1 m east/north).

    ``frame`` is the receiver's ENU frame for ``x_m``/``y_m``; by default the SDSM's own refPos
    (which, for MSight SDSMs, is the site origin, so x_m/y_m are site ENU).
    """
    ref_lat, ref_lon = units_to_latlon(value["refPos"]["lat"], value["refPos"]["long"])
    if ref_lat is None or ref_lon is None:
        raise codec.V2XCodecError("SDSM refPos is unavailable: objects cannot be placed")
    ref = EnuFrame(ref_lat, ref_lon, 0.0)
    stamp_ns = ddatetime_to_ns(value["sDSMTimeStamp"])
    objects = value["objects"]
    offsets = [
        (o["detObjCommon"]["pos"]["offsetX"] * POS_STEP_M, o["detObjCommon"]["pos"]["offsetY"] * POS_STEP_M)
        for o in objects
    ]
    lats, lons, _ = ref.to_wgs84(offsets)
    if frame is not None and frame != ref:
        xy = frame.to_enu(lats, lons)[..., :2].tolist()
    else:
        xy = offsets
    return [
        _object(o["detObjCommon"], o.get("detObjOptData"), float(la), float(lo), xy[i], stamp_ns, value["msgCnt"])
        for i, (o, la, lo) in enumerate(zip(objects, lats, lons, strict=True))
    ]


def _object(
    common: dict[str, Any],
    opt: tuple[str, dict[str, Any]] | None,
    lat: float,
    lon: float,
    xy: Sequence[float],
    stamp_ns: int | None,
    msg_cnt: int,
) -> V2XObject:
    obj_type = common["objType"]
    length = width = None
    vehicle_class = None
    if opt is not None and opt[0] == "detVeh":
        size = opt[1].get("size")
        if size is not None and size["width"] > 0 and size["length"] > 0:
            width, length = size["width"] / 100.0, size["length"] / 100.0
        vehicle_class = opt[1].get("vehicleClass")
    if obj_type == "vehicle":
        cls: ObjectClass | None = object_class_from_vehicle_class(vehicle_class)
    elif obj_type == "vru":
        cls = ObjectClass.MOTORCYCLIST_CYCLIST_PEDESTRIAN
    else:
        cls = None
    cfd = common["objTypeCfd"]
    return V2XObject(
        source="sdsm",
        object_class=cls,
        lat_deg=lat,
        lon_deg=lon,
        x_m=float(xy[0]),
        y_m=float(xy[1]),
        speed_mps=units_to_speed(common["speed"]),
        heading_deg=units_to_heading(common["heading"]),
        length_m=length,
        width_m=width,
        class_confidence=None if cfd > 100 else cfd / 100.0,
        object_id=common["objectID"],
        time_ns=None if stamp_ns is None else stamp_ns + common["measurementTime"] * 1_000_000,
        pos_confidence_m=position_confidence_m(common["posConfidence"]["pos"]),
        msg_cnt=msg_cnt,
    )
