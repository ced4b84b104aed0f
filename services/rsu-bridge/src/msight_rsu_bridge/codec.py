"""UPER codec for the project's J2735 subset: compile once, reuse, two-step open types.

asn1tools compiles ``asn1/msight_v2x.asn`` in about 0.3 s; doing that per message would dominate
every latency budget, so the compiled specification is built on first use and cached for the
life of the process (``get_spec``). MessageFrame.value and BSM partII-Value are open types that
asn1tools leaves as raw octets (it ignores table constraints): encoding is inner message first,
then the frame; decoding is the frame first, then the inner message chosen by ``messageId``
(and each Part II element by ``partII-Id``).

Values are the plain asn1tools Python forms: dicts for SEQUENCE, ``(name, value)`` for CHOICE,
``(bytes, nbits)`` for BIT STRING (most significant bit first), ``bytes`` for OCTET STRING.
``to_jsonable`` turns them into the JSON layout of ``shared/v2x/test-vectors-decoded.json``.
"""

from __future__ import annotations

import functools
from collections import Counter
from importlib import resources
from typing import Any

from msight_rsu_bridge import fastuper

BSM_ID = 20
SDSM_ID = 41

MESSAGE_TYPES: dict[int, str] = {BSM_ID: "BasicSafetyMessage", SDSM_ID: "SensorDataSharingMessage"}
PART_II_TYPES: dict[int, str] = {
    0: "VehicleSafetyExtensions",
    1: "SpecialVehicleExtensions",
    2: "SupplementalVehicleExtensions",
}
_PART_II_IDS = {name: pid for pid, name in PART_II_TYPES.items()}


# How often a message left the fast path for asn1tools (per process; reported in the bridge status).
fallbacks: Counter[str] = Counter()


class V2XCodecError(ValueError):
    """A message that cannot be encoded or decoded (malformed bytes, value out of the schema)."""


class DecodedFrame:
    """A MessageFrame after both decoding steps.

    ``value`` may be decoded on first use: the vehicle side's columnar SDSM path
    (``sdsm_columns``) reads the objects straight from ``inner`` and only a caller that wants the
    message as a dict pays for it. Such a frame was fully checked by that path, so the deferred
    decoding cannot fail.
    """

    __slots__ = ("message_id", "type_name", "inner", "_value")

    def __init__(self, message_id: int, type_name: str, value: dict[str, Any] | None = None,
                 inner: bytes | None = None) -> None:  # fmt: skip
        if value is None and inner is None:
            raise ValueError("a DecodedFrame needs its value or its inner octets")
        self.message_id = message_id
        self.type_name = type_name
        self.inner = inner
        self._value = value

    @property
    def value(self) -> dict[str, Any]:
        if self._value is None:
            assert self.inner is not None
            self._value = decode_inner(self.message_id, self.type_name, self.inner)
        return self._value

    def __repr__(self) -> str:
        return f"DecodedFrame(message_id={self.message_id}, type_name={self.type_name!r})"


@functools.cache
def parsed_module() -> dict[str, Any]:
    """The project's ASN.1 module parsed once (asn1tools' public dict form); shared with fastuper."""
    import asn1tools

    text = resources.files("msight_rsu_bridge").joinpath("asn1/msight_v2x.asn").read_text(encoding="utf-8")
    return asn1tools.parse_string(text)


@functools.cache
def get_spec() -> Any:
    """The compiled UPER specification (compiled on first call, then reused)."""
    import asn1tools

    return asn1tools.compile_dict(parsed_module(), "uper")


def warm_up() -> None:
    """Parse and compile now (~0.3 s) so that the first message does not pay for it."""
    get_spec()
    fastuper.schema()


def _asn1_errors() -> tuple[type[BaseException], ...]:
    import asn1tools

    # asn1tools raises its own Error subclasses, but corrupt input can also surface as errors of
    # its bit reader (index, value, arithmetic) or as NotImplementedError for encodings it does
    # not support (e.g. normally-small lengths > 64, found by the fuzz test): all mean "not a
    # message this codec can decode".
    return (
        asn1tools.Error,
        ValueError,
        IndexError,
        KeyError,
        TypeError,
        ArithmeticError,
        AttributeError,
        NotImplementedError,
    )


def encode_type_reference(type_name: str, value: Any) -> bytes:
    """asn1tools only (no fast path): the reference the fast path is tested against."""
    try:
        return bytes(get_spec().encode(type_name, value, check_types=False, check_constraints=True))
    except _asn1_errors() as exc:
        raise V2XCodecError(f"cannot encode {type_name}: {exc}") from exc


def decode_type_reference(type_name: str, data: bytes) -> Any:
    """asn1tools only (no fast path)."""
    try:
        return get_spec().decode(type_name, data, check_constraints=True)
    except _asn1_errors() as exc:
        raise V2XCodecError(f"cannot decode {type_name}: {exc}") from exc


def encode_type(type_name: str, value: Any) -> bytes:
    """UPER-encode one type of the module (no frame); raises V2XCodecError on a bad value.

    The fast path (``fastuper``) is tried first for the message types it knows; anything it does
    not handle, including every invalid value, goes to asn1tools.
    """
    fast = fastuper.ENCODERS.get(type_name)
    if fast is not None:
        try:
            return fast(value)
        except (fastuper.Unsupported, KeyError, TypeError, ValueError, AttributeError):
            fallbacks[f"encode {type_name}"] += 1
    try:
        return bytes(get_spec().encode(type_name, value, check_types=False, check_constraints=True))
    except _asn1_errors() as exc:
        raise V2XCodecError(f"cannot encode {type_name}: {exc}") from exc


