"""Immediate Forward datagrams: exact format, round trip, and a table of malformed inputs."""

from __future__ import annotations

import pytest

from msight_rsu_bridge.immediate_forward import ImmediateForward, ImmediateForwardError, parse

MESSAGE = ImmediateForward(
    msg_type="SDSM", psid=0x8010, priority=7, tx_mode="CONT", tx_channel=183, payload=bytes.fromhex("00290a0102")
)
TEXT = (
    "Version=0.7\nType=SDSM\nPSID=0x8010\nPriority=7\nTxMode=CONT\nTxChannel=183\nTxInterval=0\n"
    "DeliveryStart=\nDeliveryStop=\nSignature=False\nEncryption=False\nPayload=00290A0102\n"
)


def test_exact_datagram_text() -> None:
    assert MESSAGE.to_datagram().decode() == TEXT


def test_round_trip() -> None:
    msg = ImmediateForward(msg_type="BSM", psid=0x20, priority=0, tx_mode="ALT", tx_channel=172, payload=b"\x00\x14\x01\x02",
                           tx_interval=5, signature=True, encryption=False)  # fmt: skip
    assert parse(msg.to_datagram()) == msg


def test_crlf_and_blank_lines_are_accepted() -> None:
    assert parse(TEXT.replace("\n", "\r\n").encode() + b"\r\n\r\n") == MESSAGE


def _replace(key: str, value: str | None) -> bytes:
    lines = [line for line in TEXT.splitlines() if not line.startswith(key + "=")]
    if value is not None:
        lines.append(f"{key}={value}")
    return ("\n".join(lines) + "\n").encode()


@pytest.mark.parametrize(
    ("datagram", "message"),
    [
        (b"", "missing fields"),
        (b"\xff\xfe\x00", "not ASCII"),
        (b"hello world", "without '='"),
        (_replace("Version", "0.6"), "Version"),
        (_replace("Type", "FOO"), "Type"),
        (_replace("PSID", "8010"), "PSID"),
        (_replace("PSID", "0xZZ"), "PSID"),
        (_replace("Priority", "8"), "Priority"),
        (_replace("Priority", "-1"), "Priority"),
        (_replace("TxMode", "BURST"), "TxMode"),
        (_replace("TxChannel", "abc"), "TxChannel"),
        (_replace("Signature", "yes"), "Signature"),
        (_replace("Payload", ""), "Payload"),
        (_replace("Payload", "0029A"), "Payload"),
        (_replace("Payload", "zz"), "Payload"),
        (_replace("Payload", "00" * 3000), "longer"),
        (_replace("Encryption", None), "missing"),
        (TEXT.encode() + b"Payload=00\n", "repeated"),
        (TEXT.encode() + b"Color=red\n", "unknown field"),
        (b"x" * 70000, "too large"),
    ],
)
def test_malformed_datagrams(datagram: bytes, message: str) -> None:
    with pytest.raises(ImmediateForwardError, match=message):
        parse(datagram)
