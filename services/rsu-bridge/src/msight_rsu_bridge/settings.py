"""The rsu-bridge configuration (one YAML file, fields overridable by MSIGHT_RSU_BRIDGE_* variables).

``msight up`` writes ``site``, ``zenoh`` and ``rsus``; everything else has a working default.
Each message type has its own Immediate Forward parameters (PSID, channel, priority, tx mode).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, ValidationInfo, field_validator
from pydantic_settings import BaseSettings, PydanticBaseSettingsSource, SettingsConfigDict

from msight_rsu_bridge.immediate_forward import MAX_PAYLOAD_BYTES
from msight_rsu_bridge.sdsm import MIN_MESSAGE_BYTES
from msight_shared.config_errors import ConfigError, read_config_text, validation_to_config_error
from msight_shared.site import RsuEndpoint
from msight_shared.zenoh_config import ZenohSettings

TIME_CONFIDENCES = ("unavailable", "time-100-000", "time-050-000", "time-020-000", "time-010-000",
                    "time-002-000", "time-001-000", "time-000-500", "time-000-200", "time-000-100",
                    "time-000-050", "time-000-020", "time-000-010", "time-000-005", "time-000-002",
                    "time-000-001")  # fmt: skip


class MessageSettings(BaseModel):
    """Immediate Forward parameters of one message type."""

    model_config = ConfigDict(extra="forbid")
    psid: int = Field(ge=0, le=0xFFFFFFFF)  # YAML may give "0x8010" or 32784
    channel: Annotated[int, Field(ge=0, le=255)] = 183
    priority: Annotated[int, Field(ge=0, le=7)] = 7
    tx_mode: Literal["CONT", "ALT"] = "CONT"
    tx_interval: Annotated[int, Field(ge=0, le=65535)] = 0
    signature: bool = False  # True asks the RSU to sign (1609.2)
    encryption: bool = False

    @field_validator("psid", mode="before")
    @classmethod
    def _hex_psid(cls, value: Any) -> Any:
        if isinstance(value, str):
            try:
                return int(value, 16) if value.lower().startswith("0x") else int(value)
            except ValueError:
                raise ValueError(f"PSID must be an integer or 0x-prefixed hex, got {value!r}") from None
        return value


class SdsmSettings(MessageSettings):
    psid: int = Field(default=0x8010, ge=0, le=0xFFFFFFFF)  # as configured in V2X-Hub
    channel: Annotated[int, Field(ge=0, le=255)] = 183
    # Raising max_objects/max_bytes sends fewer, larger messages; radios and 1609.2 signing add
    # ~100-200 octets, so keep max_bytes well under the ~1400-octet frames a radio accepts.
    max_objects: Annotated[int, Field(ge=1, le=256)] = 64
    max_bytes: Annotated[int, Field(ge=MIN_MESSAGE_BYTES, le=MAX_PAYLOAD_BYTES)] = 1200
    time_confidence: Literal[TIME_CONFIDENCES] = "unavailable"  # type: ignore[valid-type]
    ref_semi_major_m: Annotated[float, Field(gt=0.0, le=12.7)] | None = None  # refPos accuracy; None = unavailable
    ref_semi_minor_m: Annotated[float, Field(gt=0.0, le=12.7)] | None = None  # None = ref_semi_major_m (a circle)

    @field_validator("ref_semi_minor_m")
    @classmethod
    def _minor_within_major(cls, minor: float | None, info: ValidationInfo) -> float | None:
        major = info.data.get("ref_semi_major_m")
        if minor is not None and (major is None or minor > major):
            raise ValueError("ref_semi_minor_m needs ref_semi_major_m and must not exceed it")
        return minor


class BsmSettings(MessageSettings):
    psid: int = Field(default=0x20, ge=0, le=0xFFFFFFFF)
    channel: Annotated[int, Field(ge=0, le=255)] = 172
    # A track must appear in this many lists before it gets Proxy-BSMs: higher suppresses
    # short-lived false tracks but delays the first BSM of every real vehicle.
    confirm_after: Annotated[int, Field(ge=1, le=100)] = 2
    # A track unseen this long loses its temporary id (a new vehicle never inherits it).
    track_timeout_s: Annotated[float, Field(gt=0.0, le=60.0)] = 2.0
    include_class: bool = True  # Part II SupplementalVehicleExtensions with the vehicle class


class MeasurementSettings(BaseModel):
    """Where to send phase-2 latency records (measurement runs only; off in production)."""

    model_config = ConfigDict(extra="forbid")
    host: str = "127.0.0.1"
    port: Annotated[int, Field(ge=1, le=65535)]


class Settings(BaseSettings):
    model_config = SettingsConfigDict(env_prefix="MSIGHT_RSU_BRIDGE_", env_nested_delimiter="__", extra="forbid")

    site: Path
    zenoh: ZenohSettings = Field(default_factory=ZenohSettings)
    rsus: list[RsuEndpoint] | None = None  # overrides the site's rsus when given
    formats: Annotated[list[Literal["sdsm", "bsm"]], Field(min_length=1, max_length=2)] = ["sdsm"]
    source_id: Annotated[str, Field(pattern=r"^[0-9A-Fa-f]{8}$")] = "4d534954"  # SDSM sourceID, 4 octets hex
    # Ellipsoidal height of the site for refPos/elev; None = not sent.
    elevation_m: Annotated[float, Field(ge=-1000.0, le=10000.0, allow_inf_nan=False)] | None = None
    sdsm: SdsmSettings = Field(default_factory=SdsmSettings)
    bsm: BsmSettings = Field(default_factory=BsmSettings)
    measurement: MeasurementSettings | None = None
    status_interval_s: Annotated[float, Field(gt=0.0)] = 10.0

    @classmethod
    def settings_customise_sources(
        cls,
        settings_cls: type[BaseSettings],
        init_settings: PydanticBaseSettingsSource,
        env_settings: PydanticBaseSettingsSource,
        dotenv_settings: PydanticBaseSettingsSource,
        file_secret_settings: PydanticBaseSettingsSource,
    ) -> tuple[PydanticBaseSettingsSource, ...]:
        # The environment overrides the file, as in every other service (load_yaml_model): a
        # deployment changes one field without editing the mounted YAML.
        return env_settings, init_settings, dotenv_settings, file_secret_settings

    @field_validator("formats")
    @classmethod
    def _unique(cls, formats: list[str]) -> list[str]:
        if len(set(formats)) != len(formats):
            raise ValueError("formats must not repeat")
        return formats


def load_settings(path: Path | str) -> Settings:
    """Read the YAML file (environment variables fill or override fields); ConfigError on any problem.

    A relative ``site`` path is taken relative to the config file.
    """
    path = Path(path)
    text = read_config_text(path)  # a missing, unreadable or non-UTF-8 file is a ConfigError
    try:
        data = yaml.safe_load(text) or {}
    except yaml.YAMLError:
        raise ConfigError(path, "<yaml>", "not valid YAML", "fix the YAML syntax") from None
    if not isinstance(data, dict):
        raise ConfigError(path, "<root>", "expected a mapping at the top level", "write key: value pairs")
    try:
        settings = Settings(**data)
    except ValidationError as exc:
        raise validation_to_config_error(path, exc) from None
    if not settings.site.is_absolute():
        settings = settings.model_copy(update={"site": (path.parent / settings.site).resolve()})
    return settings
