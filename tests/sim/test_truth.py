"""Exact ground truth: boxes contain the bottom centre, round trips within 1 cm, occlusion order right."""

from __future__ import annotations

import math

import numpy as np
import pytest

from msight_sim.classes import CLASS_NAMES
from msight_sim.recording import State


@pytest.fixture(scope="module")
def renderer(scene_se):
    return scene_se.renderer("SE", scene_se.clock(300.0))


@pytest.fixture(scope="module")
def frame(scene_se, renderer):
    st = scene_se.recording.state_at(300.0)
    img, objs = renderer.render(st, np.random.default_rng(1))
    return st, img, objs


def test_frame_is_1280x960_with_objects(frame):
    _, img, objs = frame
    assert img.shape == (960, 1280, 3) and img.dtype == np.uint8
    assert len(objs) >= 5


def test_bottom_centre_projects_inside_its_box(frame, renderer):
    _, _, objs = frame
    for o in objs:
        x0, y0, x1, y1 = o.bbox_xyxy
        uv, ok = renderer.cam.project_enu([[*o.world_xy_m, 0.0]])
        assert ok[0]
        assert x0 <= uv[0, 0] <= x1 and y0 <= uv[0, 1] <= y1, o
        assert np.allclose(uv[0], o.bottom_centre_px, atol=1e-6)


def test_box_is_the_projected_bottom_face(frame, renderer):
    st, _, objs = frame
    w, h = renderer.cam.image_size_px
    for o in objs:
        i = int(np.nonzero(st.ids == o.obj_id)[0][0])
        L, W = st.size_m[i, :2]
        c, s = math.cos(st.heading_rad[i]), math.sin(st.heading_rad[i])
        corners = [[st.xy_m[i, 0] + a * L / 2 * c - b * W / 2 * s, st.xy_m[i, 1] + a * L / 2 * s + b * W / 2 * c, 0.0]
                   for a, b in ((1, 1), (1, -1), (-1, -1), (-1, 1))]  # fmt: skip
        uv, _ = renderer.cam.project_enu(corners)
        uv = np.clip(uv, [0, 0], [w - 1, h - 1])
        x0, y0, x1, y1 = o.bbox_xyxy
        assert np.all(uv[:, 0] >= x0 - 1e-6) and np.all(uv[:, 0] <= x1 + 1e-6)
        assert np.all(uv[:, 1] >= y0 - 1e-6) and np.all(uv[:, 1] <= y1 + 1e-6)


def test_world_pixel_world_round_trip_within_1cm(renderer):
    cam = renderer.cam
    rng = np.random.default_rng(0)
    pts = np.column_stack([cam.centre_enu_m[:2] + rng.uniform(-60, 60, (4000, 2)), np.zeros(4000)])
    uv, ok = cam.project_enu(pts)
    back, valid = cam.pixels_to_enu(uv[ok])
    err = np.hypot(*(back[valid] - pts[ok][valid, :2]).T)
    assert valid.mean() > 0.95 and ok.sum() > 1000
    assert err.max() <= 0.01


def _state(objs: list[tuple[str, str, tuple[float, float], float, tuple[float, float, float], tuple[int, int, int]]]) -> State:
    n = len(objs)
    return State(0.0, np.arange(n), np.array([o[0] for o in objs]), np.array([CLASS_NAMES.index(o[1]) for o in objs]),
                 np.array([o[2] for o in objs], float), np.array([o[3] for o in objs]), np.zeros(n),
                 np.array([o[4] for o in objs], float), np.array([o[5] for o in objs], np.uint8))  # fmt: skip


def _along_ray(cam, bearing: float, dist: float) -> tuple[float, float]:
    c = cam.centre_enu_m
    return (c[0] + dist * math.cos(bearing), c[1] + dist * math.sin(bearing))


@pytest.mark.parametrize(("truck_m", "car_m", "car_hidden"), [(22.0, 31.0, True), (40.0, 31.0, False)])
def test_occlusion_order(renderer, truck_m, car_m, car_hidden):
    """A 3.4 m box truck between camera and car hides the car; behind the car it does not."""
    cam = renderer.cam
    toward_centre = math.atan2(-cam.centre_enu_m[1] + 0.0, -cam.centre_enu_m[0] + 0.0)
    b = toward_centre + 0.6  # a clear patch of ground beside the roundabout
    st = _state([("car_1", "sedan", _along_ray(cam, b, car_m), b, (4.8, 1.85, 1.45), (200, 20, 20)),
                 ("truck_1", "box_truck", _along_ray(cam, b, truck_m), b, (8.0, 2.45, 3.4), (20, 200, 20))])  # fmt: skip
    img, objs = renderer.render(st, np.random.default_rng(0))
    vis = {o.obj_id: o.visible_fraction for o in objs}
    assert vis["truck_1"] > 0.9
    if car_hidden:
        assert vis["car_1"] < 0.25
        u, v = (int(round(x)) for x in next(o for o in objs if o.obj_id == "car_1").bottom_centre_px)
        assert renderer.labels[v, u] == 2  # the truck (state index 1) owns the car's bottom-centre pixel
    else:
        assert vis["car_1"] > 0.9
