"""Letterbox exactly as YOLOX trains: resize keeping aspect, paste top-left on fill 114.

Training (msight_train.detector) imports this very function, so the model sees at run time the
same pixels it saw while learning. The network input is BGR 0-255 float32 CHW, no mean/std.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

FILL_VALUE = 114


@dataclass(frozen=True)
class LetterboxInfo:
    """How an original image maps into the network input: ``input = original * ratio`` (top-left)."""

    ratio: float
    original_hw: tuple[int, int]
    resized_hw: tuple[int, int]


def letterbox_ratio(original_hw: tuple[int, int], input_hw: tuple[int, int]) -> float:
    return min(input_hw[0] / original_hw[0], input_hw[1] / original_hw[1])


def letterbox(image_bgr: np.ndarray, input_hw: tuple[int, int]) -> tuple[np.ndarray, LetterboxInfo]:
    """(H, W, 3) uint8 -> ((input_h, input_w, 3) uint8 letterboxed, info). HWC, for training code."""
    _check_image(image_bgr)
    h, w = image_bgr.shape[:2]
    r = letterbox_ratio((h, w), input_hw)
    rh, rw = int(h * r), int(w * r)
    out = np.full((input_hw[0], input_hw[1], 3), FILL_VALUE, np.uint8)
    out[:rh, :rw] = cv2.resize(image_bgr, (rw, rh), interpolation=cv2.INTER_LINEAR)
    return out, LetterboxInfo(r, (h, w), (rh, rw))


def letterbox_into(image_bgr: np.ndarray, out_chw: np.ndarray) -> LetterboxInfo:
    """Letterbox straight into a (3, input_h, input_w) float32 slot of a batch (no extra copies).

    Same pixels as :func:`letterbox` followed by HWC->CHW and a float cast (a test pins that).
    """
    _check_image(image_bgr)
    h, w = image_bgr.shape[:2]
    ih, iw = out_chw.shape[1:]
    r = letterbox_ratio((h, w), (ih, iw))
    rh, rw = int(h * r), int(w * r)
    resized = cv2.resize(image_bgr, (rw, rh), interpolation=cv2.INTER_LINEAR)
    out_chw[:, rh:, :] = FILL_VALUE
    out_chw[:, :rh, rw:] = FILL_VALUE
    for c in range(3):  # per-channel strided copy is faster than one big transpose + cast
        out_chw[c, :rh, :rw] = resized[:, :, c]
    return LetterboxInfo(r, (h, w), (rh, rw))


def _check_image(image_bgr: np.ndarray) -> None:
    if not isinstance(image_bgr, np.ndarray):
        raise ValueError(f"image must be a numpy array, got {type(image_bgr).__name__}")
    if image_bgr.ndim != 3 or image_bgr.shape[2] != 3 or image_bgr.dtype != np.uint8:
        raise ValueError(f"image must be (H, W, 3) uint8 BGR, got shape {image_bgr.shape} dtype {image_bgr.dtype}")
    if image_bgr.shape[0] < 2 or image_bgr.shape[1] < 2:
        raise ValueError(f"image is too small: {image_bgr.shape[1]}x{image_bgr.shape[0]}")
