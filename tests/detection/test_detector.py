"""OnnxDetector on a real (synthetic) ONNX model: batching, bad frames counted, bad models refused."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from msight_edge_perception.detection.classes import CLASS_NAMES
from msight_edge_perception.detection.detector import DetectorSettings, ModelError, OnnxDetector
from tests.detection.helpers import build_synthetic_model, gray_image, image_with_box

BLUEISH, REDDISH = (255, 200, 200), (200, 200, 255)


@pytest.fixture
def detector(synthetic_model: Path) -> OnnxDetector:
    return OnnxDetector(DetectorSettings(model_path=synthetic_model, expected_frame_hw=(96, 128)))


def inside(dets, xyxy, margin: float = 16.0) -> bool:  # noqa: ANN001
    """Every centre within ``margin`` px of the box (the synthetic model's cells are 16 px at ratio 0.5)."""
    c = dets.bottom_center_xy()
    xyxy = (xyxy[0] - margin, xyxy[1] - margin, xyxy[2] + margin, xyxy[3] + margin)
    return bool(((c[:, 0] >= xyxy[0]) & (c[:, 0] <= xyxy[2]) & (c[:, 1] >= xyxy[1]) & (c[:, 1] <= xyxy[3])).all())


def test_four_cameras_in_one_call_each_gets_its_own_result(detector: OnnxDetector) -> None:
    box_a, box_c = (40, 30, 72, 62), (8, 8, 40, 40)
    frames = {"NE": image_with_box(box_a, BLUEISH), "NW": gray_image(), "SE": image_with_box(box_c, REDDISH),
              "SW": image_with_box(box_a, REDDISH)}  # fmt: skip
    calls = []
    run = detector.session.run
    detector.session.run = lambda *a, **k: calls.append(a[1]["images"].shape) or run(*a, **k)  # count model calls
    res = detector.detect_frames(frames)
    assert calls == [(4, 3, 64, 64)]
    assert len(res["NW"].detections) == 0
    ne, se, sw = res["NE"].detections, res["SE"].detections, res["SW"].detections
    assert len(ne) and set(ne.class_id) == {0} and inside(ne, box_a)
    assert len(se) and set(se.class_id) == {2} and inside(se, box_c)
    assert set(sw.class_id) == {2} and inside(sw, box_a)
    assert all(detector.counters[c].frames_detected == 1 for c in frames)


def test_single_image_equals_batched(detector: OnnxDetector) -> None:
    img = image_with_box((40, 30, 72, 62), BLUEISH)
    one = detector.detect(img)
    batch = detector.detect_frames({"a": gray_image(), "b": img})["b"].detections
    np.testing.assert_allclose(one.xyxy, batch.xyxy)
    np.testing.assert_allclose(one.confidence, batch.confidence, rtol=1e-5)


@pytest.mark.parametrize(
    ("frame", "reason"),
    [
        (None, "no frame"),
        (np.zeros((0, 0, 3), np.uint8), "empty frame"),
        (np.zeros((96, 128), np.uint8), "must be (H, W, 3) uint8"),
        (np.zeros((96, 128, 3), np.float32), "must be (H, W, 3) uint8"),
        (b"\xff\xd8 not decoded", "not an image array"),
        (np.zeros((8, 8, 3), np.uint8), "too small"),
        (gray_image(120, 160), "frame is 160x120, expected 128x96"),
    ],
)
def test_bad_frames_are_skipped_and_counted_never_raised(detector: OnnxDetector, frame, reason: str) -> None:  # noqa: ANN001
    res = detector.detect_frames({"bad": frame, "good": image_with_box((40, 30, 72, 62), BLUEISH)})
    assert res["bad"].detections is None and reason in res["bad"].error
    assert len(res["good"].detections) > 0
    assert detector.counters["bad"].frames_skipped == 1 and reason in detector.counters["bad"].last_error
    with pytest.raises(ValueError, match="no frame"):
        detector.detect(None)  # type: ignore[arg-type]


def test_all_frames_bad_makes_no_model_call(detector: OnnxDetector) -> None:
    detector.session = None  # any model call would fail
    res = detector.detect_frames({"a": None, "b": np.zeros((0, 0, 3), np.uint8)})
    assert res["a"].detections is None and res["b"].detections is None


def test_missing_model(tmp_path: Path) -> None:
    with pytest.raises(ModelError, match="not found"):
        OnnxDetector(DetectorSettings(model_path=tmp_path / "nope.onnx"))


def test_corrupt_model(tmp_path: Path) -> None:
    p = tmp_path / "corrupt.onnx"
    p.write_bytes(b"this is not a protobuf" * 10)
    with pytest.raises(ModelError, match="could not be loaded"):
        OnnxDetector(DetectorSettings(model_path=p))


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"input_hw": (60, 64)}, "multiples of 32"),
        ({"num_classes": 80, "class_names": None}, "output shape"),
        ({"class_names": ["person", "bicycle", "car"]}, "model classes"),
        ({"out_channels": 7}, "output shape"),
    ],
)
def test_model_that_does_not_match_is_refused(tmp_path: Path, kwargs: dict, message: str) -> None:
    pytest.importorskip("onnx", reason="onnx builds the test models")
    if kwargs.get("num_classes") == 80:
        kwargs = {**kwargs, "class_names": list(CLASS_NAMES)}  # right names, wrong class count in the output
    p = build_synthetic_model(tmp_path / "m.onnx", **kwargs)
    with pytest.raises(ModelError, match=message):
        OnnxDetector(DetectorSettings(model_path=p))


def test_fixed_batch_model_still_serves_four_cameras(tmp_path: Path) -> None:
    pytest.importorskip("onnx", reason="onnx builds the test models")
    p = build_synthetic_model(tmp_path / "b1.onnx", batch=1)
    det = OnnxDetector(DetectorSettings(model_path=p))
    res = det.detect_frames({c: image_with_box((40, 30, 72, 62), BLUEISH) for c in "ABCD"})
    assert all(len(r.detections) > 0 for r in res.values())


def test_non_finite_model_output_skips_the_frame(detector: OnnxDetector) -> None:
    detector.run_raw = lambda batch: np.full((batch.shape[0], 84, 8), np.nan, np.float32)  # a broken model
    res = detector.detect_frames({"a": gray_image()})
    assert res["a"].detections is None or len(res["a"].detections) == 0


def test_shipped_model_loads_and_fits_the_budget() -> None:
    from msight_edge_perception.detection.evaluate import default_model_path

    path = default_model_path()
    if not path.is_file():
        pytest.skip(f"no shipped model at {path}")
    assert path.stat().st_size <= 4 * 1024 * 1024
    det = OnnxDetector(DetectorSettings(model_path=path))
    assert det.input_hw == (480, 640) and det.fixed_batch is None  # a 1280 x 960 frame without padding
    res = det.detect_frames({c: np.full((960, 1280, 3), 90, np.uint8) for c in ("NE", "NW", "SE", "SW")})
    assert all(r.detections is not None for r in res.values())
