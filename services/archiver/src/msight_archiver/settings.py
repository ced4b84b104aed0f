"""The archiver's one ``Settings``: YAML from ``msight up``, ``MSIGHT_ARCHIVER_*`` env overrides."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field, SecretStr, field_validator

from msight_shared.config_errors import load_yaml_model
from msight_shared.zenoh_config import ZenohSettings

_PLACEHOLDERS = {"", "changeme", "change-me", "secret", "password", "xxx", "todo"}


class S3Settings(BaseModel):
    """The trajectories bucket and the archiver's own credentials (write there, nothing else)."""

    model_config = ConfigDict(extra="forbid")
    endpoint: str = Field(pattern=r"^https?://")
    access_key: SecretStr
    secret_key: SecretStr
    bucket: str = Field(default="msight-trajectories", min_length=3, max_length=63)
    region: str = "us-east-1"
    prefix: str = Field(default="trajectories", pattern=r"^[A-Za-z0-9_-]*$")

    @field_validator("access_key", "secret_key")
    @classmethod
    def _no_placeholder(cls, value: SecretStr) -> SecretStr:
        if value.get_secret_value().strip().lower() in _PLACEHOLDERS:
            raise ValueError("a real credential is required, not a placeholder")
        return value


class Settings(BaseModel):
    model_config = ConfigDict(extra="forbid")

    zenoh: ZenohSettings = Field(default_factory=ZenohSettings)
    s3: S3Settings
    spool_dir: Path
    writer_id: str = Field(default="archiver", pattern=r"^[A-Za-z0-9_-]{1,40}$")
    # How often an hour with new points is rewritten to storage. Shorter: fresher data for the
    # trajectory API; longer: less CPU and fewer PUTs (each flush rewrites the whole hour).
    flush_interval_s: Annotated[float, Field(gt=0.0, le=3600.0)] = 30.0
    # An hour stays in memory this long after it ends, for lists that come late.
    hour_grace_s: Annotated[float, Field(ge=0.0)] = 300.0
    # Journals of closed hours are kept this long: late lists for them are merged, not duplicated.
    journal_retention_h: Annotated[float, Field(gt=0.0)] = 48.0
    dedup_window_lists: Annotated[int, Field(ge=1000)] = 500_000
    # Recovery after a restart: samples asked for per site from the gateway's fan-out cache.
    history_max_samples: Annotated[int, Field(ge=1)] = 100_000
    row_group_rows: Annotated[int, Field(ge=1000)] = 16_384
    queue_max: Annotated[int, Field(ge=100)] = 100_000
    # After SIGTERM: longest wait for the last write-out before exiting anyway (the journal keeps it).
    shutdown_timeout_s: Annotated[float, Field(ge=1.0, le=300.0)] = 10.0
    log_level: str = "INFO"


def load_settings(path: Path | str) -> Settings:
    """The YAML at ``path`` plus environment overrides; raises ConfigError on any problem."""
    return load_yaml_model(path, Settings, env_prefix="MSIGHT_ARCHIVER_")