def decode_type(type_name: str, data: bytes) -> Any:
    """UPER-decode one type of the module (no frame); raises V2XCodecError on bad bytes.

    Fast path first (extension-free SDSM/BSM); asn1tools for everything else and for every error.
    """
    fast = fastuper.DECODERS.get(type_name)
    if fast is not None:
        try:
            return fast(data)
        except (fastuper.Unsupported, IndexError, ValueError):
            fallbacks[f"decode {type_name}"] += 1
    try:
        return get_spec().decode(type_name, data, check_constraints=True)
    except _asn1_errors() as exc:
        raise V2XCodecError(f"cannot decode {type_name}: {exc}") from exc


def _encode_part_ii(value: dict[str, Any]) -> dict[str, Any]:
    """Replace decoded Part II content ``(TypeName, dict)`` by its UPER octets (open type)."""
    part_ii = value.get("partII")
    if not part_ii:
        return value
    out = []
    for item in part_ii:
        content = item["partII-Value"]
        if isinstance(content, tuple):
            name, inner = content
            if name not in _PART_II_IDS:
                raise V2XCodecError(f"unknown Part II content type {name!r}")
            item = {"partII-Id": item.get("partII-Id", _PART_II_IDS[name]), "partII-Value": encode_type(name, inner)}
        out.append(item)
    return {**value, "partII": out}


def _decode_part_ii(value: dict[str, Any]) -> dict[str, Any]:
    """Decode each known Part II open type in place of its octets (unknown ids stay octets)."""
    part_ii = value.get("partII")
    if not part_ii:
        return value
    out = []
    for item in part_ii:
        name = PART_II_TYPES.get(item["partII-Id"])
        if name is not None and isinstance(item["partII-Value"], bytes):
            item = {**item, "partII-Value": (name, decode_type(name, item["partII-Value"]))}
        out.append(item)
    return {**value, "partII": out}


def encode_message(message_id: int, value: dict[str, Any]) -> bytes:
    """Inner message first, then the MessageFrame around its octets."""
    type_name = MESSAGE_TYPES.get(message_id)
    if type_name is None:
        raise V2XCodecError(f"unsupported messageId {message_id}")
    if message_id == BSM_ID:
        value = _encode_part_ii(value)
    inner = encode_type(type_name, value)
    try:
        return fastuper.encode_frame(message_id, inner)
    except fastuper.Unsupported:
        return encode_type("MessageFrame", {"messageId": message_id, "value": inner})


def split_frame(data: bytes | bytearray | memoryview) -> tuple[int, bytes]:
    """The MessageFrame only, any messageId -> (messageId, inner octets); V2XCodecError if malformed."""
    data = bytes(data)
    try:
        return fastuper.decode_frame(data)
    except fastuper.Unsupported:
        frame = decode_type("MessageFrame", data)
        return frame["messageId"], frame["value"]


def decode_frame(data: bytes | bytearray | memoryview) -> tuple[int, str, bytes]:
    """The MessageFrame only -> (messageId, inner type name, inner octets) of a type this codec knows."""
    message_id, inner = split_frame(data)
    type_name = MESSAGE_TYPES.get(message_id)
    if type_name is None:
        raise V2XCodecError(f"unsupported messageId {message_id}")
    return message_id, type_name, inner


def decode_inner(message_id: int, type_name: str, inner: bytes) -> dict[str, Any]:
    """The second step of ``decode_message``: the inner message's octets -> its value."""
    value = decode_type(type_name, inner)
    if message_id == BSM_ID:
        value = _decode_part_ii(value)
    return value


def decode_message(data: bytes | bytearray | memoryview) -> DecodedFrame:
    """Frame first, then the inner message by messageId; raises V2XCodecError on anything bad."""
    message_id, type_name, inner = decode_frame(data)
    return DecodedFrame(message_id, type_name, decode_inner(message_id, type_name, inner), inner)


def to_jsonable(value: Any) -> Any:
    """asn1tools values -> JSON: octets as lower-case hex, BIT STRING as {bits, nbits}, CHOICE as [name, value]."""
    if isinstance(value, dict):
        return {k: to_jsonable(v) for k, v in value.items()}
    if isinstance(value, bytes | bytearray):
        return bytes(value).hex()
    if isinstance(value, tuple):
        if len(value) == 2 and isinstance(value[0], bytes | bytearray) and isinstance(value[1], int):
            return {"bits": bytes(value[0]).hex(), "nbits": value[1]}
        return [to_jsonable(v) for v in value]
    if isinstance(value, list):
        return [to_jsonable(v) for v in value]
    return value


def from_jsonable(value: Any) -> Any:
    """Inverse of ``to_jsonable`` for values that came from it, guided by the schema-free layout.

    Hex strings cannot be told from text by shape alone, so only the keys known to hold octets
    in this module are converted back; it exists for the CLI and the tests, not the hot path.
    """
    return _from_jsonable(value, None)


_OCTET_KEYS = {"sourceID", "id", "regExtValue", "priority"}


def _from_jsonable(value: Any, key: str | None) -> Any:
    if isinstance(value, dict):
        if set(value) == {"bits", "nbits"}:
            return (bytes.fromhex(value["bits"]), int(value["nbits"]))
        return {k: _from_jsonable(v, k) for k, v in value.items()}
    if isinstance(value, list):
        if len(value) == 2 and isinstance(value[0], str) and key in ("detObjOptData", "partII-Value", "propulsion"):
            return (value[0], _from_jsonable(value[1], value[0]))
        return [_from_jsonable(v, key) for v in value]
    if isinstance(value, str) and key in _OCTET_KEYS:
        return bytes.fromhex(value)
    return value
