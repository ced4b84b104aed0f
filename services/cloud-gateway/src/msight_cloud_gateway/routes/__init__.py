"""All routes, one module per resource, combined in one router."""

from fastapi import APIRouter

from msight_cloud_gateway.routes import ingest, ops, stream

api_router = APIRouter()
api_router.include_router(ops.router)
api_router.include_router(ingest.router)
api_router.include_router(stream.router)
