"""On-arrival detection: each camera's frame is detected, then localized, by the worker thread."""

from __future__ import annotations

import threading
import time

import numpy as np

from msight_edge_perception.detection.detector import FrameResult
from msight_edge_perception.service import _NOT_LOCALIZED, ArrivalDetector
from msight_edge_perception.sources import Frame


class CountingDetector:
    def __init__(self) -> None:
        self.calls: list[str] = []

    def detect_frames(self, frames):  # noqa: ANN001, ANN201
        self.calls.extend(frames)
        return {c: FrameResult(c, None, "no boxes in a test") for c in frames}


def _frame(cam: str) -> Frame:
    return Frame(cam, np.zeros((8, 8, 3), np.uint8), 1, 1, 0)


def _run(arrival: ArrivalDetector, cams: list[str]) -> dict:
    stop = threading.Event()
    worker = threading.Thread(target=arrival.run, args=(stop,), daemon=True)
    worker.start()
    try:
        arrival.open(0)
        for cam in cams:
            arrival.offer(_frame(cam))
        deadline = time.monotonic() + 10
        while arrival.pending() or len(arrival.results) < len(arrival.cameras & set(cams)):
            assert time.monotonic() < deadline, "worker did not finish"
            time.sleep(0.01)
        return arrival.close()[1]
    finally:
        stop.set()
        worker.join(timeout=5)


def test_each_camera_is_localized_right_after_its_detection() -> None:
    seen = []

    def localize(cam: str, res: FrameResult) -> tuple:
        seen.append(cam)
        return (f"ground points of {cam}", None)

    det = CountingDetector()
    done = _run(ArrivalDetector(det, {"NE", "SW"}, lambda: None, localize), ["NE", "SW", "XX"])
    assert det.calls == ["NE", "SW"] and seen == ["NE", "SW"]  # XX is not a calibrated camera
    assert {c: loc for c, (_, _, loc) in done.items()} == {"NE": ("ground points of NE", None),
                                                          "SW": ("ground points of SW", None)}  # fmt: skip


def test_a_failing_localization_is_left_to_the_cycle() -> None:
    def localize(cam: str, res: FrameResult) -> tuple:
        raise ValueError("broken calibration")

    done = _run(ArrivalDetector(CountingDetector(), {"NE"}, lambda: None, localize), ["NE"])
    result, ms, localized = done["NE"]
    assert localized is _NOT_LOCALIZED and result.camera_id == "NE" and ms >= 0.0
