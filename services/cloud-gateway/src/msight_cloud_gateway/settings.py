"""The gateway's one ``Settings``: YAML written by ``msight up``, overridable by environment.

Environment variables ``MSIGHT_CLOUD_GATEWAY_<FIELD>`` (nested with ``__``, e.g.
``MSIGHT_CLOUD_GATEWAY_HTTP__PORT``) take precedence over the file, so a container can keep one
file and change a port or a secret. Secrets have no default and placeholders are refused.
"""

from __future__ import annotations

import functools
import os
from pathlib import Path
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, SecretStr, field_validator

from msight_shared import keys
from msight_shared.config_errors import ConfigError, load_yaml_model
from msight_shared.contracts import ID_PATTERN
from msight_shared.zenoh_config import ZenohSettings

ENV_PREFIX = "MSIGHT_CLOUD_GATEWAY_"
CONFIG_ENV = "MSIGHT_CLOUD_GATEWAY_CONFIG"
Sha256Hex = Annotated[str, Field(pattern=r"^[0-9a-f]{64}$", description="lower-case hex SHA-256 of the key")]
SiteId = Annotated[str, Field(pattern=ID_PATTERN)]
_PLACEHOLDERS = {"", "changeme", "change-me", "secret", "password", "xxx", "todo"}


class HttpSettings(BaseModel):
    model_config = ConfigDict(extra="forbid")
    host: str = "127.0.0.1"
    port: Annotated[int, Field(ge=1, le=65535)] = 8080


class S3Settings(BaseModel):
    """The raw bucket and the gateway's own credentials (no other service holds them)."""

    model_config = ConfigDict(extra="forbid")
    endpoint: str = Field(pattern=r"^https?://")
    access_key: SecretStr
    secret_key: SecretStr
    bucket: str = Field(default="msight-raw", min_length=3, max_length=63)
    region: str = "us-east-1"
    prefix: str = Field(default="raw", pattern=r"^[A-Za-z0-9_-]*$")
    connect_timeout_s: Annotated[float, Field(gt=0.0, le=60.0)] = 2.0
    read_timeout_s: Annotated[float, Field(gt=0.0, le=300.0)] = 20.0

    @field_validator("access_key", "secret_key")
    @classmethod
    def _no_placeholder(cls, value: SecretStr) -> SecretStr:
        if value.get_secret_value().strip().lower() in _PLACEHOLDERS:
            raise ValueError("a real credential is required, not a placeholder")
        return value


class EdgeKey(BaseModel):
    """One edge device: the SHA-256 of its API key, bound to exactly one site."""

    model_config = ConfigDict(extra="forbid")
    site: SiteId
    key_sha256: Sha256Hex

    @field_validator("site")
    @classmethod
    def _not_reserved(cls, site: str) -> str:
        if site == keys.CLOUD:  # the pattern lets it through; no fan-out key can name it
            raise ValueError(f"{keys.CLOUD!r} is reserved for the cloud's own services, not a site id")
        return site


class Settings(BaseModel):
    model_config = ConfigDict(extra="forbid")

    zenoh: ZenohSettings = Field(default_factory=ZenohSettings)
    http: HttpSettings = Field(default_factory=HttpSettings)
    s3: S3Settings
    spool_dir: Path
    edge_keys: list[EdgeKey] = Field(default_factory=list)
    reader_keys_sha256: list[Sha256Hex] = Field(default_factory=list)
    gateway_id: SiteId = Field(default="gw", description="names this instance in object keys; unique per replica")

    # Request limits. Raising them admits bigger batches (better throughput on catch-up) but lets
    # one request hold more memory while it is validated.
    max_body_bytes: Annotated[int, Field(ge=1024, le=256 * 2**20)] = 8 * 2**20
    max_batch_lists: Annotated[int, Field(ge=1, le=10_000)] = 500
    max_ws_message_bytes: Annotated[int, Field(ge=1024, le=64 * 2**20)] = 2 * 2**20
    max_future_skew_s: Annotated[float, Field(gt=0.0)] = 300.0
    # A connection whose request headers are not all in by then is closed (slowloris).
    header_timeout_s: Annotated[float, Field(gt=0.0, le=300.0)] = 10.0
    # A batch body not all in by then is refused with 408 (8 MiB at 1 Mbit/s takes ~70 s).
    body_timeout_s: Annotated[float, Field(gt=0.0, le=3600.0)] = 120.0

    # Processes that validate request bodies beside the event loop (0: validate inline). One
    # worker lets the gateway use a second core; more only help with more idle cores.
    validation_workers: Annotated[int, Field(ge=0, le=16)] = 2

    # Idempotency: distinct (site, seq) remembered per site. A resend older than this window is
    # stored again; a larger window costs ~100 B of memory per list.
    dedup_window_lists: Annotated[int, Field(ge=1000)] = 500_000
    dedup_retention_s: Annotated[float, Field(gt=0.0)] = 24 * 3600.0

    # Storage link: one object per site and capture minute (more parts when lists come late).
    segment_grace_s: Annotated[float, Field(ge=0.0, le=600.0)] = 5.0
    segment_idle_s: Annotated[float, Field(ge=0.0, le=600.0)] = 2.0
    segment_max_bytes: Annotated[int, Field(ge=4096)] = 128 * 2**20
    max_open_segments: Annotated[int, Field(ge=1)] = 256
    fsync_interval_s: Annotated[float, Field(gt=0.0, le=60.0)] = 1.0
    upload_retry_initial_s: Annotated[float, Field(gt=0.0)] = 0.5
    upload_retry_max_s: Annotated[float, Field(gt=0.0)] = 10.0
    shutdown_flush_s: Annotated[float, Field(ge=0.0, le=3.0)] = 2.0

    # Fan-out: the advanced publisher keeps this many recent lists per site so that a subscriber
    # that was down (the archiver restarting) recovers them. 1000 lists = 400 s at 2.5 Hz.
    fanout_cache_samples: Annotated[int, Field(ge=1, le=1_000_000)] = 1000
    # Express skips zenoh's batching. Off: a put on the event loop returns in ~23 us instead of
    # ~63 us (p50 at 2,000 lists/s), with the same end-to-end latency at 200 lists/s (bench_gateway).
    fanout_express: bool = False
    stream_queue_max: Annotated[int, Field(ge=1)] = 1000
    ws_implementation: Literal["websockets", "websockets-sansio", "wsproto"] = "websockets"  # uvicorn ws=
    log_level: str = "INFO"


def load_settings(path: Path | str) -> Settings:
    """The YAML file at ``path`` plus environment overrides; raises ConfigError on any problem."""
    return load_yaml_model(path, Settings, env_prefix=ENV_PREFIX)


@functools.lru_cache(maxsize=1)
def get_settings() -> Settings:
    """Settings from the file named by ``MSIGHT_CLOUD_GATEWAY_CONFIG`` (cached; tests override)."""
    path = os.environ.get(CONFIG_ENV)
    if not path:
        raise ConfigError("<env>", CONFIG_ENV, "not set", "pass --config FILE or set the variable")
    return load_settings(path)
