"""Operations: readiness and Prometheus metrics."""

from __future__ import annotations

from fastapi import APIRouter, Response, status
from prometheus_client import CONTENT_TYPE_LATEST, generate_latest

from msight_cloud_gateway.deps import StateDep

router = APIRouter(tags=["ops"])


@router.get("/healthz", summary="200 once zenoh, the spool and the storage link are up")
async def healthz(state: StateDep, response: Response) -> dict[str, object]:
    storage_up = state.storage.up if state.storage is not None else False
    if not state.ready:
        response.status_code = status.HTTP_503_SERVICE_UNAVAILABLE
    return {"ready": state.ready, "storage_up": storage_up}


@router.get("/metrics", summary="Prometheus metrics", response_class=Response)
async def metrics(state: StateDep) -> Response:
    if state.storage is not None and state.gateway is not None:
        segments, size = state.gateway.spool.pending()
        state.metrics.spool_segments.set(segments)
        state.metrics.spool_bytes.set(size)
    return Response(generate_latest(state.metrics.registry), media_type=CONTENT_TYPE_LATEST)
