"""The commands: streams readable like footage, datasets, previews, determinism, and bad input."""

from __future__ import annotations

import hashlib
import json
import threading
from pathlib import Path

import pytest

from msight_cli.main import main
from tests.sim.conftest import needs_basemap

RENDER = ["sim", "render", "--seed", "3", "--cameras", "SE", "--calibration", "plausible", "--start", "290", "--fps", "5"]


def _digest(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def clip(tmp_path_factory) -> Path:
    if not (Path(__file__).resolve().parents[3] / "shared" / "real-site" / "basemap").is_dir():
        pytest.skip("basemap not found (../shared/real-site)")
    out = tmp_path_factory.mktemp("clip") / "run"
    assert main([*RENDER, "--seconds", "0.4", "--out", str(out)]) == 0
    return out


def test_clip_layout_and_truth(clip):
    frames = sorted((clip / "SE").glob("*.jpg"))
    assert len(frames) == 2
    lines = [json.loads(x) for x in (clip / "truth.jsonl").read_text().splitlines()]
    assert len(lines) == 2 and all(line["camera"] == "SE" for line in lines)
    coco = json.loads((clip / "coco.json").read_text())
    assert [c["name"] for c in coco["categories"]] == ["car", "truck", "other"]
    assert len(coco["images"]) == 2 and coco["annotations"]
    manifest = json.loads((clip / "manifest.json").read_text())
    assert manifest["cameras"] == {"SE": "plausible"}
    assert (clip / "probe_trips.csv.gz").is_file()


def test_frames_read_like_recorded_footage(clip):
    sources = pytest.importorskip("msight_edge_perception.sources")
    frames = sorted((clip / "SE").glob("*.jpg"))
    stamps = [sources.capture_time_from_name(p.name) for p in frames]
    assert all(s is not None for s in stamps) and stamps[1] - stamps[0] == pytest.approx(0.2e9, abs=1e3)
    src = sources.FolderSource("SE", clip / "SE", fps=50.0, loop=False, expected_hw=(960, 1280))
    got = list(src.frames(threading.Event()))
    assert len(got) == 2 and got[0].capture_ns == stamps[0]


def test_same_seed_same_bytes(clip, tmp_path):
    again = tmp_path / "again"
    assert main([*RENDER, "--seconds", "0.4", "--out", str(again)]) == 0
    assert _digest(again) == _digest(clip)


@needs_basemap
def test_dataset_is_balanced_and_repeatable(tmp_path):
    args = ["sim", "dataset", "--images", "8", "--seed", "4", "--calibration", "plausible"]
    a, b = tmp_path / "a", tmp_path / "b"
    assert main([*args, "--out", str(a)]) == 0
    assert main([*args, "--out", str(b)]) == 0
    assert _digest(a) == _digest(b)
    coco = json.loads((a / "annotations.json").read_text())
    cams = [im["camera"] for im in coco["images"]]
    assert cams.count("NE") == 4 and cams.count("NW") == 4
    assert {im["time_stratum"] for im in coco["images"]} == {0, 1} and {im["drift_stratum"] for im in coco["images"]} == {0, 3}
    assert all(0 <= ann["visible_fraction"] <= 1 for ann in coco["annotations"])


def test_dataset_can_leave_out_the_probe_trips(tmp_path):
    """With --exclude-probe-trips no image is drawn from a probe trip (the tracking evaluation's traffic)."""
    from msight_sim.dataset import plan, probe_spans
    from msight_sim.recording import load_recording

    rec = load_recording(Path(__file__).resolve().parents[2] / "sites/state-ellsworth/twin/traffic.npz")
    spans = probe_spans(rec)
    assert len(spans) == 8 and all(b - a > 10 for a, b in spans)
    instants = [it["t_s"] for it in plan(400, 9, ["NE", "NW", "SE", "SW"], rec.duration_s, spans)]
    assert not any(a <= t <= b for t in instants for a, b in spans)
    everywhere = [it["t_s"] for it in plan(400, 9, ["NE", "NW", "SE", "SW"], rec.duration_s)]
    assert any(a <= t <= b for t in everywhere for a, b in spans)  # the default draws from the whole recording
    out = tmp_path / "d"
    assert main(["sim", "dataset", "--images", "4", "--seed", "4", "--calibration", "plausible",
                 "--exclude-probe-trips", "--out", str(out)]) == 0  # fmt: skip
    manifest = json.loads((out / "manifest.json").read_text())
    assert len(manifest["excluded_recording_s"]) == 8
    for im in json.loads((out / "annotations.json").read_text())["images"]:
        assert not any(a <= im["recording_t_s"] <= b for a, b in manifest["excluded_recording_s"])


@needs_basemap
def test_preview_png(tmp_path):
    out = tmp_path / "p.png"
    assert main(["sim", "render", "--seed", "1", "--seconds", "1", "--cameras", "SE,SW", "--calibration", "plausible",
                 "--preview", str(out)]) == 0  # fmt: skip
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(("extra", "message"), [
    (["--cameras", "XX", "--seconds", "1"], "no camera 'XX'"),
    (["--seconds", "0"], "seconds must be"),
    (["--seconds", "100000"], "seconds must be"),
    (["--seconds", "1", "--fps", "25"], "fps must be"),
])
def test_bad_render_input_is_a_clear_error_and_writes_nothing(tmp_path, capsys, extra, message):
    out = tmp_path / "out"
    args = ["sim", "render", "--seed", "1", "--calibration", "plausible", "--out", str(out), *extra]
    assert main(args) == 2
    assert message in capsys.readouterr().err
    assert not out.exists() and list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("seed", ["-1", str(2**31)])
def test_seed_out_of_range(tmp_path, capsys, seed):
    assert main(["sim", "render", "--seed", seed, "--seconds", "1", "--out", str(tmp_path / "o")]) == 2
    assert "seed must be" in capsys.readouterr().err


def test_bad_recording_is_a_clear_error(tmp_path, capsys):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"PK\x03\x04 not really a zip")
    assert main(["sim", "render", "--seed", "1", "--seconds", "1", "--recording", str(bad), "--out", str(tmp_path / "o")]) == 2
    assert "unreadable recording" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_existing_output_is_not_clobbered(tmp_path, capsys):
    out = tmp_path / "o"
    out.mkdir()
    (out / "keep.txt").write_text("x")
    assert main(["sim", "dataset", "--images", "1", "--seed", "1", "--out", str(out)]) == 2
    assert "not empty" in capsys.readouterr().err
    assert (out / "keep.txt").read_text() == "x"


