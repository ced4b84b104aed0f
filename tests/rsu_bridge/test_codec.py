"""The ASN.1 module and codec against the ten public vectors; malformed bytes never crash."""

from __future__ import annotations

import json
import random
from pathlib import Path

import pytest

from msight_rsu_bridge import codec, fastuper

# ../shared beside the repository (read-only data): the public vectors and their decoded values.
_V2X = Path(__file__).resolve().parents[3] / "shared" / "v2x"
VECTORS_JSON, VECTORS_TXT = _V2X / "test-vectors-decoded.json", _V2X / "test-vectors.txt"

VECTORS = json.loads(VECTORS_JSON.read_text())


def test_text_and_json_vectors_agree() -> None:
    rows = [line.split("|") for line in VECTORS_TXT.read_text().splitlines() if line and not line.startswith("#")]
    assert len(rows) == 10
    assert {name: hexs.lower() for name, hexs, *_ in rows} == {n: v["uper_hex"].lower() for n, v in VECTORS.items()}


@pytest.mark.parametrize("name", sorted(VECTORS))
def test_vector_decodes_to_expected_values(name: str) -> None:
    vector = VECTORS[name]
    decoded = codec.decode_message(bytes.fromhex(vector["uper_hex"]))
    assert decoded.message_id == vector["messageId"]
    assert decoded.type_name == vector["type"]
    assert codec.to_jsonable(decoded.value) == vector["decoded"]


@pytest.mark.parametrize("name", sorted(VECTORS))
def test_vector_reencodes_to_identical_bytes(name: str) -> None:
    raw = bytes.fromhex(VECTORS[name]["uper_hex"])
    decoded = codec.decode_message(raw)
    assert codec.encode_message(decoded.message_id, decoded.value) == raw


@pytest.mark.parametrize("name", sorted(VECTORS))
def test_vector_json_form_reencodes(name: str) -> None:
    """The JSON layout (CLI output) converts back to the same bytes."""
    vector = VECTORS[name]
    value = codec.from_jsonable(vector["decoded"])
    assert codec.encode_message(vector["messageId"], value) == bytes.fromhex(vector["uper_hex"])


@pytest.mark.parametrize("name", sorted(VECTORS))
def test_fast_path_equals_asn1tools_on_vectors(name: str) -> None:
    raw = bytes.fromhex(VECTORS[name]["uper_hex"])
    message_id, inner = fastuper.decode_frame(raw)
    type_name = codec.MESSAGE_TYPES[message_id]
    reference = codec.decode_type_reference(type_name, inner)
    assert fastuper.DECODERS[type_name](inner) == reference
    if "regional" not in reference:  # the fast encoder leaves regional extensions to asn1tools
        assert fastuper.ENCODERS[type_name](reference) == codec.encode_type_reference(type_name, reference)
    assert fastuper.encode_frame(message_id, inner) == raw


def test_spec_is_compiled_once() -> None:
    assert codec.get_spec() is codec.get_spec()


@pytest.mark.parametrize(
    ("payload", "why"),
    [
        (b"", "empty"),
        (b"\x00", "one octet"),
        (b"\x00\x29", "frame without length"),
        (b"\x00\x29\x05\x01", "length beyond data"),
        (b"\x00\x07\x01\x00", "unsupported messageId"),
        (b"\xff" * 8, "extension bit and garbage"),
        (bytes.fromhex("00292500"), "SDSM cut after the length"),
    ],
)
def test_malformed_payloads_raise_codec_error(payload: bytes, why: str) -> None:
    with pytest.raises(codec.V2XCodecError):
        codec.decode_message(payload)


@pytest.mark.parametrize("name", sorted(VECTORS))
def test_every_truncation_of_a_vector_is_handled(name: str) -> None:
    """Each prefix either decodes or raises V2XCodecError: never another exception."""
    raw = bytes.fromhex(VECTORS[name]["uper_hex"])
    failures = 0
    for cut in range(len(raw)):
        try:
            codec.decode_message(raw[:cut])
        except codec.V2XCodecError:
            failures += 1
    assert failures >= len(raw) // 2  # most prefixes cannot be complete messages


def test_random_bytes_never_crash_the_decoder() -> None:
    rng = random.Random(7)
    outcomes = {"ok": 0, "error": 0}
    for _ in range(3000):
        n = rng.randrange(0, 200)
        head = rng.choice([b"", b"\x00\x29", b"\x00\x14"])
        data = head + bytes(rng.randrange(256) for _ in range(n))
        try:
            codec.decode_message(data)
            outcomes["ok"] += 1
        except codec.V2XCodecError:
            outcomes["error"] += 1
    assert outcomes["error"] > 2000


def test_bit_flips_of_a_vector_never_crash() -> None:
    raw = bytearray(bytes.fromhex(VECTORS["v2xhub_json_veh"]["uper_hex"]))
    for bit in range(len(raw) * 8):
        flipped = bytearray(raw)
        flipped[bit // 8] ^= 0x80 >> (bit % 8)
        try:
            decoded = codec.decode_message(bytes(flipped))
        except codec.V2XCodecError:
            continue
        assert decoded.message_id in codec.MESSAGE_TYPES


@pytest.mark.parametrize(
    ("value", "why"),
    [
        ({"msgCnt": 128}, "msgCnt out of range and fields missing"),
        ({}, "empty"),
    ],
)
def test_invalid_values_raise_codec_error_on_encode(value: dict, why: str) -> None:
    with pytest.raises(codec.V2XCodecError):
        codec.encode_message(codec.SDSM_ID, value)


def test_out_of_range_heading_is_refused_by_both_paths() -> None:
    value = codec.decode_message(bytes.fromhex(VECTORS["v2xhub_sdsm"]["uper_hex"])).value
    value["objects"][0]["detObjCommon"]["heading"] = 28801
    with pytest.raises(fastuper.Unsupported):
        fastuper.encode_sdsm(value)
    with pytest.raises(codec.V2XCodecError):
        codec.encode_message(codec.SDSM_ID, value)


def test_unsupported_message_id_on_encode() -> None:
    with pytest.raises(codec.V2XCodecError):
        codec.encode_message(19, {})
