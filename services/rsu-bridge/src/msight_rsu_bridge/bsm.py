"""Proxy-BSMs (J2735 BasicSafetyMessage) sent by the roadside on behalf of perceived vehicles.

One BSM per confirmed vehicle track and list. Each track gets a random 4-octet temporary id when
it is confirmed and keeps it for its life (it is forgotten ``track_timeout_s`` after the track was
last seen, and every track is forgotten when the list ``seq`` goes back, i.e. perception restarted
and numbers its tracks anew), and its own msgCnt sequence, as a real sender would. Only vehicles (car,
truck_bus_trailer) get Proxy-BSMs; vulnerable road users are carried by the SDSM.

coreData mapping: secMark = capture time (ms within the UTC minute); lat/long from the object's
WGS84 position; elev from the configured site elevation or unavailable (-4096); accuracy from
cov_enu_m2 (1-sigma semi-axes, orientation of the major axis); speed, heading and size from
perception or "unavailable" (8191, 28800, 0); transmission, steering angle, acceleration and
brakes are not perceived and are sent as "unavailable". A Part II SupplementalVehicleExtensions
carrying the BasicVehicleClass (10 car, 25 truck) is added when ``include_class`` is set.
"""

from __future__ import annotations

import secrets
import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

from msight_rsu_bridge import codec
from msight_rsu_bridge.objects import (
    VEHICLE_CLASS_CAR,
    VEHICLE_CLASS_TRUCK,
    V2XObject,
    object_class_from_vehicle_class,
)
from msight_rsu_bridge.quantize import (
    ClampCounter,
    accuracy_from_units,
    clamp_int,
    elevation_to_units,
    heading_to_units,
    latlon_to_units,
    positional_accuracy,
    sec_mark_from_ns,
    speed_to_units,
    units_to_heading,
    units_to_latlon,
    units_to_speed,
)
from msight_shared.contracts import ObjectClass, VehicleList
from msight_shared.geodesy import EnuFrame

VEHICLE_CLASSES = (ObjectClass.CAR, ObjectClass.TRUCK_BUS_TRAILER)
_UNAVAILABLE_ACCEL = {"long": 2001, "lat": 2001, "vert": -127, "yaw": 0}
_UNAVAILABLE_BRAKES = {
    "wheelBrakes": (b"\x80", 5),  # only the "unavailable" bit set
    "traction": "unavailable",
    "abs": "unavailable",
    "scs": "unavailable",
    "brakeBoost": "unavailable",
    "auxBrakes": "unavailable",
}


@dataclass
class _Track:
    temp_id: bytes
    seen: int
    last_seen_ns: int
    msg_cnt: int = 0