def test_traffic_minutes_out_of_range(tmp_path, capsys):
    assert main(["sim", "traffic", "--seed", "1", "--minutes", "500", "--out", str(tmp_path / "r.npz")]) == 2
    assert "minutes must be" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("argv", [
    ["sim", "render", "--seed", "1", "--seconds", "1", "--out", "{file}"],
    ["sim", "render", "--seed", "1", "--seconds", "1", "--out", "{file}/sub"],
    ["sim", "render", "--seed", "1", "--seconds", "1", "--preview", "{dir}"],
    ["sim", "render", "--seed", "1", "--seconds", "1", "--preview", "{dir}/p.txt"],
    ["sim", "dataset", "--images", "1", "--seed", "1", "--out", "{file}"],
    ["sim", "trips", "--out", "{dir}"],
    ["sim", "trips", "--out", "{file}/t.csv.gz"],
    ["sim", "traffic", "--seed", "1", "--minutes", "1", "--out", "{dir}"],
    ["sim", "traffic", "--seed", "1", "--minutes", "1", "--out", "{dir}/r.npz", "--trips-out", "{file}/t.csv.gz"],
])
def test_unusable_output_path_is_an_argument_error(tmp_path, capsys, argv):
    """An output that is a file where a folder is needed (or the other way round) is refused when the
    arguments are parsed, not a traceback after the work (or, for traffic, after the SUMO run)."""
    (tmp_path / "f").write_text("x")
    argv = [a.format(file=tmp_path / "f", dir=tmp_path) for a in argv]
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    assert "error: argument --" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f"]
