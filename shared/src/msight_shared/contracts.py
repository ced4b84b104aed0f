"""Wire contracts: every message that crosses a process boundary, versioned and validated.

One serialisation for every wire: UTF-8 JSON produced and parsed by pydantic-core (Rust), via
``to_wire()`` / ``from_wire()``. Measured in ``bench/bench_contracts.py`` (``msight bench
contracts``). Non-finite floats are rejected on both sides, extra fields are refused, and every
model carries ``schema_version`` so a consumer can refuse a message it does not understand.

Conventions (in every field name): positions in site ENU metres (``*_m``, east x, north y, from
the site origin) and WGS84 degrees (``*_deg``); headings in degrees clockwise from true north in
[0, 360) as in SAE J2735; times are integer nanoseconds since the Unix epoch, UTC (``*_ns``).
"""

from __future__ import annotations

import math
import re
from enum import Enum
from typing import Annotated, Literal, Self, TypeVar

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

SCHEMA_VERSION = 1
PREDICTION_STEPS = 5
PREDICTION_DT_S = 0.4
MAX_OBJECTS = 1024
MAX_CAMERAS = 16  # cameras one VehicleList can name, so also the most a site may have

ID_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9_-]{0,62}$"
_ID_RE = re.compile(ID_PATTERN)

NonNeg = Annotated[float, Field(ge=0.0, allow_inf_nan=False)]
# Bounds far beyond any real value, so that every consumer can scale and store them (the
# archiver's float32 columns, the V2X quantisers) without overflowing to infinity.
SiteMetres = Annotated[float, Field(ge=-1e7, le=1e7, allow_inf_nan=False)]  # site ENU: within 10,000 km
Variance = Annotated[float, Field(ge=0.0, le=1e12, allow_inf_nan=False)]  # m^2: a 1,000 km std
Covariance = Annotated[float, Field(ge=-1e12, le=1e12, allow_inf_nan=False)]
TimeNs = Annotated[int, Field(ge=0, lt=2**63)]
Identifier = Annotated[str, Field(pattern=ID_PATTERN)]

M = TypeVar("M", bound="WireModel")


def is_identifier(text: str) -> bool:
    """True when ``text`` is usable as a site, camera or service id (and so in a key expression)."""
    return bool(_ID_RE.match(text))


class WireModel(BaseModel):
    """Base of every wire message: strict, immutable, finite floats, JSON on the wire."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    def to_wire(self) -> bytes:
        """Serialise to the one wire format (compact UTF-8 JSON)."""
        return self.model_dump_json(exclude_none=True).encode()

    @classmethod
    def from_wire(cls, payload: bytes | bytearray | memoryview | str) -> Self:
        """Parse and validate; raises ``pydantic.ValidationError`` on anything malformed.

        Strict JSON: a number must be a JSON number and an integer an integer ("7", "7.0" and 7.0
        are refused for an int; 7 is taken for a float). Lax parsing would coerce them, and a
        consumer that forwards the bytes it validated (the gateway) would pass them on.
        """
        if isinstance(payload, memoryview):
            payload = payload.tobytes()
        return cls.model_validate_json(payload, strict=True)


class ObjectClass(str, Enum):
    """The paper's three detection classes."""

    CAR = "car"
    TRUCK_BUS_TRAILER = "truck_bus_trailer"
    MOTORCYCLIST_CYCLIST_PEDESTRIAN = "motorcyclist_cyclist_pedestrian"


class Prediction(WireModel):
    """Gaussian future positions: ``PREDICTION_STEPS`` steps ``dt_s`` apart, site ENU metres."""

    dt_s: Annotated[float, Field(gt=0.0, le=5.0)] = PREDICTION_DT_S
    mean_enu_m: list[tuple[SiteMetres, SiteMetres]] = Field(min_length=PREDICTION_STEPS, max_length=PREDICTION_STEPS)
    var_enu_m2: list[tuple[Variance, Variance]] = Field(min_length=PREDICTION_STEPS, max_length=PREDICTION_STEPS)


