"""``msight calibrate`` and ``msight eval geometry`` end to end on a synthetic site."""

from __future__ import annotations

import argparse
import json
import shutil

import cv2
import numpy as np
import pytest

from msight_edge_perception.geometry.cli import register_calibrate, register_eval_geometry
from msight_shared.camera import load_calibration
from msight_shared.config_errors import ConfigError


def _run(register, argv, capsys) -> tuple[int, str]:
    parser = argparse.ArgumentParser()
    register(parser)
    args = parser.parse_args(argv)
    code = args.handler(args)
    return code, capsys.readouterr().out


@pytest.fixture(scope="module")
def site_copy(syn_site, tmp_path_factory):
    site_yaml, data, truth = syn_site
    dst = tmp_path_factory.mktemp("clisite") / "syn"
    shutil.copytree(site_yaml.parent, dst)
    return dst / "site.yaml", data, truth


def test_calibrate_writes_files_and_reports(site_copy, capsys, tmp_path):
    site_yaml, data, truth = site_copy
    code, _ = _run(register_calibrate, ["--site", str(site_yaml), "--data-root", str(data), "--camera", "NE"], capsys)
    assert code == 0
    cal = load_calibration(site_yaml.parent / "calibration" / "NE.json")
    assert cal.fit is not None and cal.fit.landmarks == 20 and len(cal.residuals) == 20
    assert np.linalg.norm(np.array(cal.camera_centre_enu_m[:2]) - truth["NE"].centre_enu_m[:2]) < 0.3
    code, out = _run(register_calibrate, ["--site", str(site_yaml), "--data-root", str(data), "--report", "--json"], capsys)
    rows = {r["camera"]: r for r in json.loads(out)["cameras"]}
    assert code == 0 and set(rows) == {"NE", "NW"}  # NW has no file yet: fitted in memory
    for r in rows.values():
        assert {"landmarks", "rmse_m", "loo_rmse_m", "max_m"} <= set(r)
        assert 0 < r["rmse_m"] <= r["max_m"] and r["loo_rmse_m"] < 0.5
    assert not (site_yaml.parent / "calibration" / "NW.json").exists()


def test_overlay_is_written_and_shows_the_basemap(site_copy, capsys, tmp_path):
    site_yaml, data, _ = site_copy
    out = tmp_path / "ov.png"
    code, _ = _run(register_calibrate, ["--site", str(site_yaml), "--data-root", str(data), "--camera", "NE", "--overlay", str(out)], capsys)
    assert code == 0
    img = cv2.imread(str(out))
    ref = cv2.imread(str(data / "standard" / "ne_std.png"))
    assert img.shape == ref.shape
    # A calibrated blend of a rendering with its own basemap is nearly the rendering itself.
    yy, xx = np.mgrid[0:960, 0:1280]
    inner = np.hypot(xx - 630, yy - 480) < 300
    assert np.median(np.abs(img.astype(int) - ref.astype(int))[inner]) < 12


def test_overlay_needs_one_camera(site_copy, capsys, tmp_path):
    site_yaml, data, _ = site_copy
    code, _ = _run(register_calibrate, ["--site", str(site_yaml), "--data-root", str(data), "--overlay", str(tmp_path / "x.png")], capsys)
    assert code == 2


def test_eval_geometry_reports_all_three_parts(site_copy, capsys, tmp_path):
    site_yaml, data, _ = site_copy
    md = tmp_path / "geo.md"
    code, out = _run(register_eval_geometry, ["--site", str(site_yaml), "--data-root", str(data), "--json", "--markdown", str(md)], capsys)
    assert code == 0
    res = json.loads(out)
    assert {r["camera"] for r in res["calibration"]} == {"NE", "NW"}
    for row in res["alignment"]:
        assert row["without_rmse_m"] > 0.2  # the later view is turned
        for motion in ("homography", "affine"):
            assert row["with"][motion]["rmse_m"] < row["june_rmse_m"] + 0.1
        fit = row["landmark_fit"]["rotation"]  # the view is a turn: the turn fitted to its landmarks explains it
        assert fit["rmse_m"] < row["june_rmse_m"] + 0.1 and fit["loo_rmse_m"] >= fit["rmse_m"] and fit["turn_deg"] > 0.5
    pair = res["cross_camera"]["june_standard"]["pairs"][0]
    assert pair["tiles"] >= 5 and pair["median_m"] < 0.3
    assert "## Alignment" in md.read_text()


