"""Unit conversions, covariance -> accuracy/confidence, time, and the clamp counter."""

from __future__ import annotations

import math

import pytest

from msight_rsu_bridge import quantize as q


@pytest.mark.parametrize(
    ("cov", "major", "minor", "orientation"),
    [
        ((4.0, 0.0, 1.0), 2.0, 1.0, 90.0),  # long axis east
        ((1.0, 0.0, 4.0), 2.0, 1.0, 0.0),  # long axis north
        ((1.0, 0.0, 1.0), 1.0, 1.0, None),  # circular: no orientation
        ((2.5, 1.5, 2.5), 2.0, 1.0, 45.0),  # long axis north-east
        ((2.5, -1.5, 2.5), 2.0, 1.0, 135.0),  # long axis south-east / north-west
        ((0.0, 0.0, 0.0), 0.0, 0.0, None),
    ],
)
def test_covariance_axes(cov, major, minor, orientation) -> None:
    got_major, got_minor, got_orientation = q.covariance_axes(cov)
    assert got_major == pytest.approx(major)
    assert got_minor == pytest.approx(minor)
    if orientation is None:
        assert got_orientation is None
    else:
        assert got_orientation == pytest.approx(orientation)


@pytest.mark.parametrize(
    ("sigma_m", "expected", "clamped"),
    [
        (0.003, "a1cm", 0),
        (0.05, "a20cm", 0),
        (0.4, "a1m", 0),
        (1.0, "a5m", 0),
        (150.0, "a500m", 0),
        (300.0, "unavailable", 1),
    ],
)
def test_position_confidence_bounds_the_95_percent_ellipse(sigma_m, expected, clamped) -> None:
    clamps = q.ClampCounter()
    assert q.position_confidence((sigma_m**2, 0.0, (0.5 * sigma_m) ** 2), clamps) == expected
    assert clamps.total == clamped
    bound = q.position_confidence_m(expected)
    if bound is not None:
        assert bound >= q.CHI2_2DOF_95_SCALE * sigma_m


@pytest.mark.parametrize(
    ("sigma_m", "semi", "clamped"),
    [(0.0, 0, 0), (0.05, 1, 0), (1.0, 20, 0), (12.65, 253, 0), (12.7, 254, 0), (50.0, 254, 1)],
)
def test_positional_accuracy_saturates_at_254(sigma_m, semi, clamped) -> None:
    clamps = q.ClampCounter()
    acc = q.positional_accuracy((sigma_m**2, 0.0, sigma_m**2), clamps)
    assert acc["semiMajor"] == semi and acc["semiMinor"] == semi
    assert clamps.total == 2 * clamped


@pytest.mark.parametrize(
    ("speed", "units", "clamped"),
    [(None, 8191, 0), (0.0, 0, 0), (0.01, 0, 0), (0.011, 1, 0), (163.8, 8190, 0), (170.0, 8190, 1), (-1.0, 0, 1)],
)
def test_speed_units(speed, units, clamped) -> None:
    clamps = q.ClampCounter()
    assert q.speed_to_units(speed, clamps) == units
    assert clamps.snapshot().get("speed", 0) == clamped


@pytest.mark.parametrize(
    ("heading", "units"),
    [(None, 28800), (0.0, 0), (0.0125, 1), (359.995, 0), (359.99, 28799), (180.0, 14400)],
)
def test_heading_units_wrap_instead_of_clamping(heading, units) -> None:
    clamps = q.ClampCounter()
    assert q.heading_to_units(heading, clamps) == units
    assert clamps.total == 0


def test_unavailable_units_decode_to_none() -> None:
    assert q.units_to_speed(8191) is None
    assert q.units_to_heading(28800) is None
    assert q.units_to_latlon(900000001, 1800000001) == (None, None)
    assert q.accuracy_from_units({"semiMajor": 255, "semiMinor": 255, "orientation": 65535}) == (None, None, None)


