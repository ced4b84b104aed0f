"""Operations: readiness (the bucket can be listed) and Prometheus metrics."""

from __future__ import annotations

import asyncio

from fastapi import APIRouter, Response
from prometheus_client import CONTENT_TYPE_LATEST, generate_latest

from msight_trajectory_api.deps import StateDep
from msight_trajectory_api.engine import StorageUnavailable

router = APIRouter(tags=["ops"])


@router.get("/healthz", summary="200 when the trajectories bucket is readable")
async def healthz(state: StateDep, response: Response) -> dict[str, object]:
    try:
        await asyncio.to_thread(state.store.check)
    except StorageUnavailable as exc:
        response.status_code = 503
        return {"ready": False, "detail": str(exc)[:300]}
    return {"ready": True}


@router.get("/metrics", summary="Prometheus metrics", response_class=Response)
async def metrics(state: StateDep) -> Response:
    return Response(generate_latest(state.metrics.registry), media_type=CONTENT_TYPE_LATEST)
