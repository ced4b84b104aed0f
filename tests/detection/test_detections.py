"""The Detections container: validation says what is wrong; filtering returns new containers."""

from __future__ import annotations

import numpy as np
import pytest

from msight_edge_perception.detection.detections import Detections


def make(n: int = 3) -> Detections:
    xyxy = np.array([[0, 0, 10, 10], [5, 5, 20, 30], [100, 100, 110, 140]], np.float32)[:n]
    return Detections(xyxy, np.array([0, 1, 2])[:n], np.array([0.9, 0.5, 0.2])[:n])


@pytest.mark.parametrize(
    ("xyxy", "class_id", "confidence", "message"),
    [
        (np.zeros((2, 3)), np.zeros(2), np.zeros(2), r"xyxy must have shape \(n, 4\), got \(2, 3\)"),
        (np.zeros((2, 4)), np.zeros(3), np.zeros(2), r"class_id must have shape \(2,\), got \(3,\)"),
        (np.zeros((2, 4)), np.zeros(2), np.zeros((2, 1)), r"confidence must have shape \(2,\)"),
        (np.array([[0, 0, np.nan, 1]]), [0], [0.5], "finite"),
        (np.array([[5, 0, 1, 1]]), [0], [0.5], "x2 >= x1"),
        (np.array([[0, 0, 1, 1]]), [-1], [0.5], "class_id must be >= 0"),
    ],
)
def test_validation_names_the_problem(xyxy, class_id, confidence, message) -> None:  # noqa: ANN001
    with pytest.raises(ValueError, match=message):
        Detections(xyxy, class_id, confidence)


def test_empty_is_an_ordinary_value() -> None:
    e = Detections.empty()
    assert len(e) == 0 and e.xyxy.shape == (0, 4) and e.bottom_center_xy().shape == (0, 2)
    assert len(Detections.merge([e, e])) == 0 and len(Detections.merge([])) == 0


def test_dtypes_are_normalised() -> None:
    d = Detections([[0, 0, 1, 2]], [1], [0.5])
    assert d.xyxy.dtype == np.float32 and d.class_id.dtype == np.int64 and d.confidence.dtype == np.float32


def test_filter_slice_merge_and_centres() -> None:
    d = make()
    high = d.with_min_confidence(0.4)
    assert len(high) == 2 and len(d) == 3  # a new container; the original is untouched
    assert list(d[np.array([2, 0])].class_id) == [2, 0]
    assert len(d[1:]) == 2 and len(d[0]) == 1
    merged = Detections.merge([d, high])
    assert len(merged) == 5 and list(merged.class_id) == [0, 1, 2, 0, 1]
    np.testing.assert_allclose(d.bottom_center_xy()[1], [12.5, 17.5])
    np.testing.assert_allclose(d.area_px2(), [100, 375, 400])
