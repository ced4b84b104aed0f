"""Free loopback ports, and a clear error when a chosen one is taken."""

from __future__ import annotations

import socket


class PortInUseError(RuntimeError):
    def __init__(self, port: int, what: str) -> None:
        super().__init__(f"port {port} on 127.0.0.1 ({what}) is already in use: stop what holds it or choose another")
        self.port = port


class DuplicatePortError(PortInUseError):
    def __init__(self, port: int, first: str, second: str) -> None:
        RuntimeError.__init__(self, f"port {port} was chosen twice ({first} and {second}): each service needs its own")
        self.port = port


def free_ports(count: int, host: str = "127.0.0.1") -> list[int]:
    """``count`` distinct ports that were free a moment ago (held open together while chosen)."""
    socks = []
    try:
        for _ in range(count):
            s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            s.bind((host, 0))
            socks.append(s)
        return [s.getsockname()[1] for s in socks]
    finally:
        for s in socks:
            s.close()


def check_free(port: int, what: str, host: str = "127.0.0.1") -> None:
    """Raise ``PortInUseError`` when something listens on ``port``. SO_REUSEADDR as the servers
    (uvicorn, zenoh) bind: a port with connections in TIME_WAIT is free to them, so it is here."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind((host, port))
        except OSError:
            raise PortInUseError(port, what) from None


def is_listening(port: int, host: str = "127.0.0.1", timeout_s: float = 0.2) -> bool:
    try:
        with socket.create_connection((host, port), timeout=timeout_s):
            return True
    except OSError:
        return False
