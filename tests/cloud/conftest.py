"""Fixtures for the cloud tests: SeaweedFS, API keys, the gateway process, zenoh sessions.

The zenoh router is the repository-wide ``zenoh_router`` fixture (tests/conftest.py).
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))  # the test kit beside this file

from cloudkit import EDGE_KEY_A, EDGE_KEY_B, READER_KEY, SITE_A, SITE_B, Service, Weed  # noqa: E402

from msight_cli.ports import free_ports  # noqa: E402
from msight_cloud_gateway.auth import hash_key  # noqa: E402
from msight_shared.zenoh_config import ZenohSettings, open_session  # noqa: E402


@pytest.fixture(scope="session")
def weed(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Weed]:
    """One SeaweedFS for the session (buckets msight-raw and msight-trajectories)."""
    server = Weed(tmp_path_factory.mktemp("weed"))
    server.start()
    try:
        yield server
    finally:
        server.stop()


def gateway_config(*, router: str, weed: Weed, spool: Path, port: int, **extra: Any) -> dict[str, Any]:
    cfg: dict[str, Any] = {
        "zenoh": {"mode": "client", "connect": [router]},
        "http": {"host": "127.0.0.1", "port": port},
        "s3": weed.s3_settings("gateway", "msight-raw"),
        "spool_dir": str(spool),
        "edge_keys": [
            {"site": SITE_A, "key_sha256": hash_key(EDGE_KEY_A)},
            {"site": SITE_B, "key_sha256": hash_key(EDGE_KEY_B)},
        ],
        "reader_keys_sha256": [hash_key(READER_KEY)],
        "segment_grace_s": 0.5,
        "segment_idle_s": 0.3,
        "upload_retry_initial_s": 0.2,
        "upload_retry_max_s": 1.0,
        "log_level": "INFO",
    }
    cfg.update(extra)
    return cfg


@dataclass
class GatewayHandle:
    service: Service
    port: int

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    def start(self) -> None:
        self.service.start(health_url=f"{self.url}/healthz")

    def stop(self) -> int | None:
        return self.service.stop()


@pytest.fixture
def gateway_factory(tmp_path: Path, zenoh_router: str, weed: Weed) -> Iterator[Callable[..., GatewayHandle]]:
    started: list[GatewayHandle] = []

    def make(
        *, weed_server: Weed | None = None, spool: Path | None = None, port: int | None = None, **extra: Any
    ) -> GatewayHandle:
        port = port or free_ports(1)[0]
        cfg = gateway_config(
            router=zenoh_router, weed=weed_server or weed, spool=spool or tmp_path / "spool", port=port, **extra
        )
        handle = GatewayHandle(Service("cloud-gateway", cfg, tmp_path), port)
        handle.start()
        started.append(handle)
        return handle

    try:
        yield make
    finally:
        for handle in started:
            handle.stop()


@pytest.fixture
def gateway(gateway_factory: Callable[..., GatewayHandle]) -> GatewayHandle:
    return gateway_factory()


@pytest.fixture
def zenoh_client(zenoh_router: str) -> Iterator[Any]:
    session = open_session(ZenohSettings(mode="client", connect=[zenoh_router]))
    try:
        yield session
    finally:
        session.close()
