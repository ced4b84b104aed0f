"""Units, quantisation and clamping shared by the SDSM and Proxy-BSM encoders and decoders.

Every conversion from perception units (metres, m/s, degrees, nanoseconds, covariance) to the
integer units of J2735 lives here, with its inverse, so that the round trip is exact up to one
quantisation step (0.1 m, 0.02 m/s, 0.0125 degree). Values that do not fit the standard's range
are clamped to the range's saturation value, or sent as "unavailable" where the standard says so,
and every such event is counted by field in a ``ClampCounter``: out-of-range input never raises.
"""

from __future__ import annotations

import math
import threading
from collections import Counter
from datetime import UTC, datetime, timedelta
from typing import Any

# --- J2735 "unavailable" values and steps -------------------------------------------------------
LAT_UNAVAILABLE = 900000001
LON_UNAVAILABLE = 1800000001
ELEV_UNAVAILABLE = -4096
SPEED_UNAVAILABLE = 8191
SPEED_MAX = 8190  # 163.80 m/s; 8191 is reserved for "unavailable"
HEADING_UNAVAILABLE = 28800
AXIS_UNAVAILABLE = 255
AXIS_SATURATED = 254  # ">= 12.70 m"
ORIENTATION_UNAVAILABLE = 65535
OBJECT_DISTANCE_MAX = 32767  # 0.1 m
MEASUREMENT_TIME_MAX_MS = 1500
DSECOND_LEAP_MAX = 60999  # DSecond: 60000..60999 a leap second, 61000..65534 reserved, 65535 unavailable

POS_STEP_M = 0.1
SPEED_STEP_MPS = 0.02
HEADING_STEP_DEG = 0.0125
AXIS_STEP_M = 0.05
ORIENTATION_STEP_DEG = 360.0 / 65535.0
LATLON_STEP_DEG = 1e-7
ELEV_STEP_M = 0.1

# 95 % of a 2-D Gaussian lies inside the 1-sigma ellipse scaled by sqrt(chi2_2(0.95)).
CHI2_2DOF_95_SCALE = 2.447746830680816

# J2735 PositionConfidence: each class is a 95 % bound in metres, finest last.
POSITION_CONFIDENCE_M: tuple[tuple[str, float], ...] = (
    ("a1cm", 0.01), ("a2cm", 0.02), ("a5cm", 0.05), ("a10cm", 0.1), ("a20cm", 0.2),
    ("a50cm", 0.5), ("a1m", 1.0), ("a2m", 2.0), ("a5m", 5.0), ("a10m", 10.0),
    ("a20m", 20.0), ("a50m", 50.0), ("a100m", 100.0), ("a200m", 200.0), ("a500m", 500.0),
)  # fmt: skip
_POSITION_CONFIDENCE_BY_NAME = dict(POSITION_CONFIDENCE_M)


class ClampCounter:
    """Counts, per field, the values that were clamped or replaced by "unavailable".

    Thread-safe: the bridge encodes on zenoh's callback threads and reports from its status timer.
    """

    def __init__(self) -> None:
        self._counts: Counter[str] = Counter()
        self._lock = threading.Lock()

    def hit(self, field: str, n: int = 1) -> None:
        with self._lock:
            self._counts[field] += n

    def snapshot(self) -> dict[str, int]:
        with self._lock:
            return dict(self._counts)

    @property
    def total(self) -> int:
        with self._lock:
            return sum(self._counts.values())


def clamp_int(value: float, lo: int, hi: int, field: str, clamps: ClampCounter) -> int:
    """Round to the nearest integer and saturate into [lo, hi], counting a saturation.

    Non-finite values (a finite input scaled past the float range, e.g. 1e308 m in 0.1 m units)
    saturate too: NaN to ``lo``, infinities to their side."""
    if not math.isfinite(value):
        clamps.hit(field)
        return hi if value > 0 else lo
    q = round(value)
    if q < lo:
        clamps.hit(field)
        return lo
    if q > hi:
        clamps.hit(field)
        return hi
    return int(q)


