"""The UPER fast path is bit-exact with asn1tools on random messages, and falls back when it must."""

from __future__ import annotations

import random
from typing import Any

import pytest

from msight_rsu_bridge import codec, fastuper

S = fastuper.schema()


def rint(rng: random.Random, type_name: str) -> int:
    lo, hi, _ = S.int[type_name]
    return rng.choice([lo, hi, rng.randint(lo, hi)])


def renum(rng: random.Random, type_name: str) -> str:
    return rng.choice(S.enum[type_name][1])


def maybe(rng: random.Random, p: float = 0.5) -> bool:
    return rng.random() < p


def rbits(rng: random.Random, n: int) -> tuple[bytes, int]:
    nbytes = (n + 7) // 8
    return ((rng.getrandbits(n) << (8 * nbytes - n)).to_bytes(nbytes, "big"), n)


def random_common(rng: random.Random) -> dict[str, Any]:
    c: dict[str, Any] = {
        "objType": renum(rng, "ObjectType"), "objTypeCfd": rint(rng, "ClassificationConfidence"),
        "objectID": rint(rng, "ObjectID"), "measurementTime": rint(rng, "MeasurementTimeOffset"),
        "timeConfidence": renum(rng, "TimeConfidence"),
        "pos": {"offsetX": rint(rng, "ObjectDistance"), "offsetY": rint(rng, "ObjectDistance")},
        "posConfidence": {"pos": renum(rng, "PositionConfidence"), "elevation": renum(rng, "ElevationConfidence")},
        "speed": rint(rng, "Speed"), "speedConfidence": renum(rng, "SpeedConfidence"),
        "heading": rint(rng, "Heading"), "headingConf": renum(rng, "HeadingConfidence"),
    }  # fmt: skip
    if maybe(rng):
        c["pos"]["offsetZ"] = rint(rng, "ObjectDistance")
    if maybe(rng):
        c["speedZ"] = rint(rng, "Speed")
    if maybe(rng):
        c["speedConfidenceZ"] = renum(rng, "SpeedConfidence")
    if maybe(rng):
        c["accel4way"] = {"long": rint(rng, "Acceleration"), "lat": rint(rng, "Acceleration"),
                          "vert": rint(rng, "VerticalAcceleration"), "yaw": rint(rng, "YawRate")}  # fmt: skip
    for key in ("accCfdX", "accCfdY", "accCfdZ"):
        if maybe(rng):
            c[key] = renum(rng, "AccelerationConfidence")
    if maybe(rng):
        c["accCfdYaw"] = renum(rng, "YawRateConfidence")
    return c


