"""Camera sources: recorded folders of frames, video files and network streams (through OpenCV).

A source yields decoded frames with their capture time; a frame that cannot be decoded or has
the wrong size is skipped and counted, never raised to the caller.
"""

from __future__ import annotations

import logging
import re
import threading
import time
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from msight_shared.site import StreamSource

log = logging.getLogger(__name__)

IMAGE_SUFFIXES = {".jpg", ".jpeg", ".png", ".bmp"}
# Recorded footage names frames by capture time, e.g. 2023-12-19_11-00-00-034395.jpg.
_STAMP = re.compile(r"(\d{4})-(\d{2})-(\d{2})_(\d{2})-(\d{2})-(\d{2})-(\d{6})")


def capture_time_from_name(name: str) -> int | None:
    """Capture time (ns since epoch, UTC) encoded in a frame's file name, if any."""
    m = _STAMP.search(name)
    if not m:
        return None
    y, mo, d, h, mi, s, us = map(int, m.groups())
    try:
        return int(datetime(y, mo, d, h, mi, s, us, tzinfo=timezone.utc).timestamp() * 1e9)
    except ValueError:
        return None


@dataclass
class Frame:
    camera_id: str
    image_bgr: np.ndarray  # (H, W, 3) uint8
    capture_ns: int  # when it was taken (file name stamp, else arrival time)
    arrival_ns: int  # when this process got it
    index: int


@dataclass
class SourceCounters:
    frames_in: int = 0
    frames_skipped: int = 0
    last_frame_ns: int | None = None
    last_error: str = ""
    lock: threading.Lock = field(default_factory=threading.Lock, repr=False)


def decode_frame(data: bytes, expected_hw: tuple[int, int] | None) -> np.ndarray:
    """Decode an encoded image; ValueError when empty, corrupt or of the wrong size."""
    import cv2

    if not data:
        raise ValueError("empty frame")
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    if img is None:
        raise ValueError("frame could not be decoded")
    if expected_hw is not None and img.shape[:2] != expected_hw:
        raise ValueError(f"frame is {img.shape[1]}x{img.shape[0]}, expected {expected_hw[1]}x{expected_hw[0]}")
    return img


class FolderSource:
    """Replays a folder of frames in name order at ``fps`` (looping if asked), like a live camera."""

    def __init__(self, camera_id: str, folder: Path, fps: float, loop: bool = True,
                 expected_hw: tuple[int, int] | None = None) -> None:  # fmt: skip
        self.camera_id, self.folder, self.fps, self.loop, self.expected_hw = camera_id, folder, fps, loop, expected_hw
        self.files = sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES) if folder.is_dir() else []
        if not self.files:
            raise FileNotFoundError(f"camera {camera_id}: no frames in {folder}")
        self.counters = SourceCounters()

    def frames(self, stop: threading.Event):  # -> Iterator[Frame]
        """Yield frames paced at ``fps`` until ``stop`` is set (or the folder ends without loop)."""
        period = 1.0 / self.fps
        index, next_t = 0, time.monotonic()
        while not stop.is_set():
            path = self.files[index % len(self.files)]
            try:
                img = decode_frame(path.read_bytes(), self.expected_hw)
            except (OSError, ValueError) as exc:
                with self.counters.lock:
                    self.counters.frames_skipped += 1
                    self.counters.last_error = f"{path.name}: {exc}"
                log.warning("camera %s: skipped %s: %s", self.camera_id, path.name, exc)
            else:
                now = time.time_ns()
                with self.counters.lock:
                    self.counters.frames_in += 1
                    self.counters.last_frame_ns = now
                yield Frame(self.camera_id, img, capture_time_from_name(path.name) or now, now, index)
            index += 1
            if index >= len(self.files) and not self.loop:
                return
            next_t += period
            stop.wait(max(0.0, next_t - time.monotonic()))


def open_source(camera_id: str, spec: StreamSource, resolve, expected_hw: tuple[int, int] | None = None):  # noqa: ANN001
    """Build the source a site file describes (``resolve`` makes its paths absolute)."""
    if spec.kind == "folder":
        return FolderSource(camera_id, resolve(spec.uri), spec.fps, spec.loop, expected_hw)
    raise NotImplementedError(f"camera {camera_id}: source kind {spec.kind!r} is not supported yet")
