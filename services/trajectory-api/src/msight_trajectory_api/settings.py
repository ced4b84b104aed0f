"""The trajectory API's one ``Settings``: YAML from ``msight up``, ``MSIGHT_TRAJECTORY_API_*`` env overrides."""

from __future__ import annotations

import functools
import os
from pathlib import Path
from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field, SecretStr, ValidationInfo, field_validator

from msight_shared.config_errors import ConfigError, load_yaml_model

CONFIG_ENV = "MSIGHT_TRAJECTORY_API_CONFIG"
_PLACEHOLDERS = {"", "changeme", "change-me", "secret", "password", "xxx", "todo"}


class HttpSettings(BaseModel):
    model_config = ConfigDict(extra="forbid")
    host: str = "127.0.0.1"
    port: Annotated[int, Field(ge=1, le=65535)] = 8090


class S3Settings(BaseModel):
    """The trajectories bucket with read-only credentials (no other bucket is reachable with them)."""

    model_config = ConfigDict(extra="forbid")
    endpoint: str = Field(pattern=r"^https?://")
    access_key: SecretStr
    secret_key: SecretStr
    bucket: str = Field(default="msight-trajectories", min_length=3, max_length=63)
    region: str = "us-east-1"
    prefix: str = Field(default="trajectories", pattern=r"^[A-Za-z0-9_-]*$")
    connect_timeout_s: Annotated[float, Field(gt=0.0)] = 2.0
    request_timeout_s: Annotated[float, Field(gt=0.0)] = 10.0

    @field_validator("access_key", "secret_key")
    @classmethod
    def _no_placeholder(cls, value: SecretStr) -> SecretStr:
        if value.get_secret_value().strip().lower() in _PLACEHOLDERS:
            raise ValueError("a real credential is required, not a placeholder")
        return value


class Settings(BaseModel):
    model_config = ConfigDict(extra="forbid")

    http: HttpSettings = Field(default_factory=HttpSettings)
    s3: S3Settings
    # The longest window one query may ask for: bounds the partitions (hours) a query may touch.
    max_window_s: Annotated[float, Field(gt=0.0)] = 24 * 3600.0
    track_default_window_s: Annotated[float, Field(gt=0.0)] = 24 * 3600.0
    default_limit: Annotated[int, Field(ge=1)] = 100
    max_limit: Annotated[int, Field(ge=1)] = 1000
    # A partition listing is reused this long: new hours appear with this delay at most.
    listing_ttl_s: Annotated[float, Field(ge=0.0)] = 5.0
    log_level: str = "INFO"

    @field_validator("max_limit")
    @classmethod
    def _not_below_default(cls, value: int, info: ValidationInfo) -> int:
        # Else every query that names no limit is refused as over the maximum.
        default = info.data.get("default_limit")
        if default is not None and value < default:
            raise ValueError(f"must be at least default_limit ({default})")
        return value


def load_settings(path: Path | str) -> Settings:
    return load_yaml_model(path, Settings, env_prefix="MSIGHT_TRAJECTORY_API_")


@functools.lru_cache(maxsize=1)
def get_settings() -> Settings:
    """Settings from the file named by ``MSIGHT_TRAJECTORY_API_CONFIG`` (cached; tests override)."""
    path = os.environ.get(CONFIG_ENV)
    if not path:
        raise ConfigError("<env>", CONFIG_ENV, "not set", "pass --config FILE or set the variable")
    return load_settings(path)
