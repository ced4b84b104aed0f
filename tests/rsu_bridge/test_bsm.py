"""Proxy-BSM encoder: temporary ids, confirmation, expiry, unavailable values, round trip."""

from __future__ import annotations

import math
import random

import pytest

from msight_rsu_bridge import codec
from msight_rsu_bridge.bsm import ProxyBsmEncoder, decode_bsm, resolve_sec_mark

from .conftest import T0_NS, make_list, make_object, random_objects


def seeded_ids(seed: int = 1):
    rng = random.Random(seed)
    return lambda n: rng.randbytes(n)


def decode(frames: list[bytes], ref_ns: int = T0_NS, frame=None):
    return [decode_bsm(codec.decode_message(f).value, ref_ns=ref_ns, frame=frame) for f in frames]


def test_one_bsm_per_confirmed_vehicle_only(frame) -> None:
    enc = ProxyBsmEncoder(confirm_after=2, id_source=seeded_ids())
    objs = [make_object(frame, 1, 0, 0), make_object(frame, 2, 5, 5, object_class="truck_bus_trailer"),
            make_object(frame, 3, 9, 9, object_class="motorcyclist_cyclist_pedestrian")]  # fmt: skip
    assert enc.encode(make_list(objs, 0)) == []  # first sighting: not confirmed yet
    frames = enc.encode(make_list(objs, 1, T0_NS + 100_000_000))
    assert len(frames) == 2 and all(f[:2] == b"\x00\x14" for f in frames)
    assert [o.object_class.value for o in decode(frames)] == ["car", "truck_bus_trailer"]


def test_temporary_id_is_random_stable_and_unique(frame) -> None:
    enc = ProxyBsmEncoder(confirm_after=1, id_source=seeded_ids(3))
    objs = [make_object(frame, i, float(i), 0.0) for i in range(1, 21)]
    ids_per_list = []
    for k in range(5):
        ids_per_list.append([o.temp_id for o in decode(enc.encode(make_list(objs, k, T0_NS + k * 100_000_000)))])
    assert all(ids == ids_per_list[0] for ids in ids_per_list)
    assert len(set(ids_per_list[0])) == 20
    assert enc.temp_id(1) == bytes.fromhex(ids_per_list[0][0])


def test_colliding_random_ids_are_redrawn(frame) -> None:
    draws = iter([b"\xaa\xaa\xaa\xaa", b"\xaa\xaa\xaa\xaa", b"\xbb\xbb\xbb\xbb"])
    enc = ProxyBsmEncoder(confirm_after=1, id_source=lambda n: next(draws))
    ids = [o.temp_id for o in decode(enc.encode(make_list([make_object(frame, 1, 0, 0), make_object(frame, 2, 1, 1)])))]
    assert ids == ["aaaaaaaa", "bbbbbbbb"]


def test_track_forgotten_after_timeout_gets_a_new_id(frame) -> None:
    enc = ProxyBsmEncoder(confirm_after=1, track_timeout_s=1.0, id_source=seeded_ids(4))
    obj = make_object(frame, 9, 0, 0)
    first = decode(enc.encode(make_list([obj], 0, T0_NS)))[0].temp_id
    assert decode(enc.encode(make_list([obj], 1, T0_NS + 900_000_000)))[0].temp_id == first
    enc.encode(make_list([], 2, T0_NS + 3_000_000_000))  # unseen for > 1 s: forgotten
    assert enc.live_tracks == 0
    again = decode(enc.encode(make_list([obj], 3, T0_NS + 3_100_000_000)))[0].temp_id
    assert again != first


def test_msg_cnt_per_track_wraps(frame) -> None:
    enc = ProxyBsmEncoder(confirm_after=1)
    obj = make_object(frame, 1, 0, 0)
    counts = [decode(enc.encode(make_list([obj], k, T0_NS + k * 10_000_000)))[0].msg_cnt for k in range(130)]
    assert counts[:2] == [0, 1] and counts[127] == 127 and counts[128] == 0