@pytest.mark.parametrize(
    ("lat", "lon", "clamped"),
    [(42.0, -83.0, 0), (90.0, 180.0, 0), (-90.0, -180.0, 1)],  # -180 is outside Longitude's range
)
def test_latlon_units(lat, lon, clamped) -> None:
    clamps = q.ClampCounter()
    la, lo = q.latlon_to_units(lat, lon, clamps)
    assert clamps.total == clamped
    assert -900000000 <= la <= 900000000 and -1799999999 <= lo <= 1800000000


@pytest.mark.parametrize("t_ns", [0, 1_765_000_000_123_456_789, 1_765_000_059_999_999_999, 4_102_444_800_000_000_000])
def test_ddatetime_round_trip_to_the_millisecond(t_ns: int) -> None:
    value, truncated = q.ddatetime_from_ns(t_ns)
    assert truncated == t_ns // 1_000_000 * 1_000_000
    assert 0 <= value["second"] <= 59_999 and value["offset"] == 0
    assert q.ddatetime_to_ns(value) == truncated


def test_ddatetime_offset_is_applied() -> None:
    value, truncated = q.ddatetime_from_ns(1_765_000_000_000_000_000)
    shifted = dict(value, hour=(value["hour"] + 1) % 24, offset=60) if value["hour"] < 23 else None
    if shifted is not None:
        assert q.ddatetime_to_ns(shifted) == truncated


def test_ddatetime_missing_fields() -> None:
    assert q.ddatetime_to_ns({"year": 2023}) is None


def test_ddatetime_whose_offset_leaves_the_calendar_is_unknown_not_a_crash() -> None:
    """0001-01-01 00:00 at offset +840 min is a legal DDateTime; its UTC instant is before year 1."""
    first = {"year": 1, "month": 1, "day": 1, "hour": 0, "minute": 0, "second": 0, "offset": 840}
    assert q.ddatetime_to_ns(first) is None
    last = {"year": 9999, "month": 12, "day": 31, "hour": 23, "minute": 59, "second": 0, "offset": -840}
    assert q.ddatetime_to_ns(last) is None


@pytest.mark.parametrize("value", [math.inf, -math.inf, math.nan, 1e308 / 0.1])
def test_clamp_int_saturates_non_finite_values(value: float) -> None:
    """A finite value scaled past the float range (1e308 m in 0.1 m units) raised OverflowError in
    round() and took the whole list down with it."""
    clamps = q.ClampCounter()
    out = q.clamp_int(value, -5, 5, "offsetX", clamps)
    assert out == (5 if value > 0 else -5) and clamps.snapshot() == {"offsetX": 1}


def test_sec_mark() -> None:
    assert q.sec_mark_from_ns(1_765_000_012_345_000_000) == (1_765_000_012_345 % 60_000)


def test_clamp_counter_counts_per_field() -> None:
    clamps = q.ClampCounter()
    assert q.clamp_int(5.0, 0, 3, "a", clamps) == 3
    assert q.clamp_int(-5.0, 0, 3, "a", clamps) == 0
    assert q.clamp_int(2.4, 0, 3, "b", clamps) == 2
    assert clamps.snapshot() == {"a": 2}
    assert not math.isnan(clamps.total)


@pytest.mark.parametrize("second", [65535, 61000, 65534, None])
def test_ddatetime_without_a_usable_second_is_unknown(second) -> None:
    """DSecond 65535 is "unavailable" and 61000..65534 are reserved (as for secMark, see
    bsm.resolve_sec_mark): they were added as 61-65 s to the minute, an instant up to a minute
    after the real one; an absent second was taken as 0 (up to 60 s early)."""
    value, _ = q.ddatetime_from_ns(1_765_000_000_000_000_000)
    if second is None:
        del value["second"]
    else:
        value["second"] = second
    assert q.ddatetime_to_ns(value) is None


def test_ddatetime_leap_second_is_kept() -> None:
    """60000..60999 is a leap second: the instant is the next minute's first second (POSIX time)."""
    value, truncated = q.ddatetime_from_ns(1_765_000_019_000_000_000)  # 05:46:59.000
    assert value["second"] == 59_000
    assert q.ddatetime_to_ns(dict(value, second=60_500)) == truncated + 1_500_000_000
