"""An RSU emulator: accepts Immediate Forward datagrams, checks them, rebroadcasts the payload.

It stands for the roadside radio in tests, ``msight eval latency`` and ``msight up``: every
well-formed Immediate Forward datagram whose Payload is a J2735 MessageFrame of the announced
type is "transmitted" by sending the bare UPER octets (what an on-board unit receives over the
air) to every listener address, after ``delay_ms`` and with probability ``loss`` of being
dropped (the radio). Malformed datagrams and payloads are counted and logged (rate-limited),
never fatal.

Run it alone: ``msight v2x emulate --listen 127.0.0.1:1516 --forward 127.0.0.1:46801``.
"""

from __future__ import annotations

import asyncio
import logging
import random
import socket
import threading
from dataclasses import asdict, dataclass
from typing import Any

from msight_rsu_bridge import codec
from msight_rsu_bridge.immediate_forward import ImmediateForwardError, parse

log = logging.getLogger("msight.rsu_bridge.emulator")

Address = tuple[str, int]
TYPE_MESSAGE_IDS = {"BSM": codec.BSM_ID, "SDSM": codec.SDSM_ID}
_LOG_FIRST = 10  # log the first N problems of each kind, then every 1000th


@dataclass
class EmulatorStats:
    received: int = 0
    forwarded: int = 0  # payloads handed to the "radio" (before loss)
    lost: int = 0  # dropped by the emulated radio
    malformed_datagram: int = 0  # not a valid Immediate Forward message
    malformed_payload: int = 0  # Payload is not a MessageFrame of the announced Type
    send_errors: int = 0

    def to_json(self) -> dict[str, int]:
        return asdict(self)


class RsuEmulator:
    """The emulator's logic, independent of sockets: ``check`` one datagram, ``transmit`` the result."""

    def __init__(
        self, forward: list[Address], *, delay_ms: float = 0.0, loss: float = 0.0, seed: int | None = None
    ) -> None:
        if not 0.0 <= loss <= 1.0:
            raise ValueError(f"loss must be a probability in [0, 1], got {loss}")
        if delay_ms < 0.0:
            raise ValueError(f"delay_ms must be >= 0, got {delay_ms}")
        self.forward = list(forward)
        self.delay_s = delay_ms / 1000.0
        self.loss = loss
        self.stats = EmulatorStats()
        self._rng = random.Random(seed)

    def check(self, datagram: bytes) -> bytes | None:
        """The UPER payload to broadcast, or None (counted) if the datagram is not acceptable."""
        self.stats.received += 1
        try:
            message = parse(datagram)
        except ImmediateForwardError as exc:
            self._problem("malformed_datagram", exc)
            return None
        expected_id = TYPE_MESSAGE_IDS.get(message.msg_type)
        try:
            message_id, _ = codec.split_frame(message.payload)
        except codec.V2XCodecError as exc:
            self._problem("malformed_payload", exc)
            return None
        if expected_id is not None and message_id != expected_id:
            self._problem("malformed_payload", f"Type={message.msg_type} but messageId={message_id}")
            return None
        return message.payload

    def radio_drops(self) -> bool:
        """One draw of the emulated radio's loss."""
        if self.loss > 0.0 and self._rng.random() < self.loss:
            self.stats.lost += 1
            return True
        return False

    def _problem(self, kind: str, detail: object) -> None:
        count = getattr(self.stats, kind) + 1
        setattr(self.stats, kind, count)
        if count <= _LOG_FIRST or count % 1000 == 0:
            log.warning("%s #%d: %s", kind.replace("_", " "), count, detail)


class _Protocol(asyncio.DatagramProtocol):
    def __init__(self, emulator: RsuEmulator) -> None:
        self.emulator = emulator
        self.transport: asyncio.DatagramTransport | None = None

    def connection_made(self, transport: Any) -> None:
        self.transport = transport

    def datagram_received(self, data: bytes, addr: Any) -> None:
        emulator = self.emulator
        payload = emulator.check(data)
        if payload is None:
            return
        emulator.stats.forwarded += 1
        if emulator.radio_drops():
            return
        if emulator.delay_s > 0.0:
            asyncio.get_running_loop().call_later(emulator.delay_s, self._send, payload)
        else:
            self._send(payload)

    def _send(self, payload: bytes) -> None:
        if self.transport is None:
            return
        for addr in self.emulator.forward:
            try:
                self.transport.sendto(payload, addr)
            except OSError:
                self.emulator.stats.send_errors += 1

    def error_received(self, exc: Exception) -> None:  # e.g. ICMP port unreachable from a listener
        self.emulator.stats.send_errors += 1


