"""The rsu-bridge: VehicleLists from zenoh -> SDSM and/or Proxy-BSMs -> every RSU (Immediate Forward).

Validation happens at the subscriber: a payload that is not a valid VehicleList (NaN, infinities,
missing fields, wrong schema) or that belongs to another site is counted and dropped before any
encoder sees it. Encoding and sending run on zenoh's callback thread, which keeps the phase-2
path to one thread hop; the encoders are thread-safe and a lock keeps lists in order.
"""

from __future__ import annotations

import logging
import socket
import threading
import time
from collections import Counter, deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from pydantic import ValidationError

from msight_rsu_bridge import codec
from msight_rsu_bridge.bsm import ProxyBsmEncoder
from msight_rsu_bridge.immediate_forward import ImmediateForward
from msight_rsu_bridge.measurement import MeasurementSender
from msight_rsu_bridge.quantize import AXIS_STEP_M, ORIENTATION_UNAVAILABLE, ClampCounter
from msight_rsu_bridge.sdsm import SdsmEncoder
from msight_rsu_bridge.settings import MessageSettings, Settings
from msight_shared.contracts import VehicleList
from msight_shared.site import RsuEndpoint, SiteConfig

log = logging.getLogger("msight.rsu_bridge")

SERVICE = "rsu-bridge"
_LOG_FIRST = 10


def status_key(site_id: str) -> str:
    """Where the bridge answers status queries."""
    from msight_shared import keys

    return keys.service_status(site_id, SERVICE)


@dataclass
class BridgeStats:
    """Counters reported by the status queryable and the periodic log line."""

    lists_in: int = 0
    lists_rejected: int = 0  # not a valid VehicleList (NaN, inf, missing fields, bad JSON)
    lists_wrong_site: int = 0
    encode_errors: int = 0
    messages: Counter[str] = field(default_factory=Counter)  # by "sdsm" / "bsm"
    bytes: Counter[str] = field(default_factory=Counter)  # UPER octets by message type
    datagrams_sent: int = 0
    send_drops: int = 0  # datagrams the OS refused (per RSU)
    internal_errors: int = 0  # bugs caught by the subscriber guard

    def to_json(self, clamps: dict[str, int], extra: dict[str, Any]) -> dict[str, Any]:
        return {
            "lists_in": self.lists_in,
            "lists_rejected": self.lists_rejected,
            "lists_wrong_site": self.lists_wrong_site,
            "encode_errors": self.encode_errors,
            "messages": dict(self.messages),
            "bytes": dict(self.bytes),
            "datagrams_sent": self.datagrams_sent,
            "drops": self.send_drops + self.encode_errors,
            "send_drops": self.send_drops,
            "internal_errors": self.internal_errors,
            "clamps": clamps,
            "clamps_total": sum(clamps.values()),
            **extra,
        }


