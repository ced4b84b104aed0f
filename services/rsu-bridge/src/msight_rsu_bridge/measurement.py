"""Phase-2 latency measurement side channel (never inside the standard message).

The bridge takes t0 just before it encodes a VehicleList. For every message it then sends the
listener one small UDP record, on a port of its own, keyed by a 64-bit BLAKE2b digest of the
exact UPER MessageFrame; the listener takes t1 just after decoding the payload it received over
the (emulated) radio, looks the digest up and reports t1 - t0. The RSU, the emulator and the
J2735 bytes are untouched, so the measured path is the production path. Records and payloads
may arrive in either order; both sides wait for their partner for ``ttl_ns``.

Record layout (21 octets): b"MSLT", version 1, digest (8 octets), t0 (signed 64-bit ns, big endian).
Clocks: ``time.time_ns`` on one machine (loopback); across machines it needs synchronised clocks,
as in the paper's field measurement.
"""

from __future__ import annotations

import hashlib
import socket
import struct
import threading
from collections import OrderedDict

MAGIC = b"MSLT"
_RECORD = struct.Struct("!4sB8sq")
RECORD_SIZE = _RECORD.size


def digest(payload: bytes) -> bytes:
    """The 8-octet key of one UPER MessageFrame."""
    return hashlib.blake2b(payload, digest_size=8).digest()


def pack_record(payload: bytes, t0_ns: int) -> bytes:
    return _RECORD.pack(MAGIC, 1, digest(payload), t0_ns)


def unpack_record(data: bytes) -> tuple[bytes, int]:
    """(digest, t0_ns); raises ValueError on anything that is not a version-1 record."""
    if len(data) != RECORD_SIZE:
        raise ValueError(f"measurement record must be {RECORD_SIZE} octets, got {len(data)}")
    magic, version, key, t0_ns = _RECORD.unpack(data)
    if magic != MAGIC or version != 1:
        raise ValueError("not an MSight latency record")
    return key, t0_ns


class MeasurementSender:
    """Bridge side: one UDP socket, fire-and-forget records to the listener's measurement port."""

    def __init__(self, host: str, port: int) -> None:
        self._addr = (host, port)
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.errors = 0

    def send(self, payload: bytes, t0_ns: int) -> None:
        try:
            self._sock.sendto(pack_record(payload, t0_ns), self._addr)
        except OSError:
            self.errors += 1

    def close(self) -> None:
        self._sock.close()


class LatencyMatcher:
    """Listener side: joins t0 records and decoded payloads by digest, in either arrival order.

    Unmatched entries older than ``ttl_ns`` are dropped (bounded memory: at most ``max_pending``
    per side); ``latencies_ns`` grows by one per matched message.
    """

    def __init__(self, ttl_ns: int = 5_000_000_000, max_pending: int = 100_000) -> None:
        self._t0: OrderedDict[bytes, int] = OrderedDict()
        self._t1: OrderedDict[bytes, int] = OrderedDict()
        self._ttl_ns = ttl_ns
        self._max = max_pending
        self._lock = threading.Lock()
        self.latencies_ns: list[int] = []
        self.matched_keys: set[bytes] = set()

    def on_t0(self, key: bytes, t0_ns: int, now_ns: int) -> None:
        with self._lock:
            t1 = self._t1.pop(key, None)
            if t1 is not None:
                self._match(key, t0_ns, t1)
            else:
                self._put(self._t0, key, t0_ns, now_ns)

    def on_t1(self, key: bytes, t1_ns: int) -> None:
        with self._lock:
            t0 = self._t0.pop(key, None)
            if t0 is not None:
                self._match(key, t0, t1_ns)
            else:
                self._put(self._t1, key, t1_ns, t1_ns)

    def pending_t0(self) -> int:
        """Records whose payload never arrived (yet): lost messages, once the run has drained."""
        with self._lock:
            return len(self._t0)

    def _match(self, key: bytes, t0_ns: int, t1_ns: int) -> None:
        self.latencies_ns.append(t1_ns - t0_ns)
        self.matched_keys.add(key)

    def _put(self, table: OrderedDict[bytes, int], key: bytes, value: int, now_ns: int) -> None:
        table[key] = value
        while table and (len(table) > self._max or now_ns - next(iter(table.values())) > self._ttl_ns):
            table.popitem(last=False)
