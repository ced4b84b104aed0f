"""Vehicle side: receive J2735 MessageFrames over UDP, decode them, measure phase-2 latency.

``V2XListener`` binds one UDP socket for the radio payloads (what the RSU emulator broadcasts)
and, optionally, one for the bridge's latency records (``measurement.py``). Every payload is
decoded to objects (SDSM -> one per detected object, BSM -> one); t1 is taken just after that
decoding. Malformed payloads and records are counted and logged (rate-limited), never fatal.
"""

from __future__ import annotations

import logging
import selectors
import socket
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import asdict, dataclass

from msight_rsu_bridge import codec, fastuper, sdsm_columns
from msight_rsu_bridge.bsm import decode_bsm
from msight_rsu_bridge.measurement import LatencyMatcher, digest, unpack_record
from msight_rsu_bridge.objects import V2XObject
from msight_rsu_bridge.sdsm import decode_sdsm
from msight_shared.geodesy import EnuFrame

log = logging.getLogger("msight.rsu_bridge.listener")

Address = tuple[str, int]
ObjectsCallback = Callable[[codec.DecodedFrame, list[V2XObject]], None]
_LOG_FIRST = 10


@dataclass
class ListenerStats:
    received: int = 0
    sdsm: int = 0
    bsm: int = 0
    objects: int = 0
    malformed: int = 0
    records: int = 0
    malformed_records: int = 0

    def to_json(self) -> dict[str, int]:
        return asdict(self)


def decode_objects(
    payload: bytes, *, frame: EnuFrame | None = None, now_ns: int | None = None
) -> tuple[codec.DecodedFrame, list[V2XObject]]:
    """One UPER MessageFrame -> (frame, objects); raises V2XCodecError for anything undecodable.

    An SDSM is read column-wise (``sdsm_columns``) when its objects have MSight's shapes; its
    frame's ``value`` is then decoded only if a caller asks for it.
    """
    message_id, type_name, inner = codec.decode_frame(payload)
    if message_id == codec.SDSM_ID:
        try:
            return codec.DecodedFrame(message_id, type_name, inner=inner), sdsm_columns.decode_objects(inner, frame)
        except fastuper.Unsupported:
            pass  # another sender's shapes, or invalid: the per-object path decides
    decoded = codec.DecodedFrame(message_id, type_name, codec.decode_inner(message_id, type_name, inner), inner)
    try:
        if decoded.message_id == codec.SDSM_ID:
            return decoded, decode_sdsm(decoded.value, frame)
        return decoded, [decode_bsm(decoded.value, ref_ns=now_ns, frame=frame)]
    except (KeyError, TypeError, ValueError, IndexError) as exc:  # schema-valid but not usable
        raise codec.V2XCodecError(f"cannot interpret {decoded.type_name}: {exc}") from exc


class V2XListener:
    """Decoder loop on a background thread. ``on_objects`` is called for each decoded message."""

    def __init__(
        self,
        listen: Address = ("127.0.0.1", 0),
        *,
        measure_listen: Address | None = None,
        frame: EnuFrame | None = None,
        on_objects: ObjectsCallback | None = None,
        clock: Callable[[], int] = time.time_ns,
    ) -> None:
        self.stats = ListenerStats()
        self.matcher = LatencyMatcher()
        self.decode_ns: deque[int] = deque(maxlen=100_000)  # receive -> decoded, per payload
        self._frame = frame
        self._on_objects = on_objects
        self._clock = clock
        self._sock = _bind(listen)
        self._measure = _bind(measure_listen) if measure_listen is not None else None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="v2x-listener", daemon=True)

    @property
    def address(self) -> Address:
        return self._sock.getsockname()[:2]

    @property
    def measure_address(self) -> Address | None:
        return None if self._measure is None else self._measure.getsockname()[:2]

    def start(self) -> V2XListener:
        self.warm_up()
        self._thread.start()
        return self

    def warm_up(self) -> None:
        """Compile the ASN.1 specification now, not on the first message (~0.3 s)."""
        codec.warm_up()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)
        self._sock.close()
        if self._measure is not None:
            self._measure.close()

    def __enter__(self) -> V2XListener:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def handle_payload(self, payload: bytes) -> None:
        """Decode one radio payload; t1 is taken right after the objects are decoded."""
        self.stats.received += 1
        t_recv_ns = self._clock()
        try:
            decoded, objects = decode_objects(payload, frame=self._frame, now_ns=t_recv_ns)
        except codec.V2XCodecError as exc:
            self.stats.malformed += 1
            if self.stats.malformed <= _LOG_FIRST or self.stats.malformed % 1000 == 0:
                log.warning("malformed payload #%d (%d octets): %s", self.stats.malformed, len(payload), exc)
            return
        t1_ns = self._clock()
        self.decode_ns.append(t1_ns - t_recv_ns)
        if self._measure is not None:
            self.matcher.on_t1(digest(payload), t1_ns)
        if decoded.message_id == codec.SDSM_ID:
            self.stats.sdsm += 1
        else:
            self.stats.bsm += 1
        self.stats.objects += len(objects)
        if self._on_objects is not None:
            self._on_objects(decoded, objects)

    def handle_record(self, data: bytes) -> None:
        try:
            key, t0_ns = unpack_record(data)
        except ValueError as exc:
            self.stats.malformed_records += 1
            if self.stats.malformed_records <= _LOG_FIRST:
                log.warning("malformed latency record: %s", exc)
            return
        self.stats.records += 1
        self.matcher.on_t0(key, t0_ns, self._clock())

    def _run(self) -> None:
        with selectors.DefaultSelector() as sel:
            sel.register(self._sock, selectors.EVENT_READ, self.handle_payload)
            if self._measure is not None:
                sel.register(self._measure, selectors.EVENT_READ, self.handle_record)
            while not self._stop.is_set():
                for key, _ in sel.select(timeout=0.1):
                    sock: socket.socket = key.fileobj  # type: ignore[assignment]
                    try:
                        data = sock.recv(65535)
                    except OSError:
                        continue
                    try:
                        key.data(data)
                    except Exception:  # a bug must cost one message, not the listener thread
                        self.stats.malformed += 1
                        log.exception("internal error on a %d-octet datagram", len(data))


def _bind(addr: Address) -> socket.socket:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 * 1024 * 1024)
    sock.bind(addr)
    sock.setblocking(False)
    return sock
