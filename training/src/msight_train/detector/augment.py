"""Training augmentation on letterboxed images, boxes transformed with the pixels (numpy + OpenCV).

Order: letterbox (the run-time function) -> horizontal flip of the image content -> optional random
crop (training at the inference scale on a part of the image) -> random affine (rotation, random
resize, shear, translation) -> HSV jitter. The flip mirrors only the content
region so the padding stays at the right and bottom, as at run time. Boxes are ``xyxy``; after the
affine the four corners are transformed and the enclosing rectangle kept (as YOLOX does), which
inflates a rotated bottom rectangle slightly: that is why the default rotation is small.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from msight_edge_perception.detection.letterbox import FILL_VALUE, letterbox


@dataclass(frozen=True)
class AugmentConfig:
    """Strength of each augmentation (0 switches it off).

    ``degrees``: rotation range (+/-); fisheye views see vehicles at every heading, but larger
    angles inflate the axis-aligned boxes (label noise). ``scale``: random resize range; wider
    covers more object sizes but wastes capacity on sizes the fixed cameras never produce.
    ``translate``: fraction of the input size. ``shear``: degrees. ``hsv_*``: OpenCV HSV units
    (hue 0-180), the twin's time-of-day and weather variation is the main colour shift to cover.
    """

    degrees: float = 5.0
    translate: float = 0.1
    scale: tuple[float, float] = (0.75, 1.25)
    shear: float = 2.0
    hsv_h: int = 5
    hsv_s: int = 30
    hsv_v: int = 30
    flip_prob: float = 0.5
    min_box_px: float = 2.0
    min_area_ratio: float = 0.2


def affine_matrix(input_hw: tuple[int, int], rng: np.random.Generator, cfg: AugmentConfig) -> tuple[np.ndarray, float]:
    """A random 2 x 3 affine about the canvas centre, and its scale factor."""
    h, w = input_hw
    angle = rng.uniform(-cfg.degrees, cfg.degrees)
    scale = rng.uniform(*cfg.scale)
    center = np.array([[1, 0, -w / 2], [0, 1, -h / 2], [0, 0, 1]], np.float64)
    rot = np.eye(3)
    rot[:2] = cv2.getRotationMatrix2D((0, 0), angle, scale)
    shear = np.eye(3)
    shear[0, 1] = math.tan(math.radians(rng.uniform(-cfg.shear, cfg.shear)))
    shear[1, 0] = math.tan(math.radians(rng.uniform(-cfg.shear, cfg.shear)))
    move = np.eye(3)
    move[0, 2] = w / 2 + rng.uniform(-cfg.translate, cfg.translate) * w
    move[1, 2] = h / 2 + rng.uniform(-cfg.translate, cfg.translate) * h
    return (move @ shear @ rot @ center)[:2], scale


def transform_boxes_xyxy(xyxy: np.ndarray, m: np.ndarray) -> np.ndarray:
    """Enclosing boxes of the four transformed corners of each box."""
    if len(xyxy) == 0:
        return xyxy.reshape(0, 4).astype(np.float32)
    x1, y1, x2, y2 = xyxy.T
    corners = np.stack([np.stack([x1, y1], 1), np.stack([x2, y1], 1), np.stack([x2, y2], 1), np.stack([x1, y2], 1)], 1)
    pts = corners @ m[:, :2].T + m[:, 2]
    return np.concatenate([pts.min(1), pts.max(1)], 1).astype(np.float32)


def keep_boxes(before: np.ndarray, after: np.ndarray, scale: float, cfg: AugmentConfig) -> np.ndarray:
    """Boolean mask of boxes still worth learning after clipping: not tiny, not mostly cut off."""
    w0, h0 = before[:, 2] - before[:, 0], before[:, 3] - before[:, 1]
    w1, h1 = after[:, 2] - after[:, 0], after[:, 3] - after[:, 1]
    ratio = (w1 * h1) / np.maximum(w0 * h0 * scale**2, 1e-9)
    return (w1 > cfg.min_box_px) & (h1 > cfg.min_box_px) & (ratio > cfg.min_area_ratio)


def random_affine(image: np.ndarray, xyxy: np.ndarray, class_id: np.ndarray, rng: np.random.Generator,
                  cfg: AugmentConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    h, w = image.shape[:2]
    m, scale = affine_matrix((h, w), rng, cfg)
    out = cv2.warpAffine(image, m, (w, h), flags=cv2.INTER_LINEAR, borderValue=(FILL_VALUE,) * 3)
    moved = transform_boxes_xyxy(xyxy, m)
    clipped = moved.copy()
    clipped[:, 0::2] = clipped[:, 0::2].clip(0, w)
    clipped[:, 1::2] = clipped[:, 1::2].clip(0, h)
    keep = keep_boxes(xyxy, clipped, scale, cfg)
    return out, clipped[keep], class_id[keep]


def hsv_jitter(image: np.ndarray, rng: np.random.Generator, cfg: AugmentConfig) -> np.ndarray:
    """Random hue/saturation/value shift (each channel on with probability 1/2), as YOLOX."""
    gains = rng.uniform(-1, 1, 3) * [cfg.hsv_h, cfg.hsv_s, cfg.hsv_v] * rng.integers(0, 2, 3)
    if not gains.any():
        return image
    hsv = cv2.cvtColor(image, cv2.COLOR_BGR2HSV).astype(np.int16)
    hsv[..., 0] = (hsv[..., 0] + int(gains[0])) % 180
    hsv[..., 1] = np.clip(hsv[..., 1] + int(gains[1]), 0, 255)
    hsv[..., 2] = np.clip(hsv[..., 2] + int(gains[2]), 0, 255)
    return cv2.cvtColor(hsv.astype(np.uint8), cv2.COLOR_HSV2BGR)


def flip_content(image: np.ndarray, xyxy: np.ndarray, content_w: int) -> tuple[np.ndarray, np.ndarray]:
    """Mirror the letterboxed content ``[:, :content_w]`` left-right; padding stays on the right."""
    out = image.copy()
    out[:, :content_w] = image[:, content_w - 1::-1] if content_w else image[:, :0]
    flipped = xyxy.copy()
    flipped[:, 0], flipped[:, 2] = content_w - xyxy[:, 2], content_w - xyxy[:, 0]
    return out, flipped


def letterbox_sample(image_bgr: np.ndarray, xyxy: np.ndarray, input_hw: tuple[int, int]
                     ) -> tuple[np.ndarray, np.ndarray, tuple[int, int]]:  # fmt: skip
    """Letterbox like run time; boxes scaled into the input; returns the content (h, w) as well."""
    boxed, info = letterbox(image_bgr, input_hw)
    return boxed, (xyxy * info.ratio).astype(np.float32), info.resized_hw


def crop_origin(size: int, crop: int, rng: np.random.Generator) -> int:
    """First row (or column) of a ``crop`` window centred at a uniform point of ``size``, kept inside."""
    centre = rng.uniform(0.0, size)
    return int(np.clip(round(centre - crop / 2), 0, max(0, size - crop)))


def random_crop(image: np.ndarray, xyxy: np.ndarray, class_id: np.ndarray, crop: int, content_hw: tuple[int, int],
                rng: np.random.Generator, cfg: AugmentConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """A ``crop`` x ``crop`` window inside the content region (padded with 114 where the content is smaller).

    The network is fully convolutional: training on crops at the inference scale keeps the objects'
    pixel size while costing a fraction of a full 640 x 640 step (the CPU budget's main lever).
    The window's centre is drawn uniformly over the content and the window then pushed inside it.
    A uniform top-left corner would cover a pixel at the border in 1 crop of ``ch - crop + 1``
    (the fisheye rim, where far and near-field vehicles are, was almost never trained); this way
    every pixel is covered by at least ~1/4 of the crops.
    """
    ch, cw = content_hw
    y0 = crop_origin(ch, crop, rng)
    x0 = crop_origin(cw, crop, rng)
    out = np.full((crop, crop, 3), FILL_VALUE, np.uint8)
    part = image[y0:y0 + crop, x0:x0 + crop]
    out[:part.shape[0], :part.shape[1]] = part
    moved = xyxy - np.array([x0, y0, x0, y0], np.float32)
    clipped = moved.copy()
    clipped[:, 0::2] = clipped[:, 0::2].clip(0, min(crop, cw - x0))
    clipped[:, 1::2] = clipped[:, 1::2].clip(0, min(crop, ch - y0))
    keep = keep_boxes(moved, clipped, 1.0, cfg)
    return out, clipped[keep], class_id[keep]


def augment_sample(boxed: np.ndarray, xyxy: np.ndarray, class_id: np.ndarray, content_hw: tuple[int, int],
                   rng: np.random.Generator, cfg: AugmentConfig, crop: int | None = None
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """Flip, (crop,) affine, HSV on an already letterboxed sample (see module docstring)."""
    if rng.random() < cfg.flip_prob:
        boxed, xyxy = flip_content(boxed, xyxy, content_hw[1])
    if crop is not None:
        boxed, xyxy, class_id = random_crop(boxed, xyxy, class_id, crop, content_hw, rng, cfg)
    boxed, xyxy, class_id = random_affine(boxed, xyxy, class_id, rng, cfg)
    return hsv_jitter(boxed, rng, cfg), xyxy, class_id
