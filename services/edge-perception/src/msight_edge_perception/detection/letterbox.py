"""Letterbox exactly as YOLOX trains: resize keeping aspect, paste top-left on fill 114.

Training (msight_train.detector) imports this very function, so the model sees at run time the
same pixels it saw while learning. The network input is BGR 0-255 float32 CHW, no mean/std.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import cv2
import numpy as np

FILL_VALUE = 114


@dataclass(frozen=True)
class LetterboxInfo:
    """How an original image maps into the network input: ``input = (original - offset) * ratio``
    (top-left); ``offset_xy`` is the corner of the window cut from the frame, (0, 0) for all of it."""

    ratio: float
    original_hw: tuple[int, int]
    resized_hw: tuple[int, int]
    offset_xy: tuple[int, int] = (0, 0)


@dataclass(frozen=True)
class DetectionWindow:
    """The part of a camera's frame the detector looks at: the corner ``(x0, y0)`` in frame pixels,
    the network input ``input_hw`` it fills, the frame -> input scale ``ratio`` (the model's
    whole-frame letterbox scale, so objects keep the size the model was trained at), and the size
    ``frame_hw`` of the frames it was planned for (a frame of another size is detected whole)."""

    x0: int
    y0: int
    input_hw: tuple[int, int]
    ratio: float
    frame_hw: tuple[int, int]

    def __post_init__(self) -> None:
        if (self.x0 < 0 or self.y0 < 0 or not self.ratio > 0 or min(self.input_hw) < 32
                or self.x0 >= self.frame_hw[1] or self.y0 >= self.frame_hw[0]):  # fmt: skip
            raise ValueError(f"invalid detection window {self}")

    @property
    def span_hw(self) -> tuple[int, int]:
        """How many frame pixels (rows, columns) the window covers (before clipping at the frame)."""
        return math.ceil(self.input_hw[0] / self.ratio), math.ceil(self.input_hw[1] / self.ratio)

    def fits(self, image_hw: tuple[int, int]) -> bool:
        return tuple(image_hw) == tuple(self.frame_hw)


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
    _paste(cv2.resize(image_bgr, (rw, rh), interpolation=cv2.INTER_LINEAR), out_chw)
    return LetterboxInfo(r, (h, w), (rh, rw))


def window_into(image_bgr: np.ndarray, window: DetectionWindow, out_chw: np.ndarray) -> LetterboxInfo:
    """Cut ``window`` from the frame and scale it by the window's ratio into a (3, H, W) float32 slot,
    top-left, the rest filled as the letterbox fills it. A window reaching past the frame's edge
    takes what there is (never upscaled: the scale stays the window's)."""
    _check_image(image_bgr)
    ih, iw = out_chw.shape[1:]
    if (ih, iw) != tuple(window.input_hw):
        raise ValueError(f"window input {window.input_hw} does not match the slot {(ih, iw)}")
    h, w = image_bgr.shape[:2]
    if window.x0 >= w or window.y0 >= h:
        raise ValueError(f"window corner ({window.x0}, {window.y0}) is outside the {w}x{h} frame")
    fh, fw = window.span_hw
    crop = image_bgr[window.y0:window.y0 + fh, window.x0:window.x0 + fw]
    ch, cw = crop.shape[:2]
    rh, rw = min(ih, int(ch * window.ratio)), min(iw, int(cw * window.ratio))
    if rh < 1 or rw < 1:
        raise ValueError(f"window {window} leaves no pixels of the {w}x{h} frame")
    _paste(cv2.resize(crop, (rw, rh), interpolation=cv2.INTER_LINEAR), out_chw)
    return LetterboxInfo(window.ratio, (h, w), (rh, rw), (window.x0, window.y0))


def _paste(resized: np.ndarray, out_chw: np.ndarray) -> None:
    rh, rw = resized.shape[:2]
    out_chw[:, rh:, :] = FILL_VALUE
    out_chw[:, :rh, rw:] = FILL_VALUE
    for c in range(3):  # per-channel strided copy is faster than one big transpose + cast
        out_chw[c, :rh, :rw] = resized[:, :, c]


def _check_image(image_bgr: np.ndarray) -> None:
    if not isinstance(image_bgr, np.ndarray):
        raise ValueError(f"image must be a numpy array, got {type(image_bgr).__name__}")
    if image_bgr.ndim != 3 or image_bgr.shape[2] != 3 or image_bgr.dtype != np.uint8:
        raise ValueError(f"image must be (H, W, 3) uint8 BGR, got shape {image_bgr.shape} dtype {image_bgr.dtype}")
    if image_bgr.shape[0] < 2 or image_bgr.shape[1] < 2:
        raise ValueError(f"image is too small: {image_bgr.shape[1]}x{image_bgr.shape[0]}")


def fit_windows(bounds_px: Mapping[str, tuple[float, float, float, float] | None], frame_hw: Mapping[str, tuple[int, int]],
                full_input_hw: tuple[int, int], pad_px: float = 32.0, multiple: int = 32) -> dict[str, DetectionWindow]:  # fmt: skip
    """One window per camera around its pixel box (grown by ``pad_px``), all of one network size so
    the cameras still share one model call.

    The scale is each frame's full letterbox scale into ``full_input_hw``. Each window's corner
    sits on the model's coarsest grid (``multiple`` network pixels, the largest stride) of the whole
    frame, so inside the window every cell sees the pixels it sees in the whole frame; only a window
    pushed against the frame's right or bottom edge may leave the grid (it must still hold its box).
    The common size is the smallest multiple of ``multiple`` that holds every grown box so placed,
    never more than a whole frame's letterbox. A camera whose box is None, or whose window would be
    no smaller than its whole frame, gets none (it is detected whole).
    """
    spans: dict[str, tuple[tuple[int, int], tuple[int, int]]] = {}  # cam -> ((first, end) cell in x, in y)
    ratios: dict[str, float] = {}
    for cam, box in bounds_px.items():
        if box is None or cam not in frame_hw:
            continue
        r = letterbox_ratio(frame_hw[cam], full_input_hw)
        cell = multiple / r  # frame pixels per coarsest cell
        h, w = frame_hw[cam]
        u0, v0 = max(box[0] - pad_px, 0.0), max(box[1] - pad_px, 0.0)
        u1, v1 = min(box[2] + pad_px, float(w)), min(box[3] + pad_px, float(h))
        ratios[cam] = r
        spans[cam] = ((math.floor(u0 / cell), math.ceil(u1 / cell)), (math.floor(v0 / cell), math.ceil(v1 / cell)))
    if not spans:
        return {}
    cells_w = max(x1 - x0 for (x0, x1), _ in spans.values())
    cells_h = max(y1 - y0 for _, (y0, y1) in spans.values())
    input_hw = (min(cells_h * multiple, full_input_hw[0]), min(cells_w * multiple, full_input_hw[1]))
    if input_hw == tuple(full_input_hw):
        return {}
    windows = {}
    for cam, ((cx0, cx1), (cy0, cy1)) in spans.items():
        r = ratios[cam]
        cell = multiple / r
        h, w = frame_hw[cam]
        fh, fw = math.ceil(input_hw[0] / r), math.ceil(input_hw[1] / r)
        if fh >= h and fw >= w:
            continue
        # centre the box's cells in the window (on the grid), then keep the window on the frame
        gx = max(0, cx0 - (input_hw[1] // multiple - (cx1 - cx0)) // 2)
        gy = max(0, cy0 - (input_hw[0] // multiple - (cy1 - cy0)) // 2)
        x0 = min(int(round(gx * cell)), max(w - fw, 0))
        y0 = min(int(round(gy * cell)), max(h - fh, 0))
        windows[cam] = DetectionWindow(x0, y0, input_hw, r, (h, w))
    return windows
