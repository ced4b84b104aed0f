"""API keys: only their SHA-256 is configured; a key is either an edge key (one site) or a reader key.

Keys are looked up by their hash (a dict lookup, then a constant-time compare of the hashes), so
the gateway never holds a key in the clear and an edge key can never name a second site.
"""

from __future__ import annotations

import hashlib
import secrets
from dataclasses import dataclass
from enum import StrEnum

from msight_cloud_gateway.settings import Settings


class Role(StrEnum):
    EDGE = "edge"
    READER = "reader"


@dataclass(frozen=True)
class Principal:
    role: Role
    site: str | None  # the one site an edge key may publish for; None for readers
    key_id: str  # first 12 hex digits of the hash: safe to log and to label metrics


def hash_key(key: str) -> str:
    """The lower-case hex SHA-256 of an API key, the form stored in configuration."""
    return hashlib.sha256(key.encode("utf-8")).hexdigest()


def new_key() -> str:
    """A fresh random API key (256 bits, URL-safe)."""
    return secrets.token_urlsafe(32)


class KeyRing:
    """Resolves a presented key to a Principal; None for an unknown or absent key."""

    def __init__(self, *, edge: dict[str, str], readers: set[str]) -> None:
        overlap = set(edge) & readers
        if overlap:
            raise ValueError(f"a key hash is both an edge key and a reader key: {sorted(overlap)[0][:12]}...")
        self._by_hash: dict[str, Principal] = {h: Principal(Role.EDGE, site, h[:12]) for h, site in edge.items()}
        self._by_hash.update({h: Principal(Role.READER, None, h[:12]) for h in readers})

    @classmethod
    def from_settings(cls, settings: Settings) -> KeyRing:
        edge: dict[str, str] = {}
        for entry in settings.edge_keys:
            if entry.key_sha256 in edge and edge[entry.key_sha256] != entry.site:
                raise ValueError(f"edge key {entry.key_sha256[:12]}... is bound to two sites")
            edge[entry.key_sha256] = entry.site
        return cls(edge=edge, readers=set(settings.reader_keys_sha256))

    def lookup(self, key: str | None) -> Principal | None:
        if not key or len(key) > 512:
            return None
        digest = hash_key(key)
        principal = self._by_hash.get(digest)
        if principal is None or not secrets.compare_digest(principal.key_id, digest[:12]):
            return None
        return principal
