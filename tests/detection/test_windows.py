"""Detection windows: a part of the frame at the whole frame's scale, boxes back in frame pixels."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from msight_edge_perception.detection.detector import DetectorSettings, ModelError, OnnxDetector
from msight_edge_perception.detection.letterbox import FILL_VALUE, DetectionWindow, fit_windows, window_into
from tests.detection.helpers import build_synthetic_model, gray_image


def test_window_into_cuts_the_frame_and_keeps_the_window_scale_at_the_frame_edge() -> None:
    img = np.random.default_rng(0).integers(0, 255, (96, 128, 3), dtype=np.uint8)
    slot = np.zeros((3, 32, 64), np.float32)
    win = DetectionWindow(x0=32, y0=16, input_hw=(32, 64), ratio=0.5, frame_hw=(96, 128))  # covers 64 x 128 frame pixels: 96 columns left
    info = window_into(img, win, slot)
    assert info.offset_xy == (32, 16) and info.ratio == 0.5 and info.original_hw == (96, 128) and info.resized_hw == (32, 48)
    expected = cv2.resize(img[16:80, 32:128], (48, 32), interpolation=cv2.INTER_LINEAR)
    assert np.array_equal(slot[:, :, :48], expected.transpose(2, 0, 1).astype(np.float32))
    assert (slot[:, :, 48:] == FILL_VALUE).all(), "never upscaled to fill: the rest is letterbox fill"


def test_window_into_refuses_windows_that_do_not_fit() -> None:
    img = gray_image(96, 128)
    with pytest.raises(ValueError, match="outside"):
        window_into(img, DetectionWindow(200, 0, (32, 32), 0.5, (96, 256)), np.zeros((3, 32, 32), np.float32))
    with pytest.raises(ValueError, match="does not match"):
        window_into(img, DetectionWindow(0, 0, (32, 32), 0.5, (96, 128)), np.zeros((3, 64, 32), np.float32))
    with pytest.raises(ValueError, match="invalid"):
        DetectionWindow(-1, 0, (32, 32), 0.5, (96, 128))
    with pytest.raises(ValueError, match="invalid"):
        DetectionWindow(128, 0, (32, 32), 0.5, (96, 128))


def test_fit_windows_share_one_size_on_the_coarsest_grid_inside_each_frame() -> None:
    frames = {"A": (960, 1280), "B": (960, 1280), "C": (960, 1280)}
    boxes = {"A": (150.0, 0.0, 1100.0, 960.0), "B": (200.0, 10.0, 1000.0, 950.0), "C": None}
    wins = fit_windows(boxes, frames, (480, 640), pad_px=16.0)
    assert set(wins) == {"A", "B"}, "no box: detected whole"
    assert {w.input_hw for w in wins.values()} == {(480, 512)}, "A's grown box spans 16 cells of 64 px: 512 wide; full height"
    for cam, w in wins.items():
        fh, fw = w.span_hw
        assert (fh, fw) == (960, 1024) and w.ratio == 0.5
        assert w.x0 % 64 == 0 and w.y0 == 0, "the corner on the stride-32 grid of the whole frame (64 frame px)"
        assert 0 <= w.x0 <= 1280 - fw
        u0, _, u1, _ = boxes[cam]  # type: ignore[misc]
        assert w.x0 <= u0 - 16 and u1 + 16 <= w.x0 + fw, "holds its grown box"
    assert (wins["A"].x0, wins["B"].x0) == (128, 64), "B's 14 cells centred in 16"
    assert fit_windows({"A": (0.0, 0.0, 1280.0, 960.0)}, frames, (480, 640)) == {}, "no smaller than the frame: none"
    edge = fit_windows({"A": (1000.0, 100.0, 1270.0, 400.0)}, frames, (480, 640), pad_px=0.0)["A"]
    assert edge.x0 + edge.span_hw[1] <= 1280 and edge.x0 % 64 == 0, "kept on the frame"


@pytest.fixture(scope="module")
def free_model(tmp_path_factory: pytest.TempPathFactory) -> Path:
    pytest.importorskip("onnx")
    # whole 128 x 256 frames are seen at 64 x 128 (scale 0.5)
    return build_synthetic_model(tmp_path_factory.mktemp("free") / "free.onnx", free_size_of=(64, 128))


def _two_cars() -> np.ndarray:
    img = gray_image(128, 256)
    img[32:64, 80:112] = (255, 200, 200)  # inside the window below
    img[32:64, 200:232] = (255, 200, 200)  # outside it
    return img


def test_a_window_finds_what_the_whole_frame_finds_inside_it_in_frame_pixels(free_model: Path) -> None:
    det = OnnxDetector(DetectorSettings(model_path=free_model, confidence_threshold=0.5))
    assert det.resizable and det.input_hw == (64, 128)
    img = _two_cars()
    whole = det.detect_frames({"A": img})["A"].detections
    win = DetectionWindow(x0=64, y0=0, input_hw=(64, 64), ratio=0.5, frame_hw=(128, 256))  # 32 network px: on the stride-32 grid
    det.check_windows({"A": win})
    res = det.detect_frames({"A": img, "B": img}, {"A": win})
    part, other = res["A"].detections, res["B"].detections
    assert res["A"].letterbox is not None and res["A"].letterbox.offset_xy == (64, 0)
    assert len(whole) and len(part) and np.array_equal(other.xyxy, whole.xyxy), "B had no window: the whole frame"
    assert (whole.xyxy[:, 0] >= 192).any(), "the whole frame also sees the right-hand car"
    centre_x = (whole.xyxy[:, 0] + whole.xyxy[:, 2]) / 2
    as_set = lambda boxes: {tuple(np.round(b, 3)) for b in boxes}  # noqa: E731
    assert as_set(whole.xyxy[(centre_x >= 64) & (centre_x < 192)]) == as_set(part.xyxy), "same boxes, in whole-frame pixels"
    assert ((part.xyxy[:, 0] + part.xyxy[:, 2]) / 2 < 192).all(), "nothing from outside the window"


def test_a_fixed_size_model_refuses_windows_of_another_size(synthetic_model: Path) -> None:
    det = OnnxDetector(DetectorSettings(model_path=synthetic_model))
    assert not det.resizable
    det.check_windows({"A": DetectionWindow(0, 0, det.input_hw, 0.5, (128, 128))})
    with pytest.raises(ModelError, match="fixed input"):
        det.check_windows({"A": DetectionWindow(0, 0, (32, 32), 0.5, (128, 128))})


def test_a_free_size_model_needs_its_whole_frame_size(tmp_path: Path) -> None:
    pytest.importorskip("onnx")
    import onnx

    path = build_synthetic_model(tmp_path / "m.onnx", free_size_of=(64, 128))
    proto = onnx.load(str(path))
    kept = [p for p in proto.metadata_props if p.key != "input_hw"]
    del proto.metadata_props[:]
    proto.metadata_props.extend(kept)
    onnx.save(proto, str(path))
    with pytest.raises(ModelError, match="input_hw metadata"):
        OnnxDetector(DetectorSettings(model_path=path))


def test_a_frame_of_another_size_than_its_window_was_planned_for_is_detected_whole(free_model: Path) -> None:
    det = OnnxDetector(DetectorSettings(model_path=free_model, confidence_threshold=0.5))
    img = _two_cars()  # 128 x 256
    whole = det.detect_frames({"A": img})["A"].detections
    planned_for_wider = DetectionWindow(x0=300, y0=0, input_hw=(64, 64), ratio=0.5, frame_hw=(128, 512))
    res = det.detect_frames({"A": img, "B": img}, {"A": planned_for_wider, "B": DetectionWindow(64, 0, (64, 64), 0.5, (128, 256))})
    assert res["A"].detections is not None and np.array_equal(res["A"].detections.xyxy, whole.xyxy)
    assert res["A"].letterbox is not None and res["A"].letterbox.offset_xy == (0, 0)
    assert det.counters["A"].frames_skipped == 0
    assert res["B"].letterbox is not None and res["B"].letterbox.offset_xy == (64, 0)


def test_fit_windows_hold_their_box_at_the_frame_edge_with_a_fractional_scale() -> None:
    # 1000 x 1000 frames into 480 x 480: scale 0.48, a coarsest cell is 66.67 frame pixels
    frames = {"A": (1000, 1000), "B": (1000, 1000)}
    boxes = {"A": (700.0, 100.0, 1000.0, 400.0), "B": (100.0, 500.0, 300.0, 1000.0)}
    wins = fit_windows(boxes, frames, (480, 480), pad_px=0.0)
    assert set(wins) == {"A", "B"}
    for cam, w in wins.items():
        u0, v0, u1, v1 = boxes[cam]
        fh, fw = w.span_hw
        assert w.x0 <= u0 and u1 <= w.x0 + fw and w.y0 <= v0 and v1 <= w.y0 + fh, (cam, w)
        assert w.x0 + fw <= 1000 + 1 and w.y0 + fh <= 1000 + 1, "on the frame"
