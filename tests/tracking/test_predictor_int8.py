"""The int8 copy of the predictor that the edge runs: made from the shipped float file, close to it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from msight_edge_perception.tracking import DEFAULT_MODEL, INT8_MODEL, OnnxPredictor

quantize = pytest.importorskip("msight_train.predictor.quantize")
onnx = pytest.importorskip("onnx")
RECORDING = Path(__file__).resolve().parents[2] / "sites" / "state-ellsworth" / "twin" / "traffic.npz"


def test_shipped_int8_copy_is_made_from_the_shipped_float_file(tmp_path):
    """A retrained float file with a stale int8 copy beside it fails here. Re-making the copy
    gives the same answers where the onnxruntime that made it is installed (another release may
    fold or round differently, which is not a stale copy)."""
    import onnxruntime

    meta = OnnxPredictor(INT8_MODEL).metadata
    assert meta["source_sha256"] == quantize.sha256_of(DEFAULT_MODEL)
    if meta.get("onnxruntime_version") != onnxruntime.__version__:
        pytest.skip(f"copy made with onnxruntime {meta.get('onnxruntime_version')}, {onnxruntime.__version__} installed")
    again = quantize.quantize_predictor(DEFAULT_MODEL, tmp_path / "predictor_int8.onnx")
    past = np.random.default_rng(3).normal(0.0, 20.0, (1, 6, 2)).cumsum(axis=1).repeat(9, axis=0)
    past += np.arange(9)[:, None, None] * 4.0
    shipped, remade = OnnxPredictor(INT8_MODEL).predict(past), OnnxPredictor(again).predict(past)
    assert np.allclose(shipped[0], remade[0], atol=1e-4) and np.allclose(shipped[1], remade[1], rtol=1e-4)


def test_embedding_and_heads_stay_float():
    model = onnx.load(str(INT8_MODEL))
    ops = [n.op_type for n in model.graph.node]
    assert ops.count("MatMulInteger") == 4 * 4  # qkv, out, two MLP layers in each of 4 encoder layers
    float_weights = [n.name for n in model.graph.node if n.op_type == "MatMul"
                     and n.input[1] in {i.name for i in model.graph.initializer}]  # fmt: skip
    assert len(float_weights) == 3  # the embedding and the mean and variance heads
    encoder, kept = quantize.weight_matmuls(model)
    assert encoder == [] and len(kept) == 3  # nothing float left to quantise but those three


@pytest.fixture(scope="module")
def held_out_scenes():
    from msight_train.predictor.pipeline import PipelineOptions, load_scenes

    _, _, tests, _ = load_scenes(PipelineOptions(recordings=[RECORDING]))
    return tests["truth"]


def test_int8_moves_the_means_less_than_a_centimetre_of_input_noise(held_out_scenes):
    report = quantize.drift(DEFAULT_MODEL, INT8_MODEL, held_out_scenes, every=7)
    assert report["objects"] > 2000 and report["acceptable"]
    assert report["int8"]["p99_m"] < report["reference"]["p99_m"] < 0.2
    assert 0.0 < report["int8"]["p50_m"] < 0.05  # it is a different model, slightly


def test_int8_copy_is_close_to_the_float_file_on_a_ring_scene():
    rng = np.random.default_rng(4)
    r, a0 = rng.choice([16.0, 20.0], 6), rng.uniform(0, 2 * np.pi, 6)
    a = a0[:, None] + (6.0 / r)[:, None] * (np.arange(-5, 1) * 0.4)[None]
    past = np.stack([r[:, None] * np.cos(a), r[:, None] * np.sin(a)], axis=-1)
    int8, fp32 = OnnxPredictor(INT8_MODEL), OnnxPredictor(DEFAULT_MODEL)
    assert np.abs(int8.predict(past)[0] - fp32.predict(past)[0]).max() < 0.5


def test_a_copy_that_drifts_too_far_is_not_written(tmp_path, held_out_scenes, monkeypatch):
    fp32 = tmp_path / "predictor.onnx"
    fp32.write_bytes(DEFAULT_MODEL.read_bytes())
    copy = quantize.int8_path_for(fp32)
    few = held_out_scenes.subset(np.arange(0, held_out_scenes.n_scenes, 60))
    assert quantize.write_int8_copy(fp32, few)["written"] and copy.is_file()
    good = copy.read_bytes()
    monkeypatch.setattr(quantize, "BUDGET_FACTOR", 0.0)  # no drift allowed at all
    assert not quantize.write_int8_copy(fp32, few)["written"]
    assert copy.read_bytes() == good  # the copy already there was made from this file: kept
    assert sorted(p.name for p in tmp_path.iterdir()) == ["predictor.onnx", "predictor_int8.onnx"]  # no leftovers
    retrained = onnx.load(str(DEFAULT_MODEL))  # another valid file, another hash: the copy is now stale
    retrained.metadata_props.add(key="retrained", value="yes")
    onnx.save(retrained, str(fp32))
    assert not quantize.write_int8_copy(fp32, few)["written"] and not copy.exists()


def test_no_int8_run_removes_only_a_stale_copy(tmp_path):
    fp32 = tmp_path / "predictor.onnx"
    fp32.write_bytes(DEFAULT_MODEL.read_bytes())
    copy = quantize.int8_path_for(fp32)
    copy.write_bytes(INT8_MODEL.read_bytes())
    assert not quantize.remove_stale_copy(fp32) and copy.is_file()  # made from this file
    fp32.write_bytes(DEFAULT_MODEL.read_bytes() + b"\n")
    assert quantize.remove_stale_copy(fp32) and not copy.exists()
