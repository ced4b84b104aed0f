"""The stream API for third parties: WebSocket and Server-Sent Events, reader keys only.

Both relay what the gateway's own zenoh subscriber sees on ``msight/cloud/sites/<site>/vehicles``.
Each client has a bounded queue (``stream_queue_max``); a client too slow to keep up loses its
oldest lists (counted in ``msight_gateway_stream_dropped_total``) and never slows the others.
"""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator
from typing import Annotated

from fastapi import APIRouter, Depends, HTTPException, Query, Request, WebSocket, status
from fastapi.responses import JSONResponse
from fastapi.sse import EventSourceResponse, ServerSentEvent
from starlette.websockets import WebSocketDisconnect

from msight_cloud_gateway.auth import Role
from msight_cloud_gateway.deps import API_KEY_HEADER, ReaderDep, StateDep
from msight_cloud_gateway.fanout import END_OF_STREAM, StreamClient, StreamHub
from msight_shared import keys
from msight_shared.contracts import ID_PATTERN

router = APIRouter(tags=["stream"])
SiteQuery = Annotated[str, Query(pattern=ID_PATTERN, description="site id")]
KEEPALIVE_S = 15.0
_DENIAL_DETAIL = {
    401: f"missing or unknown API key ({API_KEY_HEADER} header)",
    403: "the stream API needs a reader key",
    503: "gateway is starting",
}


def stream_site_problem(sites: list[str]) -> str:
    """Why the query's ``site`` values cannot be streamed ("" if they can): the pattern lets
    through the reserved id, and a repeated ``site`` would silently stream only the last one."""
    if len(sites) > 1:
        return "one site per stream (open a stream for each site)"
    try:
        keys.cloud_vehicles(sites[0] if sites else "")
    except ValueError as exc:
        return str(exc)
    return ""


def stream_site(site: SiteQuery, request: Request) -> str:
    if problem := stream_site_problem(request.query_params.getlist("site")):
        raise HTTPException(422, f"site: {problem}")
    return site


def stream_hub(state: StateDep) -> StreamHub:
    if state.hub is None:
        raise HTTPException(status.HTTP_503_SERVICE_UNAVAILABLE, "gateway is starting")
    return state.hub


# Checked as dependencies: they run before the event stream starts, so a refusal is a real
# 422 / 503 and not a 200 whose body is cut off.
StreamSite = Annotated[str, Depends(stream_site)]
HubDep = Annotated[StreamHub, Depends(stream_hub)]


async def sse_client(site: StreamSite, reader: ReaderDep, state: StateDep, hub: HubDep) -> AsyncIterator[StreamClient]:
    """Registered for the request and unregistered by FastAPI when it ends. Not in the event
    generator: a client that stopped reading parks it at a ``yield``, and when that client went
    away the response was cancelled there and the generator's ``finally`` never ran."""
    client = hub.register(site, on_drop=state.metrics.stream_dropped.inc)
    state.metrics.stream_clients.labels("sse").inc()
    try:
        yield client
    finally:
        hub.unregister(client)
        state.metrics.stream_clients.labels("sse").dec()


SseClient = Annotated[StreamClient, Depends(sse_client)]


@router.get(
    "/v1/stream",
    response_class=EventSourceResponse,
    summary="Live vehicle lists of one site as Server-Sent Events (event: vehicle_list)",
    responses={401: {}, 403: {}, 422: {}, 503: {}},
)
async def sse_stream(client: SseClient) -> AsyncIterator[ServerSentEvent]:
    while True:
        try:
            payload = await asyncio.wait_for(client.queue.get(), timeout=KEEPALIVE_S)
        except TimeoutError:
            yield ServerSentEvent(comment="keep-alive")
            continue
        if payload == END_OF_STREAM:  # the gateway is shutting down
            return
        yield ServerSentEvent(raw_data=payload.decode(), event="vehicle_list")


@router.websocket("/v1/stream")
async def ws_stream(websocket: WebSocket, state: StateDep) -> None:
    """One text message per VehicleList of ``site``; the client sends nothing."""
    principal = state.keyring.lookup(websocket.headers.get(API_KEY_HEADER))
    # Read here, not as a Query parameter: FastAPI's validation would close a bad or missing site
    # before the key is checked, a 403 with no body as if the key were wrong.
    sites = websocket.query_params.getlist("site")
    problem = stream_site_problem(sites)
    if principal is None or principal.role is not Role.READER or state.hub is None or problem:
        code = 401 if principal is None else (403 if principal.role is not Role.READER else (422 if problem else 503))
        reason = {401: "unauthorized", 403: "forbidden", 422: "malformed", 503: "not_ready"}[code]
        state.metrics.rejected.labels(reason).inc()
        detail = f"site: {problem}" if code == 422 else _DENIAL_DETAIL[code]
        await websocket.send_denial_response(JSONResponse({"detail": detail}, status_code=code))
        return
    hub = state.hub
    await websocket.accept()
    client = hub.register(sites[0], on_drop=state.metrics.stream_dropped.inc)
    state.metrics.stream_clients.labels("websocket").inc()
    closed = asyncio.ensure_future(_wait_closed(websocket))
    try:
        while not closed.done():
            getter = asyncio.ensure_future(client.queue.get())
            done, _ = await asyncio.wait({getter, closed}, return_when=asyncio.FIRST_COMPLETED)
            if getter not in done:
                getter.cancel()
                break
            if (payload := getter.result()) == END_OF_STREAM:
                await websocket.close(status.WS_1001_GOING_AWAY)  # shutting down: reconnect elsewhere or later
                break
            await websocket.send_text(payload.decode())
    except WebSocketDisconnect:
        pass
    finally:
        closed.cancel()
        hub.unregister(client)
        state.metrics.stream_clients.labels("websocket").dec()


async def _wait_closed(websocket: WebSocket) -> None:
    """Drain client frames until it disconnects (a reader sends nothing we act on)."""
    while True:
        message = await websocket.receive()
        if message["type"] == "websocket.disconnect":
            return
