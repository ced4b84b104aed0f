"""Predictor training code: scenes from trajectories, the paper's model and loss, ONNX export.

Needs torch (the training extra); the runtime tests (test_predictor_runtime.py) prove the
service side without it.
"""

from __future__ import annotations

import argparse
import io
import json
import re
import zipfile
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("msight_train")

from msight_edge_perception.tracking import OnnxPredictor  # noqa: E402
from msight_train.predictor.dataset import Trajectories, build_scenes, load_twin_recording, split_by_time  # noqa: E402
from msight_train.predictor.export import export_onnx  # noqa: E402
from msight_train.predictor.model import (  # noqa: E402
    PredictorConfig,
    TrajectoryPredictor,
    paper_loss,
    positional_mapping,
)
from msight_train.predictor.synthetic import simulate  # noqa: E402
from msight_train.predictor.train import TrainConfig, train  # noqa: E402

TINY = PredictorConfig(d_model=32, n_layers=1, n_heads=4, d_ff=64, n_freq=3)


def line_trajectories(n_frames: int = 60) -> Trajectories:
    """Object 0: x = t m (1 m/s east) over all frames; object 1 appears at frame 30, y = 2 t."""
    rows = [(f, 0, 0.1 * f, 0.0) for f in range(n_frames)] + [(f, 1, 0.0, 0.2 * (f - 30)) for f in range(30, n_frames)]
    a = np.array(rows, float)
    return Trajectories.from_samples(a[:, 0].astype(int), a[:, 1].astype(int), a[:, 2:4], np.full(len(a), 90.0),
                                     np.zeros(2, int), n_frames)  # fmt: skip


def test_scenes_cut_past_and_future_at_0_4_s():
    scenes = build_scenes(line_trajectories(), anchor_stride=1)
    s = int(np.nonzero(scenes.anchor_frame == 25)[0][0])
    row = scenes.start[s]
    assert scenes.start[s + 1] - row == 1  # object 1 is not there yet
    assert np.allclose(scenes.past[row, :, 0], [0.5, 0.9, 1.3, 1.7, 2.1, 2.5])
    assert np.allclose(scenes.future[row, :, 0], [2.9, 3.3, 3.7, 4.1, 4.5])
    assert scenes.future_valid[row].all() and scenes.n_real_past[row] == 6


def test_young_object_history_is_extrapolated_backwards_and_future_masked():
    scenes = build_scenes(line_trajectories(), anchor_stride=1)
    s = int(np.nonzero(scenes.anchor_frame == 34)[0][0])  # object 1 seen at frames 30 and 34 only
    rows = range(scenes.start[s], scenes.start[s + 1])
    young = [r for r in rows if scenes.n_real_past[r] == 2][0]
    # Recorded at 0.0 (frame 30) and 0.8 (frame 34); the four earlier ones continue the line back.
    assert np.allclose(scenes.past[young, :, 1], [-3.2, -2.4, -1.6, -0.8, 0.0, 0.8])
    s_end = int(np.nonzero(scenes.anchor_frame == 50)[0][0])  # frames 54, 58 exist; 62, 66, 70 do not
    end_row = scenes.start[s_end]
    assert list(scenes.future_valid[end_row]) == [True, True, False, False, False]


def test_split_by_time_keeps_a_gap():
    scenes = build_scenes(simulate(120.0, seed=1))
    train_set, held = split_by_time(scenes, 0.25, gap_frames=60)
    assert train_set.n_scenes > 2 * held.n_scenes > 0
    assert train_set.anchor_frame.max() + 60 <= held.anchor_frame.min()


def test_synthetic_traffic_yields():
    """Someone stops at an entry while the ring is busy: the data has yielding in it."""
    traj = simulate(240.0, seed=2, arrivals_per_leg_s=1 / 5.0)
    speeds = np.linalg.norm(np.diff(traj.xy_m, axis=0), axis=1) / 0.1
    same_obj = np.diff(np.repeat(np.arange(len(traj.first)), traj.length)) == 0
    r = np.linalg.norm(traj.xy_m[1:], axis=1)
    stopped_at_entry = (speeds < 0.3) & same_obj & (r > 19.0) & (r < 30.0)
    assert stopped_at_entry.sum() > 10


