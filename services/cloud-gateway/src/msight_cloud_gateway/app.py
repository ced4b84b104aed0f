"""The FastAPI application and its lifespan (zenoh session, spool recovery, storage threads)."""

from __future__ import annotations

import asyncio
import logging
import os
import time
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from typing import Any

from fastapi import FastAPI
from fastapi.openapi.utils import get_openapi

from msight_cloud_gateway import __version__
from msight_cloud_gateway.auth import KeyRing
from msight_cloud_gateway.dedup import SeqWindow
from msight_cloud_gateway.fanout import Fanout, StreamHub
from msight_cloud_gateway.metrics import Metrics
from msight_cloud_gateway.parsing import IngestBatch
from msight_cloud_gateway.routes import api_router
from msight_cloud_gateway.service import Gateway
from msight_cloud_gateway.settings import Settings, get_settings
from msight_cloud_gateway.spool import Spool
from msight_cloud_gateway.state import AppState
from msight_cloud_gateway.storage import StorageLink, make_s3_client
from msight_cloud_gateway.validation import Validator
from msight_shared.presence import declare_presence
from msight_shared.zenoh_config import open_session

log = logging.getLogger(__name__)
SERVICE = "cloud-gateway"


def _build_gateway(state: AppState, session: Any) -> Gateway:
    s = state.settings
    boot = f"{s.gateway_id}-{time.time_ns() // 1_000_000:x}"
    spool = Spool(s.spool_dir, boot=boot, max_segment_bytes=s.segment_max_bytes, max_open=s.max_open_segments)
    dedup = SeqWindow(s.dedup_window_lists)
    entries = spool.recover()
    for site, seq, capture_ns in entries:
        dedup.add(site, seq, capture_ns)
    log.info("spool recovered: %d lists in the idempotency window", len(entries))
    fanout = Fanout(session, cache_samples=s.fanout_cache_samples, express=s.fanout_express)
    return Gateway(
        spool=spool, dedup=dedup, fanout=fanout, metrics=state.metrics, max_future_skew_s=s.max_future_skew_s
    )


@asynccontextmanager
async def lifespan(app: FastAPI) -> AsyncIterator[None]:
    state: AppState = app.state.gw
    s = state.settings
    session = await asyncio.to_thread(open_session, s.zenoh)
    state.session = session
    presence = None
    try:
        state.validator = Validator(s.validation_workers)
        await state.validator.start()
        state.gateway = _build_gateway(state, session)
        state.hub = StreamHub(session, asyncio.get_running_loop(), queue_max=s.stream_queue_max)
        state.storage = StorageLink(
            settings=s, spool=state.gateway.spool, metrics=state.metrics, client=make_s3_client(s.s3)
        )
        state.storage.start()
        presence = declare_presence(session, scope="cloud", service=SERVICE, version=__version__)
        state.ready = True
        log.info("gateway ready on %s:%d (pid %d)", s.http.host, s.http.port, os.getpid())
        yield
    finally:
        state.ready = False
        if state.storage is not None:
            await asyncio.to_thread(state.storage.stop, flush_s=s.shutdown_flush_s)
        if presence is not None:
            presence.undeclare()
        if state.hub is not None:
            state.hub.close()
        if state.gateway is not None:
            state.gateway.fanout.close()
        if state.validator is not None:
            await state.validator.aclose()
        session.close()
        log.info("gateway stopped")


def _openapi(app: FastAPI) -> dict[str, Any]:
    """FastAPI's schema plus the batch body model (the route reads the raw body itself)."""
    if app.openapi_schema is None:
        schema = get_openapi(title=app.title, version=app.version, description=app.description, routes=app.routes)
        batch = IngestBatch.model_json_schema(ref_template="#/components/schemas/{model}")
        components = schema.setdefault("components", {}).setdefault("schemas", {})
        components.update(batch.pop("$defs", {}))
        components["IngestBatch"] = batch
        app.openapi_schema = schema
    return app.openapi_schema


def create_app(settings: Settings | None = None) -> FastAPI:
    """The gateway app; ``settings`` defaults to ``get_settings()`` (the file named in the env)."""
    settings = settings or get_settings()
    app = FastAPI(
        title="MSight cloud gateway",
        version=__version__,
        description="Edge ingest (HTTP batch and WebSocket), zenoh fan-out, raw storage link, live stream API.",
        lifespan=lifespan,
    )
    app.state.gw = AppState(settings=settings, keyring=KeyRing.from_settings(settings), metrics=Metrics())
    app.include_router(api_router)
    app.openapi = lambda: _openapi(app)  # type: ignore[method-assign]
    return app
