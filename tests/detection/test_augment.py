"""Augmentation moves the boxes with the pixels: painted rectangles end up exactly in their boxes."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("msight_train", reason="the training package (pip install -e training) holds the augmentation")

from msight_train.detector.augment import (  # noqa: E402
    AugmentConfig,
    augment_sample,
    flip_content,
    letterbox_sample,
    transform_boxes_xyxy,  # fmt: skip
)

COLORS = [(255, 0, 0), (0, 255, 0), (0, 0, 255), (255, 255, 0)]
BOXES = np.array([[20, 30, 80, 70], [150, 40, 190, 130], [60, 140, 130, 180], [200, 150, 250, 185]], np.float32)


def painted(h: int = 200, w: int = 260) -> np.ndarray:
    img = np.full((h, w, 3), 114, np.uint8)
    for (x1, y1, x2, y2), c in zip(BOXES.astype(int), COLORS, strict=True):
        img[y1:y2, x1:x2] = c
    return img


def color_bbox(img: np.ndarray, color: tuple[int, int, int], tol: int = 60) -> np.ndarray | None:
    """Enclosing box of the pixels close to ``color`` (interpolated edges count when mostly that colour)."""
    mask = (np.abs(img.astype(int) - np.array(color)).max(axis=2) < tol)
    ys, xs = np.nonzero(mask)
    if len(xs) < 4:
        return None
    return np.array([xs.min(), ys.min(), xs.max() + 1, ys.max() + 1], np.float32)


@pytest.mark.parametrize("seed", range(6))
def test_geometric_augmentation_keeps_boxes_on_their_pixels(seed: int) -> None:
    cfg = AugmentConfig(degrees=10.0, translate=0.1, scale=(0.7, 1.3), shear=2.0, hsv_h=0, hsv_s=0, hsv_v=0, flip_prob=0.5)
    boxed, xyxy, content_hw = letterbox_sample(painted(), BOXES, (160, 160))
    rng = np.random.default_rng(seed)
    out, boxes, cls = augment_sample(boxed, xyxy, np.arange(4), content_hw, rng, cfg)
    assert out.shape == (160, 160, 3) and len(boxes) == len(cls) >= 1
    for box, k in zip(boxes, cls, strict=True):
        found = color_bbox(out, COLORS[int(k)])
        assert found is not None
        np.testing.assert_allclose(found, box, atol=2.5)


def test_flip_keeps_padding_on_the_right() -> None:
    boxed, xyxy, (rh, rw) = letterbox_sample(painted(), BOXES, (160, 160))
    flipped, fb = flip_content(boxed, xyxy, rw)
    assert (flipped[:, rw:] == 114).all() and (flipped[rh:] == 114).all()
    for box, c in zip(fb, COLORS, strict=True):
        np.testing.assert_allclose(color_bbox(flipped, c), box, atol=1.5)


def test_hsv_changes_colours_not_geometry() -> None:
    cfg = AugmentConfig(degrees=0, translate=0, scale=(1, 1), shear=0, flip_prob=0, hsv_h=20, hsv_s=60, hsv_v=60)
    boxed, xyxy, hw = letterbox_sample(painted(), BOXES, (160, 160))
    changed = 0
    for seed in range(5):
        out, boxes, _ = augment_sample(boxed, xyxy, np.arange(4), hw, np.random.default_rng(seed), cfg)
        np.testing.assert_allclose(boxes, xyxy, atol=1e-4)
        changed += int(not np.array_equal(out, boxed))
    assert changed >= 3


def test_boxes_pushed_out_of_the_image_are_dropped() -> None:
    cfg = AugmentConfig(degrees=0, translate=0.0, scale=(1, 1), shear=0, flip_prob=0, hsv_h=0, hsv_s=0, hsv_v=0)
    img = np.full((100, 100, 3), 114, np.uint8)
    xyxy = np.array([[10, 10, 30, 30], [99.5, 50, 100, 60]], np.float32)  # the second is 0.5 px wide: dropped
    _, boxes, cls = augment_sample(img, xyxy, np.array([0, 1]), (100, 100), np.random.default_rng(0), cfg)
    assert list(cls) == [0]


def test_transform_boxes_rotation_encloses_corners() -> None:
    m = np.array([[0.0, -1.0, 100.0], [1.0, 0.0, 0.0]])  # 90 degrees
    np.testing.assert_allclose(transform_boxes_xyxy(np.array([[10, 20, 30, 60]], np.float32), m), [[40, 10, 80, 30]])


@pytest.mark.parametrize("seed", range(4))
def test_random_crop_keeps_boxes_on_their_pixels(seed: int) -> None:
    cfg = AugmentConfig(degrees=5.0, translate=0.1, scale=(0.8, 1.2), shear=2.0, hsv_h=0, hsv_s=0, hsv_v=0)
    boxed, xyxy, content_hw = letterbox_sample(painted(), BOXES, (256, 256))
    out, boxes, cls = augment_sample(boxed, xyxy, np.arange(4), content_hw, np.random.default_rng(seed), cfg, crop=128)
    assert out.shape == (128, 128, 3)
    for box, k in zip(boxes, cls, strict=True):
        np.testing.assert_allclose(color_bbox(out, COLORS[int(k)]), box, atol=2.5)


def test_random_crops_cover_the_content_border() -> None:
    """A pixel on the content's border is inside a good share of the crops, not 1 in ch - crop + 1."""
    from msight_train.detector.augment import crop_origin

    rng = np.random.default_rng(0)
    ch, cw, crop = 480, 640, 320
    y0 = np.array([crop_origin(ch, crop, rng) for _ in range(4000)])
    x0 = np.array([crop_origin(cw, crop, rng) for _ in range(4000)])
    assert y0.min() == 0 and y0.max() == ch - crop and x0.min() == 0 and x0.max() == cw - crop
    for origins, size in ((y0, ch), (x0, cw)):
        covered = [np.mean((origins <= p) & (p < origins + crop)) for p in (0, size // 2, size - 1)]
        assert covered[0] > 0.2 and covered[2] > 0.2  # was ~0.006 with a uniform corner
        assert covered[1] > 0.5
    assert crop_origin(200, 320, rng) == 0  # content smaller than the crop: padded, origin 0
