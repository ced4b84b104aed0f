"""The bridge core in-process: validation at the subscriber, Immediate Forward to every RSU, counters."""

from __future__ import annotations

import json
import socket
import time
from pathlib import Path

import pytest

from msight_rsu_bridge import codec
from msight_rsu_bridge.immediate_forward import parse
from msight_rsu_bridge.service import Bridge
from msight_rsu_bridge.settings import Settings
from msight_shared.site import load_site

from .conftest import SITE_ID, make_list, make_object, random_objects


@pytest.fixture()
def rsu_sockets():
    socks = []
    for _ in range(2):
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("127.0.0.1", 0))
        s.settimeout(2.0)
        socks.append(s)
    try:
        yield socks
    finally:
        for s in socks:
            s.close()


def bridge_for(site_path: Path, rsu_sockets, **kw) -> Bridge:
    rsus = [{"name": f"rsu{i}", "host": "127.0.0.1", "port": s.getsockname()[1]} for i, s in enumerate(rsu_sockets)]
    settings = Settings(site=site_path, rsus=rsus, **kw)
    return Bridge(settings, load_site(site_path))


def drain(sock: socket.socket) -> list[bytes]:
    out = []
    sock.settimeout(0.3)
    try:
        while True:
            out.append(sock.recv(65535))
    except TimeoutError:
        return out


def test_every_message_goes_to_every_rsu_with_per_type_parameters(site_path, rsu_sockets, frame) -> None:
    bridge = bridge_for(site_path, rsu_sockets, formats=["sdsm", "bsm"], bsm={"confirm_after": 1, "channel": 172, "psid": "0x20"},
                        sdsm={"psid": "0x8010", "channel": 183, "priority": 5, "tx_mode": "ALT"})  # fmt: skip
    try:
        objects = [
            make_object(frame, 1, 1.0, 2.0),
            make_object(frame, 2, -3.0, 4.0, object_class="motorcyclist_cyclist_pedestrian"),
        ]
        bridge.handle_payload(make_list(objects).to_wire())
        for sock in rsu_sockets:
            messages = [parse(d) for d in drain(sock)]
            kinds = sorted((m.msg_type, m.psid, m.tx_channel, m.priority, m.tx_mode) for m in messages)
            assert kinds == [("BSM", 0x20, 172, 7, "CONT"), ("SDSM", 0x8010, 183, 5, "ALT")]
            for m in messages:
                assert codec.decode_message(m.payload).message_id == (
                    codec.SDSM_ID if m.msg_type == "SDSM" else codec.BSM_ID
                )
        status = bridge.status()
        assert status["messages"] == {"sdsm": 1, "bsm": 1}
        assert status["datagrams_sent"] == 4 and status["drops"] == 0
        assert status["bytes"]["sdsm"] > 0 and status["bytes"]["bsm"] > 0
        assert json.loads(json.dumps(status)) == status
    finally:
        bridge.close()


def _bad_payloads(frame) -> list[tuple[bytes, str]]:
    good = make_list([make_object(frame, 1, 1.25, 2.0)]).to_wire()
    assert b'"x_m":1.25' in good
    return [
        (good.replace(b'"x_m":1.25', b'"x_m":NaN'), "NaN"),
        (good.replace(b'"x_m":1.25', b'"x_m":Infinity'), "infinity"),
        (good.replace(b'"x_m":1.25', b'"x_m":-Infinity'), "-infinity"),
        (good.replace(b'"x_m":1.25,', b""), "missing field"),
        (good.replace(b'"site_id"', b'"site"'), "wrong key"),
        (b"{not json", "not JSON"),
        (b"", "empty"),
        (good.replace(b'"heading_deg":123.456', b'"heading_deg":400.0'), "heading out of range"),
    ]


