"""`msight up`: every part starts and is healthy, and nothing is left behind however it stops."""

from __future__ import annotations

import json
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from msight_cli.ports import is_listening
from tests.support import pid_exists, requires_real_site

MSIGHT = str(Path(sys.executable).parent / "msight")
PARTS = ["zenoh-edge", "zenoh-cloud", "seaweedfs", "cloud-gateway", "archiver", "trajectory-api", "rsu-bridge", "edge-perception"]

pytestmark = requires_real_site()


def _start(run_dir: Path, *extra: str) -> subprocess.Popen[str]:
    return subprocess.Popen([MSIGHT, "up", "--run-dir", str(run_dir), *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)  # fmt: skip


def _wait_up(proc: subprocess.Popen[str], timeout_s: float = 240) -> list[str]:
    lines: list[str] = []
    deadline = time.monotonic() + timeout_s
    assert proc.stdout is not None
    for line in proc.stdout:
        lines.append(line)
        if "Ctrl-C stops everything" in line:
            return lines
        assert time.monotonic() < deadline, "".join(lines)
    raise AssertionError(f"msight up ended before it was up:\n{''.join(lines)}\n{proc.stderr.read() if proc.stderr else ''}")


def _pids(lines: list[str]) -> dict[str, int]:
    found = {}
    for line in lines:
        m = re.match(r"\s+(\S+)\s+pid (\d+)", line)
        if m:
            found[m.group(1)] = int(m.group(2))
    return found


def _ports(run_dir: Path) -> list[int]:
    endpoints = json.loads((run_dir / "endpoints.json").read_text())
    return [int(p) for v in endpoints.values() for p in re.findall(r"127\.0\.0\.1:(\d+)", str(v))]


def _assert_all_gone(pids: dict[str, int], ports: list[int], within_s: float = 15, log_dir: Path | None = None) -> None:
    deadline = time.monotonic() + within_s
    while time.monotonic() < deadline:
        alive = {n: p for n, p in pids.items() if pid_exists(p)}
        busy = [p for p in ports if is_listening(p)]
        if not alive and not busy:
            return
        time.sleep(0.2)
    raise AssertionError(f"left behind: processes {alive}, ports {busy}\n{_diagnose(alive, log_dir)}")


def _diagnose(alive: dict[str, int], log_dir: Path | None) -> str:
    """What each process left behind is doing: state, kernel wait channel, its log's last lines."""
    out = []
    for name, pid in alive.items():
        try:
            state = next(line for line in Path(f"/proc/{pid}/status").read_text().splitlines() if line.startswith("State"))
            wchan = Path(f"/proc/{pid}/wchan").read_text()
        except (OSError, StopIteration):
            state = wchan = "?"
        log = log_dir / f"{name}.log" if log_dir else None
        tail = "\n    ".join(log.read_text(errors="replace").splitlines()[-12:]) if log and log.exists() else ""
        out.append(f"{name} (pid {pid}): {state}, wchan {wchan}\n    {tail}")
    return "\n".join(out)


def _check_cloud_router_logins(run_dir: Path) -> None:
    """As in compose: the fan-out reaches the third-party login, and nobody gets in without one."""
    import zenoh

    from msight_shared import keys
    from msight_shared.zenoh_config import ZenohSettings, ZenohUser, open_session

    endpoints = json.loads((run_dir / "endpoints.json").read_text())
    router = endpoints["zenoh-cloud"].split()[0]
    with pytest.raises(zenoh.ZError):
        open_session(ZenohSettings(connect=[router], connect_timeout_ms=2000)).close()
    got: list[bytes] = []
    with open_session(ZenohSettings(connect=[router], auth=ZenohUser(**endpoints["zenoh_reader"]))) as session:
        sub = session.declare_subscriber(keys.cloud_vehicles_all(), lambda s: got.append(s.payload.to_bytes()))
        deadline = time.monotonic() + 15
        while not got and time.monotonic() < deadline:
            time.sleep(0.2)
        sub.undeclare()
    assert got, "no vehicle list reached the third-party login on the cloud fan-out"


def test_up_for_20_seconds_starts_everything_and_leaves_nothing(tmp_path):
    proc = _start(tmp_path, "--for", "20")
    try:
        lines = _wait_up(proc)
        pids = _pids(lines)
        assert set(PARTS) <= set(pids), lines
        _check_cloud_router_logins(tmp_path)
        out, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    assert "stack stopped" in out
    # The run's summary, from the services' own counters: the demo's lists went all the way through.
    published = re.search(r"edge-perception: (\d+) vehicle lists published in (\d+) cycles, 0 failed", out)
    bridge = re.search(r"rsu-bridge: (\d+) lists in, (\d+) SDSM sent as (\d+) Immediate Forward datagrams, 0 dropped", out)
    accepted = re.search(r"cloud-gateway: (\d+) lists accepted from the edge", out)
    assert published and bridge and accepted, out
    assert int(published.group(1)) >= 10 and int(bridge.group(2)) >= 10 and int(accepted.group(1)) >= 1, out
    _assert_all_gone(pids, _ports(tmp_path), log_dir=tmp_path / "logs")
    for part in PARTS:
        assert (tmp_path / "logs" / f"{part}.log").exists()


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL])
def test_no_orphans_after_sigterm_or_sigkill(tmp_path, sig):
    proc = _start(tmp_path)
    try:
        pids = _pids(_wait_up(proc))
        ports = _ports(tmp_path)
        proc.send_signal(sig)
        proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    if sig == signal.SIGTERM:
        assert proc.returncode == 0
    # After SIGKILL nothing stops the children but PR_SET_PDEATHSIG: they must still go.
    _assert_all_gone(pids, ports, within_s=30, log_dir=tmp_path / "logs")


def test_a_dying_child_is_named_and_the_rest_stopped(tmp_path):
    proc = _start(tmp_path)
    try:
        pids = _pids(_wait_up(proc))
        import os

        os.kill(pids["archiver"], signal.SIGKILL)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 1
    assert "archiver died" in err and "stopping the rest" in err
    _assert_all_gone(pids, _ports(tmp_path), log_dir=tmp_path / "logs")
