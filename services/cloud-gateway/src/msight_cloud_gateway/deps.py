"""FastAPI dependencies as ``Annotated`` aliases: the app state, the caller's key, their role."""

from __future__ import annotations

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


async def get_state(conn: HTTPConnection) -> AppState:
    return conn.app.state.gw  # type: ignore[no-any-return]


StateDep = Annotated[AppState, Depends(get_state)]


async def get_gateway(state: StateDep) -> Gateway:
    if state.gateway is None or not state.ready:
        raise HTTPException(status.HTTP_503_SERVICE_UNAVAILABLE, "gateway is starting")
    return state.gateway


GatewayDep = Annotated[Gateway, Depends(get_gateway)]


async def get_validator(state: StateDep) -> Validator:
    if state.validator is None or not state.ready:
        raise HTTPException(status.HTTP_503_SERVICE_UNAVAILABLE, "gateway is starting")
    return state.validator


ValidatorDep = Annotated[Validator, Depends(get_validator)]


async def get_principal(state: StateDep, key: Annotated[str | None, Security(api_key_scheme)]) -> Principal:
    principal = state.keyring.lookup(key)
    if principal is None:
        state.metrics.rejected.labels("unauthorized").inc()
        raise HTTPException(status.HTTP_401_UNAUTHORIZED, f"missing or unknown API key ({API_KEY_HEADER} header)")
    return principal


PrincipalDep = Annotated[Principal, Depends(get_principal)]


async def get_edge(state: StateDep, principal: PrincipalDep) -> Principal:
    if principal.role is not Role.EDGE:
        state.metrics.rejected.labels("forbidden").inc()
        raise HTTPException(status.HTTP_403_FORBIDDEN, "this key may not ingest (it is a read-only key)")
    return principal


async def get_reader(state: StateDep, principal: PrincipalDep) -> Principal:
    if principal.role is not Role.READER:
        state.metrics.rejected.labels("forbidden").inc()
        raise HTTPException(status.HTTP_403_FORBIDDEN, "the stream API needs a reader key")
    return principal


EdgeDep = Annotated[Principal, Depends(get_edge)]
ReaderDep = Annotated[Principal, Depends(get_reader)]
