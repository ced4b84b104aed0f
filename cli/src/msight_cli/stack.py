"""Start, watch and stop the child processes of a local stack, leaving no orphan behind.

Each child gets its own process group (so a terminal's Ctrl-C reaches only ``msight up``, which
then stops the children in reverse start order) and, on Linux, PR_SET_PDEATHSIG so that even a
``kill -9`` of ``msight up`` takes its children down with it. That signal is SIGKILL, not SIGTERM:
with the supervisor gone, nine children stopping at once on a loaded machine each wait on the
others (storage, routers) that are stopping too, and one of them may outlive any deadline. Every
service is safe against a kill (spool, journal and uplink queue are on disk before an ack), so
the abnormal path is the certain one; the graceful stop stays for Ctrl-C and SIGTERM.
"""

from __future__ import annotations

import ctypes
import functools
import logging
import os
import signal
import subprocess
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

log = logging.getLogger("msight.up")

_PR_SET_PDEATHSIG = 1


def _die_with_parent(parent_pid: int) -> None:
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
    except OSError:  # not Linux: process groups and the stop path still apply
        return
    if os.getppid() != parent_pid:  # the parent died before prctl took effect: no signal will come
        os._exit(1)


class ChildFailed(RuntimeError):
    def __init__(self, name: str, reason: str, log_path: Path) -> None:
        tail = ""
        try:
            tail = "\n".join(log_path.read_text(errors="replace").splitlines()[-15:])
        except OSError:
            pass
        super().__init__(f"{name} {reason} (log: {log_path})" + (f"\n--- last lines of its log ---\n{tail}" if tail else ""))
        self.name = name


@dataclass
class Child:
    name: str
    argv: list[str]
    ready: Callable[[], bool]
    log_path: Path
    listens: str = ""  # what to print once ready
    env: dict[str, str] | None = None
    proc: subprocess.Popen[bytes] | None = field(default=None, repr=False)

    @property
    def pid(self) -> int | None:
        return self.proc.pid if self.proc else None


class StopFlag:
    """``threading.Event``'s ``set``/``is_set``/``wait`` without its lock, for a signal handler to set.

    A handler runs in the main thread between two lines, also inside ``Event.wait`` while that
    thread holds the Event's lock (not reentrant): ``Event.set`` in the handler then waits on it
    forever, and ``msight up`` hangs with the whole stack running. A plain attribute takes no lock.
    """

    def __init__(self) -> None:
        self._set = False

    def set(self) -> None:
        self._set = True

    def is_set(self) -> bool:
        return self._set

    def wait(self, timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        while not self._set and (left := deadline - time.monotonic()) > 0:
            time.sleep(min(left, 0.05))  # a signal ends the sleep early only to run its handler
        return self._set


class Stack:
    """An ordered set of children: ``start`` each and wait until it is ready; ``stop`` all."""

    def __init__(self) -> None:
        self.children: list[Child] = []

    def start(self, child: Child, timeout_s: float = 60.0, stop: threading.Event | StopFlag | None = None) -> bool:
        """Start ``child`` and wait until it is ready: True; False as soon as ``stop`` is set.

        Either way the child is in ``children``, for ``stop()`` to stop with the others.
        """
        child.log_path.parent.mkdir(parents=True, exist_ok=True)
        with open(child.log_path, "ab") as logf:
            try:
                child.proc = subprocess.Popen(
                    child.argv,
                    stdin=subprocess.DEVNULL,
                    stdout=logf,
                    stderr=subprocess.STDOUT,
                    start_new_session=True,
                    preexec_fn=functools.partial(_die_with_parent, os.getpid()),
                    env={**os.environ, **(child.env or {})},
                )
            except OSError as exc:  # a console script not installed, not executable: name it, no traceback
                raise ChildFailed(child.name, f"could not be started: {exc}", child.log_path) from None
        self.children.append(child)
        log.info("started %s (pid %d)", child.name, child.proc.pid)
        deadline = time.monotonic() + timeout_s
        while True:
            # The ones started before too: a router that dies now would leave this one waiting on it
            # until its timeout, named as the one at fault.
            dead = self.first_dead()
            if dead is not None:
                during = "starting" if dead is child else f"{child.name} was starting"
                raise ChildFailed(dead.name, f"exited with status {dead.proc.returncode} while {during}", dead.log_path)
            try:
                if child.ready():
                    log.info("%s is ready%s", child.name, f": {child.listens}" if child.listens else "")
                    return True
            except Exception as exc:  # a health probe that errors just means "not yet"
                log.debug("%s not ready yet: %s", child.name, exc)
            if time.monotonic() > deadline:
                raise ChildFailed(child.name, f"was not ready within {timeout_s:.0f} s", child.log_path)
            if stop is not None and stop.is_set():
                log.info("stop requested while %s was starting", child.name)
                return False
            if stop is not None:
                stop.wait(0.1)
            else:
                time.sleep(0.1)

    def first_dead(self) -> Child | None:
        for child in self.children:
            if child.proc is not None and child.proc.poll() is not None:
                return child
        return None

    def stop(self, grace_s: float = 10.0) -> None:
        """SIGTERM in reverse order, wait, then SIGKILL each process group still there."""
        for child in reversed(self.children):
            if child.proc is not None and child.proc.poll() is None:
                _signal_group(child.proc, signal.SIGTERM)
                try:
                    child.proc.wait(timeout=grace_s)
                except subprocess.TimeoutExpired:
                    log.warning("%s did not stop within %.0f s: killing it", child.name, grace_s)
                    _signal_group(child.proc, signal.SIGKILL)
                    child.proc.wait(timeout=5)
            if child.proc is not None:
                _signal_group(child.proc, signal.SIGKILL)  # stragglers of its group, if any
                log.info("stopped %s (status %s)", child.name, child.proc.returncode)


def _signal_group(proc: subprocess.Popen[bytes], sig: signal.Signals) -> None:
    try:
        os.killpg(proc.pid, sig)
    except (ProcessLookupError, PermissionError):
        pass
