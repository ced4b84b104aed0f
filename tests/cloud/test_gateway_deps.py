"""The ingest route's single dependency keeps the refusal order of the chain it replaced:
key (401), then role (403), then readiness (503). Run on the real app before its lifespan has
started, which is the state in which a gateway answers 503."""

from __future__ import annotations

import asyncio

import httpx
import pytest

from msight_cloud_gateway.app import create_app
from msight_cloud_gateway.auth import hash_key
from msight_cloud_gateway.settings import Settings

EDGE, READER = "e" * 32, "r" * 32


def not_started_app(tmp_path):
    settings = Settings.model_validate({
        "zenoh": {"mode": "client", "connect": ["tcp/127.0.0.1:9"]},
        "s3": {"endpoint": "http://127.0.0.1:9", "access_key": "a", "secret_key": "b", "bucket": "raw"},
        "spool_dir": str(tmp_path / "spool"),
        "edge_keys": [{"site": "site-a", "key_sha256": hash_key(EDGE)}],
        "reader_keys_sha256": [hash_key(READER)],
    })  # fmt: skip
    return create_app(settings)


@pytest.mark.parametrize(
    ("key", "site", "status"),
    [(None, "site-a", 401), ("unknown", "site-a", 401), (READER, "site-a", 403), (EDGE, "site-a", 503),
     (EDGE, "site-b", 503)],
)  # fmt: skip
def test_refusal_order_before_the_gateway_is_ready(tmp_path, key, site, status):
    app = not_started_app(tmp_path)  # httpx's ASGI transport does not run the lifespan

    async def go() -> httpx.Response:
        headers = {"Content-Type": "application/x-ndjson"} | ({"X-API-Key": key} if key else {})
        async with httpx.AsyncClient(transport=httpx.ASGITransport(app=app), base_url="http://gw") as client:
            return await client.post(f"/v1/sites/{site}/vehicle-lists", content=b"{}", headers=headers)

    response = asyncio.run(go())
    assert response.status_code == status, response.text
    if status == 503:
        assert "starting" in response.json()["detail"]


def test_ingest_key_is_documented_as_a_security_scheme(tmp_path):
    schema = not_started_app(tmp_path).openapi()
    route = schema["paths"]["/v1/sites/{site}/vehicle-lists"]["post"]
    assert route["security"] == [{"APIKeyHeader": []}]
    assert schema["components"]["securitySchemes"]["APIKeyHeader"]["name"] == "X-API-Key"
