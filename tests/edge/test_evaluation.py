"""The twin evaluation: windows, the truth-box ablation end to end on one short trip, the commands."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from msight_edge_perception.evaluation.capture import CaptureConfig, plan_windows
from msight_edge_perception.evaluation.replay import TruthNoise, replay, score
from msight_edge_perception.evaluation.report import probe_points, tracking_markdown, trip_figure
from msight_edge_perception.metrics import MetricsConfig, PerceivedFrame, TruthTrajectory
from tests.edge.conftest import SITE_YAML

MSIGHT = str(Path(sys.executable).parent / "msight")


@pytest.mark.parametrize(
    ("spans", "expected"),
    [
        ({"a": (10.0, 20.0)}, [(["a"], 6.0, 21.2)]),
        ({"a": (10.0, 20.0), "b": (22.0, 30.0)}, [(["a", "b"], 6.0, 31.2)]),  # overlapping rolls merge
        ({"a": (10.0, 20.0), "b": (40.0, 50.0)}, [(["a"], 6.0, 21.2), (["b"], 36.0, 51.2)]),
        ({"a": (1.0, 5.0)}, [(["a"], 0.0, 6.2)]),  # clipped at the recording start
    ],
)
def test_windows_cover_each_trip_with_its_rolls(spans, expected) -> None:  # noqa: ANN001
    cfg = CaptureConfig(seed=1, site_yaml=SITE_YAML)
    got = plan_windows(spans, cfg, duration_s=600.0)
    assert [names for names, _ in got] == [names for names, _, _ in expected]
    for (_, times), (_, t0, t1) in zip(got, expected, strict=True):
        assert times[0] == pytest.approx(t0)
        assert times[-1] <= t1 + 1e-9 and times[-1] > t1 - 0.4
        assert np.allclose(np.diff(times), 0.4)


def test_probe_points_take_the_object_nearest_the_truth() -> None:
    t = np.array([0, 1_000_000_000], dtype=np.int64)
    truth = TruthTrajectory(t, np.array([[0.0, 0.0], [10.0, 0.0]]), np.array([90.0, 90.0]))
    frames = [PerceivedFrame(500_000_000, np.array([1, 2]), np.array([[5.2, 0.1], [5.0, 3.5]])),
              PerceivedFrame(900_000_000, np.array([3]), np.array([[30.0, 0.0]]))]  # fmt: skip
    pts, ids = probe_points(truth, frames, MetricsConfig())
    assert ids.tolist() == [1] and np.allclose(pts, [[5.2, 0.1]])


@pytest.fixture(scope="module")
def short_spec(tmp_path_factory: pytest.TempPathFactory):  # noqa: ANN201
    """Trip 7 (a short right turn), truth only, cameras exactly as calibrated (no drift: no alignment)."""
    pytest.importorskip("msight_sim")
    from msight_edge_perception.evaluation.run import EvalSpec

    return EvalSpec(site_yaml=SITE_YAML, seed=5, detector="truth", predictor="cv", trips=("probe7",), align=False,
                    drift=False, pre_roll_s=2.0, cache_dir=tmp_path_factory.mktemp("cache"))  # fmt: skip


@pytest.fixture(scope="module")
def short_capture(short_spec):  # noqa: ANN001, ANN201
    from msight_edge_perception.evaluation.run import capture_for

    return capture_for(short_spec)[0]


def test_truth_box_ablation_scores_a_trip_end_to_end(short_capture, tmp_path: Path) -> None:  # noqa: ANN001
    noise = TruthNoise(miss_rate=0.0, false_alarms_per_frame=0.0, centre_sigma_px=0.5)
    run = replay(short_capture, ["NE", "NW", "SE", "SW"], "truth", predictor="cv", noise=noise)
    m = score(short_capture, run)["per_trip"]["probe7"]
    assert m["gt_dets"] >= 15
    assert m["fn_rate"] <= 0.1 and m["fp_rate"] <= 0.05 and m["mota"] >= 0.85
    assert m["lat_error_m"] < 0.5 and m["id_switches"] <= 1
    assert m["predictions"] > 0 and m["fde_lat_m"] is not None
    # Losing every camera but one hurts: the metrics must be able to say so.
    one = score(short_capture, replay(short_capture, ["NE"], "truth", predictor="cv", noise=noise))["per_trip"]["probe7"]
    assert one["fn_rate"] >= m["fn_rate"]


def test_noise_is_what_the_ablation_says(short_capture) -> None:  # noqa: ANN001
    clean = score(short_capture, replay(short_capture, ["NE", "NW", "SE", "SW"], "truth", predictor="cv",
                                        noise=TruthNoise(miss_rate=0.0, false_alarms_per_frame=0.0, centre_sigma_px=0.0)))  # fmt: skip
    blind = score(short_capture, replay(short_capture, ["NE", "NW", "SE", "SW"], "truth", predictor="cv",
                                        noise=TruthNoise(miss_rate=1.0)))  # fmt: skip
    assert clean["overall"]["fn_rate"] < 0.15
    assert blind["overall"]["fn_rate"] == 1.0 and blind["overall"]["mota"] == 0.0


def test_markdown_and_figure(short_capture, tmp_path: Path) -> None:  # noqa: ANN001
    pytest.importorskip("matplotlib")
    from msight_edge_perception.evaluation.replay import trip_frames

    run = replay(short_capture, ["NE", "SW"], "truth", predictor="cv")
    metrics = score(short_capture, run)
    result = {"seed": 5, "cameras": ["NE", "SW"], "detector": "truth", "predictor": run.predictor, "geometry": "plausible",
              "per_trip": metrics["per_trip"], **metrics["overall"]}  # fmt: skip
    md = tracking_markdown(result)
    assert "| MSight (paper, field test) | NE + SW |" in md and "| probe7 |" in md
    png = trip_figure(trip_frames(short_capture, run), tmp_path / "trips.png", "test")
    assert png is not None and png.stat().st_size > 10_000


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["eval", "tracking", "--seed", "1", "--cameras", "NE,XX", "--detector", "truth"], "--cameras"),
        (["eval", "tracking", "--seed", "1", "--model", "/nonexistent.onnx"], "no detector model"),
        (["eval", "prediction", "--seed", "1", "--detector", "truth", "--baselines", "lstm"], "--baselines"),
        (["eval", "tracking", "--seed", "1", "--low-confidence", "0.5"], "--low-confidence"),
        (["eval", "tracking", "--seed", "1", "--low-confidence", "0.01"], "--low-confidence"),
        # were tracebacks from numpy (negative seed) or the run (a negative sleep), or NaN-drifted cameras
        (["eval", "tracking", "--seed", "-1", "--detector", "truth"], "--seed"),
        (["eval", "prediction", "--seed", "1", "--detector", "truth", "--drift-days", "nan"], "--drift-days"),
        (["eval", "phase1", "--seed", "-3"], "--seed"),
        (["eval", "phase1", "--seconds", "-1"], "--seconds"),
        (["eval", "phase1", "--runs", "0"], "--runs"),  # was an empty result with exit status 0
        # were an all-null result with exit status 0 (no trip of that name: nothing rendered)
        (["eval", "tracking", "--seed", "1", "--detector", "truth", "--no-cache", "--no-align", "--trips", "probe7,probe99"], "probe99"),
        (["eval", "prediction", "--seed", "1", "--detector", "truth", "--no-cache", "--no-align", "--trips", ","], "--trips"),
        # was a traceback (NotADirectoryError) once the whole evaluation had run
        (["eval", "tracking", "--seed", "1", "--detector", "truth", "--no-cache", "--no-align", "--trips", "probe7",
          "--out", "/dev/null/out"], "--out"),
    ],
)
def test_eval_commands_refuse_bad_input_in_one_line(argv: list[str], message: str) -> None:
    proc = subprocess.run([MSIGHT, *argv], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert message in proc.stderr.strip().splitlines()[-1]


def test_eval_tracking_json_has_the_paper_keys(short_spec, short_capture, tmp_path: Path) -> None:  # noqa: ANN001
    """Same spec as the fixture: the capture comes from its cache (no second render)."""
    from msight_edge_perception.evaluation.run import tracking_result

    result = tracking_result(short_spec, ["NE", "NW", "SE", "SW"], tmp_path)
    assert result["timing_s"]["render_s"] == short_capture.timing_s["render_s"], "read from the cache"
    for key in ("fn_rate", "fp_rate", "lat_error_m", "lon_error_m", "id_switches", "longest_track_pct", "mota"):
        assert key in result and key in result["per_trip"]["probe7"]
    assert "ABLATION" in result["detector"]
    json.dumps(result)
    assert (tmp_path / "tracking-NE-NW-SE-SW-seed5-truth.md").is_file()
