"""The lane map: structure, radii from the basemap, SUMO lane naming, and clear errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from msight_sim.mapbuild import STATE_ELLSWORTH, RoundaboutSpec, _check_ring_order
from msight_sim.roadmap import MapError, load_map


def test_map_has_four_legs_two_lanes_each_way(roadmap):
    assert roadmap.legs == ["E", "N", "S", "W"]
    for leg in roadmap.legs:
        for role in ("entry", "exit"):
            lanes = [ln for ln in roadmap.lanes.values() if ln.leg == leg and ln.role == role]
            assert sorted(ln.index for ln in lanes) == [0, 1]
    ring = [ln for ln in roadmap.lanes.values() if ln.role == "ring"]
    assert len(ring) == 16  # 8 ring edges x 2 lanes


@pytest.mark.parametrize(("index", "radius_m"), [(0, 22.575), (1, 17.725)])
def test_ring_lanes_are_circles_at_the_measured_radii(roadmap, index, radius_m):
    assert (roadmap.outer_lane_radius_m, roadmap.inner_lane_radius_m)[index] == pytest.approx(radius_m)
    for ln in roadmap.lanes.values():
        if ln.role == "ring" and ln.index == index:
            r = np.hypot(*(ln.xy - roadmap.centre_m).T)
            assert np.allclose(r, radius_m, atol=0.05), (ln.id, r.min(), r.max())


def test_lanes_are_offsets_of_their_edge(roadmap):
    for ln in roadmap.lanes.values():
        e = roadmap.edges[ln.edge]
        assert ln.id == f"{e.id}_{ln.index}"
        d = np.min(np.hypot(*(ln.xy[:, None, :] - e.xy[None, :, :]).transpose(2, 0, 1)), axis=1)
        assert np.median(d) == pytest.approx(e.width_m / 2 * (e.lanes - 1), abs=0.05)


def test_map_in_site_enu_near_origin(roadmap):
    # The island centre is a few metres from the site origin (the origin is the README's rounded centre).
    assert np.hypot(*roadmap.centre_m) < 6.0


@pytest.mark.parametrize(("mutate", "message"), [
    (lambda d: d.update(schema="other/1"), "not a twin map"),
    (lambda d: d["origin"].update(lat_deg=10.0), "rebuild the map"),
    (lambda d: d.update(features=[]), "lacks its centre"),
    (lambda d: d["features"].__setitem__(0, {"type": "Feature"}), "malformed"),
])
def test_bad_maps_are_refused_with_the_reason(tmp_path, site_yaml, enu, mutate, message):
    doc = json.loads((site_yaml.parent / "map.geojson").read_text())
    mutate(doc)
    bad = tmp_path / "map.geojson"
    bad.write_text(json.dumps(doc))
    with pytest.raises(MapError, match=message):
        load_map(bad, enu)


def test_overlapping_legs_are_refused():
    nodes = [(0.0, "N_ring_out", "ring_exit"), (0.1, "E_ring_out", "ring_exit"), (0.2, "N_ring_in", "ring_entry"),
             (0.3, "E_ring_in", "ring_entry")]  # fmt: skip
    with pytest.raises(ValueError, match="out of order"):
        _check_ring_order(nodes)


def test_spec_is_a_two_lane_roundabout():
    assert isinstance(STATE_ELLSWORTH, RoundaboutSpec)
    assert 4.0 < STATE_ELLSWORTH.ring_lane_width_m < 5.5
