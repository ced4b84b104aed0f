"""Where the twin finds its inputs: the site file, the map beside it, the basemap in ../shared.

Everything is resolved against the site file (as the site config does), never against the working
directory: the real-site data lives at ``<site dir>/../../../shared/real-site`` next to the repo.
"""

from __future__ import annotations

from pathlib import Path

REPO = Path(__file__).resolve().parents[3]
SITES_DIR = REPO / "sites"
REAL_SITE_FROM_SITE_DIR = Path("../../../shared/real-site")


def default_site_yaml() -> Path:
    return SITES_DIR / "state-ellsworth" / "site.yaml"


def site_dir(site_yaml: Path | None = None) -> Path:
    return (site_yaml or default_site_yaml()).resolve().parent


def real_site_dir(site_yaml: Path | None = None) -> Path:
    return (site_dir(site_yaml) / REAL_SITE_FROM_SITE_DIR).resolve()


def default_basemap(site_yaml: Path | None = None) -> Path:
    return real_site_dir(site_yaml) / "basemap" / "roundabout_large.jpg"


def default_map(site_yaml: Path | None = None) -> Path:
    return site_dir(site_yaml) / "map.geojson"


def twin_dir(site_yaml: Path | None = None) -> Path:
    return site_dir(site_yaml) / "twin"


def calibration_dir(site_yaml: Path | None = None) -> Path:
    return site_dir(site_yaml) / "calibration"
