"""Helpers shared by tests (importable as tests.support)."""

from __future__ import annotations

import os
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
