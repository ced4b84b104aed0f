"""Where things are: the repository (found from this file), sites, and the real footage beside it."""

from __future__ import annotations

from pathlib import Path

from msight_shared.config_errors import ConfigError
from msight_shared.site import SiteConfig, find_site, load_site


def repo_root() -> Path:
    """The folder holding ``sites/``, found by walking up from this package (editable install)."""
    for parent in Path(__file__).resolve().parents:
        if (parent / "sites").is_dir() and (parent / "shared").is_dir():
            return parent
    raise ConfigError(Path(__file__), "<install>", "cannot find the repository (no sites/ above the package)", "install editable from the repository: pip install -e services/edge-perception")


def default_real_site_root() -> Path:
    """``<repo>/../shared/real-site``: the real footage the landmark files' paths are relative to."""
    return (repo_root().parent / "shared" / "real-site").resolve()


def resolve_site(name_or_path: str) -> SiteConfig:
    """A site id (``<repo>/sites/<id>/site.yaml``) or a path to a site.yaml, loaded and validated."""
    return load_site(find_site(name_or_path, repo_root() / "sites"))
