"""``msight eval detection``: AP JSON and preview on a labelled set, counts and previews on real frames."""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path

import cv2
import pytest

from msight_edge_perception.detection import cli
from tests.detection.helpers import image_with_box, write_coco

BLUEISH, REDDISH = (255, 200, 200), (200, 200, 255)
REAL_SITE = Path(__file__).resolve().parents[3] / "shared" / "real-site"


def run_cli(argv: list[str], capsys: pytest.CaptureFixture) -> tuple[int, str, str]:
    parser = argparse.ArgumentParser()
    cli.register(parser)
    args = parser.parse_args(argv)
    rc = args.handler(args)
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_eval_json_and_preview(tmp_path: Path, synthetic_model: Path, capsys: pytest.CaptureFixture) -> None:
    # The synthetic model puts a 32 px box (stride 16 at ratio 0.5) centred on the top-left corner of a
    # bright cell: painted (32, 32, 64, 64) -> box (16, 16, 48, 48). The last VRU is never detected.
    samples = [(image_with_box((32, 32, 64, 64), BLUEISH), [([16, 16, 48, 48], 1)]),
               (image_with_box((64, 32, 96, 64), REDDISH), [([48, 16, 80, 48], 3)]),
               (image_with_box((32, 32, 64, 64), BLUEISH), [([16, 16, 48, 48], 1), ([0, 64, 16, 80], 3)])]  # fmt: skip
    root = write_coco(tmp_path / "val", samples)
    preview = tmp_path / "p.png"
    rc, out, _ = run_cli(["--data", str(root), "--model", str(synthetic_model), "--json", "--preview", str(preview)], capsys)
    assert rc == 0
    m = json.loads(out)
    assert m["images"] == 3 and m["ground_truth_boxes"] == {"car": 2, "truck_bus_trailer": 0,
                                                            "motorcyclist_cyclist_pedestrian": 2}  # fmt: skip
    assert m["ap50"]["truck_bus_trailer"] is None
    assert 0.0 < m["ap50"]["car"] <= 1.0 and 0.0 <= m["ap50"]["motorcyclist_cyclist_pedestrian"] < 1.0
    assert cv2.imread(str(preview)) is not None


def test_eval_errors_are_exit_2_with_a_message(tmp_path: Path, synthetic_model: Path, capsys: pytest.CaptureFixture) -> None:
    rc, _, err = run_cli(["--data", str(tmp_path / "none"), "--model", str(synthetic_model)], capsys)
    assert rc == 2 and "data set not found" in err
    rc, _, err = run_cli(["--data", str(tmp_path), "--model", str(tmp_path / "missing.onnx")], capsys)
    assert rc == 2 and "error" in err


def test_frames_mode_counts_and_previews(tmp_path: Path, synthetic_model: Path, capsys: pytest.CaptureFixture) -> None:
    for cam in ("NE", "NW", "SE", "SW"):
        (tmp_path / "frames" / cam).mkdir(parents=True)
        for i in range(3):
            cv2.imwrite(str(tmp_path / "frames" / cam / f"{i}.jpg"), image_with_box((32, 32, 64, 64), BLUEISH))
    (tmp_path / "frames" / "SW" / "1.jpg").write_bytes(b"corrupt")  # counted as skipped, not a crash
    rc, out, _ = run_cli(["--frames", str(tmp_path / "frames"), "--model", str(synthetic_model), "--json",
                          "--preview-dir", str(tmp_path / "prev")], capsys)  # fmt: skip
    assert rc == 0
    r = json.loads(out)
    assert r["frame_sets"] == 3 and r["per_camera"]["SW"]["skipped"] == 1
    assert r["per_camera"]["NE"]["mean_per_frame"]["car"] >= 1
    assert len(r["previews"]) == 1 and Path(r["previews"][0]).is_file()


@pytest.mark.skipif(not REAL_SITE.is_dir(), reason=f"real-site data not found at {REAL_SITE}")
def test_real_site_frames_run(tmp_path: Path, synthetic_model: Path, capsys: pytest.CaptureFixture) -> None:
    frames = tmp_path / "frames"
    for cam in ("NE", "NW", "SE", "SW"):
        (frames / cam).mkdir(parents=True)
        for p in sorted((REAL_SITE / "frames" / cam).glob("*.jpg"))[:2]:
            shutil.copy(p, frames / cam / p.name)
    rc, out, _ = run_cli(["--frames", str(frames), "--model", str(synthetic_model), "--json"], capsys)
    assert rc == 0 and json.loads(out)["frame_sets"] == 2


@pytest.mark.parametrize(
    "argv",
    [["--max-images", "-1"], ["--max-images", "0"], ["--threads", "0"], ["--confidence", "1.5"], ["--confidence", "nan"],
     ["--preview", "/dev/null/p.png"], ["--preview-dir", "/dev/null/previews"]],
)  # fmt: skip
def test_bad_numbers_and_outputs_are_argument_errors(argv: list[str], tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    """--max-images -1 silently dropped the last image; 0 scored nothing; an unwritable preview was a traceback at the end."""
    parser = argparse.ArgumentParser()
    cli.register(parser)
    with pytest.raises(SystemExit) as info:
        parser.parse_args(["--data", str(tmp_path), *argv])
    assert info.value.code == 2 and f"error: argument {argv[0]}" in capsys.readouterr().err