def test_twin_recording_reader(tmp_path):
    meta = {"schema": "msight-twin-recording/1", "dt_s": 0.1, "n_frames": 3, "classes": ["sedan", "bus", "pedestrian"]}
    arrays = {"s_frame": np.array([0, 1, 2, 1], np.uint32), "s_obj": np.array([0, 0, 0, 1], np.uint32),
              "s_x_cm": np.array([0, 100, 200, 5], np.int32), "s_y_cm": np.array([0, 0, 0, 7], np.int32),
              "s_heading_cdeg": np.array([0, 0, 0, 9000], np.uint16), "obj_class": np.array([1, 2], np.uint8)}  # fmt: skip
    path = tmp_path / "traffic.npz"
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("meta.json", json.dumps(meta))
        for name, arr in arrays.items():
            buf = io.BytesIO()
            np.save(buf, arr)
            zf.writestr(f"{name}.npy", buf.getvalue())
    traj = load_twin_recording(path)
    assert list(traj.class_id) == [1, 2]  # bus -> truck/bus/trailer, pedestrian -> VRU
    assert np.allclose(traj.xy_m[:3, 0], [0.0, 1.0, 2.0])
    assert traj.heading_deg[0] == pytest.approx(90.0)  # CCW from east 0 -> clockwise from north 90
    assert traj.heading_deg[3] == pytest.approx(0.0)


def _unreadable_recordings(tmp_path):
    """A missing file, a cut-off download, a plain ``np.savez`` file (no meta.json), a directory."""
    cut = tmp_path / "cut.npz"
    cut.write_bytes((Path(__file__).resolve().parents[2] / "sites/state-ellsworth/twin/traffic.npz").read_bytes()[:50_000])
    plain = tmp_path / "plain.npz"
    np.savez(plain, s_frame=np.zeros(3, np.uint32))
    return [tmp_path / "missing.npz", cut, plain, tmp_path]


def test_unreadable_recording_is_a_value_error_naming_the_file(tmp_path):
    for path in _unreadable_recordings(tmp_path):
        with pytest.raises(ValueError, match=f"^{re.escape(str(path))}: "):
            load_twin_recording(path)


def test_unreadable_recording_is_a_clear_error_of_both_commands(tmp_path, capsys, caplog):
    """``msight train predictor`` and ``python -m msight_train.predictor.quantize`` on a recording
    that is not one: one error line naming the file and exit status 2, not a traceback."""
    from msight_cli.main import main
    from msight_train.predictor import quantize

    for path in _unreadable_recordings(tmp_path):
        caplog.clear()
        assert main(["train", "predictor", "--recording", str(path), "--out", str(tmp_path / "p.onnx"),
                     "--report", str(tmp_path / "r.json"), "--minutes", "0.01"]) == 2  # fmt: skip
        assert str(path) in caplog.text
        assert quantize.main(["--recording", str(path), "--model", str(tmp_path / "p.onnx")]) == 2
        assert str(path) in capsys.readouterr().err
    assert not (tmp_path / "p.onnx").exists()


def test_positional_mapping_is_2l_plus_1_per_value():
    x = torch.tensor([[0.25, -0.5]])
    out = positional_mapping(x, 3)
    assert out.shape == (1, 2 * 7)
    assert torch.allclose(out[0, :2], x[0])
    assert out[0, 2].item() == pytest.approx(np.sin(np.pi * 0.25))  # sin(2^0 pi x) of the first value


def test_paper_loss_by_hand():
    mean = torch.zeros(1, 1, 1, 2)
    var = torch.tensor([[[[1.0, 2.0]]]])
    target = torch.tensor([[[[1.0, 2.0]]]])
    total, l_mu, l_var = paper_loss(mean, var, target, torch.ones(1, 1, 1, dtype=torch.bool))
    assert l_mu.item() == pytest.approx(1.0 + 4.0)
    assert l_var.item() == pytest.approx((1.0 - 1.0) ** 2 + (4.0 - 2.0) ** 2)
    assert total.item() == pytest.approx(9.0)


