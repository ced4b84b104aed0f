"""Helpers shared by tests (importable as tests.support)."""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
REAL_SITE = REPO.parent / "shared" / "real-site"


def pid_exists(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    # A zombie still "exists": treat it as gone when it is one.
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(")")[-1].split()[0] != "Z"
    except OSError:
        return False


def requires_real_site() -> pytest.MarkDecorator:
    return pytest.mark.skipif(not REAL_SITE.is_dir(), reason=f"real-site data not found at {REAL_SITE}")


def wait_for(predicate: Callable[[], object], timeout_s: float = 30.0, step_s: float = 0.05) -> bool:
    """Poll ``predicate`` until it is true (True) or ``timeout_s`` passes (its last answer).

    The generous default only lengthens a failing wait; callers that expect a quick answer pass
    their own bound."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(step_s)
    return bool(predicate())
