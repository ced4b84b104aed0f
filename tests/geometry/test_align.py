"""ECC alignment on synthetic warps: recovery, point path vs warp path, failure handling, worker."""

from __future__ import annotations

import math
import time

import cv2
import numpy as np
import pytest

from msight_edge_perception.geometry.align import (
    Alignment,
    AlignmentConfig,
    BackgroundAligner,
    EccAligner,
    temporal_median,
    to_gray,
    warp_frame,
)
from msight_edge_perception.geometry.localize import CameraLocalizer, apply_homography


@pytest.fixture(scope="module")
def standard(syn_site):
    _, data, truth = syn_site
    return cv2.imread(str(data / "standard" / "ne_std.png")), truth["NE"]


def _warp(cam, deg: float, shift: tuple[float, float], persp: tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
    """Standard -> frame map: a turn about the circle centre, a shift, a little perspective."""
    h = np.vstack([cv2.getRotationMatrix2D((cam.circle.cx_px, cam.circle.cy_px), deg, 1.0), [0.0, 0.0, 1.0]])
    h[0, 2] += shift[0]
    h[1, 2] += shift[1]
    h[2, :2] = persp
    return h


def _ground_pixels(cam, n: int = 300, radius_m: float = 35.0) -> np.ndarray:
    g = cam.centre_enu_m[:2] + np.random.default_rng(5).uniform(-radius_m, radius_m, (n * 3, 2))
    uv, ok = cam.project_enu(g)
    inner = np.hypot(uv[:, 0] - cam.circle.cx_px, uv[:, 1] - cam.circle.cy_px) < cam.circle.radius_px - 80
    return uv[ok & inner][:n]


CASES = [
    ("homography", 1.5, (8.0, -5.0), (2e-6, -1e-6)),
    ("homography", -0.8, (-12.0, 6.0), (0.0, 0.0)),
    ("affine", 1.0, (5.0, 9.0), (0.0, 0.0)),
]


@pytest.mark.parametrize("motion, deg, shift, persp", CASES)
def test_recovers_a_known_warp_to_centimetres_on_the_ground(standard, motion, deg, shift, persp):
    std, cam = standard
    h_true = _warp(cam, deg, shift, persp)
    frame = cv2.warpPerspective(std, h_true, (1280, 960))
    aligner = EccAligner(std, AlignmentConfig(motion=motion, coarse_search=False, exclude_vegetation=False), cam.circle, cam)
    res = aligner.align(to_gray(frame))
    assert res.alignment is not None, res.message
    p_std = _ground_pixels(cam)
    p_frame = apply_homography(h_true, p_std)
    loc = CameraLocalizer(cam)
    truth, _, ok_t = loc.pixels_to_enu(p_std)
    got, _, ok = loc.pixels_to_enu(p_frame, res.alignment.frame_to_standard)
    err = np.hypot(*(got - truth)[ok & ok_t].T)
    raw, _, _ = loc.pixels_to_enu(p_frame)
    assert np.nanmedian(np.hypot(*(raw - truth).T)) > 0.3  # the warp matters
    # Half-resolution ECC is good to ~0.1-0.3 px, i.e. a few cm on the ground within 35 m.
    assert np.median(err) < 0.03 and np.percentile(err, 95) < 0.12


def _draw_markers(img: np.ndarray, pts: np.ndarray) -> np.ndarray:
    out = img.copy()
    for p in pts:
        cv2.circle(out, (int(round(p[0])), int(round(p[1]))), 4, (255, 0, 255), -1, cv2.LINE_AA)
    return out


def _find_markers(img: np.ndarray) -> np.ndarray:
    """Centroids of the magenta markers: a stand-in detector working on whatever image it gets."""
    b, g, r = (img[..., i].astype(int) for i in range(3))
    mask = ((b > 215) & (r > 215) & (g < 60)).astype(np.uint8)  # the texture never exceeds 200
    n, _, _, cents = cv2.connectedComponentsWithStats(mask)
    return cents[1:]


def _match(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mutual nearest neighbours (the markers are metres apart)."""
    d = np.hypot(*(a[:, None, :] - b[None, :, :]).transpose(2, 0, 1))
    j, i = d.argmin(axis=1), d.argmin(axis=0)
    keep = i[j] == np.arange(len(a))
    return a[keep], b[j[keep]]


def test_point_path_and_warp_path_agree_within_5_cm(standard):
    std, cam = standard
    rng = np.random.default_rng(7)
    g = cam.centre_enu_m[:2] + rng.uniform(-25, 25, (80, 2))
    p_std, ok = cam.project_enu(g)
    inner = np.hypot(p_std[:, 0] - cam.circle.cx_px, p_std[:, 1] - cam.circle.cy_px) < cam.circle.radius_px - 120
    p_std = p_std[ok & inner]
    spaced = [p_std[0]]
    for p in p_std[1:]:
        if np.min(np.hypot(*(np.array(spaced) - p).T)) > 25:
            spaced.append(p)
    h_true = _warp(cam, 1.2, (9.0, -6.0), (1.5e-6, 0.0))
    frame = cv2.warpPerspective(_draw_markers(std, np.array(spaced)), h_true, (1280, 960))
    aligner = EccAligner(std, AlignmentConfig(coarse_search=False, exclude_vegetation=False), cam.circle, cam)
    a = aligner.align(to_gray(frame)).alignment
    assert a is not None
    loc = CameraLocalizer(cam)
    det_frame = _find_markers(frame)  # point path: detect on the raw frame, map the points
    pos_point, _, _ = loc.pixels_to_enu(det_frame, a.frame_to_standard)
    det_warp = _find_markers(warp_frame(frame, a))  # paper path: warp the frame, detect on it
    pos_warp, _, _ = loc.pixels_to_enu(det_warp)
    assert len(det_frame) == len(spaced) and len(det_warp) == len(spaced) >= 15
    pp, pw = _match(pos_point, pos_warp)
    assert len(pp) == len(spaced)
    assert np.hypot(*(pp - pw).T).max() < 0.05


def test_failed_update_keeps_the_previous_transform_and_reports_it(standard):
    std, cam = standard
    h_true = _warp(cam, 0.7, (6.0, 3.0))
    good = to_gray(cv2.warpPerspective(std, h_true, (1280, 960)))
    cfg = AlignmentConfig(coarse_search=False, exclude_vegetation=False, median_frames=1, sample_every=1)
    bg = BackgroundAligner(EccAligner(std, cfg, cam.circle, cam), clock_ns=lambda: 123)
    assert bg.update_now() is None  # nothing submitted yet
    bg.submit(good)
    assert bg.update_now().alignment is not None
    kept = bg.current().frame_to_standard.copy()
    st = bg.status()
    assert st.converged and st.failures == 0 and st.last_update_ns == 123
    noise = np.random.default_rng(0).integers(0, 255, good.shape, dtype=np.uint8)
    bg.submit(noise)
    res = bg.update_now()
    assert res.alignment is None
    assert np.array_equal(bg.current().frame_to_standard, kept)
    st = bg.status()
    assert not st.converged and st.failures == 1 and "keeping the previous transform" in st.message


def test_an_update_that_raises_is_counted_and_keeps_the_previous_transform(standard):
    # A frame OpenCV refuses (here one channel as (h, w, 1)) raised cv2.error out of update_now:
    # the service's alignment loop only logged it, and the camera status went on saying converged.
    std, cam = standard
    good = to_gray(cv2.warpPerspective(std, _warp(cam, 0.7, (6.0, 3.0)), (1280, 960)))
    cfg = AlignmentConfig(coarse_search=False, exclude_vegetation=False, median_frames=1, sample_every=1)
    bg = BackgroundAligner(EccAligner(std, cfg, cam.circle, cam))
    bg.submit(good)
    assert bg.update_now().alignment is not None
    kept = bg.current()
    bg.submit(good[..., None])
    res = bg.update_now()
    assert res is not None and res.alignment is None
    assert bg.current() is kept
    st = bg.status()
    assert not st.converged and st.failures == 1 and "keeping the previous transform" in st.message


def test_background_worker_updates_and_stops(standard):
    std, cam = standard
    frame = cv2.warpPerspective(std, _warp(cam, 0.5, (4.0, -4.0)), (1280, 960))
    cfg = AlignmentConfig(coarse_search=False, exclude_vegetation=False, interval_s=0.05, median_frames=3, sample_every=2)
    bg = BackgroundAligner(EccAligner(std, cfg, cam.circle, cam))
    t0 = time.perf_counter()
    for _ in range(6):
        bg.submit(frame)
    submit_ms = (time.perf_counter() - t0) * 1e3 / 6
    assert submit_ms < 1.0  # the frame path only keeps a reference
    bg.start()
    try:
        deadline = time.monotonic() + 20.0
        while bg.status().last_update_ns is None and time.monotonic() < deadline:
            time.sleep(0.05)
    finally:
        bg.stop()
    assert bg.status().converged
    assert bg._thread is None
    assert bg.current().shift_px((cam.circle.cx_px, cam.circle.cy_px)) > 3.0


def test_cold_start_recovers_a_large_turn(standard):
    std, cam = standard
    h_true = _warp(cam, 12.0, (30.0, -40.0))
    frame = cv2.warpPerspective(std, h_true, (1280, 960))
    aligner = EccAligner(std, AlignmentConfig(exclude_vegetation=False), cam.circle, cam)
    a = aligner.align(to_gray(frame)).alignment
    assert a is not None
    p = _ground_pixels(cam, 100)
    assert np.abs(a.map_points(apply_homography(h_true, p)) - p).max() < 1.0


def test_temporal_median_removes_a_moving_vehicle(standard):
    std, _ = standard
    base = to_gray(std)
    frames = []
    for i in range(7):
        f = base.copy()
        cv2.rectangle(f, (300 + 60 * i, 400), (340 + 60 * i, 430), 0, -1)  # a car driving by
        frames.append(f)
    med = temporal_median(frames)
    assert np.abs(med.astype(int) - base.astype(int)).max() <= 1


def test_a_mirrored_view_is_refused(standard):
    # No camera motion mirrors the image; ECC matched a mirrored frame exactly (correlation 1.0,
    # centre shift 0, |det| 1) and the mirror was accepted as "converged".
    std, cam = standard
    aligner = EccAligner(std, AlignmentConfig(exclude_vegetation=False), cam.circle, cam)
    res = aligner.align(to_gray(std[:, ::-1].copy()))
    assert res.alignment is None and "mirror" in res.message


def test_alignment_shift_and_identity():
    a = Alignment.identity()
    assert a.shift_px((640.0, 480.0)) == 0.0
    t = np.eye(3)
    t[0, 2] = 3.0
    t[1, 2] = 4.0
    assert Alignment(t).shift_px((0.0, 0.0)) == pytest.approx(5.0)
    assert math.isclose(Alignment(t).map_points(np.array([[1.0, 1.0]]))[0, 0], 4.0)


@pytest.fixture(scope="module")
def tilted(syn_site):
    """The NE camera tilted by 2 degrees (a bent pole): a real fisheye view, not a warped image."""
    from msight_edge_perception.geometry.synthetic import SYN_ORIGIN, perturbed, render_fisheye, synthetic_georef
    from msight_shared.geodesy import EnuFrame

    _, data, truth = syn_site
    cam = truth["NE"]
    later = perturbed(cam, (0.035, 0.0, 0.0))
    tex = cv2.imread(str(data / "basemap" / "base.jpg"))
    return cam, later, render_fisheye(later, tex, synthetic_georef(), EnuFrame(*SYN_ORIGIN))


@pytest.mark.parametrize("motion, max_rmse_m", [("homography", 0.6), ("rotation", 0.02), ("rotation+centre", 0.02)])
def test_a_tilt_is_exact_for_ray_models_and_approximate_for_a_homography(standard, tilted, motion, max_rmse_m):
    std, _ = standard
    cam, later, frame = tilted
    from msight_edge_perception.geometry.align import make_aligner

    aligner = make_aligner(std, AlignmentConfig(motion=motion, exclude_vegetation=False), cam.circle, cam)
    res = aligner.align(to_gray(frame))
    assert res.alignment is not None, res.message
    g = cam.centre_enu_m[:2] + np.random.default_rng(3).uniform(-40, 40, (3000, 2))
    g = g[np.hypot(*(g - cam.centre_enu_m[:2]).T) < 40]
    uv, ok = later.project_enu(g)
    got, _, valid = CameraLocalizer(cam).pixels_to_enu(uv[ok], res.alignment)
    rmse = float(np.sqrt(np.nanmean(np.sum((got - g[ok]) ** 2, axis=1))))
    assert rmse < max_rmse_m
    if motion == "homography":
        assert rmse > 0.15  # the model error the ray models remove
    else:
        assert np.allclose(res.alignment.rotation_rvec, (0.035, 0.0, 0.0), atol=1e-3)
        # warm update from the result stays put and is fast
        warm = aligner.align(to_gray(frame), res.alignment)
        assert warm.alignment is not None and np.allclose(warm.alignment.rotation_rvec, res.alignment.rotation_rvec, atol=2e-4)
        # map_points agrees with localizing through the turned camera
        std_px = res.alignment.map_points(uv[ok][:50], cam)
        direct, _, _ = CameraLocalizer(cam).pixels_to_enu(std_px)
        assert np.nanmax(np.abs(direct - got[:50])) < 1e-6


def test_ray_model_warp_path_matches_point_path(standard, tilted):
    std, _ = standard
    cam, later, frame = tilted
    from msight_edge_perception.geometry.align import make_aligner

    a = make_aligner(std, AlignmentConfig(motion="rotation", exclude_vegetation=False), cam.circle, cam).align(to_gray(frame)).alignment
    g = cam.centre_enu_m[:2] + np.random.default_rng(4).uniform(-25, 25, (60, 2))
    uv_f, ok = later.project_enu(g)
    warped = warp_frame(frame, a, cam)
    # a ground point seen at uv_f in the frame appears in the warped frame where the standard camera sees it
    uv_s, _ = cam.project_enu(g[ok])
    loc = CameraLocalizer(cam)
    via_warp, _, _ = loc.pixels_to_enu(uv_s)
    via_points, _, _ = loc.pixels_to_enu(uv_f[ok], a)
    assert np.nanmax(np.hypot(*(via_warp - via_points).T)) < 0.05
    patch_std = cv2.cvtColor(std, cv2.COLOR_BGR2GRAY)[300:660, 400:880].astype(float)
    patch_w = cv2.cvtColor(warped, cv2.COLOR_BGR2GRAY)[300:660, 400:880].astype(float)
    assert np.corrcoef(patch_std.ravel(), patch_w.ravel())[0, 1] > 0.95


def test_another_cameras_view_is_refused(standard, syn_site):
    std, cam = standard
    _, data, _ = syn_site
    other = cv2.imread(str(data / "standard" / "nw_std.png"))  # the NW camera: same ground, other place
    res = EccAligner(std, AlignmentConfig(exclude_vegetation=False), cam.circle, cam).align(to_gray(other))
    assert res.alignment is None
    assert any(word in res.message for word in ("correlation", "shift", "scale", "converge"))
