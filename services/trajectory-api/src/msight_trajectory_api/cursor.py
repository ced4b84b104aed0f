"""Opaque pagination cursors, bound to the query they came from (a cursor of query A is refused for B)."""

from __future__ import annotations

import base64
import hashlib
import json

# Track ids are 0 <= id < 2**32 (msight_shared.contracts). The fingerprint does not cover the id,
# so an edited cursor can carry any number: one beyond int64 overflowed the scan filter (a 500).
MAX_TRACK_ID = 2**32 - 1


def _fingerprint(parts: tuple[object, ...]) -> str:
    return hashlib.sha256(repr(parts).encode()).hexdigest()[:16]


def encode(after_track: int, query_parts: tuple[object, ...]) -> str:
    doc = {"a": after_track, "q": _fingerprint(query_parts)}
    return base64.urlsafe_b64encode(json.dumps(doc, separators=(",", ":")).encode()).decode().rstrip("=")


def decode(cursor: str, query_parts: tuple[object, ...]) -> int:
    """The track id to continue after; ValueError for a cursor that is malformed or of another query."""
    try:
        raw = base64.urlsafe_b64decode(cursor + "=" * (-len(cursor) % 4))
        doc = json.loads(raw)
        after, fingerprint = int(doc["a"]), str(doc["q"])
    except (ValueError, KeyError, TypeError, OverflowError):  # OverflowError: {"a": 1e999} is int(inf)
        raise ValueError("cursor is not one this API issued") from None
    if not 0 <= after <= MAX_TRACK_ID:
        raise ValueError("cursor is not one this API issued")
    if fingerprint != _fingerprint(query_parts):
        raise ValueError("cursor belongs to another query (same site, window, bbox and class required)")
    return after
