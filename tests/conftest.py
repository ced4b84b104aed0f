"""Fixtures that start real infrastructure on loopback and stop it by PID."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from msight_cli.ports import free_ports, is_listening
from tests.support import REAL_SITE, REPO  # noqa: F401


def stop_process(proc: subprocess.Popen, grace_s: float = 10.0) -> None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout=grace_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=5)


@pytest.fixture
def zenoh_router(tmp_path: Path) -> Iterator[str]:
    """A real zenoh router (pure-Python router session) on a free loopback port; yields its endpoint."""
    (port,) = free_ports(1)
    endpoint = f"tcp/127.0.0.1:{port}"
    with open(tmp_path / "zenoh-router.log", "wb") as log:
        proc = subprocess.Popen([sys.executable, "-m", "msight_cli.zenoh_router", "--listen", endpoint],
                                stdout=log, stderr=subprocess.STDOUT)  # fmt: skip
    try:
        deadline = time.monotonic() + 20
        while not is_listening(port):
            assert proc.poll() is None, (tmp_path / "zenoh-router.log").read_text()
            assert time.monotonic() < deadline, "zenoh router did not start"
            time.sleep(0.05)
        yield endpoint
    finally:
        stop_process(proc)
