"""Letterbox: top-left paste on 114, aspect kept; the batch-slot variant gives the same pixels."""

from __future__ import annotations

import numpy as np
import pytest

from msight_edge_perception.detection.letterbox import FILL_VALUE, letterbox, letterbox_into


@pytest.mark.parametrize(
    ("hw", "input_hw", "ratio", "resized_hw"),
    [((960, 1280), (640, 640), 0.5, (480, 640)), ((100, 50), (64, 64), 0.64, (64, 32)), ((32, 32), (64, 64), 2.0, (64, 64))],
)
def test_ratio_and_padding(hw, input_hw, ratio, resized_hw) -> None:  # noqa: ANN001
    rng = np.random.default_rng(0)
    img = rng.integers(0, 255, (*hw, 3), dtype=np.uint8)
    out, info = letterbox(img, input_hw)
    assert out.shape == (*input_hw, 3) and info.ratio == pytest.approx(ratio) and info.resized_hw == resized_hw
    assert (out[resized_hw[0]:, :] == FILL_VALUE).all() and (out[:, resized_hw[1]:] == FILL_VALUE).all()


def test_letterbox_into_matches_letterbox_exactly() -> None:
    rng = np.random.default_rng(1)
    slot = np.zeros((3, 64, 64), np.float32) - 1  # stale content from a previous frame must be overwritten
    for hw in [(96, 128), (128, 96), (64, 64)]:
        img = rng.integers(0, 255, (*hw, 3), dtype=np.uint8)
        ref, info_ref = letterbox(img, (64, 64))
        info = letterbox_into(img, slot)
        assert info == info_ref
        np.testing.assert_array_equal(slot, ref.transpose(2, 0, 1).astype(np.float32))


@pytest.mark.parametrize("bad", [np.zeros((10, 10), np.uint8), np.zeros((10, 10, 3), np.float32), np.zeros((1, 5, 3), np.uint8)])
def test_bad_images_raise_clear_errors(bad) -> None:  # noqa: ANN001
    with pytest.raises(ValueError, match="image"):
        letterbox(bad, (64, 64))
