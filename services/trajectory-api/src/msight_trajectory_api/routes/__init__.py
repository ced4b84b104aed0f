"""All routes, one module per resource, combined in one router."""

from fastapi import APIRouter

from msight_trajectory_api.routes import ops, tracks, trajectories

api_router = APIRouter()
api_router.include_router(ops.router)
api_router.include_router(trajectories.router)
api_router.include_router(tracks.router)