@pytest.mark.parametrize("offset_m", [0.0, 0.6])
def test_cross_camera_tiles_measure_a_known_offset(syn_site, offset_m):
    from msight_edge_perception.geometry.evaluate import tile_shifts
    from msight_shared.camera import FisheyeCamera

    _, data, truth = syn_site
    ne, nw = truth["NE"], truth["NW"]
    moved = FisheyeCamera(nw.intrinsics, nw.rotation, nw.centre_enu_m + [offset_m, 0.0, 0.0], nw.image_size_px, nw.circle)
    img_ne = cv2.imread(str(data / "standard" / "ne_std.png"))
    img_nw = cv2.imread(str(data / "standard" / "nw_std.png"))
    tiles = tile_shifts(ne, img_ne, moved, img_nw)
    shifts = np.array([t["shift_m"] for t in tiles])
    assert len(shifts) >= 10
    assert abs(np.median(shifts) - offset_m) < 0.1
    # direction: camera NW, moved east, puts the same paint further east
    assert abs(np.median([t["de_m"] for t in tiles]) - offset_m) < 0.1
    assert abs(np.median([t["dn_m"] for t in tiles])) < 0.1


def test_an_unknown_camera_is_a_clear_error(site_copy, capsys):
    site_yaml, data, _ = site_copy
    parser = argparse.ArgumentParser()
    register_calibrate(parser)
    args = parser.parse_args(["--site", str(site_yaml), "--data-root", str(data), "--camera", "ZZ", "--report"])
    assert args.handler(args) == 2
    assert "unknown camera ZZ" in capsys.readouterr().err  # was a KeyError traceback


@pytest.mark.parametrize(
    ("register", "argv"),
    [(register_calibrate, ["--residual-scale", "nan"]), (register_calibrate, ["--residual-scale", "0"]),
     (register_eval_geometry, ["--motions", "bogus"]), (register_eval_geometry, ["--motions", ","])],
)  # fmt: skip
def test_bad_numbers_and_unknown_motions_are_argument_errors(register, argv, capsys):
    parser = argparse.ArgumentParser()
    register(parser)
    with pytest.raises(SystemExit) as info:
        parser.parse_args(argv)
    assert info.value.code == 2 and "error: argument" in capsys.readouterr().err


def test_a_repeated_camera_is_fitted_once(site_copy, capsys, tmp_path):
    """Was two rows for NE in --json, and '--overlay needs exactly one --camera' for --camera NE --camera NE."""
    site_yaml, data, _ = site_copy
    common = ["--site", str(site_yaml), "--data-root", str(data), "--camera", "NE", "--camera", "NE"]
    code, out = _run(register_calibrate, [*common, "--report", "--json"], capsys)
    assert code == 0 and [r["camera"] for r in json.loads(out)["cameras"]] == ["NE"]
    code, _ = _run(register_calibrate, [*common, "--overlay", str(tmp_path / "ov.png")], capsys)
    assert code == 0 and (tmp_path / "ov.png").is_file()


def test_the_overlay_never_overwrites_an_input(site_copy, capsys):
    site_yaml, data, _ = site_copy
    ref = data / "standard" / "ne_std.png"
    before = ref.read_bytes()
    with pytest.raises(ConfigError, match="--overlay"):
        _run(register_calibrate, ["--site", str(site_yaml), "--data-root", str(data), "--camera", "NE", "--overlay", str(ref)], capsys)
    assert ref.read_bytes() == before  # was overwritten by the overlay drawn on it


@pytest.mark.parametrize(
    ("register", "flag", "name"),
    [(register_calibrate, "--overlay", "a.txt/ov.png"), (register_calibrate, "--overlay", "ov.txt"),
     (register_eval_geometry, "--markdown", "a.txt/geo.md")],
)  # fmt: skip
def test_an_output_that_cannot_be_written_is_an_argument_error(register, flag, name, capsys, tmp_path):
    """Were tracebacks (FileExistsError; cv2.error 'could not find a writer') after the fit or evaluation."""
    (tmp_path / "a.txt").write_text("x")
    parser = argparse.ArgumentParser()
    register(parser)
    with pytest.raises(SystemExit) as info:
        parser.parse_args([flag, str(tmp_path / name)])
    assert info.value.code == 2 and f"error: argument {flag}" in capsys.readouterr().err


def test_motions_parse_to_the_known_models():
    parser = argparse.ArgumentParser()
    register_eval_geometry(parser)
    assert parser.parse_args(["--motions", "affine, rotation"]).motions == ("affine", "rotation")
    assert parser.parse_args([]).motions == ("homography", "affine", "rotation", "rotation+centre")
