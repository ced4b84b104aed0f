"""The paper's eight probe trips: manoeuvres, lanes, and the 50 Hz truth."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from msight_sim.trips import RTK_HZ, hermite_resample, probe_truths, read_trips_csv

SHIPPED_TRIPS = Path(__file__).resolve().parents[2] / "sites" / "state-ellsworth" / "twin" / "probe_trips.csv.gz"


@pytest.fixture(scope="module")
def trips(recording, roadmap):
    return probe_truths(recording, roadmap.centre_m)


def test_eight_trips_four_of_each_kind(trips):
    kinds = [t.manoeuvre for t in trips]
    assert kinds.count("270deg_inner_lane") == 4 and kinds.count("90deg_outer_lane") == 4


@pytest.mark.parametrize("k", range(8))
def test_turn_angle_and_lane(trips, roadmap, k):
    tr = trips[k]
    want = 270.0 if tr.manoeuvre.startswith("270") else 90.0
    # Net heading change: a left turn (270 deg around the ring) is +90, a right turn -90 (legs are skewed up to 20 deg).
    turn = np.degrees(np.unwrap(tr.heading_rad))
    assert abs((turn[-1] - turn[0]) - (90.0 if want == 270 else -90.0)) < 30.0, (tr.name, turn[-1] - turn[0])
    # Angle swept counter-clockwise around the centre from leg to leg (measured on the 40 m circle).
    r = np.hypot(*(tr.xy_m - roadmap.centre_m).T)
    near = r < 40.0
    polar = np.degrees(np.unwrap(np.arctan2(*(tr.xy_m[near] - roadmap.centre_m).T[::-1])))
    assert abs((polar[-1] - polar[0]) - want) < 45.0, (tr.name, polar[-1] - polar[0])
    in_ring = (r < 25.0) & (r > 15.3)
    lane_r = roadmap.inner_lane_radius_m if want == 270 else roadmap.outer_lane_radius_m
    # While circulating (away from the entry and exit curves) the probe keeps its lane.
    core = r[in_ring][len(r[in_ring]) // 4: 3 * len(r[in_ring]) // 4]
    assert abs(np.median(core) - lane_r) < 1.2, (tr.name, np.median(core))


def test_truth_is_50hz_and_passes_through_the_10hz_samples(recording):
    t, xy, hd, sp = recording.track("probe3")
    tt, p, _, _ = hermite_resample(t, xy, hd, sp, RTK_HZ)
    assert np.allclose(np.diff(tt), 1 / RTK_HZ)
    on_grid = np.isin(np.round(tt, 3), np.round(t, 3))
    assert np.allclose(p[on_grid], xy, atol=1e-9)


def test_shipped_trip_file_matches_the_recording(trips):
    rows = read_trips_csv(SHIPPED_TRIPS)
    assert sorted(rows) == sorted(t.name for t in trips)
    for tr in trips:
        assert np.allclose(rows[tr.name]["x_m"], tr.xy_m[:, 0], atol=1e-4)