# --- positions ------------------------------------------------------------------------------
def latlon_to_units(lat_deg: float, lon_deg: float, clamps: ClampCounter) -> tuple[int, int]:
    """WGS84 degrees -> J2735 Latitude/Longitude (1e-7 degree), saturated into range."""
    lat = clamp_int(lat_deg * 1e7, -900000000, 900000000, "lat", clamps)
    lon = clamp_int(lon_deg * 1e7, -1799999999, 1800000000, "long", clamps)
    return lat, lon


def units_to_latlon(lat: int, lon: int) -> tuple[float | None, float | None]:
    return (None if lat == LAT_UNAVAILABLE else lat * LATLON_STEP_DEG,
            None if lon == LON_UNAVAILABLE else lon * LATLON_STEP_DEG)  # fmt: skip


def elevation_to_units(h_m: float | None, clamps: ClampCounter) -> int:
    """Metres above the WGS84 ellipsoid -> Elevation (0.1 m); None -> unavailable (-4096)."""
    if h_m is None:
        return ELEV_UNAVAILABLE
    return clamp_int(h_m / ELEV_STEP_M, -4095, 61439, "elevation", clamps)


def offset_to_units(d_m: float, field: str, clamps: ClampCounter) -> int:
    """Metres from refPos -> ObjectDistance (0.1 m), saturated at +-3276.7 m."""
    return clamp_int(d_m / POS_STEP_M, -OBJECT_DISTANCE_MAX, OBJECT_DISTANCE_MAX, field, clamps)


# --- motion ---------------------------------------------------------------------------------
def speed_to_units(speed_mps: float | None, clamps: ClampCounter) -> int:
    """m/s -> Speed (0.02 m/s); None -> 8191 (unavailable); above 163.8 m/s saturates at 8190."""
    if speed_mps is None:
        return SPEED_UNAVAILABLE
    return clamp_int(speed_mps / SPEED_STEP_MPS, 0, SPEED_MAX, "speed", clamps)


def units_to_speed(speed: int) -> float | None:
    return None if speed == SPEED_UNAVAILABLE else speed * SPEED_STEP_MPS


def heading_to_units(heading_deg: float | None, clamps: ClampCounter) -> int:
    """Degrees clockwise from north -> Heading (0.0125 degree); None -> 28800 (unavailable).

    Headings are angles, so they wrap (359.99 rounds to 0) instead of being clamped.
    """
    if heading_deg is None:
        return HEADING_UNAVAILABLE
    return int(round(heading_deg / HEADING_STEP_DEG)) % 28800


def units_to_heading(heading: int) -> float | None:
    return None if heading >= HEADING_UNAVAILABLE else heading * HEADING_STEP_DEG


# --- covariance -----------------------------------------------------------------------------
def covariance_axes(cov_enu_m2: tuple[float, float, float]) -> tuple[float, float, float | None]:
    """(var_e, cov_en, var_n) -> (sigma_major_m, sigma_minor_m, orientation_deg or None).

    The orientation of the major axis is in degrees clockwise from north in [0, 180); it is None
    for a circular (isotropic) covariance, where any orientation is equally right.
    """
    var_e, cov_en, var_n = cov_enu_m2
    half_trace = 0.5 * (var_e + var_n)
    disc = math.hypot(0.5 * (var_e - var_n), cov_en)
    major = math.sqrt(max(half_trace + disc, 0.0))
    minor = math.sqrt(max(half_trace - disc, 0.0))
    if disc <= 1e-12 * max(half_trace, 1e-300):
        return major, minor, None
    theta_from_east_deg = 0.5 * math.degrees(math.atan2(2.0 * cov_en, var_e - var_n))
    return major, minor, (90.0 - theta_from_east_deg) % 180.0


