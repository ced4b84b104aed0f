"""SDSM encoder and decoder: mapping, round trip within quantisation, splitting, msgCnt, clamps."""

from __future__ import annotations

import math

import pytest

from msight_rsu_bridge import codec
from msight_rsu_bridge.quantize import ddatetime_to_ns
from msight_rsu_bridge.sdsm import SdsmEncoder, decode_sdsm

from .conftest import ORIGIN, T0_NS, make_list, make_object, random_objects

STAMP_NS = T0_NS + 7_000_000  # the bridge encodes 7 ms after publication


def encoder(**kw) -> SdsmEncoder:
    args = {
        "source_id": b"\x01\x02\x03\x04",
        "ref_lat_deg": ORIGIN[0],
        "ref_lon_deg": ORIGIN[1],
        "clock": lambda: STAMP_NS,
    }
    args.update(kw)
    return SdsmEncoder(**args)


def decode_all(frames: list[bytes]) -> list:
    return [o for f in frames for o in decode_sdsm(codec.decode_message(f).value)]


def test_message_fields(frame) -> None:
    frames = encoder(ref_elevation_m=271.3).encode(make_list([make_object(frame, 7, 12.34, -5.67)]))
    assert len(frames) == 1 and frames[0][:2] == b"\x00\x29"
    v = codec.decode_message(frames[0]).value
    assert v["sourceID"] == b"\x01\x02\x03\x04" and v["equipmentType"] == "rsu" and v["msgCnt"] == 0
    assert v["refPos"] == {"lat": 422294100, "long": -837389700, "elevation": 2713}
    assert ddatetime_to_ns(v["sDSMTimeStamp"]) == STAMP_NS // 1_000_000 * 1_000_000
    common = v["objects"][0]["detObjCommon"]
    assert common["objType"] == "vehicle" and common["objTypeCfd"] == 87 and common["objectID"] == 7
    assert common["pos"] == {"offsetX": 123, "offsetY": -57}
    assert common["measurementTime"] == -47  # capture is 40 ms before publication, 47 ms before the stamp
    assert common["speed"] == 556 and common["heading"] == 9876
    assert common["posConfidence"] == {"pos": "a2m", "elevation": "unavailable"}
    assert v["objects"][0]["detObjOptData"] == (
        "detVeh",
        {"vehicleClass": 10, "classConf": 87, "size": {"width": 187, "length": 461}},
    )


@pytest.mark.parametrize("seed", range(5))
def test_round_trip_within_quantisation(frame, seed: int) -> None:
    objects = random_objects(frame, 60, seed)
    decoded = decode_all(encoder().encode(make_list(objects)))
    assert len(decoded) == len(objects)
    for obj, got in zip(objects, decoded, strict=True):
        assert got.object_id == obj.track_id & 0xFFFF
        assert abs(got.x_m - obj.x_m) <= 0.05 + 1e-9 and abs(got.y_m - obj.y_m) <= 0.05 + 1e-9
        assert math.dist((got.lat_deg, got.lon_deg), (obj.lat_deg, obj.lon_deg)) < 2e-6  # < ~0.2 m
        if obj.speed_mps is None:
            assert got.speed_mps is None
        else:
            assert abs(got.speed_mps - obj.speed_mps) <= 0.01 + 1e-9
        if obj.heading_deg is None:
            assert got.heading_deg is None
        else:
            assert abs((got.heading_deg - obj.heading_deg + 180.0) % 360.0 - 180.0) <= 0.00625 + 1e-9
        assert got.object_class == obj.object_class
        assert abs(got.class_confidence - obj.class_confidence) <= 0.005 + 1e-9
        if obj.object_class.value != "motorcyclist_cyclist_pedestrian" and obj.length_m is not None:
            assert abs(got.length_m - obj.length_m) <= 0.005 + 1e-9 and abs(got.width_m - obj.width_m) <= 0.005 + 1e-9
        assert got.time_ns == T0_NS - 40_000_000


@pytest.mark.parametrize(
    ("n", "max_objects", "max_bytes", "messages"),
    [
        (1, 48, 1200, 1),
        (48, 48, 2302, 1),
        (49, 48, 2302, 2),
        (100, 48, 2302, 3),
        (256, 256, 2302, 3),
        (50, 10, 2302, 5),
    ],
)
def test_split_by_count_and_size(frame, n, max_objects, max_bytes, messages) -> None:
    objects = random_objects(frame, n, n)
    enc = encoder(max_objects=max_objects, max_bytes=max_bytes)
    frames = enc.encode(make_list(objects))
    assert len(frames) >= messages
    assert all(len(f) <= max_bytes for f in frames)
    values = [codec.decode_message(f).value for f in frames]
    assert all(len(v["objects"]) <= max_objects for v in values)
    assert [v["msgCnt"] for v in values] == list(range(len(frames)))
    assert len({str(v["sDSMTimeStamp"]) for v in values}) == 1
    assert sorted(o.object_id for o in decode_all(frames)) == sorted(o.track_id & 0xFFFF for o in objects)


@pytest.mark.parametrize("max_bytes", [200, 400, 800])
def test_byte_bound_splits_further(frame, max_bytes: int) -> None:
    frames = encoder(max_bytes=max_bytes).encode(make_list(random_objects(frame, 48, 1)))
    assert len(frames) > 1 and all(len(f) <= max_bytes for f in frames)
    assert sum(len(codec.decode_message(f).value["objects"]) for f in frames) == 48


