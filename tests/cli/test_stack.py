import sys
import time

import pytest

from msight_cli.stack import Child, ChildFailed, Stack
from tests.support import pid_exists


def _child(tmp_path, name, code, ready=lambda: True):
    return Child(name, [sys.executable, "-c", code], ready, tmp_path / f"{name}.log")


def test_a_child_that_exits_while_starting_is_named_with_its_log(tmp_path):
    stack = Stack()
    with pytest.raises(ChildFailed, match=r"broken exited with status 3 while starting[\s\S]*boom"):
        stack.start(_child(tmp_path, "broken", "import sys; print('boom', flush=True); sys.exit(3)", ready=lambda: False))
    stack.stop()


def test_not_ready_in_time_is_an_error(tmp_path):
    stack = Stack()
    with pytest.raises(ChildFailed, match="slow was not ready within 1 s"):
        stack.start(_child(tmp_path, "slow", "import time; time.sleep(30)", ready=lambda: False), timeout_s=1)
    stack.stop()
    assert not pid_exists(stack.children[0].pid)


def test_stop_reaches_children_that_ignore_sigterm_and_their_grandchildren(tmp_path):
    code = (
        "import signal, subprocess, sys, time; signal.signal(signal.SIGTERM, signal.SIG_IGN);"
        "p = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(60)']);"
        "open(sys.argv[1], 'w').write(str(p.pid)); time.sleep(60)"
    )
    pidfile = tmp_path / "grandchild.pid"
    stack = Stack()
    child = Child("stubborn", [sys.executable, "-c", code, str(pidfile)], pidfile.exists, tmp_path / "s.log")
    stack.start(child)
    grandchild = int(pidfile.read_text())
    t0 = time.monotonic()
    stack.stop(grace_s=1)
    assert time.monotonic() - t0 < 10
    time.sleep(0.3)
    assert not pid_exists(child.pid) and not pid_exists(grandchild)
    assert stack.first_dead() is child


def test_a_stop_during_start_up_ends_the_readiness_wait_and_stops_the_started_children(tmp_path):
    import threading

    stop = threading.Event()
    stack = Stack()
    assert stack.start(_child(tmp_path, "first", "import time; time.sleep(60)"), stop=stop)
    threading.Timer(0.5, stop.set).start()
    t0 = time.monotonic()
    ready = stack.start(_child(tmp_path, "never", "import time; time.sleep(60)", ready=lambda: False), timeout_s=60, stop=stop)
    assert not ready and time.monotonic() - t0 < 5
    stack.stop(grace_s=2)
    assert [c.name for c in stack.children] == ["first", "never"]
    assert not any(pid_exists(c.pid) for c in stack.children)


def test_a_started_child_that_dies_while_a_later_one_starts_is_named_at_once(tmp_path):
    stack = Stack()
    stack.start(_child(tmp_path, "router", "import sys, time; time.sleep(1); print('router gone', flush=True); sys.exit(4)"))
    t0 = time.monotonic()
    with pytest.raises(ChildFailed, match=r"router exited with status 4[\s\S]*router gone"):
        # Waiting on the router, this one would never be ready: the wait must not outlast the router.
        stack.start(_child(tmp_path, "client", "import time; time.sleep(60)", ready=lambda: False), timeout_s=30)
    assert time.monotonic() - t0 < 10
    stack.stop(grace_s=2)
    assert not any(pid_exists(c.pid) for c in stack.children)


def test_a_child_that_cannot_be_executed_is_named_and_the_started_ones_still_stop(tmp_path):
    stack = Stack()
    first = _child(tmp_path, "first", "import time; time.sleep(60)")
    stack.start(first)
    missing = Child("archiver", [str(tmp_path / "no-such-msight-archiver")], lambda: True, tmp_path / "archiver.log")
    with pytest.raises(ChildFailed, match=r"archiver could not be started: .*no-such-msight-archiver"):
        stack.start(missing)
    stack.stop(grace_s=2)
    assert not pid_exists(first.pid)
