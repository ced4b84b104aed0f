import os
import signal
import subprocess
import sys
import time
from datetime import UTC, datetime
from pathlib import Path

import pytest

from msight_cli.main import build_parser
from msight_cli.up import RunDirError, lock_run_dir, new_run_dir, write_private

MSIGHT = str(Path(sys.executable).parent / "msight")


def test_the_default_run_folder_is_unique_within_one_second(tmp_path):
    now = datetime(2024, 5, 1, 12, 0, 0, tzinfo=UTC)
    first, second = new_run_dir(tmp_path, now), new_run_dir(tmp_path, now)
    assert first != second and first.is_dir() and second.is_dir()
    assert first.name == "20240501T120000Z" and second.name == "20240501T120000Z-1"


def test_a_locked_run_folder_is_refused_naming_the_holder(tmp_path):
    fd = lock_run_dir(tmp_path / "run")
    try:
        with pytest.raises(RunDirError, match=rf"in use by another msight up \(pid {os.getpid()}\)"):
            lock_run_dir(tmp_path / "run")
    finally:
        os.close(fd)
    os.close(lock_run_dir(tmp_path / "run"))  # free again once the holder closes it


def test_a_second_up_on_a_running_folder_exits_2_and_writes_nothing(tmp_path):
    fd = lock_run_dir(tmp_path)
    try:
        res = subprocess.run([MSIGHT, "up", "--run-dir", str(tmp_path), "--for", "1"], capture_output=True, text=True, timeout=60)
    finally:
        os.close(fd)
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert f"pid {os.getpid()}" in res.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["msight-up.lock"]


@pytest.mark.parametrize("option", ["--for", "--start-timeout"])
@pytest.mark.parametrize("value", ["0", "-1", "nan", "inf", "soon"])
def test_durations_must_be_finite_and_above_0(capsys, option, value):
    with pytest.raises(SystemExit) as exc:
        build_parser().parse_args(["up", option, value])
    assert exc.value.code == 2
    assert f"error: argument {option}" in capsys.readouterr().err


def test_credentials_files_are_0600_also_when_they_existed(tmp_path):
    path = tmp_path / "endpoints.json"
    path.write_text("old")
    path.chmod(0o644)
    write_private(path, '{"reader_key": "k"}')
    assert path.read_text() == '{"reader_key": "k"}' and path.stat().st_mode & 0o777 == 0o600


def test_a_short_run_writes_every_credentials_file_0600_and_releases_its_folder(tmp_path):
    res = subprocess.run([MSIGHT, "up", "--run-dir", str(tmp_path), "--for", "1"], capture_output=True, text=True, timeout=180)
    assert res.returncode == 0, res.stderr[-2000:]
    private = [tmp_path / "endpoints.json", *sorted((tmp_path / "config").iterdir())]
    assert {p.name: p.stat().st_mode & 0o777 for p in private} == {p.name: 0o600 for p in private}
    os.close(lock_run_dir(tmp_path))  # the lock went with the process


# The handler is called at the n-th line that runs inside stop.wait(), as the interpreter would run a
# signal handler there; faulthandler ends a process that hangs.
_SIGNAL_INSIDE_WAIT = """
import faulthandler, signal, sys
from msight_cli.up import _stop_on_signals
faulthandler.dump_traceback_later(10, exit=True)
for n in range(1, 40):
    stop, lines = _stop_on_signals(), 0
    def tracer(frame, event, arg):
        global lines
        if event == "line":
            lines += 1
            if lines == n:
                signal.getsignal(signal.SIGTERM)(signal.SIGTERM, frame)
        return tracer
    sys.settrace(tracer)
    stop.wait(0.01)
    sys.settrace(None)
    assert stop.is_set() or lines < n, n
print("ok")
"""


def test_a_signal_at_any_point_of_the_stop_wait_sets_the_flag_and_never_hangs():
    res = subprocess.run([sys.executable, "-c", _SIGNAL_INSIDE_WAIT], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0 and res.stdout == "ok\n", res.stderr[-3000:]


def test_the_cloud_router_logins_are_0600_also_in_a_reused_run_folder(tmp_path):
    from msight_cli.up import _cloud_router_config

    for name in ("zenoh-cloud-users.txt", "zenoh-cloud.json5"):  # left by an earlier run, or copied
        (tmp_path / name).write_text("old")
        (tmp_path / name).chmod(0o644)
    path = _cloud_router_config(tmp_path, "state-ellsworth", "tcp/127.0.0.1:7448", {"gateway": "pw-gateway"})
    users = tmp_path / "zenoh-cloud-users.txt"
    assert users.read_text() == "gateway:pw-gateway\n" and "zenoh-cloud-users.txt" in path.read_text()
    assert {p.name: p.stat().st_mode & 0o777 for p in (users, path)} == {users.name: 0o600, path.name: 0o600}


def test_the_s3_keys_file_is_0600_from_its_creation(tmp_path, monkeypatch):
    from msight_cli.seaweed import SeaweedPlan

    # A chmod after the write leaves the keys readable by anyone until it runs: without it
    # (as in that moment), the file must still be 0600.
    monkeypatch.setattr(os, "chmod", lambda *a, **k: None)
    old = os.umask(0o022)
    try:
        path = SeaweedPlan(tmp_path / "s3" / "data", 1, {}).write_config()
    finally:
        os.umask(old)
    assert path.stat().st_mode & 0o777 == 0o600 and "secretKey" in path.read_text()


def _child_running(parent: int, word: str) -> int | None:
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            ppid = int(stat.read_text().rsplit(")", 1)[1].split()[1])
            if ppid == parent and word in (stat.parent / "cmdline").read_text():
                return int(stat.parent.name)
        except (OSError, ValueError, IndexError):
            continue
    return None


def test_ctrl_c_while_the_cloud_router_config_is_made_stops_cleanly(tmp_path):
    # A terminal's Ctrl-C goes to its whole foreground process group: msight up's own session here.
    proc = subprocess.Popen([MSIGHT, "up", "--run-dir", str(tmp_path), "--for", "30"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)  # fmt: skip
    try:
        deadline = time.monotonic() + 60
        while _child_running(proc.pid, "zenoh-acl") is None:
            assert proc.poll() is None and time.monotonic() < deadline, proc.stderr.read() if proc.stderr else ""
            time.sleep(0.005)
        os.killpg(proc.pid, signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0 and "Traceback" not in err, err[-3000:]
    assert "stack stopped" in out and "MSight is up" not in out
