"""The cycle's frame set: per camera the frame closest in time to the capture time most cameras
agree on; a camera whose clock jumped (and that its clock guard re-based onto) drops out alone."""

from __future__ import annotations

import numpy as np
import pytest

from msight_edge_perception.service import frame_set
from msight_edge_perception.sources import ClockGuard, Frame

S = 1_000_000_000
SKEW = int(0.25 * S)
T0 = 1_700_000_000 * S


def _rings(jumps_s: dict[str, float], cams=("NE", "NW", "SE", "SW"), n: int = 20) -> dict[str, list[Frame]]:  # noqa: ANN001
    """Each camera's last four frames at 5 fps, through a real clock guard; ``jumps_s``: a camera's
    clock set by that much from its 6th frame on (the guard re-bases onto it after 10 frames)."""
    rings = {}
    for k, cam in enumerate(cams):
        guard = ClockGuard()
        frames = []
        for i in range(n):
            arrival = T0 + int(i * 0.2 * S) + k * 30_000_000  # unsynchronised: 30 ms apart
            capture = arrival + (int(jumps_s.get(cam, 0.0) * S) if i >= 5 else 0)
            frames.append(Frame(cam, np.zeros((1, 1, 3), np.uint8), guard.correct(capture, arrival, lambda: 0), arrival, i))
        rings[cam] = frames[-4:]
    return rings


@pytest.mark.parametrize("jump_s", [86_400.0, 3_600.0, -60.0])
def test_a_camera_whose_clock_jumped_drops_out_and_the_others_stay(jump_s: float) -> None:
    chosen, dropped = frame_set(_rings({"NE": jump_s}), SKEW)
    assert sorted(chosen) == ["NW", "SE", "SW"] and dropped == ["NE"]
    caps = [f.capture_ns for f in chosen.values()]
    assert max(caps) - min(caps) <= SKEW
    assert all(f.index == 19 for f in chosen.values()), "the healthy cameras' newest frames"


def test_healthy_cameras_take_the_frames_closest_to_the_newest() -> None:
    chosen, dropped = frame_set(_rings({}), SKEW)
    assert sorted(chosen) == ["NE", "NW", "SE", "SW"] and dropped == []
    assert {f.index for f in chosen.values()} == {19}


@pytest.mark.parametrize(("previous_s", "kept"), [(None, "NE"), (-0.4, "NW"), (86_400.0 - 0.4, "NE")])
def test_two_cameras_that_disagree_keep_the_list_timeline(previous_s: float | None, kept: str) -> None:
    # No majority: the camera closest to the previous cycle's reference stays (the list's time goes
    # on); without one (first cycle) the newest, as with healthy cameras.
    rings = _rings({"NE": 86_400.0}, cams=("NE", "NW"))
    newest = max(r[-1].capture_ns for r in rings.values()) if previous_s is None else None
    previous = None if previous_s is None else rings["NW"][-1].capture_ns + int(previous_s * S)
    chosen, dropped = frame_set(rings, SKEW, previous)
    assert list(chosen) == [kept] and dropped == [c for c in ("NE", "NW") if c != kept]
    if newest is not None:
        assert chosen[kept].capture_ns == newest


def test_no_frames_no_set() -> None:
    assert frame_set({}, SKEW) == ({}, [])