def test_invalid_lists_are_rejected_before_the_encoder(site_path, rsu_sockets, frame) -> None:
    bridge = bridge_for(site_path, rsu_sockets)
    try:
        bad = _bad_payloads(frame)
        for payload, _ in bad:
            bridge.handle_payload(payload)
        assert bridge.stats.lists_rejected == len(bad)
        assert bridge.stats.lists_in == 0 and bridge.status()["messages"] == {}
        assert drain(rsu_sockets[0]) == []
    finally:
        bridge.close()


def test_list_of_another_site_is_dropped(site_path, rsu_sockets, frame) -> None:
    bridge = bridge_for(site_path, rsu_sockets)
    try:
        bridge.handle_payload(make_list([make_object(frame, 1, 0, 0)], site_id="other-site").to_wire())
        assert bridge.stats.lists_wrong_site == 1 and bridge.stats.lists_in == 0
    finally:
        bridge.close()


def test_clamps_are_reported(site_path, rsu_sockets, frame) -> None:
    bridge = bridge_for(site_path, rsu_sockets)
    try:
        bridge.handle_payload(make_list([make_object(frame, 1, 9000.0, 0.0)], t_ns=time.time_ns()).to_wire())
        assert bridge.status()["clamps"] == {"offsetX": 1}
    finally:
        bridge.close()


@pytest.mark.parametrize(
    ("sdsm", "expected"),
    [
        ({}, {"semiMajor": 255, "semiMinor": 255, "orientation": 65535}),  # not configured: unavailable
        ({"ref_semi_major_m": 0.5}, {"semiMajor": 10, "semiMinor": 10, "orientation": 0}),  # a circle
        # An ellipse of unknown orientation: was sent with orientation 0, "major axis north-south".
        ({"ref_semi_major_m": 2.0, "ref_semi_minor_m": 1.0}, {"semiMajor": 40, "semiMinor": 20, "orientation": 65535}),
    ],
)
def test_ref_pos_accuracy_claims_no_orientation_it_was_not_given(site_path, rsu_sockets, frame, sdsm, expected) -> None:
    bridge = bridge_for(site_path, rsu_sockets, sdsm=sdsm)
    try:
        assert bridge.sdsm is not None
        v = codec.decode_message(bridge.sdsm.encode(make_list([make_object(frame, 1, 0, 0)]))[0]).value
        assert v["refPosXYConf"] == expected
    finally:
        bridge.close()


def test_site_rsus_are_used_without_override(site_path, frame) -> None:
    site = load_site(site_path).model_copy(update={"rsus": []})
    bridge = Bridge(Settings(site=site_path), site)
    try:
        bridge.handle_payload(make_list(random_objects(frame, 5, 1)).to_wire())
        assert bridge.status()["messages"] == {"sdsm": 1} and bridge.stats.datagrams_sent == 0
    finally:
        bridge.close()


def test_unreachable_rsu_counts_drops(site_path, frame) -> None:
    settings = Settings(site=site_path, rsus=[{"name": "bad", "host": "256.0.0.1", "port": 1516}])
    bridge = Bridge(settings, load_site(site_path))
    try:
        bridge.handle_payload(make_list([make_object(frame, 1, 0, 0)]).to_wire())
        assert bridge.status()["send_drops"] == 1 and bridge.status()["drops"] == 1
    finally:
        bridge.close()


def test_site_id_constant() -> None:
    assert SITE_ID == "test-site"


def test_a_bug_in_handling_costs_one_list_not_the_subscription(site_path, rsu_sockets, frame, monkeypatch) -> None:
    bridge = bridge_for(site_path, rsu_sockets)
    try:
        calls = []

        def broken(vehicles):
            calls.append(vehicles.seq)
            raise RuntimeError("simulated bug")

        monkeypatch.setattr(bridge, "process", broken)
        bridge.on_sample(make_list([make_object(frame, 1, 0, 0)], seq=5, t_ns=time.time_ns()).to_wire())
        assert calls == [5] and bridge.status()["internal_errors"] == 1
    finally:
        bridge.close()
