"""RSU 4.1 "Immediate Forward" UDP datagrams: format (bridge side) and parse (emulator side).

One datagram per message, newline-separated ``Key=Value`` text fields in a fixed order, the UPER
MessageFrame as upper-case hex in ``Payload``. ``parse`` validates every field and raises
``ImmediateForwardError`` (a ValueError) naming the first problem: the emulator counts and logs
it and never crashes on a bad datagram.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Literal

VERSION = "0.7"
DEFAULT_PORT = 1516
MAX_DATAGRAM_BYTES = 65507  # IPv4 UDP payload limit
MAX_PAYLOAD_BYTES = 2302  # J2735 MessageFrame cap in practice; a larger Payload is malformed

TxMode = Literal["CONT", "ALT"]
MESSAGE_TYPES = ("BSM", "SDSM", "SPAT", "MAP", "TIM", "RSA", "PSM", "SRM", "SSM")
_FIELDS = (
    "Version", "Type", "PSID", "Priority", "TxMode", "TxChannel", "TxInterval",
    "DeliveryStart", "DeliveryStop", "Signature", "Encryption", "Payload",
)  # fmt: skip
_PSID_RE = re.compile(r"^0x[0-9A-Fa-f]{1,8}$")


class ImmediateForwardError(ValueError):
    """A datagram that is not a well-formed Immediate Forward message."""


@dataclass(frozen=True)
class ImmediateForward:
    """One Immediate Forward message. ``psid`` is an integer (written as 0x hex)."""

    msg_type: str
    psid: int
    priority: int
    tx_mode: TxMode
    tx_channel: int
    payload: bytes
    tx_interval: int = 0
    delivery_start: str = ""
    delivery_stop: str = ""
    signature: bool = False
    encryption: bool = False

    def to_datagram(self) -> bytes:
        """The UDP payload, ASCII; fields in the order RSUs expect."""
        lines = (
            f"Version={VERSION}",
            f"Type={self.msg_type}",
            f"PSID=0x{self.psid:X}",
            f"Priority={self.priority}",
            f"TxMode={self.tx_mode}",
            f"TxChannel={self.tx_channel}",
            f"TxInterval={self.tx_interval}",
            f"DeliveryStart={self.delivery_start}",
            f"DeliveryStop={self.delivery_stop}",
            f"Signature={'True' if self.signature else 'False'}",
            f"Encryption={'True' if self.encryption else 'False'}",
            f"Payload={self.payload.hex().upper()}",
        )
        return ("\n".join(lines) + "\n").encode("ascii")


def _bool(key: str, text: str) -> bool:
    if text not in ("True", "False"):
        raise ImmediateForwardError(f"{key} must be True or False, got {text[:20]!r}")
    return text == "True"


def _int(key: str, text: str, lo: int, hi: int) -> int:
    if not text.isdigit():
        raise ImmediateForwardError(f"{key} must be an integer, got {text[:20]!r}")
    value = int(text)
    if not lo <= value <= hi:
        raise ImmediateForwardError(f"{key} must be in {lo}..{hi}, got {value}")
    return value


def parse(datagram: bytes) -> ImmediateForward:
    """Parse and validate one datagram; raises ImmediateForwardError on anything malformed."""
    if len(datagram) > MAX_DATAGRAM_BYTES:
        raise ImmediateForwardError("datagram too large")
    try:
        text = datagram.decode("ascii")
    except UnicodeDecodeError:
        raise ImmediateForwardError("datagram is not ASCII text") from None
    fields: dict[str, str] = {}
    for line in text.splitlines():
        if not line.strip():
            continue
        key, sep, value = line.partition("=")
        if not sep:
            raise ImmediateForwardError(f"line without '=': {line[:40]!r}")
        key = key.strip()
        if key not in _FIELDS:
            raise ImmediateForwardError(f"unknown field {key[:40]!r}")
        if key in fields:
            raise ImmediateForwardError(f"field {key} repeated")
        fields[key] = value.strip()
    missing = [k for k in _FIELDS if k not in fields]
    if missing:
        raise ImmediateForwardError(f"missing fields {missing}")
    if fields["Version"] != VERSION:
        raise ImmediateForwardError(f"unsupported Version {fields['Version'][:20]!r} (expected {VERSION})")
    if fields["Type"] not in MESSAGE_TYPES:
        raise ImmediateForwardError(f"unknown Type {fields['Type'][:20]!r}")
    if not _PSID_RE.match(fields["PSID"]):
        raise ImmediateForwardError(f"PSID must be 0x-prefixed hex, got {fields['PSID'][:20]!r}")
    if fields["TxMode"] not in ("CONT", "ALT"):
        raise ImmediateForwardError(f"TxMode must be CONT or ALT, got {fields['TxMode'][:20]!r}")
    payload_hex = fields["Payload"]
    if len(payload_hex) // 2 > MAX_PAYLOAD_BYTES:
        raise ImmediateForwardError(f"Payload longer than {MAX_PAYLOAD_BYTES} octets")
    # fromhex checks the digits in C; it also skips whitespace, which the length check catches.
    try:
        payload = bytes.fromhex(payload_hex)
    except ValueError:
        payload = b""
    if not payload or 2 * len(payload) != len(payload_hex):
        raise ImmediateForwardError("Payload must be a non-empty even-length hex string")
    return ImmediateForward(
        msg_type=fields["Type"],
        psid=int(fields["PSID"], 16),
        priority=_int("Priority", fields["Priority"], 0, 7),
        tx_mode=fields["TxMode"],  # type: ignore[arg-type]
        tx_channel=_int("TxChannel", fields["TxChannel"], 0, 255),
        tx_interval=_int("TxInterval", fields["TxInterval"], 0, 65535),
        delivery_start=fields["DeliveryStart"],
        delivery_stop=fields["DeliveryStop"],
        signature=_bool("Signature", fields["Signature"]),
        encryption=_bool("Encryption", fields["Encryption"]),
        payload=payload,
    )
