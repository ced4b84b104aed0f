"""RSU emulator and vehicle-side listener over real loopback UDP; bad input is counted, not fatal."""

from __future__ import annotations

import random
import socket
import time

import pytest

from msight_rsu_bridge import codec
from msight_rsu_bridge.emulator import EmulatorThread, RsuEmulator, parse_address
from msight_rsu_bridge.immediate_forward import ImmediateForward
from msight_rsu_bridge.listener import V2XListener
from msight_rsu_bridge.measurement import LatencyMatcher, digest, pack_record, unpack_record
from msight_rsu_bridge.sdsm import SdsmEncoder
from tests.support import wait_for

from .conftest import ORIGIN, make_list, make_object


def sdsm_frames(frame, n_objects: int = 3) -> list[bytes]:
    enc = SdsmEncoder(source_id=b"\x00\x00\x00\x01", ref_lat_deg=ORIGIN[0], ref_lon_deg=ORIGIN[1])
    return enc.encode(make_list([make_object(frame, i, float(i), 2.0 * i) for i in range(1, n_objects + 1)]))


def datagram(payload: bytes, msg_type: str = "SDSM") -> bytes:
    return ImmediateForward(
        msg_type=msg_type, psid=0x8010, priority=7, tx_mode="CONT", tx_channel=183, payload=payload
    ).to_datagram()


def send(addr, data: bytes) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.sendto(data, addr)


@pytest.mark.parametrize(
    ("data", "kind"),
    [
        (b"garbage", "malformed_datagram"),
        (datagram(b"\x00\x29\x7f"), "malformed_payload"),  # frame length beyond data
        (datagram(b"\x00\x14\x01\x00", "SDSM"), "malformed_payload"),  # a BSM frame announced as SDSM
    ],
)
def test_emulator_check_counts_problems(data: bytes, kind: str) -> None:
    emulator = RsuEmulator([("127.0.0.1", 9)])
    assert emulator.check(data) is None
    assert getattr(emulator.stats, kind) == 1


def test_emulator_check_accepts_a_valid_datagram(frame) -> None:
    payload = sdsm_frames(frame)[0]
    assert RsuEmulator([("127.0.0.1", 9)]).check(datagram(payload)) == payload


def test_emulator_forwards_payloads_to_every_listener(frame) -> None:
    frames = sdsm_frames(frame)
    with V2XListener() as a, V2XListener() as b:
        with EmulatorThread(RsuEmulator([a.address, b.address])) as emu:
            for f in frames:
                send(emu.address, datagram(f))
            assert wait_for(lambda: a.stats.sdsm == len(frames) and b.stats.sdsm == len(frames))
            assert emu.emulator.stats.forwarded == len(frames)
    assert a.stats.objects == 3 and a.stats.malformed == 0


def test_emulator_delay_and_loss(frame) -> None:
    payload = sdsm_frames(frame)[0]
    with V2XListener() as lst:
        with EmulatorThread(RsuEmulator([lst.address], delay_ms=80.0)) as emu:
            t = time.monotonic()
            send(emu.address, datagram(payload))
            assert wait_for(lambda: lst.stats.sdsm == 1)
            assert time.monotonic() - t >= 0.075
        with EmulatorThread(RsuEmulator([lst.address], loss=0.5, seed=1)) as emu:
            for _ in range(200):
                send(emu.address, datagram(payload))
            assert wait_for(lambda: emu.emulator.stats.received == 200)
            stats = emu.emulator.stats
            assert 60 < stats.lost < 140
            assert wait_for(lambda: lst.stats.sdsm == 1 + stats.forwarded - stats.lost)


def test_random_and_truncated_datagrams_never_stop_the_emulator(frame) -> None:
    payload = sdsm_frames(frame)[0]
    good = datagram(payload)
    rng = random.Random(11)
    bad = [rng.randbytes(rng.randrange(0, 300)) for _ in range(150)]
    bad += [good[:cut] for cut in range(0, len(good) - 1, 7)]
    bad += [datagram(payload[:cut]) for cut in range(1, len(payload))]
    with V2XListener() as lst:
        with EmulatorThread(RsuEmulator([lst.address])) as emu:
            for data in bad:
                send(emu.address, data)
            send(emu.address, good)
            assert wait_for(lambda: lst.stats.sdsm >= 1 and emu.emulator.stats.received == len(bad) + 1), (
                len(bad),
                emu.emulator.stats,
                lst.stats,
            )
            stats = emu.emulator.stats
            assert stats.malformed_datagram + stats.malformed_payload + stats.forwarded == len(bad) + 1
            assert stats.malformed_datagram > 100