async def serve(
    emulator: RsuEmulator,
    listen: Address,
    stop: asyncio.Event,
    ready: threading.Event | None = None,
    bound: list[Address] | None = None,
) -> None:
    """Receive on ``listen`` until ``stop`` is set. ``bound`` gets the actual address (port 0 -> free port)."""
    codec.warm_up()  # compile before the first datagram, not on it
    loop = asyncio.get_running_loop()
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 * 1024 * 1024)  # bursts of a 50-object list
    try:
        sock.bind(listen)
    except OSError:
        sock.close()
        raise
    transport, _ = await loop.create_datagram_endpoint(lambda: _Protocol(emulator), sock=sock)
    try:
        if bound is not None:
            bound.append(transport.get_extra_info("sockname")[:2])
        if ready is not None:
            ready.set()
        log.info(
            "RSU emulator listening on %s:%d, forwarding to %s (delay %.1f ms, loss %.3f)",
            *listen,
            emulator.forward,
            emulator.delay_s * 1000.0,
            emulator.loss,
        )
        await stop.wait()
    finally:
        transport.close()


class EmulatorThread:
    """The emulator on a background thread with its own event loop (tests, ``msight eval latency``)."""

    def __init__(self, emulator: RsuEmulator, listen: Address = ("127.0.0.1", 0)) -> None:
        self.emulator = emulator
        self._listen = listen
        self._loop = asyncio.new_event_loop()
        self._stop: asyncio.Event | None = None
        self._ready = threading.Event()
        self._bound: list[Address] = []
        self._thread = threading.Thread(target=self._run, name="rsu-emulator", daemon=True)

    @property
    def address(self) -> Address:
        return self._bound[0]

    def start(self, timeout_s: float = 5.0) -> EmulatorThread:
        self._thread.start()
        if not self._ready.wait(timeout_s):
            raise RuntimeError("RSU emulator did not start")
        return self

    def _run(self) -> None:
        asyncio.set_event_loop(self._loop)
        self._stop = asyncio.Event()
        try:
            self._loop.run_until_complete(serve(self.emulator, self._listen, self._stop, self._ready, self._bound))
        finally:
            self._loop.close()

    def stop(self) -> None:
        if self._stop is not None and self._thread.is_alive():
            self._loop.call_soon_threadsafe(self._stop.set)
        self._thread.join(timeout=5.0)

    def __enter__(self) -> EmulatorThread:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()


def parse_address(text: str) -> Address:
    """'HOST:PORT' -> (host, port); raises ValueError with a readable message."""
    host, sep, port = text.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 <= int(port) <= 65535:
        raise ValueError(f"expected HOST:PORT, got {text!r}")
    return host, int(port)


def add_arguments(parser: Any) -> None:
    """The emulator's command-line arguments (shared by ``msight v2x emulate`` and ``-m``)."""
    parser.add_argument("--listen", default="127.0.0.1:1516", help="HOST:PORT for Immediate Forward datagrams")
    parser.add_argument("--forward", action="append", required=True, help="HOST:PORT of a listener (repeatable)")
    parser.add_argument("--delay-ms", type=float, default=0.0, help="radio delay added to every message")
    parser.add_argument("--loss", type=float, default=0.0, help="probability that the radio drops a message")
    parser.add_argument("--seed", type=int, default=None, help="seed of the loss draws")
    parser.add_argument("--status-interval-s", type=float, default=10.0)


def run_from_args(args: Any) -> int:
    """Run until SIGTERM/SIGINT; 2 for bad arguments."""
    import signal
    import sys

    try:
        listen = parse_address(args.listen)
        forward = [parse_address(f) for f in args.forward]
        emulator = RsuEmulator(forward, delay_ms=args.delay_ms, loss=args.loss, seed=args.seed)
    except ValueError as exc:
        sys.stderr.write(f"msight v2x emulate: error: {exc}\n")
        return 2

    async def main() -> None:
        stop = asyncio.Event()
        loop = asyncio.get_running_loop()
        for sig in (signal.SIGTERM, signal.SIGINT):
            loop.add_signal_handler(sig, stop.set)

        async def report() -> None:
            while not stop.is_set():
                await asyncio.sleep(args.status_interval_s)
                log.info("status %s", emulator.stats.to_json())

        task = asyncio.create_task(report())
        try:
            await serve(emulator, listen, stop)
        finally:
            task.cancel()
            log.info("stopped; final status %s", emulator.stats.to_json())

    try:
        asyncio.run(main())
    except OSError as exc:
        sys.stderr.write(f"msight v2x emulate: error: cannot listen on {args.listen}: {exc}\n")
        return 1
    return 0


if __name__ == "__main__":
    import argparse
    import sys

    logging.basicConfig(level=logging.INFO, stream=sys.stderr, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    _parser = argparse.ArgumentParser(
        prog="python -m msight_rsu_bridge.emulator", description="RSU 4.1 Immediate Forward emulator"
    )
    add_arguments(_parser)
    sys.exit(run_from_args(_parser.parse_args()))
