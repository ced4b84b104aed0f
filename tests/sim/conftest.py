"""Shared fixtures of the twin's tests: the shipped map, recording and one camera's scene (built once)."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.support import REAL_SITE

# The twin is its own distribution (sim/); until every checkout installs it, say so instead of erroring.
pytest.importorskip("msight_sim", reason="msight-sim is not installed: .venv/bin/pip install -e sim")

SITE_YAML = Path(__file__).resolve().parents[2] / "sites" / "state-ellsworth" / "site.yaml"
BASEMAP = REAL_SITE / "basemap" / "roundabout_large.jpg"
needs_basemap = pytest.mark.skipif(not BASEMAP.is_file(), reason=f"basemap not found at {BASEMAP} (../shared/real-site)")


def has_libsumo() -> bool:
    try:
        import libsumo  # noqa: F401
        import sumo  # noqa: F401
    except ImportError:
        return False
    return True


needs_sumo = pytest.mark.skipif(not has_libsumo(), reason="libsumo/eclipse-sumo not installed (optional extra msight-sim[sumo])")


@pytest.fixture(scope="session")
def site_yaml() -> Path:
    return SITE_YAML


@pytest.fixture(scope="session")
def enu():
    from msight_shared.site import load_site

    return load_site(SITE_YAML).enu


@pytest.fixture(scope="session")
def roadmap(enu):
    from msight_sim.roadmap import load_map

    return load_map(SITE_YAML.parent / "map.geojson", enu)


@pytest.fixture(scope="session")
def recording():
    from msight_sim.recording import load_recording

    return load_recording(SITE_YAML.parent / "twin" / "traffic.npz")


@pytest.fixture(scope="session")
def scene_se():
    """One camera (SE, plausible stand-in so results do not move when the calibration is refitted)."""
    if not BASEMAP.is_file():
        pytest.skip(f"basemap not found at {BASEMAP}")
    from msight_sim.scene import Scene

    return Scene.open(SITE_YAML, 7, camera_ids=["SE"], calibration="plausible")
