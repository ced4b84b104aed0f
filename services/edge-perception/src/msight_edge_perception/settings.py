"""Settings of the edge-perception service (one YAML file, see docs/helpers/service-configs.md)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field

from msight_shared.config_errors import load_yaml_model
from msight_shared.zenoh_config import ZenohSettings


class GatewayUplink(BaseModel):
    """Where the lists are pushed to the cloud (store-and-forward); absent = roadside only."""

    model_config = ConfigDict(extra="forbid")
    url: str
    api_key: str = Field(min_length=16)
    spool_dir: Path
    spool_max_mb: Annotated[float, Field(gt=0)] = 256.0


class EdgeSettings(BaseModel):
    model_config = ConfigDict(extra="forbid")
    site: Path
    zenoh: ZenohSettings = Field(default_factory=ZenohSettings)
    gateway: GatewayUplink | None = None
    # Camera status period: shorter shows faults sooner but costs a message per camera per period.
    status_period_s: Annotated[float, Field(gt=0.05, le=60.0)] = 1.0
    # A camera with no frame for this long is "down"; too short flags jitter, too long hides faults.
    camera_timeout_s: Annotated[float, Field(gt=0.0, le=300.0)] = 3.0
    # Vehicle list rate (the paper runs at 2.5 Hz).
    cycle_hz: Annotated[float, Field(gt=0.0, le=30.0)] = 2.5


def load_settings(path: Path) -> EdgeSettings:
    return load_yaml_model(path, EdgeSettings, env_prefix="MSIGHT_EDGE_PERCEPTION_")
