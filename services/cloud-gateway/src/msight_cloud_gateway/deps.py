"""FastAPI dependencies as ``Annotated`` aliases: the app state, the caller's key, their role.

The batch ingest route, the hot path, takes a single dependency (``IngestDep``) that checks the
key, the role and readiness itself: FastAPI resolves every dependency of a chain on every
request, and the route's chain of five cost about a third of FastAPI's time per request
(services/cloud-gateway/README.md, Benchmark).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated

from fastapi import Depends, HTTPException, Security, status
from fastapi.security import APIKeyHeader
from starlette.requests import HTTPConnection

from msight_cloud_gateway.auth import Principal, Role
from msight_cloud_gateway.service import Gateway
from msight_cloud_gateway.state import AppState
from msight_cloud_gateway.validation import Validator

API_KEY_HEADER = "X-API-Key"
api_key_scheme = APIKeyHeader(name=API_KEY_HEADER, auto_error=False, description="edge key or reader key")
ApiKey = Annotated[str | None, Security(api_key_scheme)]


async def get_state(conn: HTTPConnection) -> AppState:
    return conn.app.state.gw  # type: ignore[no-any-return]


StateDep = Annotated[AppState, Depends(get_state)]


def principal_with_role(state: AppState, key: str | None, role: Role, refusal: str) -> Principal:
    """The key's principal when it has ``role``: 401 for a missing or unknown key, else 403."""
    principal = state.keyring.lookup(key)
    if principal is None:
        state.metrics.rejected.labels("unauthorized").inc()
        raise HTTPException(status.HTTP_401_UNAUTHORIZED, f"missing or unknown API key ({API_KEY_HEADER} header)")
    if principal.role is not role:
        state.metrics.rejected.labels("forbidden").inc()
        raise HTTPException(status.HTTP_403_FORBIDDEN, refusal)
    return principal


async def get_reader(state: StateDep, key: ApiKey) -> Principal:
    return principal_with_role(state, key, Role.READER, "the stream API needs a reader key")


ReaderDep = Annotated[Principal, Depends(get_reader)]


@dataclass(frozen=True, slots=True)
class Ingest:
    """An edge caller and the parts that take its lists."""

    state: AppState
    edge: Principal
    gateway: Gateway
    validator: Validator


async def get_ingest(conn: HTTPConnection, key: ApiKey) -> Ingest:
    """Key (401), role (403), then readiness (503), in that order."""
    state: AppState = conn.app.state.gw
    edge = principal_with_role(state, key, Role.EDGE, "this key may not ingest (it is a read-only key)")
    if state.gateway is None or state.validator is None or not state.ready:
        raise HTTPException(status.HTTP_503_SERVICE_UNAVAILABLE, "gateway is starting")
    return Ingest(state, edge, state.gateway, state.validator)


IngestDep = Annotated[Ingest, Depends(get_ingest)]
