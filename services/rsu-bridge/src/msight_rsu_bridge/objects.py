"""What the vehicle side gets back from an SDSM or a Proxy-BSM: one ``V2XObject`` per road user.

The fields mirror ``msight_shared.contracts.DetectedObject`` (same units and names) where the
standard message carries the value, and are None where it does not (or sent "unavailable").
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, Literal

from msight_shared.contracts import ObjectClass

Source = Literal["sdsm", "bsm"]

# BasicVehicleClass values the encoders send, and how ranges of it map back to MSight classes.
VEHICLE_CLASS_CAR = 10  # passenger-Vehicle-TypeUnknown
VEHICLE_CLASS_TRUCK = 25  # truck-Vehicle-TypeUnknown


def object_class_from_vehicle_class(vehicle_class: int | None) -> ObjectClass:
    """BasicVehicleClass -> MSight class: trucks (20-35) and transit (50-59) are truck_bus_trailer,
    motorcycles (40-49) join the vulnerable road users, everything else is a car."""
    if vehicle_class is None:
        return ObjectClass.CAR
    if 20 <= vehicle_class <= 35 or 50 <= vehicle_class <= 59:
        return ObjectClass.TRUCK_BUS_TRAILER
    if 40 <= vehicle_class <= 49:
        return ObjectClass.MOTORCYCLIST_CYCLIST_PEDESTRIAN
    return ObjectClass.CAR


@dataclass(slots=True)
class V2XObject:
    """One decoded road user. ``object_id`` is the SDSM objectID, ``temp_id`` the BSM id (hex).

    Treat it as read-only. It is not ``frozen`` because a frozen dataclass costs three times as
    much to construct, and the vehicle side builds one per object of every message (phase 2).
    """

    source: Source
    object_class: ObjectClass | None
    lat_deg: float | None
    lon_deg: float | None
    x_m: float | None = None  # site ENU (SDSM offsets from refPos; BSM only given a frame)
    y_m: float | None = None
    speed_mps: float | None = None
    heading_deg: float | None = None
    length_m: float | None = None
    width_m: float | None = None
    class_confidence: float | None = None
    object_id: int | None = None
    temp_id: str | None = None
    time_ns: int | None = None  # when the object was at this position (UTC ns)
    pos_confidence_m: float | None = None  # SDSM: 95 % bound of the class sent
    sigma_major_m: float | None = None  # BSM: 1-sigma semi-axes and orientation (deg from north)
    sigma_minor_m: float | None = None
    orientation_deg: float | None = None
    msg_cnt: int | None = None

    def to_json(self) -> dict[str, Any]:
        out = {k: v for k, v in asdict(self).items() if v is not None}
        if self.object_class is not None:
            out["object_class"] = self.object_class.value
        return out
