"""SUMO-dependent checks (skipped without the optional sumo extra): network, determinism, errors."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from tests.sim.conftest import needs_sumo

pytestmark = needs_sumo


def test_network_builds_with_the_maps_lanes(roadmap, tmp_path):
    from msight_sim.geometry import resample
    from msight_sim.network import build_network, read_lane_shapes

    shapes = read_lane_shapes(build_network(roadmap, tmp_path / "twin.net.xml"))
    for lane_id, lane in roadmap.lanes.items():
        assert lane_id in shapes
        # netconvert keeps our coordinates (no offset) and our lane geometry (it only clips at junctions).
        dense = resample(lane.xy, 0.1)
        d = np.min(np.hypot(shapes[lane_id][:, None, 0] - dense[None, :, 0], shapes[lane_id][:, None, 1] - dense[None, :, 1]), axis=1)
        assert d.max() < 0.3, (lane_id, d.max())


def test_failing_network_is_a_clear_error_and_leaves_nothing(roadmap, tmp_path):
    from msight_sim.network import NetworkBuildError, build_network

    broken = replace(roadmap, edges={**roadmap.edges, "N_in": replace(roadmap.edges["N_in"], lanes=0)})
    with pytest.raises(NetworkBuildError, match="needs at least one lane"):
        build_network(broken, tmp_path / "x" / "twin.net.xml")
    assert not (tmp_path / "x").exists()


def test_same_seed_same_recording_bytes(roadmap, tmp_path):
    from msight_sim.recording import load_recording
    from msight_sim.traffic import simulate

    a, b = tmp_path / "a.npz", tmp_path / "b.npz"
    simulate(roadmap, 11, 0.5, a)
    simulate(roadmap, 11, 0.5, b)
    assert a.read_bytes() == b.read_bytes()
    rec = load_recording(a)
    assert rec.n_frames == 301


def test_recorded_centre_is_the_geometric_centre(roadmap, recording):
    """Front-bumper pitfall: on straight leg sections, recorded centres lie on a lane centreline."""
    lanes = [ln.xy for ln in roadmap.lanes.values() if ln.role != "ring"]
    pts = np.vstack([ln for ln in lanes])
    st = recording.frame(3000)
    far = np.hypot(*(st.xy_m - roadmap.centre_m).T) > 45.0
    cars = np.isin(st.cls, [0, 1, 2])
    sel = far & cars
    assert sel.sum() >= 3
    d = np.min(np.hypot(st.xy_m[sel, None, 0] - pts[None, :, 0], st.xy_m[sel, None, 1] - pts[None, :, 1]), axis=1)
    assert np.median(d) < 0.35, d
