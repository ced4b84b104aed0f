"""The edge service gives each real camera its clutter mask (the alignment settings' polygons)."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from msight_edge_perception.service import EdgeService
from msight_edge_perception.settings import EdgeSettings

REPO = Path(__file__).resolve().parents[2]
SITE = REPO / "sites" / "state-ellsworth"


def test_every_real_camera_gets_its_clutter_mask():
    svc = EdgeService(EdgeSettings(site=SITE / "site.yaml"))
    for cam, model in svc.pipeline.cameras.items():
        assert model.clutter is not None and model.clutter.image_hw == model.frame_hw, cam
        assert "clutter" not in svc.workers[cam].problems


@pytest.mark.parametrize("alignment", ["clutter_polygons_px: 7\n",
                                       # an empty polygon (and one of two points) made fillPoly raise cv2.error: no service
                                       "clutter_polygons_px: [[[1, 2], [3, 4], [5, 9]], []]\n",
                                       "clutter_polygons_px: [[[1, 2], [3, 4]]]\n",
                                       "clutter_polygons_px: [[[1, 2], [3, .nan], [5, 9]]]\n"])
def test_a_malformed_alignment_file_costs_the_mask_not_the_camera(tmp_path, alignment):
    site = tmp_path / "site"
    shutil.copytree(SITE, site, ignore=shutil.ignore_patterns("twin"))
    text = (site / "site.yaml").read_text().replace("../../../shared/", str(REPO.parent / "shared") + "/")
    (site / "site.yaml").write_text(text)
    (site / "calibration" / "NW.alignment.yaml").write_text(alignment)
    if not (REPO.parent / "shared" / "real-site").is_dir():
        pytest.skip("../shared/real-site is not beside the repository")
    svc = EdgeService(EdgeSettings(site=site / "site.yaml"))
    assert "NW" in svc.pipeline.cameras and svc.pipeline.cameras["NW"].clutter is None
    assert "clutter mask off" in svc.workers["NW"].problems["clutter"]
    assert svc.pipeline.cameras["NE"].clutter is not None