class Bridge:
    """Encodes and forwards. ``handle_payload`` is the subscriber callback; ``process`` the core."""

    def __init__(
        self,
        settings: Settings,
        site: SiteConfig,
        *,
        clock: Callable[[], int] = time.time_ns,
        id_source: Callable[[int], bytes] | None = None,
    ) -> None:
        self.settings = settings
        self.site = site
        self.stats = BridgeStats()
        self.clamps = ClampCounter()
        self._clock = clock
        self.rsus: list[RsuEndpoint] = list(settings.rsus if settings.rsus is not None else site.rsus)
        self._targets = [(r.host, r.port) for r in self.rsus]
        if not self._targets:
            log.warning(
                "no RSUs configured (site %s has none and the config gives none): messages are encoded and dropped",
                site.id,
            )
        self.sdsm: SdsmEncoder | None = None
        self.bsm: ProxyBsmEncoder | None = None
        if "sdsm" in settings.formats:
            s = settings.sdsm
            accuracy = None
            if s.ref_semi_major_m is not None:
                minor = s.ref_semi_minor_m if s.ref_semi_minor_m is not None else s.ref_semi_major_m
                semi_major, semi_minor = round(s.ref_semi_major_m / AXIS_STEP_M), round(minor / AXIS_STEP_M)
                accuracy = {
                    "semiMajor": semi_major,
                    "semiMinor": semi_minor,
                    # A circle has every orientation; an ellipse's is not configured: unavailable.
                    "orientation": 0 if semi_minor == semi_major else ORIENTATION_UNAVAILABLE,
                }
            self.sdsm = SdsmEncoder(
                source_id=bytes.fromhex(settings.source_id),
                ref_lat_deg=site.origin.lat_deg,
                ref_lon_deg=site.origin.lon_deg,
                ref_elevation_m=settings.elevation_m,
                ref_accuracy=accuracy,
                max_objects=s.max_objects,
                max_bytes=s.max_bytes,
                time_confidence=s.time_confidence,
                clock=clock,
                clamps=self.clamps,
            )
        if "bsm" in settings.formats:
            b = settings.bsm
            kwargs: dict[str, Any] = {} if id_source is None else {"id_source": id_source}
            self.bsm = ProxyBsmEncoder(
                elevation_m=settings.elevation_m,
                confirm_after=b.confirm_after,
                track_timeout_s=b.track_timeout_s,
                include_class=b.include_class,
                clamps=self.clamps,
                **kwargs,
            )
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 4 * 1024 * 1024)
        m = settings.measurement
        self._measurement = MeasurementSender(m.host, m.port) if m is not None else None
        self._lock = threading.Lock()
        self._encode_ms: deque[float] = deque(maxlen=1000)  # encode + send time per list, last 1000
        codec.warm_up()  # compile the ASN.1 module now, not on the first VehicleList (~0.3 s)

    def close(self) -> None:
        self._sock.close()
        if self._measurement is not None:
            self._measurement.close()

    def on_sample(self, payload: bytes) -> None:
        """The subscriber callback: ``handle_payload`` behind a last-resort guard, so that a bug
        costs one list (counted, logged with its traceback), never the subscription."""
        try:
            self.handle_payload(payload)
        except Exception:
            self.stats.internal_errors += 1
            log.exception("internal error on a VehicleList (#%d); the bridge keeps running", self.stats.internal_errors)

    def handle_payload(self, payload: bytes) -> None:
        """Validate one zenoh payload; only a valid VehicleList of this site reaches the encoders."""
        try:
            vehicles = VehicleList.from_wire(payload)
        except (ValidationError, ValueError) as exc:
            self.stats.lists_rejected += 1
            if self.stats.lists_rejected <= _LOG_FIRST or self.stats.lists_rejected % 1000 == 0:
                first = exc.errors()[0] if isinstance(exc, ValidationError) else {"msg": str(exc)}
                log.warning(
                    "rejected VehicleList #%d: %s at %s",
                    self.stats.lists_rejected,
                    first.get("msg"),
                    first.get("loc", ""),
                )
            return
        if vehicles.site_id != self.site.id:
            self.stats.lists_wrong_site += 1
            if self.stats.lists_wrong_site <= _LOG_FIRST:
                log.warning("VehicleList of site %r on the key of site %r: dropped", vehicles.site_id, self.site.id)
            return
        self.process(vehicles)

    def process(self, vehicles: VehicleList) -> None:
        """Encode one list per configured format and send every message to every RSU."""
        with self._lock:
            self.stats.lists_in += 1
            t0_ns = self._clock()  # phase 2 starts here: just before encoding
            for kind, encoder, params in (
                ("sdsm", self.sdsm, self.settings.sdsm),
                ("bsm", self.bsm, self.settings.bsm),
            ):
                if encoder is None:
                    continue
                try:
                    for frame in encoder.iter_encode(vehicles):  # each frame leaves as soon as it is encoded
                        self._send(kind, params, frame, t0_ns)
                except (codec.V2XCodecError, ValueError) as exc:  # a bug, not bad input: input was validated
                    self.stats.encode_errors += 1
                    log.error("%s encoding failed for list seq=%d: %s", kind, vehicles.seq, exc)
            self._encode_ms.append((self._clock() - t0_ns) / 1e6)

    def _send(self, kind: str, params: MessageSettings, frame: bytes, t0_ns: int) -> None:
        datagram = ImmediateForward(
            msg_type=kind.upper(),
            psid=params.psid,
            priority=params.priority,
            tx_mode=params.tx_mode,
            tx_channel=params.channel,
            tx_interval=params.tx_interval,
            signature=params.signature,
            encryption=params.encryption,
            payload=frame,
        ).to_datagram()
        self.stats.messages[kind] += 1
        self.stats.bytes[kind] += len(frame)
        for target in self._targets:
            try:
                self._sock.sendto(datagram, target)
                self.stats.datagrams_sent += 1
            except OSError as exc:
                self.stats.send_drops += 1
                if self.stats.send_drops <= _LOG_FIRST:
                    log.warning("send to RSU %s:%d failed: %s", *target, exc)
        # The latency record goes after the datagram: a loopback send wakes its receiver, and the
        # record's receiver must not delay the message itself (the listener matches either order).
        if self._measurement is not None:
            self._measurement.send(frame, t0_ns)

    def status(self) -> dict[str, Any]:
        extra = {
            "site": self.site.id,
            "formats": list(self.settings.formats),
            "rsus": [f"{r.name}={r.host}:{r.port}" for r in self.rsus],
            "bsm_live_tracks": 0 if self.bsm is None else self.bsm.live_tracks,
            "sdsm_oversize": 0 if self.sdsm is None else self.sdsm.oversize_objects,
            "codec_fallbacks": dict(codec.fallbacks),
            "list_encode_send_ms_p50": _percentile(list(self._encode_ms), 50),
            "list_encode_send_ms_p99": _percentile(list(self._encode_ms), 99),
        }
        return self.stats.to_json(self.clamps.snapshot(), extra)


def _percentile(values: list[float], q: float) -> float | None:
    if not values:
        return None
    ordered = sorted(values)
    return round(ordered[min(len(ordered) - 1, int(round(q / 100.0 * (len(ordered) - 1))))], 3)
