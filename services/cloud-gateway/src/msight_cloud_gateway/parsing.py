"""Turning request bodies into validated lists, keeping each list's wire bytes.

Two batch encodings: ``application/x-ndjson`` (one VehicleList per line; the fast path, since
each line is validated once and forwarded as is) and ``application/json`` (``{"lists": [...]}``,
re-serialised per list after validation). A payload that is not a single line of JSON is
re-serialised too, so the spool keeps one list per line.
"""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from msight_shared.contracts import VehicleList


class IngestBatch(BaseModel):
    """A batch of vehicle lists of one site, oldest first."""

    model_config = ConfigDict(extra="forbid")
    lists: list[VehicleList] = Field(min_length=1)


class BadInput(ValueError):
    """Input refused with an HTTP status (413 or 422) and a message for the sender."""

    def __init__(self, status_code: int, reason: str, message: str) -> None:
        super().__init__(message)
        self.status_code, self.reason, self.message = status_code, reason, message


def describe(exc: ValidationError, where: str = "") -> str:
    err = exc.errors(include_url=False)[0]
    loc = ".".join(str(p) for p in err.get("loc", ()))
    more = f" (+{exc.error_count() - 1} more)" if exc.error_count() > 1 else ""
    path = ".".join(p for p in (where, loc) if p)
    return f"{path or '<body>'}: {err['msg']}{more}"


def wire_bytes(vl: VehicleList, raw: bytes) -> bytes:
    return raw if b"\n" not in raw and b"\r" not in raw else vl.to_wire()


def parse_one(raw: bytes, where: str = "") -> tuple[VehicleList, bytes]:
    try:
        vl = VehicleList.from_wire(raw)
    except ValidationError as exc:
        raise BadInput(422, "malformed", describe(exc, where)) from None
    return vl, wire_bytes(vl, raw.strip())


def split_ndjson(body: bytes, *, max_lists: int) -> list[bytes]:
    """The non-blank lines of an NDJSON body, stripped; refuses empty and oversized batches."""
    lines = [stripped for line in body.split(b"\n") if (stripped := line.strip())]
    if not lines:
        raise BadInput(422, "malformed", "<body>: empty batch (send one VehicleList per line)")
    if len(lines) > max_lists:
        raise BadInput(413, "too_many_lists", f"{len(lines)} lists in one batch; at most {max_lists}")
    return lines


def parse_json_batch(body: bytes, *, max_lists: int) -> list[tuple[VehicleList, bytes]]:
    try:
        batch = IngestBatch.model_validate_json(body, strict=True)  # as VehicleList.from_wire
    except ValidationError as exc:
        raise BadInput(422, "malformed", describe(exc)) from None
    if len(batch.lists) > max_lists:
        raise BadInput(413, "too_many_lists", f"{len(batch.lists)} lists in one batch; at most {max_lists}")
    return [(vl, vl.to_wire()) for vl in batch.lists]
