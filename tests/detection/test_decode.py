"""Decoding over strides 8/16/32 and class-aware NMS, on hand-made outputs with known answers."""

from __future__ import annotations

import numpy as np
import pytest

from msight_edge_perception.detection.decode import (
    Thresholds,
    anchor_grid,
    batched_nms_xyxy,
    decode_boxes_xyxy,
    nms_xyxy,  # fmt: skip
    num_anchors,
    postprocess,
)
from msight_edge_perception.detection.letterbox import LetterboxInfo


def test_anchor_grid_order_is_stride_then_row_major() -> None:
    grid, stride = anchor_grid((64, 96))
    assert len(grid) == num_anchors((64, 96)) == 8 * 12 + 4 * 6 + 2 * 3
    assert list(grid[:3].ravel()) == [0, 0, 1, 0, 2, 0]  # (x, y): x runs fastest
    assert list(grid[12]) == [0, 1]
    assert stride[0] == 8 and stride[96] == 16 and stride[-1] == 32 and list(grid[-1]) == [2, 1]


def test_decode_follows_yolox() -> None:
    raw = np.array([[0.5, 0.25, np.log(2.0), 0.0]], np.float32)
    box = decode_boxes_xyxy(raw, np.array([[3.0, 4.0]], np.float32), np.array([16.0], np.float32))
    # centre ((0.5 + 3) * 16, (0.25 + 4) * 16) = (56, 68); size (2 * 16, 16)
    np.testing.assert_allclose(box, [[40, 60, 72, 76]])


def test_nms_hand_case() -> None:
    boxes = np.array([[0, 0, 10, 10], [1, 1, 11, 11], [20, 20, 30, 30], [0, 0, 10, 9]], np.float32)
    scores = np.array([0.9, 0.8, 0.7, 0.95])
    assert list(nms_xyxy(boxes, scores, 0.5)) == [3, 2]  # 0 (IoU 0.9 with 3) and 1 suppressed
    assert list(nms_xyxy(boxes, scores, 0.95)) == [3, 0, 1, 2]
    assert list(nms_xyxy(boxes, scores, 0.5, max_keep=1)) == [3]


def test_nms_is_class_aware() -> None:
    boxes = np.array([[0, 0, 10, 10], [0, 0, 10, 10], [0, 0, 10, 10]], np.float32)
    scores = np.array([0.9, 0.8, 0.7])
    assert list(batched_nms_xyxy(boxes, scores, np.array([0, 1, 0]), 0.5)) == [0, 1]
    assert len(batched_nms_xyxy(np.zeros((0, 4), np.float32), np.zeros(0), np.zeros(0, int), 0.5)) == 0


def raw_with(input_hw: tuple[int, int], rows: dict[int, tuple[float, float, float, float, float, list[float]]]) -> np.ndarray:
    raw = np.zeros((num_anchors(input_hw), 8), np.float32)
    for idx, (dx, dy, lw, lh, obj, cls) in rows.items():
        raw[idx] = [dx, dy, lw, lh, obj, *cls]
    return raw


def test_postprocess_maps_back_to_the_original_image() -> None:
    # anchor 9 of stride 8 at 64x64 input is cell (1, 1); centre (1.5 * 8, 1.5 * 8) = (12, 12), size 16
    raw = raw_with((64, 64), {9: (0.5, 0.5, np.log(2.0), np.log(2.0), 0.9, [0.1, 0.8, 0.1]),
                               10: (0.5, 0.5, np.log(2.0), np.log(2.0), 0.2, [0.9, 0.0, 0.0])})  # fmt: skip
    info = LetterboxInfo(ratio=0.5, original_hw=(100, 128), resized_hw=(50, 64))
    dets = postprocess(raw, info, (64, 64), Thresholds(confidence=0.3))
    assert len(dets) == 1 and dets.class_id[0] == 1
    np.testing.assert_allclose(dets.confidence, [0.72], rtol=1e-6)
    np.testing.assert_allclose(dets.xyxy, [[8, 8, 40, 40]])  # (4..20) / 0.5


def test_postprocess_clips_to_the_image_and_respects_max_detections() -> None:
    rows = {i: (0.0, 0.0, np.log(4.0), np.log(4.0), 0.9, [0.9, 0, 0]) for i in range(0, 64, 9)}
    raw = raw_with((64, 64), rows)
    info = LetterboxInfo(ratio=1.0, original_hw=(64, 64), resized_hw=(64, 64))
    dets = postprocess(raw, info, (64, 64), Thresholds(confidence=0.3, nms_iou=1.0, max_detections=3))
    assert len(dets) == 3
    assert dets.xyxy.min() >= 0 and dets.xyxy.max() <= 64


def test_postprocess_nothing_above_threshold_is_empty_and_bad_shape_raises() -> None:
    info = LetterboxInfo(1.0, (64, 64), (64, 64))
    assert len(postprocess(raw_with((64, 64), {}), info, (64, 64), Thresholds())) == 0
    with pytest.raises(ValueError, match="raw output must be"):
        postprocess(np.zeros((10, 8), np.float32), info, (64, 64), Thresholds())


@pytest.mark.parametrize("kwargs", [{"confidence": 1.5}, {"nms_iou": 0.0}, {"max_detections": 0}])
def test_bad_thresholds(kwargs) -> None:  # noqa: ANN001
    with pytest.raises(ValueError, match="invalid thresholds"):
        Thresholds(**kwargs)
