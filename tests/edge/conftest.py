"""Fixtures for the edge service tests: a short rendered twin clip with its site folder."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.support import REPO

SITE_YAML = REPO / "sites" / "state-ellsworth" / "site.yaml"


@pytest.fixture(scope="session")
def twin_clip(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    """A 3 s, 5 fps, four-camera twin clip (``msight sim render`` layout), rendered once per session."""
    pytest.importorskip("msight_sim", reason="the twin clip needs msight-sim")
    from msight_edge_perception.evaluation.twin_site import render_clip

    out = tmp_path_factory.mktemp("twin") / "clip"
    render_clip(SITE_YAML, out, seed=11, seconds=3.0, start_s=100.0)
    yield out
