"""Geometry fixtures: one synthetic site on disk (rendered fisheye views of a textured ground)."""

from __future__ import annotations

from pathlib import Path

import pytest

from msight_edge_perception.geometry.synthetic import build_synthetic_site


@pytest.fixture(scope="session")
def syn_site(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, dict]:
    """(site.yaml, data root, {camera id: true FisheyeCamera}) for cameras NE and NW."""
    root = tmp_path_factory.mktemp("synsite")
    return build_synthetic_site(root)
