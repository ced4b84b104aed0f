"""The camera reader thread (``CameraWorker``) outlives what goes wrong in one of its iterations."""

from __future__ import annotations

import threading
from pathlib import Path

from msight_edge_perception.service import CameraWorker
from msight_edge_perception.sources import ClockGuard, FolderSource
from msight_shared.contracts import CameraState
from tests.edge.test_sources import _folder
from tests.support import wait_for


class _FailsOnce(FolderSource):
    """A real folder source whose first pass raises what no source catches (a bug, a library error)."""

    calls = 0

    def frames(self, stop):  # noqa: ANN001, ANN201
        self.calls += 1
        for i, f in enumerate(super().frames(stop)):
            if self.calls == 1 and i == 5:
                raise RuntimeError("reader bug")
            yield f


def test_a_source_that_raises_is_restarted_counted_and_shown(tmp_path: Path) -> None:
    src = _FailsOnce("NE", _folder(tmp_path, n=12), fps=50.0, loop=False)
    w = CameraWorker("NE", src, ClockGuard())
    seen: list[int] = []
    w.on_frame = lambda frame: seen.append(frame.index)
    stop = threading.Event()
    w.start(stop)
    try:
        assert wait_for(lambda: len(seen) >= 5 + 12), f"the camera never delivered again after one failure: {seen}"
        st = w.status("s", timeout_s=3.0, recent_s=10.0)
        assert st.state == CameraState.DEGRADED and "reader bug" in st.message
        assert src.counters.reconnects == 1 and src.calls == 2
        assert seen == sorted(set(seen)), "the restarted source's frames come after the ones already used"
    finally:
        stop.set()


def test_a_frame_callback_that_raises_does_not_end_the_reader(tmp_path: Path) -> None:
    src = FolderSource("NE", _folder(tmp_path), fps=50.0, loop=True)
    w = CameraWorker("NE", src, ClockGuard())
    seen: list[int] = []

    def on_frame(frame) -> None:  # noqa: ANN001
        seen.append(frame.index)
        if len(seen) == 2:
            raise RuntimeError("subscriber bug")

    w.on_frame = on_frame
    stop = threading.Event()
    w.start(stop)
    try:
        assert wait_for(lambda: len(seen) >= 10), f"the reader stopped after the callback raised: {seen}"
        assert seen == list(range(len(seen))), "the replay goes on where it was (no restart from frame 0)"
        st = w.status("s", timeout_s=3.0, recent_s=10.0)
        assert st.state == CameraState.DEGRADED and "subscriber bug" in st.message
    finally:
        stop.set()