def positional_accuracy(cov_enu_m2: tuple[float, float, float], clamps: ClampCounter) -> dict[str, int]:
    """Covariance -> J2735 PositionalAccuracy (1-sigma semi-axes in 0.05 m, orientation 360/65535 deg)."""
    major, minor, orientation_deg = covariance_axes(cov_enu_m2)
    return {
        "semiMajor": clamp_int(major / AXIS_STEP_M, 0, AXIS_SATURATED, "semiMajor", clamps),
        "semiMinor": clamp_int(minor / AXIS_STEP_M, 0, AXIS_SATURATED, "semiMinor", clamps),
        "orientation": 0 if orientation_deg is None else int(round(orientation_deg / ORIENTATION_STEP_DEG)) % 65535,
    }


def accuracy_from_units(acc: dict[str, int]) -> tuple[float | None, float | None, float | None]:
    """PositionalAccuracy -> (sigma_major_m, sigma_minor_m, orientation_deg); None where unavailable."""

    def axis(v: int) -> float | None:
        return None if v == AXIS_UNAVAILABLE else v * AXIS_STEP_M

    orientation = acc["orientation"]
    return axis(acc["semiMajor"]), axis(acc["semiMinor"]), (
        None if orientation == ORIENTATION_UNAVAILABLE else orientation * ORIENTATION_STEP_DEG)  # fmt: skip


def position_confidence(cov_enu_m2: tuple[float, float, float], clamps: ClampCounter) -> str:
    """Covariance -> J2735 PositionConfidence: the finest class that bounds the 95 % ellipse."""
    var_e, cov_en, var_n = cov_enu_m2
    major = math.sqrt(max(0.5 * (var_e + var_n) + math.hypot(0.5 * (var_e - var_n), cov_en), 0.0))
    radius_m = CHI2_2DOF_95_SCALE * major
    for name, bound_m in POSITION_CONFIDENCE_M:
        if radius_m <= bound_m:
            return name
    clamps.hit("posConfidence")
    return "unavailable"


def position_confidence_m(name: str) -> float | None:
    """PositionConfidence class -> its 95 % bound in metres (None for unavailable)."""
    return _POSITION_CONFIDENCE_BY_NAME.get(name)


# --- time -----------------------------------------------------------------------------------
def ddatetime_from_ns(t_ns: int) -> tuple[dict[str, int], int]:
    """UTC nanoseconds -> (full DDateTime with second in ms and offset 0, the instant it encodes in ns).

    The returned instant is truncated to the millisecond, so offsets computed against it are exact.
    """
    ms_total = t_ns // 1_000_000
    dt = datetime.fromtimestamp(ms_total // 1000, tz=UTC)
    value = {
        "year": dt.year, "month": dt.month, "day": dt.day, "hour": dt.hour, "minute": dt.minute,
        "second": dt.second * 1000 + ms_total % 1000, "offset": 0,
    }  # fmt: skip
    return value, ms_total * 1_000_000


def ddatetime_to_ns(value: dict[str, Any]) -> int | None:
    """A DDateTime with year..second -> UTC nanoseconds (None when fields are missing or unavailable).

    A second above 60999 (reserved, or 65535 unavailable) or none at all leaves the instant unknown
    within its minute: None, not a guess. A leap second (60000..60999) counts into the next minute.
    """
    second = value.get("second")
    if second is None or second > DSECOND_LEAP_MAX:
        return None
    try:
        base = datetime(value["year"], value["month"], value["day"], value["hour"], value["minute"], tzinfo=UTC)
    except (KeyError, ValueError):
        return None
    try:  # a legal offset can move year 1 / 9999 out of datetime's range
        base -= timedelta(minutes=value.get("offset", 0))
    except OverflowError:
        return None
    return int(base.timestamp()) * 1_000_000_000 + second * 1_000_000


def sec_mark_from_ns(t_ns: int) -> int:
    """UTC nanoseconds -> DSecond: milliseconds within the UTC minute (0..59999)."""
    return (t_ns // 1_000_000) % 60_000