def test_model_shapes_padding_and_constant_velocity_start():
    torch.manual_seed(0)
    model = TrajectoryPredictor(TINY).eval()
    t = torch.arange(6, dtype=torch.float32) * 0.4
    past = torch.stack([5.0 * t, 0.0 * t], dim=-1).expand(1, 3, 6, 2).clone()
    past[0, 1, :, 1] += 4.0
    pad = torch.tensor([[False, False, True]])
    with torch.no_grad():
        mean, var = model(past, pad)
        past_other = past.clone()
        past_other[0, 2] = 1e3  # whatever is in a padding row must not matter
        mean2, _ = model(past_other, pad)
    assert mean.shape == var.shape == (1, 3, 5, 2) and (var > 0).all()
    assert torch.allclose(mean[0, :2], mean2[0, :2], atol=1e-5)
    # The mean head starts at zero: an untrained model is constant velocity (5 m/s east).
    assert torch.allclose(mean[0, 0, :, 0], 10.0 + 5.0 * 0.4 * torch.arange(1, 6), atol=1e-4)


def test_short_training_and_onnx_export_agree(tmp_path):
    scenes = build_scenes(simulate(90.0, seed=3))
    train_set, val_set = split_by_time(scenes, 0.3, gap_frames=10)
    model, log = train(train_set, val_set, TINY, TrainConfig(max_steps=30, eval_every=15, eval_scenes=20, batch_scenes=4))
    assert log["steps"] == 30 and len(log["history"]) == 2
    path = tmp_path / "predictor.onnx"
    export_onnx(model, path)
    runtime = OnnxPredictor(path)
    assert (runtime.n_past, runtime.n_future, runtime.dt_s) == (6, 5, 0.4)
    rows = slice(int(val_set.start[0]), int(val_set.start[1]))
    got, _ = runtime.predict(val_set.past[rows])
    with torch.no_grad():
        ref, _ = model(torch.from_numpy(val_set.past[rows].astype(np.float32))[None], torch.zeros(1, rows.stop - rows.start, dtype=torch.bool))
    assert np.allclose(got, ref[0].numpy(), atol=1e-3)
    # The exported file loads back into torch (fine-tuning starts from the shipped model).
    from msight_train.predictor.export import load_onnx_weights, onnx_config, verify_onnx

    back = load_onnx_weights(TrajectoryPredictor(onnx_config(path)), path).eval()
    assert back.cfg == TINY and verify_onnx(back, path) < 1e-4


def test_cli_registers_arguments():
    from msight_train.predictor.cli import register

    parser = argparse.ArgumentParser()
    register(parser)
    args = parser.parse_args(["--synthetic-minutes", "1", "--minutes", "0.5"])
    assert args.handler is not None and args.synthetic_minutes == 1.0 and args.minutes == 0.5
    with pytest.raises(SystemExit):
        parser.parse_args([])  # a data source is required


@pytest.mark.parametrize("argv", [
    ["--minutes", "0"], ["--minutes", "-1"], ["--minutes", "nan"],  # 0 steps: an untrained export (default: the shipped file)
    ["--synthetic-minutes", "-1"], ["--synthetic-minutes", "nan"], ["--held-out", "1.5"],
    ["--out", "{file}/p.onnx"], ["--out", "{dir}"], ["--out", "{dir}/p.txt"], ["--report", "{dir}"],
    ["--threads", "0"], ["--batch-scenes", "0"], ["--d-ff", "0"], ["--tracked-seeds", "-1"], ["--tracked-phases", "0"],
    ["--seed", "-1"], ["--lr", "nan"], ["--lr", "0"], ["--noise-max-m", "-0.1"], ["--offset-noise-max-m", "nan"],
])
def test_cli_refuses_bad_numbers_and_paths_when_parsing(tmp_path, argv):
    """Checked at parse time (exit status 2): before, --minutes 0 or nan ran no training step and
    exported the untrained network, by default over the shipped predictor.onnx."""
    from msight_train.predictor.cli import register

    (tmp_path / "f").write_text("x")
    parser = argparse.ArgumentParser()
    register(parser)
    base = ["--recording", "r.npz"] if argv[0] != "--synthetic-minutes" else []
    with pytest.raises(SystemExit) as exc:
        parser.parse_args(base + [a.format(file=tmp_path / "f", dir=tmp_path) for a in argv])
    assert exc.value.code == 2


def test_context_only_objects_are_never_targets():
    traj = line_trajectories()
    scenes = build_scenes(traj, anchor_stride=1, context_only=np.array([1]))
    s = int(np.nonzero(scenes.anchor_frame == 40)[0][0])
    rows = np.arange(scenes.start[s], scenes.start[s + 1])
    assert len(rows) == 2  # object 1 is in the scene ...
    assert scenes.future_valid[rows].sum(axis=1).tolist().count(0) == 1  # ... but has no target