def test_core_data_fields(frame) -> None:
    enc = ProxyBsmEncoder(confirm_after=1, elevation_m=271.0)
    obj = make_object(frame, 1, 10.0, 20.0)
    core = codec.decode_message(enc.encode(make_list([obj]))[0]).value["coreData"]
    assert core["secMark"] == ((T0_NS - 40_000_000) // 1_000_000) % 60_000
    assert core["lat"] == round(obj.lat_deg * 1e7) and core["long"] == round(obj.lon_deg * 1e7)
    assert core["elev"] == 2710
    assert core["speed"] == 556 and core["heading"] == 9876 and core["size"] == {"width": 187, "length": 461}
    assert core["accuracy"]["semiMajor"] == 10 and core["accuracy"]["semiMinor"] == 7  # sigma 0.52 / 0.37 m
    assert core["transmission"] == "unavailable" and core["angle"] == 127
    assert core["accelSet"] == {"long": 2001, "lat": 2001, "vert": -127, "yaw": 0}
    assert core["brakes"]["wheelBrakes"] == (b"\x80", 5)


def test_unavailable_when_perception_has_no_value(frame) -> None:
    enc = ProxyBsmEncoder(confirm_after=1)
    obj = make_object(frame, 1, 0, 0, heading_deg=None, speed_mps=None, length_m=None, width_m=None)
    core = codec.decode_message(enc.encode(make_list([obj]))[0]).value["coreData"]
    assert core["speed"] == 8191 and core["heading"] == 28800 and core["elev"] == -4096
    assert core["size"] == {"width": 0, "length": 0}
    got = decode(enc.encode(make_list([obj], 1)))[0]
    assert got.speed_mps is None and got.heading_deg is None and got.length_m is None


@pytest.mark.parametrize("seed", range(4))
def test_round_trip_within_quantisation(frame, seed: int) -> None:
    objects = [o for o in random_objects(frame, 40, seed) if o.object_class.value != "motorcyclist_cyclist_pedestrian"]
    got = decode(ProxyBsmEncoder(confirm_after=1).encode(make_list(objects)), frame=frame)
    assert len(got) == len(objects)
    for obj, dec in zip(objects, got, strict=True):
        assert abs(dec.lat_deg - obj.lat_deg) <= 0.5e-7 + 1e-12 and abs(dec.lon_deg - obj.lon_deg) <= 0.5e-7 + 1e-12
        assert math.hypot(dec.x_m - obj.x_m, dec.y_m - obj.y_m) < 0.02
        assert (dec.speed_mps is None) == (obj.speed_mps is None)
        if obj.speed_mps is not None:
            assert abs(dec.speed_mps - obj.speed_mps) <= 0.01 + 1e-9
        if obj.heading_deg is not None:
            assert abs((dec.heading_deg - obj.heading_deg + 180.0) % 360.0 - 180.0) <= 0.00625 + 1e-9
        assert dec.object_class == obj.object_class
        assert dec.time_ns == T0_NS - 40_000_000


def test_speed_out_of_range_is_clamped_and_counted(frame) -> None:
    enc = ProxyBsmEncoder(confirm_after=1)
    obj = make_object(frame, 1, 0, 0).model_copy(update={"speed_mps": 500.0, "lat_deg": -90.0, "lon_deg": -180.0})
    core = codec.decode_message(enc.encode(make_list([obj]))[0]).value["coreData"]
    assert core["speed"] == 8190 and core["long"] == -1799999999
    assert enc.clamps.snapshot() == {"speed": 1, "long": 1}


@pytest.mark.parametrize(
    ("sec_mark", "ref_ms", "expected_ms"),
    [
        (30_000, 60_020_000, 60_030_000),  # 10 s after the reference, same minute
        (59_000, 60_020_000, 59_999_000),  # 21 s before: the previous minute
        (1_000, 60_059_000, 60_061_000),  # 2 s after: the next minute
        (65535, 60_000_000, None),  # unavailable
    ],
)
def test_resolve_sec_mark(sec_mark, ref_ms, expected_ms) -> None:
    got = resolve_sec_mark(sec_mark, ref_ms * 1_000_000)
    assert got == (None if expected_ms is None else expected_ms * 1_000_000)


def test_confirm_after_must_be_positive() -> None:
    with pytest.raises(ValueError):
        ProxyBsmEncoder(confirm_after=0)


def test_perception_restart_gives_every_track_a_new_id(frame) -> None:
    """A restarted edge-perception numbers its lists (seq) and its tracks from the start again:
    track 1 of the new run is another vehicle, which inherited the old track 1's temporary id and
    msgCnt sequence while the old entry had not yet timed out."""
    enc = ProxyBsmEncoder(confirm_after=1, track_timeout_s=10.0, id_source=seeded_ids(5))
    old = decode(enc.encode(make_list([make_object(frame, 1, 0, 0)], 500, T0_NS)))[0]
    new = decode(enc.encode(make_list([make_object(frame, 1, 50, 50)], 0, T0_NS + 3_000_000_000)))[0]
    assert new.temp_id != old.temp_id and new.msg_cnt == 0
    assert enc.live_tracks == 1
    # Lists of one run keep their ids.
    again = decode(enc.encode(make_list([make_object(frame, 1, 51, 51)], 1, T0_NS + 3_100_000_000)))[0]
    assert again.temp_id == new.temp_id and again.msg_cnt == 1