class ProxyBsmEncoder:
    """Encodes the vehicles of each VehicleList into Proxy-BSM MessageFrames.

    Contract: call ``encode`` once per list, in capture order, also for empty lists (that is how
    tracks age out). A list whose ``seq`` is lower than the previous one starts a new run of the
    producer: its track ids name other vehicles, so every track gets a new temporary id. ``id_source(n)`` returns n random octets (``secrets.token_bytes`` by default;
    pass a seeded one in tests). Raising ``confirm_after`` suppresses BSMs for short-lived false
    tracks but delays the first BSM of every new vehicle by that many lists.
    """

    def __init__(
        self,
        *,
        elevation_m: float | None = None,
        confirm_after: int = 2,
        track_timeout_s: float = 2.0,
        include_class: bool = True,
        id_source: Callable[[int], bytes] = secrets.token_bytes,
        clamps: ClampCounter | None = None,
    ) -> None:
        if confirm_after < 1:
            raise ValueError("confirm_after must be >= 1")
        self.clamps = clamps if clamps is not None else ClampCounter()
        self._elev = elevation_to_units(elevation_m, self.clamps)
        self._confirm_after = confirm_after
        self._timeout_ns = int(track_timeout_s * 1e9)
        self._include_class = include_class
        self._id_source = id_source
        self._tracks: dict[int, _Track] = {}
        self._last_seq: int | None = None
        self._lock = threading.Lock()

    @property
    def live_tracks(self) -> int:
        return len(self._tracks)

    def temp_id(self, track_id: int) -> bytes | None:
        """The temporary id currently given to ``track_id`` (None before confirmation)."""
        track = self._tracks.get(track_id)
        return track.temp_id if track is not None and track.seen >= self._confirm_after else None

    def encode(self, vehicles: VehicleList) -> list[bytes]:
        """One BSM MessageFrame per confirmed vehicle of the list."""
        return list(self.iter_encode(vehicles))

    def iter_encode(self, vehicles: VehicleList) -> Iterator[bytes]:
        """The frames of ``encode`` one by one (consume it fully: track state advances as it goes)."""
        now_ns = vehicles.capture_time_ns
        sec_mark = sec_mark_from_ns(now_ns)
        with self._lock:
            if self._last_seq is not None and vehicles.seq < self._last_seq:
                self._tracks.clear()  # perception restarted: its track 1 is not our track 1
            self._last_seq = vehicles.seq
            self._expire(now_ns)
            for obj in vehicles.objects:
                if obj.object_class not in VEHICLE_CLASSES:
                    continue
                track = self._touch(obj.track_id, now_ns)
                if track.seen < self._confirm_after:
                    continue
                frame = codec.encode_message(codec.BSM_ID, self._message(obj, track, sec_mark))
                track.msg_cnt = (track.msg_cnt + 1) % 128
                yield frame

    def _expire(self, now_ns: int) -> None:
        stale = [tid for tid, t in self._tracks.items() if now_ns - t.last_seen_ns > self._timeout_ns]
        for tid in stale:
            del self._tracks[tid]

    def _touch(self, track_id: int, now_ns: int) -> _Track:
        track = self._tracks.get(track_id)
        if track is None:
            track = _Track(self._new_id(), 0, now_ns)
            self._tracks[track_id] = track
        track.seen += 1
        track.last_seen_ns = now_ns
        return track

    def _new_id(self) -> bytes:
        """A random 4-octet id not used by any live track."""
        used = {t.temp_id for t in self._tracks.values()}
        while True:
            candidate = bytes(self._id_source(4))
            if len(candidate) != 4:
                raise ValueError("id_source must return 4 octets")
            if candidate not in used:
                return candidate

    def _message(self, obj: Any, track: _Track, sec_mark: int) -> dict[str, Any]:
        c = self.clamps
        lat, lon = latlon_to_units(obj.lat_deg, obj.lon_deg, c)
        if obj.length_m is not None and obj.width_m is not None:
            size = {"width": clamp_int(obj.width_m * 100.0, 1, 1023, "width", c),
                    "length": clamp_int(obj.length_m * 100.0, 1, 4095, "length", c)}  # fmt: skip
        else:
            size = {"width": 0, "length": 0}  # 0 = not known
        core = {
            "msgCnt": track.msg_cnt,
            "id": track.temp_id,
            "secMark": sec_mark,
            "lat": lat,
            "long": lon,
            "elev": self._elev,
            "accuracy": positional_accuracy(obj.cov_enu_m2, c),
            "transmission": "unavailable",
            "speed": speed_to_units(obj.speed_mps, c),
            "heading": heading_to_units(obj.heading_deg, c),
            "angle": 127,
            "accelSet": _UNAVAILABLE_ACCEL,
            "brakes": _UNAVAILABLE_BRAKES,
            "size": size,
        }
        message: dict[str, Any] = {"coreData": core}
        if self._include_class:
            cls = VEHICLE_CLASS_TRUCK if obj.object_class is ObjectClass.TRUCK_BUS_TRAILER else VEHICLE_CLASS_CAR
            message["partII"] = [
                {"partII-Id": 2, "partII-Value": ("SupplementalVehicleExtensions", {"classification": cls})}
            ]
        return message


def decode_bsm(value: dict[str, Any], *, ref_ns: int | None = None, frame: EnuFrame | None = None) -> V2XObject:
    """The road user of a decoded BSM.

    ``ref_ns`` (e.g. the receive time) resolves secMark, which is only the millisecond within the
    minute, to the nearest absolute instant; ``frame`` adds ENU x_m/y_m.
    """
    core = value["coreData"]
    lat, lon = units_to_latlon(core["lat"], core["long"])
    x = y = None
    if frame is not None and lat is not None and lon is not None:
        e, n, _ = frame.to_enu(lat, lon).tolist()
        x, y = float(e), float(n)
    major, minor, orientation = accuracy_from_units(core["accuracy"])
    size = core["size"]
    vehicle_class = None
    for item in value.get("partII", ()):  # classification from SupplementalVehicleExtensions
        content = item["partII-Value"]
        if isinstance(content, tuple) and content[0] == "SupplementalVehicleExtensions":
            vehicle_class = content[1].get("classification")
    return V2XObject(
        source="bsm",
        object_class=object_class_from_vehicle_class(vehicle_class),
        lat_deg=lat,
        lon_deg=lon,
        x_m=x,
        y_m=y,
        speed_mps=units_to_speed(core["speed"]),
        heading_deg=units_to_heading(core["heading"]),
        length_m=size["length"] / 100.0 if size["length"] > 0 else None,
        width_m=size["width"] / 100.0 if size["width"] > 0 else None,
        temp_id=bytes(core["id"]).hex(),
        time_ns=None if ref_ns is None else resolve_sec_mark(core["secMark"], ref_ns),
        sigma_major_m=major,
        sigma_minor_m=minor,
        orientation_deg=orientation,
        msg_cnt=core["msgCnt"],
    )


def resolve_sec_mark(sec_mark: int, ref_ns: int) -> int | None:
    """secMark (ms within a minute) -> the absolute UTC ns nearest to ``ref_ns``; None if unavailable."""
    if sec_mark >= 60_000:  # 65535 = unavailable; 60000..60999 leap second, not resolvable here
        return None
    minute_ms = (ref_ns // 1_000_000) // 60_000 * 60_000
    candidates = [minute_ms + d + sec_mark for d in (-60_000, 0, 60_000)]
    best = min(candidates, key=lambda ms: abs(ms * 1_000_000 - ref_ns))
    return best * 1_000_000