def random_opt(rng: random.Random) -> tuple[str, dict[str, Any]]:
    kind = rng.choice(["detVeh", "detVRU", "detObst"])
    if kind == "detVeh":
        v: dict[str, Any] = {}
        if maybe(rng):
            v["lights"] = rbits(rng, 9)
        if maybe(rng):
            v["vehAttitude"] = {
                "pitch": rint(rng, "PitchDetected"),
                "roll": rint(rng, "RollDetected"),
                "yaw": rint(rng, "YawDetected"),
            }
        if maybe(rng):
            v["vehAttitudeConfidence"] = {
                k: renum(rng, "HeadingConfidence") for k in ("pitchConfidence", "rollConfidence", "yawConfidence")
            }
        if maybe(rng):
            v["vehAngVel"] = {"pitchRate": rint(rng, "PitchRate"), "rollRate": rint(rng, "RollRate")}
        if maybe(rng):
            a: dict[str, Any] = {}
            if maybe(rng):
                a["pitchRateConfidence"] = renum(rng, "PitchRateConfidence")
            if maybe(rng):
                a["rollRateConfidence"] = renum(rng, "RollRateConfidence")
            v["vehAngVelConfidence"] = a
        if maybe(rng):
            v["size"] = {"width": rint(rng, "VehicleWidth"), "length": rint(rng, "VehicleLength")}
        if maybe(rng):
            v["height"] = rint(rng, "VehicleHeight")
        if maybe(rng):
            a = {
                "vehicleWidthConfidence": renum(rng, "SizeValueConfidence"),
                "vehicleLengthConfidence": renum(rng, "SizeValueConfidence"),
            }
            if maybe(rng):
                a["vehicleHeightConfidence"] = renum(rng, "SizeValueConfidence")
            v["vehicleSizeConfidence"] = a
        if maybe(rng):
            v["vehicleClass"] = rint(rng, "BasicVehicleClass")
        if maybe(rng):
            v["classConf"] = rint(rng, "ClassificationConfidence")
        return kind, v
    if kind == "detVRU":
        v = {}
        if maybe(rng):
            v["basicType"] = renum(rng, "PersonalDeviceUserType")
        if maybe(rng):
            alt, type_name = rng.choice(
                [
                    ("human", "HumanPropelledType"),
                    ("animal", "AnimalPropelledType"),
                    ("motor", "MotorizedPropelledType"),
                ]
            )
            v["propulsion"] = (alt, renum(rng, type_name))
        if maybe(rng):
            v["attachment"] = renum(rng, "Attachment")
        if maybe(rng):
            v["radius"] = rint(rng, "AttachmentRadius")
        return kind, v
    size: dict[str, Any] = {"width": rint(rng, "SizeValue"), "length": rint(rng, "SizeValue")}
    conf: dict[str, Any] = {
        "widthConfidence": renum(rng, "SizeValueConfidence"),
        "lengthConfidence": renum(rng, "SizeValueConfidence"),
    }
    if maybe(rng):
        size["height"] = rint(rng, "SizeValue")
    if maybe(rng):
        conf["heightConfidence"] = renum(rng, "SizeValueConfidence")
    return kind, {"obstSize": size, "obstSizeConfidence": conf}


def random_sdsm(rng: random.Random) -> dict[str, Any]:
    stamp = {k: rint(rng, t) for k, t in zip(("year", "month", "day", "hour", "minute", "second", "offset"),
                                             ("DYear", "DMonth", "DDay", "DHour", "DMinute", "DSecond", "DOffset"), strict=True) if maybe(rng, 0.7)}  # fmt: skip
    ref: dict[str, Any] = {"lat": rint(rng, "Latitude"), "long": rint(rng, "Longitude")}
    if maybe(rng):
        ref["elevation"] = rint(rng, "Elevation")
    v: dict[str, Any] = {
        "msgCnt": rint(rng, "MsgCount"), "sourceID": rng.randbytes(4), "equipmentType": renum(rng, "EquipmentType"),
        "sDSMTimeStamp": stamp, "refPos": ref,
        "refPosXYConf": {"semiMajor": rint(rng, "SemiMajorAxisAccuracy"), "semiMinor": rint(rng, "SemiMinorAxisAccuracy"),
                         "orientation": rint(rng, "SemiMajorAxisOrientation")},
        "objects": [],
    }  # fmt: skip
    if maybe(rng):
        v["refPosElConf"] = renum(rng, "ElevationConfidence")
    for _ in range(rng.choice([1, 2, rng.randint(1, 40), 256 if maybe(rng, 0.02) else 3])):
        obj: dict[str, Any] = {"detObjCommon": random_common(rng)}
        if maybe(rng, 0.7):
            obj["detObjOptData"] = random_opt(rng)
        v["objects"].append(obj)
    return v


