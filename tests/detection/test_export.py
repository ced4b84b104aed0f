"""ONNX export: onnxruntime agrees with torch, the runtime accepts the file, the size fits the budget."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch", reason="torch is the train extra: pip install torch==2.13.0")
pytest.importorskip("onnx", reason="export writes ONNX with the onnx package")

import onnxruntime as ort  # noqa: E402

from msight_edge_perception.detection.decode import anchor_grid, decode_boxes_xyxy  # noqa: E402
from msight_edge_perception.detection.detector import DetectorSettings, OnnxDetector  # noqa: E402
from msight_train.detector.export import export_onnx, free_input_size, resize_input  # noqa: E402
from msight_train.detector.losses import decode_levels  # noqa: E402
from msight_train.detector.model import YOLOX, ExportModel  # noqa: E402


@pytest.fixture(scope="module")
def trained_like(tmp_path_factory: pytest.TempPathFactory) -> tuple[YOLOX, Path]:
    """A model whose BatchNorm statistics are not the identity (so BN folding is exercised)."""
    torch.manual_seed(0)
    model = YOLOX()
    for m in model.modules():
        if isinstance(m, torch.nn.BatchNorm2d):
            m.running_mean.uniform_(-1, 1)
            m.running_var.uniform_(0.5, 2)
            m.weight.data.uniform_(0.5, 1.5)
            m.bias.data.uniform_(-0.5, 0.5)
    model.eval()
    path = export_onnx(model, tmp_path_factory.mktemp("export") / "m.onnx", (96, 128), {"note": "test"})
    return model, path


def test_onnxruntime_matches_torch(trained_like: tuple[YOLOX, Path]) -> None:
    model, path = trained_like
    x = torch.rand(2, 3, 96, 128) * 255  # batch 2: the batch axis is dynamic
    with torch.no_grad():
        ref = ExportModel(model)(x).numpy()
    sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    out = sess.run(None, {"images": x.numpy()})[0]
    assert out.shape == ref.shape == (2, 252, 8)
    assert float(np.abs(out - ref).max()) < 1e-3
    assert float(np.abs(out[..., 4:] - ref[..., 4:]).max()) < 1e-5  # probabilities


def test_numpy_decode_equals_torch_decode(trained_like: tuple[YOLOX, Path]) -> None:
    model, _ = trained_like
    with torch.no_grad():
        levels = model(torch.rand(1, 3, 96, 128) * 255)
        raw, boxes, _, _ = decode_levels(levels)
    grid, stride = anchor_grid((96, 128))
    xyxy = decode_boxes_xyxy(raw[0, :, :4].numpy(), grid, stride)
    b = boxes[0].numpy()
    np.testing.assert_allclose(xyxy, np.concatenate([b[:, :2] - b[:, 2:] / 2, b[:, :2] + b[:, 2:] / 2], 1), rtol=1e-4, atol=1e-3)


def test_runtime_accepts_the_export_and_reads_metadata(trained_like: tuple[YOLOX, Path]) -> None:
    _, path = trained_like
    det = OnnxDetector(DetectorSettings(model_path=path, confidence_threshold=0.0))
    assert det.input_hw == (96, 128) and det.fixed_batch is None
    meta = det.session.get_modelmeta().custom_metadata_map
    assert json.loads(meta["class_names"]) == ["car", "truck_bus_trailer", "motorcyclist_cyclist_pedestrian"]
    assert meta["note"] == "test" and "letterbox" in meta["preprocessing"]
    res = det.detect_frames({c: np.full((960, 1280, 3), 90, np.uint8) for c in ("NE", "NW", "SE", "SW")})
    assert all(r.detections is not None for r in res.values())


def test_640_model_fits_the_size_budget(tmp_path: Path) -> None:
    path = export_onnx(YOLOX(), tmp_path / "m640.onnx", (640, 640))
    assert path.stat().st_size <= 4 * 1024 * 1024


def test_warm_start_from_onnx_reproduces_the_exported_model(trained_like: tuple[YOLOX, Path]) -> None:
    """The export folds BatchNorm away; loading the file back must give the same function in
    eval mode, and batch statistics (train mode) close to the recalibrated running ones."""
    from msight_train.detector.warmstart import load_exported_onnx

    model, path = trained_like
    torch.manual_seed(1)
    calib = torch.rand(4, 3, 96, 128) * 255
    fresh = YOLOX()
    assert load_exported_onnx(fresh, path, calib) == sum(isinstance(m, torch.nn.Conv2d) for m in fresh.modules())
    x = torch.rand(2, 3, 96, 128) * 255
    with torch.no_grad():
        ref = ExportModel(model)(x)
        got = ExportModel(fresh.eval())(x)
        assert float((got - ref).abs().max()) < 1e-3
        train_mode = ExportModel(fresh.train())(calib)
        eval_mode = ExportModel(fresh.eval())(calib)
    assert float((train_mode[..., 4:] - eval_mode[..., 4:]).abs().max()) < 1e-3  # the calibration batch itself


def test_warm_start_refuses_a_file_of_another_architecture(tmp_path: Path) -> None:
    from msight_train.detector.model import ModelConfig
    from msight_train.detector.warmstart import load_exported_onnx

    other = export_onnx(YOLOX(ModelConfig(num_classes=5)), tmp_path / "other.onnx", (64, 64))
    with pytest.raises(ValueError, match="weight"):
        load_exported_onnx(YOLOX(), other, torch.zeros(1, 3, 64, 64))


def test_a_resized_export_equals_a_fresh_export_at_that_size(trained_like: tuple[YOLOX, Path], tmp_path: Path) -> None:
    model, path = trained_like  # exported at 96 x 128
    resized = resize_input(path, tmp_path / "r.onnx", (64, 128))
    fresh = export_onnx(model, tmp_path / "f.onnx", (64, 128))
    x = (np.random.default_rng(0).random((2, 3, 64, 128)) * 255).astype(np.float32)
    out_r = ort.InferenceSession(str(resized), providers=["CPUExecutionProvider"]).run(None, {"images": x})[0]
    out_f = ort.InferenceSession(str(fresh), providers=["CPUExecutionProvider"]).run(None, {"images": x})[0]
    assert out_r.shape == out_f.shape == (2, 168, 8)
    assert float(np.abs(out_r - out_f).max()) < 1e-4
    det = OnnxDetector(DetectorSettings(model_path=resized))
    assert det.input_hw == (64, 128)
    assert json.loads(det.session.get_modelmeta().custom_metadata_map["input_hw"]) == [64, 128]
    with pytest.raises(ValueError, match="multiples of 32"):
        resize_input(path, tmp_path / "bad.onnx", (60, 128))


def test_a_free_size_file_runs_any_size_as_a_fresh_export_and_keeps_its_whole_frame_size(trained_like: tuple[YOLOX, Path],
                                                                                         tmp_path: Path) -> None:  # fmt: skip
    model, path = trained_like  # exported at 96 x 128
    free = free_input_size(path, tmp_path / "free.onnx")
    fixed_sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    free_sess = ort.InferenceSession(str(free), providers=["CPUExecutionProvider"])
    x = (np.random.default_rng(1).random((1, 3, 96, 128)) * 255).astype(np.float32)
    assert np.array_equal(free_sess.run(None, {"images": x})[0], fixed_sess.run(None, {"images": x})[0])
    small = (np.random.default_rng(2).random((2, 3, 64, 96)) * 255).astype(np.float32)
    fresh = export_onnx(model, tmp_path / "f.onnx", (64, 96))
    out_free = free_sess.run(None, {"images": small})[0]
    out_fresh = ort.InferenceSession(str(fresh), providers=["CPUExecutionProvider"]).run(None, {"images": small})[0]
    assert out_free.shape == out_fresh.shape and float(np.abs(out_free - out_fresh).max()) < 1e-4
    det = OnnxDetector(DetectorSettings(model_path=free))
    assert det.resizable and det.input_hw == (96, 128), "the whole-frame size from the metadata"
    meta = free_sess.get_modelmeta().custom_metadata_map
    assert json.loads(meta["input_hw"]) == [96, 128] and "class_names" in meta


def test_the_shipped_detector_has_a_free_input_size() -> None:
    from msight_edge_perception.detection.evaluate import default_model_path

    det = OnnxDetector(DetectorSettings(model_path=default_model_path()))
    assert det.resizable and det.input_hw == (480, 640)
