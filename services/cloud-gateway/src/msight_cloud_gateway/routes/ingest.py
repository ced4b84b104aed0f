"""Edge ingest: the HTTP batch endpoint and the WebSocket stream. Only edge keys may use them.

Refusals: unknown key 401; reader key, or an edge key for another site 403; body over
``max_body_bytes`` (or more than ``max_batch_lists`` lists) 413; a body not all in within
``body_timeout_s`` 408; a compressed body
(Content-Encoding) 415; anything malformed 422, and a list stamped too far in the future 422
with ``X-MSight-Reason: clock_skew`` (resend it once the edge clock is fixed; do not drop it). A refusal stores nothing and is counted in
``msight_gateway_rejected_total{reason}``.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import time
from typing import Annotated, Any

from fastapi import APIRouter, HTTPException, Path, Request, WebSocket, status
from fastapi.responses import JSONResponse, Response
from starlette.websockets import WebSocketDisconnect

from msight_cloud_gateway.auth import Role
from msight_cloud_gateway.deps import API_KEY_HEADER, IngestDep, StateDep
from msight_cloud_gateway.parsing import BadInput
from msight_cloud_gateway.service import ClockSkewError, IngestResult
from msight_cloud_gateway.state import AppState
from msight_cloud_gateway.validation import Item, Validator
from msight_shared.contracts import ID_PATTERN

log = logging.getLogger(__name__)
router = APIRouter(tags=["ingest"])

NDJSON = "application/x-ndjson"
REASON_HEADER = "X-MSight-Reason"  # on a 422 that is not the list's fault (clock_skew)
WS_PIPELINE = 32  # messages of one socket being validated at once
_BATCH_BODY: dict[str, Any] = {
    "requestBody": {
        "required": True,
        "description": "Vehicle lists of this site, oldest first: NDJSON (one VehicleList per line, "
        'preferred) or JSON {"lists": [...]}.',
        "content": {
            NDJSON: {"schema": {"type": "string", "description": "one VehicleList JSON per line"}},
            "application/json": {"schema": {"$ref": "#/components/schemas/IngestBatch"}},
        },
    }
}


async def read_limited(request: Request, limit: int) -> bytes:
    """The body, refusing with 413 as soon as it is known to exceed ``limit`` bytes."""
    declared = request.headers.get("content-length")
    if declared is not None:
        if not declared.isdigit():
            raise BadInput(400, "bad_length", "Content-Length is not a number")
        if int(declared) > limit:
            raise BadInput(413, "too_large", f"body of {declared} B exceeds the limit of {limit} B")
    chunks: list[bytes] = []
    total = 0
    async for chunk in request.stream():
        total += len(chunk)
        if total > limit:
            raise BadInput(413, "too_large", f"body exceeds the limit of {limit} B")
        chunks.append(chunk)
    return b"".join(chunks)


@router.post(
    "/v1/sites/{site}/vehicle-lists",
    response_model=IngestResult,
    openapi_extra=_BATCH_BODY,
    responses={401: {}, 403: {}, 408: {}, 413: {}, 415: {}, 422: {}},
    summary="Ingest a batch of vehicle lists (idempotent on site and seq)",
)
async def post_vehicle_lists(
    site: Annotated[str, Path(pattern=ID_PATTERN)],
    request: Request,
    ingest: IngestDep,
) -> Response:
    received_ns = time.time_ns()
    state, gateway, validator = ingest.state, ingest.gateway, ingest.validator
    if ingest.edge.site != site:
        state.metrics.rejected.labels("wrong_site").inc()
        raise HTTPException(status.HTTP_403_FORBIDDEN, f"this key publishes for site {ingest.edge.site!r} only")
    s = state.settings
    try:
        # A compressed body is not read as lists: its 422 ("malformed") would tell the edge to drop them.
        coding = request.headers.get("content-encoding", "identity").strip().lower()
        if coding not in ("", "identity"):
            raise BadInput(415, "unsupported_encoding", f"Content-Encoding {coding!r}: send the body uncompressed")
        try:
            async with asyncio.timeout(s.body_timeout_s):
                body = await read_limited(request, s.max_body_bytes)
        except TimeoutError:  # a stalled sender would hold the request (and its connection) for ever
            raise BadInput(408, "body_timeout", f"body not received within {s.body_timeout_s:g} s") from None
        media_type = request.headers.get("content-type", "").split(";")[0].strip().lower()  # case-insensitive
        kind = "ndjson" if media_type == NDJSON else "json"
        items = await validator.validate(kind, body, max_lists=s.max_batch_lists)
        for i, (vl, _) in enumerate(items):
            if vl.site_id != site:
                raise BadInput(
                    422, "site_mismatch", f"list {i}: site_id {vl.site_id!r} differs from the path's {site!r}"
                )
        gateway.check_clock(items, now_ns=received_ns)
    except BadInput as exc:
        state.metrics.rejected.labels(exc.reason).inc()
        raise HTTPException(exc.status_code, exc.message) from None
    except ClockSkewError as exc:
        state.metrics.rejected.labels("clock_skew").inc()
        # The list is fine, the edge's clock is not: the header tells an uplink to keep it and retry.
        raise HTTPException(422, str(exc), headers={REASON_HEADER: "clock_skew"}) from None
    result = gateway.accept(items, received_ns=received_ns)
    # Serialised here, once: FastAPI's response_model path would validate the model a second time.
    return Response(result.model_dump_json().encode(), media_type="application/json")


def _ack(seq: int | None, status_text: str, code: int = 200, detail: str | None = None, reason: str | None = None) -> str:
    doc: dict[str, Any] = {"seq": seq, "status": status_text}
    if code != 200:
        doc["code"] = code
    if detail:
        doc["detail"] = detail
    if reason:
        doc["reason"] = reason  # as the HTTP route's X-MSight-Reason header
    return json.dumps(doc, separators=(",", ":"))


@router.websocket("/v1/ingest")
async def ws_ingest(websocket: WebSocket, state: StateDep) -> None:
    """One VehicleList per message (text or binary); one JSON ack per message, in order.

    Ack: ``{"seq": n, "status": "accepted" | "duplicate"}``, or ``{"seq": n|null,
    "status": "error", "code": 403 | 422 | 5xx, "detail": ...}`` for a refused message (the
    connection stays open; ``"reason": "clock_skew"`` when the list is fine but stamped in the
    future; 5xx: not stored, resend it). A
    message over ``max_ws_message_bytes`` closes the socket with 1009.
    """
    principal = state.keyring.lookup(websocket.headers.get(API_KEY_HEADER))
    gateway, validator = state.gateway, state.validator
    if principal is None or principal.role is not Role.EDGE or gateway is None or validator is None or not state.ready:
        code = 503 if principal is not None and principal.role is Role.EDGE else (401 if principal is None else 403)
        state.metrics.rejected.labels({401: "unauthorized", 403: "forbidden", 503: "not_ready"}[code]).inc()
        await websocket.send_denial_response(JSONResponse({"detail": "refused"}, status_code=code))
        return
    await websocket.accept()
    state.metrics.ingest_connections.inc()
    # Validation of up to WS_PIPELINE messages overlaps (it runs in the validator's processes);
    # lists are accepted and acked strictly in the order they were received.
    pending: asyncio.Queue[tuple[asyncio.Future[list[Item]], int] | None] = asyncio.Queue(maxsize=WS_PIPELINE)
    writer = asyncio.create_task(_ws_ack_in_order(websocket, pending, state, principal.site or ""))
    too_large = None
    try:
        too_large = await _ws_read(websocket, pending, state, validator)
    except WebSocketDisconnect:
        pass
    finally:
        with contextlib.suppress(asyncio.QueueFull):
            pending.put_nowait(None)
        try:  # the acks of what was received go out before any close: those lists are stored
            await asyncio.wait_for(writer, timeout=5.0)
        except TimeoutError:  # cancelled: what it had not accepted is not acked either (the edge resends)
            log.warning("ingest: gave up waiting 5 s for a closing WebSocket's acks")
        except (WebSocketDisconnect, RuntimeError, asyncio.CancelledError):
            pass
        finally:
            state.metrics.ingest_connections.dec()
    if too_large is not None:
        with contextlib.suppress(WebSocketDisconnect, RuntimeError, OSError):
            await websocket.close(code=1009, reason=too_large)


async def _ws_read(websocket: WebSocket, pending: asyncio.Queue, state: AppState, validator: Validator) -> str | None:
    """Queue each message for validation until the client leaves; the close reason when a message
    is too large (the caller closes once the acks before it are out)."""
    limit = state.settings.max_ws_message_bytes
    while True:
        message = await websocket.receive()
        if message["type"] == "websocket.disconnect":
            break
        received_ns = time.time_ns()
        raw = message.get("bytes")
        if raw is None:
            raw = (message.get("text") or "").encode()
        if len(raw) > limit:
            state.metrics.rejected.labels("too_large").inc()
            await pending.put(None)
            return f"message exceeds {limit} B"
        await pending.put((asyncio.ensure_future(validator.validate("one", raw, max_lists=1)), received_ns))
    await pending.put(None)
    return None


async def _ws_ack_in_order(websocket: WebSocket, pending: asyncio.Queue, state: AppState, site: str) -> None:
    """Accept and ack in receipt order. Once the socket is gone it keeps draining ``pending`` (and
    still accepts what was validated: it was received), so the reader never blocks on a full queue."""
    open_ = True
    while (entry := await pending.get()) is not None:
        future, received_ns = entry
        try:
            ack = await _ws_handle(future, received_ns, state, site)
        except Exception:  # noqa: BLE001 - a writer that died would leave the reader blocked on a full queue
            log.exception("ingest: a WebSocket message failed")
            ack = _ack(None, "error", 500, "the gateway could not handle this message; resend it")
        if open_:
            try:
                await websocket.send_text(ack)
            except (WebSocketDisconnect, RuntimeError, OSError):
                open_ = False


async def _ws_handle(future: asyncio.Future[list[Item]], received_ns: int, state: AppState, site: str) -> str:
    """The ack text for one received message (accepting the list when it is good)."""
    gateway = state.gateway
    if gateway is None:
        return _ack(None, "error", 503, "gateway is stopping")
    try:
        ((meta, payload),) = await future
    except BadInput as exc:
        state.metrics.rejected.labels(exc.reason).inc()
        return _ack(None, "error", exc.status_code, exc.message)
    if meta.site_id != site:
        state.metrics.rejected.labels("wrong_site").inc()
        return _ack(meta.seq, "error", 403, f"this key publishes for {site!r} only")
    try:
        gateway.check_clock([(meta, payload)], now_ns=received_ns)
    except ClockSkewError as exc:
        state.metrics.rejected.labels("clock_skew").inc()
        return _ack(meta.seq, "error", 422, str(exc), reason="clock_skew")
    try:
        result = gateway.accept([(meta, payload)], received_ns=received_ns)
    except Exception:  # noqa: BLE001 - e.g. the spool write failed (disk full): nothing stored, say so
        log.exception("ingest: storing %s/%d failed", meta.site_id, meta.seq)
        return _ack(meta.seq, "error", 500, "the gateway could not store this list; resend it")
    return _ack(meta.seq, result.results[0].status.value)