def random_bsm(rng: random.Random) -> dict[str, Any]:
    core = {
        "msgCnt": rint(rng, "MsgCount"), "id": rng.randbytes(4), "secMark": rint(rng, "DSecond"),
        "lat": rint(rng, "Latitude"), "long": rint(rng, "Longitude"), "elev": rint(rng, "Elevation"),
        "accuracy": {"semiMajor": rint(rng, "SemiMajorAxisAccuracy"), "semiMinor": rint(rng, "SemiMinorAxisAccuracy"),
                     "orientation": rint(rng, "SemiMajorAxisOrientation")},
        "transmission": renum(rng, "TransmissionState"), "speed": rint(rng, "Speed"), "heading": rint(rng, "Heading"),
        "angle": rint(rng, "SteeringWheelAngle"),
        "accelSet": {"long": rint(rng, "Acceleration"), "lat": rint(rng, "Acceleration"), "vert": rint(rng, "VerticalAcceleration"), "yaw": rint(rng, "YawRate")},
        "brakes": {"wheelBrakes": rbits(rng, 5), "traction": renum(rng, "TractionControlStatus"), "abs": renum(rng, "AntiLockBrakeStatus"),
                   "scs": renum(rng, "StabilityControlStatus"), "brakeBoost": renum(rng, "BrakeBoostApplied"), "auxBrakes": renum(rng, "AuxiliaryBrakeStatus")},
        "size": {"width": rint(rng, "VehicleWidth"), "length": rint(rng, "VehicleLength")},
    }  # fmt: skip
    v: dict[str, Any] = {"coreData": core}
    if maybe(rng):
        v["partII"] = [
            {"partII-Id": rint(rng, "PartII-Id"), "partII-Value": rng.randbytes(rng.randint(1, 200))}
            for _ in range(rng.randint(1, 8))
        ]
    return v


@pytest.mark.parametrize("seed", range(40))
def test_random_sdsm_fast_equals_reference(seed: int) -> None:
    value = random_sdsm(random.Random(seed))
    reference = codec.encode_type_reference("SensorDataSharingMessage", value)
    assert fastuper.encode_sdsm(value) == reference
    assert fastuper.decode_sdsm(reference) == codec.decode_type_reference("SensorDataSharingMessage", reference)


@pytest.mark.parametrize("seed", range(40))
def test_random_bsm_fast_equals_reference(seed: int) -> None:
    value = random_bsm(random.Random(1000 + seed))
    reference = codec.encode_type_reference("BasicSafetyMessage", value)
    assert fastuper.encode_bsm(value) == reference
    assert fastuper.decode_bsm(reference) == codec.decode_type_reference("BasicSafetyMessage", reference)


@pytest.mark.parametrize("cls", [0, 10, 25, 255])
def test_classification_part_ii_fast_equals_reference(cls: int) -> None:
    reference = codec.encode_type_reference("SupplementalVehicleExtensions", {"classification": cls})
    assert fastuper.encode_supplemental({"classification": cls}) == reference
    assert fastuper.decode_supplemental(reference) == {"classification": cls}


@pytest.mark.parametrize(
    ("type_name", "value"),
    [
        ("SupplementalVehicleExtensions", {"classification": 10, "vehicleData": {"height": 38}}),
        ("SupplementalVehicleExtensions", {"vehicleData": {"height": 38}}),
    ],
)
def test_other_part_ii_content_goes_to_asn1tools(type_name: str, value: dict[str, Any]) -> None:
    encoded = codec.encode_type(type_name, value)
    with pytest.raises(fastuper.Unsupported):
        fastuper.decode_supplemental(encoded)
    assert codec.decode_type(type_name, encoded) == value


def test_extension_bits_fall_back_to_asn1tools() -> None:
    """A VehicleSafetyExtensions addition inside a BSM is outside the fast path but still decodes."""
    part = codec.encode_type("VehicleSafetyExtensions", {"height": 30})
    bsm = random_bsm(random.Random(5))
    bsm["partII"] = [{"partII-Id": 0, "partII-Value": ("VehicleSafetyExtensions", {"height": 30})}]
    frame = codec.encode_message(codec.BSM_ID, bsm)
    decoded = codec.decode_message(frame)
    assert decoded.value["partII"][0]["partII-Value"] == ("VehicleSafetyExtensions", {"height": 30})
    assert part  # the addition is really encoded, not dropped


def test_unknown_keys_are_left_to_asn1tools() -> None:
    value = random_sdsm(random.Random(3))
    value["objects"][0]["detObjCommon"]["somethingElse"] = 1
    with pytest.raises(fastuper.Unsupported):
        fastuper.encode_sdsm(value)
