"""The committed calibrations of the real site: fresh, physical, and alignment on real later views.

Needs ../shared/real-site (the real footage beside the repository); skipped where it is absent.
"""

from __future__ import annotations

import numpy as np
import pytest

from msight_edge_perception.geometry.paths import default_real_site_root, repo_root

REAL = default_real_site_root()
SITE = repo_root() / "sites" / "state-ellsworth"
pytestmark = pytest.mark.skipif(not (REAL / "standard").is_dir(), reason=f"real footage not found at {REAL}")
CAMERAS = ["NE", "NW", "SE", "SW"]
ISLAND_CENTRE_EN_M = (-3.6, -2.3)
CORNER_SIGN = {"NE": (1, 1), "NW": (-1, 1), "SE": (1, -1), "SW": (-1, -1)}


@pytest.fixture(scope="module")
def site():
    from msight_edge_perception.geometry.paths import resolve_site

    return resolve_site("state-ellsworth")


@pytest.mark.parametrize("cam_id", CAMERAS)
def test_calibration_is_fresh_and_physical(site, cam_id):
    from msight_edge_perception.geometry.workflow import CameraFiles, sha256_of
    from msight_shared.camera import load_calibration

    files = CameraFiles.of(site, cam_id, REAL)
    if not files.landmarks.exists():
        pytest.skip(f"no landmark file for {cam_id} yet")
    cal = load_calibration(files.calibration)
    assert cal.fit is not None
    assert cal.fit.landmarks_sha256 == sha256_of(files.landmarks), "landmarks changed: run msight calibrate --site state-ellsworth"
    cam = cal.camera()
    east, north = cam.centre_enu_m[0] - ISLAND_CENTRE_EN_M[0], cam.centre_enu_m[1] - ISLAND_CENTRE_EN_M[1]
    se, sn = CORNER_SIGN[cam_id]
    assert east * se > 10 and north * sn > 10  # on its own corner, off the roundabout
    assert 8.0 < cam.height_m < 14.0  # a ~10 m pole
    assert cam.rotation[2, 2] < -0.9  # looking down
    # every landmark's pixel lands on the ground, within 2 m of its basemap position
    pos, ok = cam.pixels_to_enu(np.array([r.pixel for r in cal.residuals]))
    assert ok.all()
    assert np.hypot(*(pos - np.array([r.enu_m for r in cal.residuals])).T).max() < 2.0


@pytest.mark.parametrize("cam_id", CAMERAS)
def test_december_alignment_converges_and_keeps_the_error(site, cam_id):
    from msight_edge_perception.geometry.align import load_alignment_config, make_aligner
    from msight_edge_perception.geometry.evaluate import later_view_image
    from msight_edge_perception.geometry.localize import CameraLocalizer
    from msight_edge_perception.geometry.workflow import CameraFiles, load_camera_landmarks, read_image
    from msight_shared.camera import load_calibration

    files = CameraFiles.of(site, cam_id, REAL)
    if not files.landmarks.exists():
        pytest.skip(f"no landmark file for {cam_id} yet")
    lms, _, _ = load_camera_landmarks(site, files)
    ids, px, enu = lms.later("2023-12")
    if not ids:
        pytest.skip(f"{cam_id}: no landmarks re-located in the December 2023 frames")
    cal = load_calibration(files.calibration)
    cam = cal.camera()
    cfg = load_alignment_config(files.alignment)
    _, gray = later_view_image(REAL, lms.file.later_views["2023-12"], cfg.median_frames, cfg.sample_every)
    res = make_aligner(read_image(REAL / cal.reference_image), cfg, cam.circle, cam).align(gray)
    assert res.alignment is not None, res.message
    loc = CameraLocalizer(cam)
    june = {r.id: r.residual_m for r in cal.residuals}
    june_rmse = float(np.sqrt(np.mean([june[i] ** 2 for i in ids])))
    aligned, _, _ = loc.pixels_to_enu(px, res.alignment)
    raw, _, _ = loc.pixels_to_enu(px)
    rmse = float(np.sqrt(np.nanmean(np.sum((aligned - enu) ** 2, axis=1))))
    rmse_raw = float(np.sqrt(np.nanmean(np.sum((raw - enu) ** 2, axis=1))))
    assert rmse < june_rmse + 0.15
    assert rmse < rmse_raw + 0.05  # never (much) worse than not aligning