def test_listener_counts_malformed_payloads_and_keeps_going(frame) -> None:
    payload = sdsm_frames(frame)[0]
    rng = random.Random(5)
    junk = [rng.randbytes(rng.randrange(1, 120)) for _ in range(100)] + [
        payload[:cut] for cut in range(1, len(payload) - 1)
    ]
    with V2XListener() as lst:
        for data in junk:
            send(lst.address, data)
        send(lst.address, payload)
        # received is counted before a payload is decoded: wait for the decode as well (a busy box
        # ran the assertions between the two)
        assert wait_for(lambda: lst.stats.received == len(junk) + 1 and lst.stats.sdsm >= 1), lst.stats
        assert lst.stats.malformed >= len(junk) - 5


def test_latency_records_match_in_either_order() -> None:
    m = LatencyMatcher()
    m.on_t0(b"a" * 8, 100, 100)
    m.on_t1(b"a" * 8, 350)
    m.on_t1(b"b" * 8, 900)
    m.on_t0(b"b" * 8, 400, 950)
    assert m.latencies_ns == [250, 500]
    assert m.pending_t0() == 0


def test_latency_matcher_is_bounded() -> None:
    m = LatencyMatcher(ttl_ns=1000, max_pending=10)
    for i in range(100):
        m.on_t0(i.to_bytes(8, "big"), i * 10, i * 10)
    assert m.pending_t0() <= 10


def test_measurement_record_round_trip() -> None:
    payload = b"\x00\x29\x01\x02"
    assert unpack_record(pack_record(payload, 123456789)) == (digest(payload), 123456789)
    with pytest.raises(ValueError):
        unpack_record(b"MSLT" + b"\x00" * 10)


def test_listener_measures_latency_from_records(frame) -> None:
    payload = sdsm_frames(frame)[0]
    with V2XListener(measure_listen=("127.0.0.1", 0)) as lst:
        t0 = time.time_ns()
        send(lst.measure_address, pack_record(payload, t0))
        send(lst.measure_address, b"not a record")
        send(lst.address, payload)
        assert wait_for(lambda: len(lst.matcher.latencies_ns) == 1)
        assert 0 < lst.matcher.latencies_ns[0] < 5_000_000_000
        assert lst.stats.malformed_records == 1


@pytest.mark.parametrize(
    ("text", "ok"),
    [
        ("127.0.0.1:1516", True),
        ("localhost:0", True),
        ("1516", False),
        (":80", False),
        ("h:99999", False),
        ("h:x", False),
    ],
)
def test_parse_address(text: str, ok: bool) -> None:
    if ok:
        assert parse_address(text)[1] == int(text.rsplit(":", 1)[1])
    else:
        with pytest.raises(ValueError):
            parse_address(text)


@pytest.mark.parametrize(("kw", "message"), [({"loss": 1.5}, "loss"), ({"delay_ms": -1.0}, "delay")])
def test_emulator_refuses_bad_parameters(kw, message) -> None:
    with pytest.raises(ValueError, match=message):
        RsuEmulator([("127.0.0.1", 9)], **kw)


def test_decode_objects_of_a_bsm_vector() -> None:
    from msight_rsu_bridge.listener import decode_objects

    raw = bytes.fromhex(
        "00143d604043030280ffdbfba868b3584ec40824646400320032000c888fc834e37fff0aaa960fa0040d082408801148d693a431ad275c7c6b49d9e8d693b60e"
    )
    frame_, objects = decode_objects(raw)
    assert frame_.message_id == codec.BSM_ID and objects[0].temp_id == "010c0c0a"
    assert objects[0].lat_deg == pytest.approx(3.8954961) and objects[0].speed_mps == pytest.approx(2.0)
