"""The shipped predictor files (float and its int8 copy) through onnxruntime: contract, padding mask,
scene attention, no torch; which file the edge runs."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import numpy as np
import pytest

from msight_edge_perception.geometry.workflow import sha256_of
from msight_edge_perception.tracking import (
    DEFAULT_MODEL,
    INT8_MODEL,
    ConstantTurnRate,
    ConstantVelocity,
    OnnxPredictor,
    make_predictor,
    shipped_model,
)
from msight_edge_perception.tracking import predictor as predictor_module


@pytest.fixture(scope="module", params=[DEFAULT_MODEL, INT8_MODEL], ids=["float", "int8"])
def predictor(request) -> OnnxPredictor:
    return OnnxPredictor(request.param)


def ring_histories(n: int, seed: int = 0) -> np.ndarray:
    """``n`` vehicles on the 16-20 m rings, 6 positions 0.4 s apart: (n, 6, 2)."""
    rng = np.random.default_rng(seed)
    r = rng.choice([16.0, 20.0], n)
    a0 = rng.uniform(0, 2 * np.pi, n)
    w = rng.uniform(5, 8, n) / r
    t = np.arange(-5, 1) * 0.4
    a = a0[:, None] + w[:, None] * t[None]
    return np.stack([r[:, None] * np.cos(a), r[:, None] * np.sin(a)], axis=-1)


def test_model_contract(predictor):
    assert (predictor.n_past, predictor.n_future, predictor.dt_s) == (6, 5, 0.4)
    mean, var = predictor.predict(ring_histories(7))
    assert mean.shape == var.shape == (7, 5, 2)
    assert np.isfinite(mean).all() and (var > 0).all()
    empty_mean, _ = predictor.predict(np.zeros((0, 6, 2)))
    assert empty_mean.shape == (0, 5, 2)


@pytest.mark.parametrize("pad_multiple", [1, 3, 8, 64])
def test_padding_does_not_change_real_rows(predictor, pad_multiple):
    past = ring_histories(5, seed=1)
    ref, _ = predictor.predict(past)
    padded = OnnxPredictor(predictor.path, pad_multiple=pad_multiple)
    got, _ = padded.predict(past)
    assert np.allclose(got, ref, atol=1e-4)


def test_objects_attend_to_each_other_and_order_does_not_matter(predictor):
    past = ring_histories(6, seed=2)
    alone, _ = predictor.predict(past[:1])
    together, _ = predictor.predict(past)
    assert np.abs(alone[0] - together[0]).max() > 1e-5  # the others change its prediction
    perm = np.array([3, 0, 5, 1, 4, 2])
    permuted, _ = predictor.predict(past[perm])
    assert np.allclose(permuted, together[perm], atol=1e-4)


@pytest.mark.parametrize("shape", [(3, 5, 2), (3, 6, 3), (6, 2)])
def test_bad_history_shape_is_refused(predictor, shape):
    with pytest.raises(ValueError, match="expected shape"):
        predictor.predict(np.zeros(shape))


def test_non_finite_history_is_refused(predictor):
    past = ring_histories(2)
    past[1, 2, 0] = np.nan
    with pytest.raises(ValueError, match="finite"):
        predictor.predict(past)


def test_missing_model_file(tmp_path):
    with pytest.raises(FileNotFoundError):
        OnnxPredictor(tmp_path / "nope.onnx")
    (tmp_path / "bad.onnx").write_bytes(b"\x08\x07garbage")
    with pytest.raises(ValueError, match="could not be loaded"):  # onnxruntime's InvalidProtobuf, as a ValueError
        OnnxPredictor(tmp_path / "bad.onnx")


def test_beats_constant_velocity_on_a_circle(predictor):
    """On a ring the transformer (trained on the twin) must do better than straight lines at 1.2 s."""
    past = ring_histories(20, seed=3)
    r = np.linalg.norm(past[:, -1], axis=1)
    step = past[:, -1] - past[:, -2]
    a_last = np.arctan2(past[:, -1, 1], past[:, -1, 0])
    w = np.linalg.norm(step, axis=1) / r / 0.4
    truth = np.stack([r * np.cos(a_last + w * 1.2), r * np.sin(a_last + w * 1.2)], axis=-1)
    err = {p.name: np.linalg.norm(p.predict(past)[0][:, 2] - truth, axis=1).mean()
           for p in (predictor, ConstantVelocity(), ConstantTurnRate())}  # fmt: skip
    assert err["transformer"] < err["cv"]


def test_runtime_path_works_without_torch():
    """Tracker + ONNX predictor in a fresh interpreter where ``import torch`` fails."""
    code = textwrap.dedent("""
        import importlib.abc
        import sys

        class NoTorch(importlib.abc.MetaPathFinder):
            def find_spec(self, name, path=None, target=None):
                if name == "torch" or name.startswith("torch."):
                    raise ImportError(f"{name} is blocked: the runtime must not need torch")
                return None

        sys.meta_path.insert(0, NoTorch())
        import numpy as np
        from msight_edge_perception.tracking import GroundDetections, OnnxPredictor, Tracker, TrackerConfig
        from msight_edge_perception.metrics import evaluate_trips
        tracker = Tracker(TrackerConfig(min_hits=1), predictor=OnnxPredictor())
        for k in range(8):
            out = tracker.update(GroundDetections.from_arrays([[4.0 * k, 1.0], [-30.0, 2.0 * k]]), (k + 1) * 400_000_000)
        assert len(out) == 2 and out.pred_mean_enu_m.shape == (2, 5, 2), out
        loaded = [m for m in sys.modules if m == "torch" or m.startswith("torch.")]
        assert not loaded, loaded
        print("ok")
    """)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "ok"


@pytest.mark.parametrize(("name", "cls"), [("transformer", OnnxPredictor), ("ctrv", ConstantTurnRate), ("cv", ConstantVelocity)])
def test_factory(name, cls):
    from msight_edge_perception.tracking import make_tracker

    tracker = make_tracker(name)
    assert isinstance(tracker.predictor, cls) and tracker.config.association == "predictor"
    with pytest.raises(ValueError, match="unknown predictor"):
        make_tracker("oracle")  # type: ignore[arg-type]


def test_the_edge_runs_the_int8_copy_made_from_the_float_file():
    assert shipped_model() == INT8_MODEL
    default = make_predictor("transformer")
    assert default.path == INT8_MODEL and default.quantized and not OnnxPredictor(DEFAULT_MODEL).quantized
    assert default.metadata["source_sha256"] == sha256_of(DEFAULT_MODEL)


def test_a_stale_or_broken_int8_copy_is_not_run(tmp_path, monkeypatch):
    """After a retrain the copy beside the new float file is of the old one: the float file runs."""
    float_file, copy = tmp_path / "predictor.onnx", tmp_path / "predictor_int8.onnx"
    float_file.write_bytes(DEFAULT_MODEL.read_bytes() + b"\n")  # another file: another hash
    copy.write_bytes(INT8_MODEL.read_bytes())
    monkeypatch.setattr(predictor_module, "DEFAULT_MODEL", float_file)
    monkeypatch.setattr(predictor_module, "INT8_MODEL", copy)
    assert predictor_module.shipped_model() == float_file
    copy.write_bytes(b"not an onnx file")
    assert predictor_module.shipped_model() == float_file
    copy.unlink()
    assert predictor_module.shipped_model() == float_file


def test_service_falls_back_to_the_float_file_then_to_ctrv(tmp_path, monkeypatch):
    import msight_edge_perception.tracking as tracking
    from msight_edge_perception.pipeline import build_predictor

    broken = tmp_path / "predictor_int8.onnx"
    broken.write_bytes(b"truncated")
    monkeypatch.setattr(tracking, "shipped_model", lambda: broken)
    _, name = build_predictor("transformer")
    assert name == f"transformer:{DEFAULT_MODEL.name}"
    monkeypatch.setattr(tracking, "DEFAULT_MODEL", tmp_path / "missing.onnx")
    predictor, name = build_predictor("transformer")
    assert name.startswith("ctrv (transformer unusable") and "predictor_int8.onnx" in name