def test_tracked_scenes_come_from_the_tracker_on_noisy_detections():
    from msight_train.predictor.dataset import DetectionNoise, tracked_scenes

    traj = simulate(60.0, seed=4)
    clean = tracked_scenes(traj, phases=(0,), noise=DetectionNoise(0.0, 0.0, 0.0, 0.0))
    noisy = tracked_scenes(traj, phases=(0,), noise=DetectionNoise(0.5, 0.7, 0.1, 1.0))
    assert clean.n_scenes > 50 and noisy.n_scenes > 50
    med = {}
    for name, scenes in (("clean", clean), ("noisy", noisy)):
        ok = scenes.future_valid[:, :2].all(axis=1) & (scenes.n_real_past == 6)
        now_true = 2 * scenes.future[ok, 0] - scenes.future[ok, 1]  # back one step from t + 0.4 s
        med[name] = float(np.median(np.linalg.norm(scenes.past[ok, -1] - now_true, axis=1)))
    # The last past position is the tracker's estimate of where the road user is now.
    assert med["clean"] < 0.3
    assert med["clean"] < med["noisy"] < 1.0


def test_probe_trip_reader_converts_heading(tmp_path):
    import gzip

    from msight_train.predictor.probe_eval import read_probe_trips

    path = tmp_path / "trips.csv.gz"
    header = "trip,manoeuvre,t_s,utc,x_m,y_m,lat_deg,lon_deg,heading_deg,speed_mps,in_eval_area\n"
    rows = "".join(f"p1,m,{0.02 * i:.2f},u,0.0,{0.2 * i:.4f},0,0,90.000,10.0,1\n" for i in range(5))  # moving north
    with gzip.open(path, "wt") as f:
        f.write(header + rows)
    truth = read_probe_trips(path)["p1"]
    assert np.allclose(truth.heading_deg, 0.0)  # CCW from east 90 = clockwise from north 0
    assert truth.t_ns[1] == 20_000_000


def test_float16_weights_halve_the_file_and_keep_the_predictions(tmp_path):
    from msight_train.predictor.export import FP16_DRIFT_MAX_M, load_onnx_weights, onnx_config

    torch.manual_seed(0)
    model = TrajectoryPredictor(TINY).eval()
    with torch.no_grad():  # as if trained: no two weights alike (the exporter merges equal ones)
        for p in model.parameters():
            p.add_(0.05 * torch.randn_like(p))
    fp32, fp16 = tmp_path / "fp32.onnx", tmp_path / "fp16.onnx"
    export_onnx(model, fp32, fp16_weights=False)
    export_onnx(model, fp16)
    assert fp16.stat().st_size < 0.7 * fp32.stat().st_size  # the tiny model: graph and small tensors stay
    past = np.random.default_rng(0).normal(0.0, 20.0, (7, 6, 2)).astype(np.float32)
    a, var_a = OnnxPredictor(fp32).predict(past)
    b, var_b = OnnxPredictor(fp16).predict(past)
    assert np.abs(a - b).max() < FP16_DRIFT_MAX_M and np.allclose(var_a, var_b, rtol=0.02, atol=1e-4)
    # Fine-tuning reads float16-stored weights back as float32.
    back = load_onnx_weights(TrajectoryPredictor(onnx_config(fp16)), fp16)
    assert all(p.dtype == torch.float32 for p in back.parameters())


def test_offset_noise_moves_each_history_as_a_whole():
    from msight_train.predictor.train import batch

    scenes = build_scenes(simulate(60.0, seed=4))
    idx = np.arange(min(4, scenes.n_scenes))
    clean = batch(scenes, idx, np.random.default_rng(0), 0.0)
    shifted = batch(scenes, idx, np.random.default_rng(0), 0.0, offset_noise_max_m=1.0)
    real = ~clean["pad"].numpy()
    delta = (shifted["past"] - clean["past"]).numpy()[real]  # (objects, T, 2)
    assert np.abs(delta).max() > 0.01  # it moved ...
    assert np.allclose(delta, delta[:, :1], atol=1e-5)  # ... by one offset per object