class DetectedObject(WireModel):
    """One tracked road user at one instant.

    ``cov_enu_m2`` is the 2x2 position covariance in site ENU as (var_east, cov_east_north,
    var_north); it must be positive semi-definite. ``heading_deg`` and ``speed_mps`` are absent
    when perception has no value (e.g. a new track has no motion yet).
    """

    track_id: Annotated[int, Field(ge=0, lt=2**32)]
    object_class: ObjectClass
    class_confidence: Annotated[float, Field(ge=0.0, le=1.0)] = 1.0
    lat_deg: Annotated[float, Field(ge=-90.0, le=90.0)]
    lon_deg: Annotated[float, Field(ge=-180.0, le=180.0)]
    x_m: SiteMetres
    y_m: SiteMetres
    heading_deg: Annotated[float, Field(ge=0.0, lt=360.0)] | None = None
    speed_mps: Annotated[float, Field(ge=0.0, le=163.8, allow_inf_nan=False)] | None = None
    length_m: Annotated[float, Field(gt=0.0, le=40.0)] | None = None
    width_m: Annotated[float, Field(gt=0.0, le=10.0)] | None = None
    cov_enu_m2: tuple[Variance, Covariance, Variance]
    prediction: Prediction | None = None

    @field_validator("cov_enu_m2")
    @classmethod
    def _psd(cls, cov: tuple[float, float, float]) -> tuple[float, float, float]:
        var_e, cov_en, var_n = cov
        if cov_en * cov_en > var_e * var_n * (1.0 + 1e-9) + 1e-12:
            raise ValueError("covariance is not positive semi-definite: cov_en^2 > var_e * var_n")
        return cov


class VehicleList(WireModel):
    """Everything perceived at one site in one cycle, with per-stage timestamps.

    ``capture_time_ns``: when the (oldest) frame of the cycle was captured;
    ``perception_done_ns``: when tracking and prediction finished; ``publish_time_ns``: when
    the list was handed to the wire. ``seq`` increases by one per list and per site; with the
    site id it is the idempotency key downstream.
    """

    schema_version: Literal[1] = SCHEMA_VERSION
    site_id: Identifier
    seq: Annotated[int, Field(ge=0, lt=2**63)]
    capture_time_ns: TimeNs
    perception_done_ns: TimeNs
    publish_time_ns: TimeNs
    cameras: list[Identifier] = Field(default_factory=list, max_length=MAX_CAMERAS)
    objects: list[DetectedObject] = Field(default_factory=list, max_length=MAX_OBJECTS)
    # Phase-1 latency breakdown, e.g. {"detect": 21.5, "localize": 0.2, "track": 1.1}, milliseconds.
    stages_ms: dict[Annotated[str, Field(max_length=32)], NonNeg] | None = Field(default=None, max_length=16)

    @model_validator(mode="after")
    def _times_ordered(self) -> Self:
        if not self.capture_time_ns <= self.perception_done_ns <= self.publish_time_ns:
            raise ValueError("timestamps must satisfy capture <= perception_done <= publish")
        return self


class CameraState(str, Enum):
    OK = "ok"
    DEGRADED = "degraded"  # frames arrive but some are skipped, or alignment is stale
    DOWN = "down"  # no frame within the source's timeout


class AlignmentStatus(WireModel):
    """Run-time image alignment of one camera to its standard image."""

    converged: bool
    last_update_ns: TimeNs | None = None
    correlation: Annotated[float, Field(ge=-1.0, le=1.0)] | None = None
    shift_px: NonNeg | None = None  # displacement of the image centre by the current transform
    failures: Annotated[int, Field(ge=0)] = 0
    message: str = ""


class CameraStatus(WireModel):
    schema_version: Literal[1] = SCHEMA_VERSION
    site_id: Identifier
    camera_id: Identifier
    time_ns: TimeNs
    state: CameraState
    frames_in: Annotated[int, Field(ge=0)] = 0
    frames_skipped: Annotated[int, Field(ge=0)] = 0
    last_frame_ns: TimeNs | None = None
    alignment: AlignmentStatus | None = None
    message: str = Field(default="", max_length=500)


class SitePresence(WireModel):
    """Answer of a service's presence queryable (``keys.alive``); its liveliness token is the live bit."""

    schema_version: Literal[1] = SCHEMA_VERSION
    scope: Identifier  # a site id, or "cloud"
    service: Identifier
    version: str
    started_ns: TimeNs
    pid: Annotated[int, Field(ge=0)]


def finite_or_none(value: float | None) -> float | None:
    """Map NaN/inf to None, for producers that compute optional fields."""
    return None if value is None or not math.isfinite(value) else value