def test_msg_cnt_wraps_at_128(frame) -> None:
    enc = encoder()
    lst = make_list([make_object(frame, 1, 0.0, 0.0)])
    counts = [codec.decode_message(enc.encode(lst)[0]).value["msgCnt"] for _ in range(130)]
    assert counts[:3] == [0, 1, 2] and counts[127] == 127 and counts[128] == 0 and counts[129] == 1


def test_empty_list_sends_nothing(frame) -> None:
    assert encoder().encode(make_list([])) == []


@pytest.mark.parametrize(
    ("overrides", "field"),
    [({"x_m": 5000.0}, "offsetX"), ({"y_m": -4000.0}, "offsetY"), ({"cov_enu_m2": (1e5, 0.0, 1e5)}, "posConfidence")],
)
def test_out_of_range_values_are_clamped_and_counted(frame, overrides, field) -> None:
    enc = encoder()
    obj = make_object(frame, 1, 0.0, 0.0).model_copy(update=overrides)
    frames = enc.encode(make_list([obj]))
    assert len(frames) == 1
    assert enc.clamps.snapshot().get(field) == 1


def test_measurement_time_is_clamped_for_old_lists(frame) -> None:
    enc = encoder(clock=lambda: T0_NS + 5_000_000_000)
    v = codec.decode_message(enc.encode(make_list([make_object(frame, 1, 0.0, 0.0)]))[0]).value
    assert v["objects"][0]["detObjCommon"]["measurementTime"] == -1500
    assert enc.clamps.snapshot() == {"measurementTime": 1}


def test_vru_and_truck_classes(frame) -> None:
    objs = [make_object(frame, 1, 0, 0, object_class="motorcyclist_cyclist_pedestrian"),
            make_object(frame, 2, 1, 1, object_class="truck_bus_trailer")]  # fmt: skip
    v = codec.decode_message(encoder().encode(make_list(objs))[0]).value
    assert v["objects"][0]["detObjCommon"]["objType"] == "vru" and "detObjOptData" not in v["objects"][0]
    assert v["objects"][1]["detObjOptData"][1]["vehicleClass"] == 25
    assert [o.object_class.value for o in decode_sdsm(v)] == ["motorcyclist_cyclist_pedestrian", "truck_bus_trailer"]


def test_missing_size_is_not_sent(frame) -> None:
    v = codec.decode_message(encoder().encode(make_list([make_object(frame, 1, 0, 0, length_m=None)]))[0]).value
    assert "size" not in v["objects"][0]["detObjOptData"][1]


@pytest.mark.parametrize(
    ("kw", "message"),
    [({"source_id": b"123"}, "4 octets"), ({"max_objects": 0}, "max_objects"), ({"max_objects": 257}, "max_objects")],
)
def test_bad_configuration(kw, message) -> None:
    with pytest.raises(ValueError, match=message):
        encoder(**kw)


def test_decoder_refuses_unavailable_ref_pos(frame) -> None:
    v = codec.decode_message(encoder().encode(make_list([make_object(frame, 1, 0, 0)]))[0]).value
    v["refPos"] = {"lat": 900000001, "long": 1800000001}
    with pytest.raises(codec.V2XCodecError):
        decode_sdsm(v)


def test_msight_messages_stay_on_the_fast_path(frame) -> None:
    from msight_rsu_bridge.bsm import ProxyBsmEncoder

    before = dict(codec.fallbacks)
    objects = random_objects(frame, 80, 9)
    frames = encoder().encode(make_list(objects)) + ProxyBsmEncoder(confirm_after=1).encode(make_list(objects))
    for f in frames:
        decode = codec.decode_message(f)
        assert decode.message_id in (codec.SDSM_ID, codec.BSM_ID)
    assert dict(codec.fallbacks) == before


def test_unavailable_stamp_second_gives_no_object_time(frame) -> None:
    """sDSMTimeStamp.second 65535 is "unavailable": both decoders gave the objects a time 65.5 s
    after the start of the minute instead of none."""
    from msight_rsu_bridge.listener import decode_objects

    v = codec.decode_message(encoder().encode(make_list([make_object(frame, 1, 0, 0)]))[0]).value
    v["sDSMTimeStamp"] = dict(v["sDSMTimeStamp"], second=65535)
    payload = codec.encode_message(codec.SDSM_ID, v)
    assert [o.time_ns for o in decode_sdsm(codec.decode_message(payload).value)] == [None]
    assert [o.time_ns for o in decode_objects(payload)[1]] == [None]  # the columnar path


@pytest.mark.parametrize("heading", [0.0, 0.00624, 359.99, 359.99375, 359.999999])
@pytest.mark.parametrize("xy", [(3276.7, -3276.7), (-3276.7, 3276.7), (0.04, -0.04)])
def test_round_trip_bounds_hold_at_the_range_limits_and_the_heading_wrap(frame, heading, xy) -> None:
    """0.05 m, 0.01 m/s and 0.00625 degree (half a step) at the ends of ObjectDistance and Speed,
    and across the 360 -> 0 wrap of Heading, on both decoding paths."""
    from msight_rsu_bridge.listener import decode_objects

    obj = make_object(frame, 1, *xy, heading_deg=heading, speed_mps=163.8)
    payload = encoder().encode(make_list([obj]))[0]
    for got in (decode_all([payload])[0], decode_objects(payload)[1][0]):
        assert abs(got.x_m - xy[0]) <= 0.05 + 1e-9 and abs(got.y_m - xy[1]) <= 0.05 + 1e-9
        assert abs(got.speed_mps - 163.8) <= 0.01 + 1e-9
        assert 0.0 <= got.heading_deg < 360.0
        assert abs((got.heading_deg - heading + 180.0) % 360.0 - 180.0) <= 0.00625 + 1e-9
