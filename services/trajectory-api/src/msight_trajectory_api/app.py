"""The trajectory API application."""

from __future__ import annotations

from fastapi import FastAPI

from msight_trajectory_api import __version__
from msight_trajectory_api.engine import TrajectoryStore
from msight_trajectory_api.routes import api_router
from msight_trajectory_api.settings import Settings, get_settings
from msight_trajectory_api.state import ApiState, Metrics


def create_app(settings: Settings | None = None) -> FastAPI:
    """The API; ``settings`` defaults to ``get_settings()`` (the file named in the env)."""
    settings = settings or get_settings()
    app = FastAPI(
        title="MSight trajectory API",
        version=__version__,
        description="Archived trajectories by site, time window, bbox and class (JSON or GeoJSON).",
    )
    store = TrajectoryStore(settings.s3, listing_ttl_s=settings.listing_ttl_s)
    app.state.api = ApiState(settings=settings, store=store, metrics=Metrics())
    app.include_router(api_router)
    return app
