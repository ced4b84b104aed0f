"""On-arrival detection: each camera's first frame of the open cycle, detected on the worker thread
through that cycle's detection window; late, doubled or failing frames never reach the cycle."""

from __future__ import annotations

import threading
import time
from collections.abc import Mapping

import numpy as np

from msight_edge_perception.detection.detections import Detections
from msight_edge_perception.detection.detector import FrameResult
from msight_edge_perception.detection.letterbox import DetectionWindow
from msight_edge_perception.service import ArrivalDetector
from msight_edge_perception.sources import Frame

WIN = DetectionWindow(x0=128, y0=0, input_hw=(480, 512), ratio=0.5, frame_hw=(960, 1280))


class RecordingDetector:
    def __init__(self, fail_on: str = "") -> None:
        self.calls: list[tuple[str, dict]] = []
        self.fail_on = fail_on

    def detect_frames(self, frames: Mapping[str, object], windows: Mapping[str, DetectionWindow] | None = None) -> dict:
        (cam,) = frames
        self.calls.append((cam, dict(windows or {})))
        if cam == self.fail_on:
            raise RuntimeError("model call failed")
        return {cam: FrameResult(cam, Detections.empty())}


def _frame(cam: str, index: int = 0) -> Frame:
    return Frame(cam, np.zeros((960, 1280, 3), np.uint8), 1_700_000_000_000_000_000, 0, index)


def _wait(arrival: ArrivalDetector, cams: set[str], timeout_s: float = 5.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        with arrival._lock:
            if cams <= set(arrival.results):
                return
        time.sleep(0.005)
    raise AssertionError(f"no results for {cams - set(arrival.results)}")


def test_each_cameras_first_frame_is_detected_through_its_window() -> None:
    det = RecordingDetector(fail_on="SE")
    notified = threading.Event()
    arrival = ArrivalDetector(det, {"NE", "NW", "SE"}, notified.set)
    stop = threading.Event()
    worker = threading.Thread(target=arrival.run, args=(stop,), daemon=True)
    worker.start()
    try:
        arrival.offer(_frame("NE"))  # no cycle open: ignored
        arrival.open(0, {"NE": WIN})
        arrival.offer(_frame("NE", 1))
        arrival.offer(_frame("NE", 2))  # the camera's second frame of the cycle: ignored
        arrival.offer(_frame("NW", 1))
        arrival.offer(_frame("SE", 1))
        arrival.offer(_frame("SW", 1))  # not a camera of this detector
        _wait(arrival, {"NE", "NW", "SE"})
        picked, done = arrival.close()
    finally:
        stop.set()
        worker.join(timeout=5)
    assert not worker.is_alive()
    assert notified.is_set()
    assert {c: f.index for c, f in picked.items()} == {"NE": 1, "NW": 1, "SE": 1}
    assert sorted(det.calls, key=lambda c: c[0]) == [("NE", {"NE": WIN}), ("NW", {}), ("SE", {})]
    assert done["NE"][0].detections is not None and done["NW"][0].detections is not None
    assert done["SE"][0].detections is None and "detection failed" in done["SE"][0].error, "a failing call is that camera's fault"


def test_a_frame_of_a_closed_cycle_is_not_detected_into_the_next() -> None:
    det = RecordingDetector()
    arrival = ArrivalDetector(det, {"NE"}, lambda: None)
    arrival.open(0, {"NE": WIN})
    arrival.offer(_frame("NE", 1))  # queued, but cycle 0 closes before the worker runs
    arrival.close()
    arrival.open(1)
    stop = threading.Event()
    worker = threading.Thread(target=arrival.run, args=(stop,), daemon=True)
    worker.start()
    try:
        arrival.offer(_frame("NE", 2))
        _wait(arrival, {"NE"})
        picked, done = arrival.close()
    finally:
        stop.set()
        worker.join(timeout=5)
    assert picked["NE"].index == 2 and set(done) == {"NE"}
    assert det.calls == [("NE", {})], "only cycle 1's frame, and cycle 1 has no window"


class _PickedArrival:
    """What ``ArrivalDetector`` hands the cycle when it closes: these frames, each detected."""

    def __init__(self, frames: dict[str, Frame]) -> None:
        self.cameras = set(frames)
        self.picked = dict(frames)
        self._frames = frames

    def open(self, cycle: int, windows=None) -> None:  # noqa: ANN001
        pass

    def pending(self) -> set[str]:
        return set()

    def close(self):  # noqa: ANN201
        return dict(self._frames), {c: (FrameResult(c, Detections.empty()), 1.0) for c in self._frames}


def test_a_camera_captured_far_from_the_others_is_left_out_of_the_cycle() -> None:
    """On-arrival mode took each camera's first frame of the cycle whatever its capture time: a
    lagging stream's frame (3 s old here) was fused with the others'. It is dropped and counted,
    as in the frame-set mode."""
    from pathlib import Path

    from msight_edge_perception.service import EdgeService
    from msight_edge_perception.settings import EdgeSettings

    site = Path(__file__).resolve().parents[2] / "sites" / "state-ellsworth" / "site.yaml"
    svc = EdgeService(EdgeSettings(site=site))
    t0 = 1_700_000_000_000_000_000
    frames = {c: Frame(c, np.zeros((960, 1280, 3), np.uint8), t0 + k * 20_000_000, t0, 1) for k, c in enumerate(("NE", "NW", "SE"))}
    frames["SW"] = Frame("SW", np.zeros((960, 1280, 3), np.uint8), t0 - 3_000_000_000, t0, 1)
    svc.arrival = _PickedArrival(frames)
    chosen, results, _ = svc.gather_detected()
    assert set(chosen) == set(results) == {"NE", "NW", "SE"}
    assert svc.counters.frames_dropped_skew == 1
