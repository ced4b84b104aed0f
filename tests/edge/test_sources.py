"""Camera sources: frame decoding and validation, folder replay across loops, the clock guard."""

from __future__ import annotations

import re
import threading
from pathlib import Path

import cv2
import numpy as np
import pytest

from msight_edge_perception.sources import (
    ClockGuard,
    FolderSource,
    TwinSpec,
    UrlSource,
    VideoSource,
    capture_time_from_name,
    decode_frame,
    open_source,
)
from msight_shared.site import StreamSource

S = 1_000_000_000


def _jpeg(h: int = 48, w: int = 64, value: int = 120) -> bytes:
    img = np.full((h, w, 3), value, np.uint8)
    cv2.circle(img, (w // 2, h // 2), 10, (0, 0, 255), -1)
    return cv2.imencode(".jpg", img)[1].tobytes()


@pytest.mark.parametrize(
    ("name", "expected_ns"),
    [
        ("2023-12-19_11-00-00-034395.jpg", 1702983600_034395_000),
        ("ne_2022-06-23_10-00-25-310367.jpg", 1655978425_310367_000),
        ("frame_0001.jpg", None),
        ("2023-13-19_11-00-00-000000.jpg", None),  # month 13: not a time
    ],
)
def test_capture_time_from_name_is_exact_to_the_microsecond(name: str, expected_ns: int | None) -> None:
    assert capture_time_from_name(name) == expected_ns


@pytest.mark.parametrize(
    ("data", "expected_hw", "message"),
    [
        (b"", None, "empty"),
        (b"not an image at all", None, "could not be decoded"),
        (_jpeg()[:-200], None, "truncated JPEG"),
        (_jpeg(), (96, 128), "expected 128x96"),
    ],
)
def test_bad_frames_are_refused_with_the_reason(data: bytes, expected_hw, message: str) -> None:  # noqa: ANN001
    with pytest.raises(ValueError, match=message):
        decode_frame(data, expected_hw)


def test_a_good_frame_decodes() -> None:
    assert decode_frame(_jpeg(), (48, 64)).shape == (48, 64, 3)


def _with_thumbnail(jpeg: bytes) -> bytes:
    """``jpeg`` with an APP1 segment holding a whole small JPEG (as EXIF thumbnails are): an
    end-of-image marker in the header that is not the image's."""
    payload = b"Exif\x00\x00" + _jpeg(8, 8)
    return jpeg[:2] + b"\xff\xe1" + (len(payload) + 2).to_bytes(2, "big") + payload + jpeg[2:]


def _progressive() -> bytes:
    img = cv2.resize(cv2.imdecode(np.frombuffer(_jpeg(), np.uint8), cv2.IMREAD_COLOR), (64, 48))
    return cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_PROGRESSIVE, 1])[1].tobytes()


@pytest.mark.parametrize(
    ("data", "complete"),
    [
        (_jpeg() + bytes(100), True),  # padding after the end marker
        (_jpeg() + b"X" * 4096, True),  # metadata after it
        (_with_thumbnail(_jpeg()), True),
        (_progressive() + bytes(300), True),
        (_with_thumbnail(_jpeg())[:-200], False),  # cut short: the thumbnail's marker does not count
        (_progressive()[:-150], False),
        (_jpeg()[:2], False),
        (_jpeg()[:40], False),  # cut in the header
    ],
)
def test_jpeg_end_marker_may_be_followed_by_bytes_but_must_follow_the_image(data: bytes, complete: bool) -> None:
    if complete:
        assert decode_frame(data, (48, 64)).shape == (48, 64, 3)
    else:
        with pytest.raises(ValueError, match="truncated JPEG"):
            decode_frame(data, (48, 64))


def _folder(tmp_path: Path, n: int = 4, period_us: int = 200_000) -> Path:
    d = tmp_path / "cam"
    d.mkdir()
    for i in range(n):
        us = 100_000 + i * period_us
        (d / f"2023-12-19_11-00-0{us // 1_000_000}-{us % 1_000_000:06d}.jpg").write_bytes(_jpeg())
    return d


def _take(source, n: int) -> list:  # noqa: ANN001
    stop = threading.Event()
    out = []
    for f in source.frames(stop):
        out.append(f)
        if len(out) >= n:
            stop.set()
    return out


def test_folder_replay_continues_capture_times_across_loops(tmp_path: Path) -> None:
    src = FolderSource("NE", _folder(tmp_path), fps=50.0, loop=True)
    frames = _take(src, 10)
    caps = np.array([f.capture_ns for f in frames])
    assert np.all(np.diff(caps) > 0), "a looping replay must not go back in time"
    assert np.allclose(np.diff(caps), 0.2 * S, atol=1000), "the loop continues at the recorded period"
    assert src.counters.frames_in == 10 and src.counters.frames_skipped == 0


def test_folder_replay_skips_and_counts_corrupt_and_vanished_files(tmp_path: Path) -> None:
    d = _folder(tmp_path, n=4)
    files = sorted(d.iterdir())
    files[1].write_bytes(b"\xff\xd8garbage")
    src = FolderSource("NE", d, fps=100.0, loop=False)
    files[2].unlink()  # gone after the source listed the folder
    frames = _take(src, 10)
    assert [f.index for f in frames] == [0, 3]
    assert src.counters.frames_skipped == 2
    assert files[2].name in src.counters.last_error


def _huge_png() -> bytes:
    """A PNG whose header declares 60000 x 60000 pixels: OpenCV refuses it with cv2.error, not None."""
    import struct
    import zlib

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    ihdr = struct.pack(">IIBBBBB", 60000, 60000, 8, 2, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(b"\0" * 100)) + chunk(b"IEND", b"")


def test_a_frame_declaring_a_huge_picture_is_skipped_not_raised(tmp_path: Path) -> None:
    """cv2.error (not a ValueError) escaped the folder source and ended the camera's reader thread:
    the camera stayed down until the service was restarted."""
    with pytest.raises(ValueError, match="could not be decoded"):
        decode_frame(_huge_png(), None)
    d = _folder(tmp_path, n=3)
    files = sorted(d.iterdir())
    files[1].rename(files[1].with_suffix(".png")).write_bytes(_huge_png())
    src = FolderSource("NE", d, fps=100.0, loop=False)
    frames = _take(src, 10)
    assert [f.index for f in frames] == [0, 2]
    assert src.counters.frames_skipped == 1 and "could not be decoded" in src.counters.last_error


def test_folder_without_frames_is_a_clear_error(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match="no frames"):
        FolderSource("NE", tmp_path / "missing", fps=5.0)


def test_video_file_source_loops(tmp_path: Path) -> None:
    path = tmp_path / "clip.mp4"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 5.0, (64, 48))
    if not writer.isOpened():
        pytest.skip("this OpenCV build cannot write mp4v")
    for i in range(3):
        writer.write(np.full((48, 64, 3), 40 * i, np.uint8))
    writer.release()
    src = VideoSource("NE", path, fps=100.0, loop=True, expected_hw=(48, 64))
    frames = _take(src, 7)
    assert len(frames) == 7 and frames[0].image_bgr.shape == (48, 64, 3)
    assert src.counters.frames_in == 7


def _mjpg_video(path: Path, n: int = 10, blank_frames: bool = False) -> Path:
    """A 320 x 240 MJPG AVI; ``blank_frames``: every frame's payload zeroed (it opens, nothing decodes)."""
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 5.0, (320, 240))
    if not writer.isOpened():
        pytest.skip("this OpenCV build cannot write MJPG")
    for i in range(n):
        writer.write(np.full((240, 320, 3), 20 * i, np.uint8))
    writer.release()
    if blank_frames:
        data = bytearray(path.read_bytes())
        for m in re.finditer(rb"00dc", bytes(data)):  # AVI video chunk: id, size, payload
            size, start = int.from_bytes(data[m.start() + 4:m.start() + 8], "little"), m.start() + 8
            if 0 < size < 5000:
                data[start:start + size] = bytes(size)
        path.write_bytes(bytes(data))
    return path


def _run_for(source, seconds: float) -> tuple[int, float, float]:  # noqa: ANN001
    """(frames delivered, CPU seconds the reading thread used, seconds until the source ended) in
    at most ``seconds`` of wall time."""
    import time

    stop, out = threading.Event(), {}
    t0 = time.monotonic()

    def read() -> None:
        out["frames"] = sum(1 for _ in source.frames(stop))
        out["cpu_s"], out["took_s"] = time.thread_time(), time.monotonic() - t0

    thread = threading.Thread(target=read, daemon=True)
    thread.start()
    time.sleep(seconds)
    stop.set()
    thread.join(5)
    assert not thread.is_alive(), "the source must stop when asked"
    return out["frames"], out["cpu_s"], out["took_s"]


def test_a_video_without_decodable_frames_backs_off_and_says_so(tmp_path: Path) -> None:
    src = VideoSource("NE", _mjpg_video(tmp_path / "blank.avi", blank_frames=True), fps=20.0, loop=True)
    frames, cpu_s, _ = _run_for(src, 1.6)
    assert frames == 0
    assert cpu_s < 0.4, f"reading a frameless video used {cpu_s:.2f} s of CPU in 1.6 s: it spins"
    assert 1 <= src.counters.reconnects <= 3, "reopened with the capped back-off (0.5, 1, 2 s ...)"
    assert "no frame could be read" in src.counters.last_error


@pytest.mark.parametrize("loop", [False, True])
def test_video_frames_of_the_wrong_size_are_paced_and_counted(tmp_path: Path, loop: bool) -> None:
    src = VideoSource("NE", _mjpg_video(tmp_path / "clip.avi"), fps=20.0, loop=loop, expected_hw=(100, 100))
    frames, cpu_s, took_s = _run_for(src, 1.0)
    assert frames == 0 and "expected 100x100" in src.counters.last_error
    if loop:
        assert 10 <= src.counters.frames_skipped <= 25, "one per frame period, not as fast as they decode"
    else:
        assert src.counters.frames_skipped == 10 and took_s > 0.35, "the 10 frames take their 0.5 s"
    assert cpu_s < 0.5


@pytest.mark.parametrize(
    ("kind", "uri", "error"),
    [
        ("url", "ftp://camera/stream", "rtsp://"),
        ("video", "missing.mp4", "no video file"),
        ("folder", "missing-folder", "no frames"),
    ],
)
def test_open_source_refuses_bad_specs(tmp_path: Path, kind: str, uri: str, error: str) -> None:
    spec = StreamSource(kind=kind, uri=uri)
    with pytest.raises((ValueError, FileNotFoundError), match=error):
        open_source("NE", spec, lambda p: tmp_path / p)


@pytest.mark.parametrize(
    ("uri", "expected"),
    [
        ("seed=7", TwinSpec(7)),
        ("seed=3, start=120, calibration=plausible, drift_days=30", TwinSpec(3, 120.0, "plausible", 30.0)),
        ("start=5", None),
        ("seed=1,colour=red", None),
        ("seed=1,calibration=best", None),
    ],
)
def test_twin_spec_parsing(uri: str, expected: TwinSpec | None) -> None:
    if expected is None:
        with pytest.raises(ValueError, match="twin source"):
            TwinSpec.parse(uri)
    else:
        assert TwinSpec.parse(uri) == expected


def _feed(guard: ClockGuard, offsets_s: list[float], period_s: float = 0.2) -> list[int]:
    out = []
    for i, off in enumerate(offsets_s):
        arrival = 10_000 * S + int(i * period_s * S)
        out.append(guard.correct(arrival + int(off * S), arrival, lambda: 0))
    return out


def test_clock_guard_passes_a_steady_clock_untouched() -> None:
    guard = ClockGuard()
    offsets = [-3600.0 + 0.01 * (i % 3) for i in range(20)]  # a replay from an hour ago, with jitter
    fixed = _feed(guard, offsets)
    arrival = [10_000 * S + int(i * 0.2 * S) for i in range(20)]
    assert fixed == [a + int(o * S) for a, o in zip(arrival, offsets, strict=True)]
    assert guard.jumps == 0


def test_clock_guard_replaces_a_jump_and_says_so() -> None:
    guard = ClockGuard()
    fixed = _feed(guard, [0.0] * 5 + [3600.0] + [0.0] * 3)
    assert guard.jumps == 1
    assert "jumped by +3600" in guard.message
    assert abs(fixed[5] - (10_000 * S + int(5 * 0.2 * S))) < 0.05 * S
    assert np.all(np.diff(fixed) > 0)


def test_clock_guard_refuses_time_going_backwards() -> None:
    guard = ClockGuard()
    fixed = _feed(guard, [0.0, 0.0, 0.0, -0.5, 0.0])  # 4th frame stamped before the 3rd
    assert guard.jumps == 1 and np.all(np.diff(fixed) > 0)


def test_clock_guard_rebases_after_a_lasting_clock_change() -> None:
    guard = ClockGuard(rebase_after=5)
    fixed = _feed(guard, [0.0] * 3 + [60.0] * 8)
    assert guard.jumps == 5, "only the frames before the re-base are jumps"
    assert "re-based" in guard.message
    assert fixed[-1] - (10_000 * S + int(10 * 0.2 * S)) == pytest.approx(60 * S, abs=0.05 * S)


def test_clock_guard_rebased_onto_a_clock_set_back_continues_at_the_frame_rate() -> None:
    guard = ClockGuard(rebase_after=10)
    fixed = _feed(guard, [0.0] * 5 + [-60.0] * 25)  # set back 60 s at frame 5, and it stays there
    assert "re-based by -60" in guard.message
    # frame 14 is the re-base: from there the camera's own (set back) times, at its real rate
    assert np.allclose(np.diff(fixed[14:]), 0.2 * S, atol=1000), "not 1 ns steps until the old times are passed"
    assert fixed[-1] - (10_000 * S + int(29 * 0.2 * S)) == pytest.approx(-60 * S, abs=0.05 * S)
    assert np.all(np.diff(fixed[:14]) > 0) and np.all(np.diff(fixed[15:]) > 0), "only the re-base steps back"


def _stamped_folder(root: Path, name: str, first_us: int, n: int = 6, period_us: int = 100_000) -> Path:
    d = root / name
    d.mkdir()
    for i in range(n):
        us = first_us + i * period_us
        (d / f"2023-12-19_11-00-0{us // 1_000_000}-{us % 1_000_000:06d}.jpg").write_bytes(_jpeg())
    return d


def test_recorded_time_replay_keeps_the_cameras_phases(tmp_path: Path) -> None:
    import time

    a = FolderSource("A", _stamped_folder(tmp_path, "a", 0), fps=10.0, loop=False)
    b = FolderSource("B", _stamped_folder(tmp_path, "b", 40_000), fps=10.0, loop=False)  # 40 ms after A
    origin = min(a.first_stamp_ns, b.first_stamp_ns)
    start = time.monotonic() + 0.05
    assert a.replay_at_recorded_times(origin, start) and b.replay_at_recorded_times(origin, start)
    got: dict[str, list] = {}
    threads = [threading.Thread(target=lambda s=s: got.setdefault(s.camera_id, _take(s, 6))) for s in (a, b)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(10)
    phase = np.median([(fb.arrival_ns - fa.arrival_ns) / 1e6 for fa, fb in zip(got["A"], got["B"], strict=True)])
    assert 20 < phase < 60, f"B should arrive ~40 ms after A, got {phase:.1f} ms"
    assert np.allclose(np.diff([f.arrival_ns for f in got["A"]]) / 1e6, 100, atol=40)


def test_shifted_stamps_move_every_capture_time_by_one_offset(tmp_path: Path) -> None:
    src = FolderSource("A", _stamped_folder(tmp_path, "a", 0, n=3), fps=10.0, loop=True)
    before = [src.capture_ns(i, 0) for i in range(7)]  # across two loops
    first = src.first_stamp_ns
    offset = 3 * 365 * 86_400 * 10**9 + 123
    src.shift_stamps(offset)
    assert [src.capture_ns(i, 0) for i in range(7)] == [t + offset for t in before]
    assert src.first_stamp_ns == first + offset
    src.shift_stamps(0)
    assert [src.capture_ns(i, 0) for i in range(7)] == before


def _backjump_folder(root: Path, n: int = 10, period_us: int = 50_000, back_s: int = 3600) -> Path:
    """Stamps that go back ``back_s`` halfway (the camera's clock was reset while recording)."""
    d = root / "backjump"
    d.mkdir()
    for i in range(n):
        t_us = 11 * 3600 * 1_000_000 + i * period_us - (back_s * 1_000_000 if i >= n // 2 else 0)
        h, rest = divmod(t_us, 3600 * 1_000_000)
        m, rest = divmod(rest, 60 * 1_000_000)
        s, us = divmod(rest, 1_000_000)
        (d / f"{i:03d}_2023-12-19_{h:02d}-{m:02d}-{s:02d}-{us:06d}.jpg").write_bytes(_jpeg())
    return d


def _replay(src: FolderSource, n: int, behind_s: float = 0.0) -> tuple[list, float]:
    import time

    src.replay_at_recorded_times(src.first_stamp_ns, time.monotonic() - behind_s)
    t0 = time.monotonic()
    frames = _take(src, n)
    return frames, time.monotonic() - t0


@pytest.mark.parametrize("loop", [False, True])
def test_recorded_time_replay_keeps_its_pace_when_the_stamps_go_back(tmp_path: Path, loop: bool) -> None:
    src = FolderSource("NE", _backjump_folder(tmp_path), fps=20.0, loop=loop)
    frames, took_s = _replay(src, 25)
    n = 25 if loop else 10
    assert [f.index for f in frames] == list(range(n)), "every frame, in order, across the jump (and the loop)"
    assert src.counters.frames_skipped == 0
    assert took_s > 0.7 * (n - 1) / 20.0, f"{n} frames at 20 fps took {took_s:.2f} s: a burst"
    steps = np.diff([f.capture_ns for f in frames[:10]]) / S
    assert steps[4] == pytest.approx(-3600 + 0.05), "the jump reaches the clock guard, which flags it"


def test_recorded_time_replay_that_fell_behind_counts_the_frames_it_drops(tmp_path: Path) -> None:
    src = FolderSource("NE", _folder(tmp_path, n=30, period_us=50_000), fps=20.0, loop=False)
    frames, _ = _replay(src, 30, behind_s=0.5)
    assert frames and frames[0].index > 0, "a late start drops frames like a live camera"
    assert len(frames) + src.counters.frames_skipped == 30, "each frame is delivered or counted"
    assert "behind" in src.counters.last_error


# -- url sources against a real local MJPEG stream -------------------------------------------------


class _MjpegServer:
    """An HTTP camera on 127.0.0.1 serving ``multipart/x-mixed-replace`` JPEG parts at ``fps``.

    ``mode``: ``ok``; ``stall`` (connections stay open, nothing more is sent; a new one gets its
    headers, then nothing, until ``ok`` again); ``404``. ``bad_every``: every n-th part is
    ``bad`` (``garbage``, ``header_cut``: cut in the JPEG header, ``scan_cut``: cut in the image
    data). ``down()`` closes the listener and every connection (connections are refused),
    ``up()`` listens on the same port again.
    """

    def __init__(self, hw: tuple[int, int] = (48, 64), fps: float = 25.0) -> None:
        import http.server

        self.hw, self.period, self.mode = hw, 1.0 / fps, "ok"
        self.bad, self.bad_every = "garbage", 0
        self.connections = 0
        self._closing = threading.Event()
        self._handlers: list[threading.Thread] = []
        server = self

        class Handler(http.server.BaseHTTPRequestHandler):
            def log_message(self, *args) -> None:  # noqa: ANN002
                return None

            def do_GET(self) -> None:
                server._handlers.append(threading.current_thread())
                server.connections += 1
                server._serve(self)

        self._handler_cls = Handler
        self.port = 0
        self.up()

    def up(self) -> None:
        import http.server

        self._closing.clear()
        self._httpd = http.server.ThreadingHTTPServer(("127.0.0.1", self.port), self._handler_cls)
        self._httpd.daemon_threads = True
        self.port = self._httpd.server_address[1]
        self._thread = threading.Thread(target=self._httpd.serve_forever, kwargs={"poll_interval": 0.05}, daemon=True)
        self._thread.start()

    def url(self, auth: str = "") -> str:
        return f"http://{auth}127.0.0.1:{self.port}/stream.mjpg"

    def _part(self, i: int) -> bytes:
        img = np.full((*self.hw, 3), (30 * i) % 250, np.uint8)
        data = cv2.imencode(".jpg", img)[1].tobytes()
        if self.bad_every and i % self.bad_every == self.bad_every - 1:
            data = {"garbage": b"not a jpeg " * 40, "header_cut": data[:200], "scan_cut": data[:-40]}[self.bad]
        return b"--frame\r\nContent-Type: image/jpeg\r\nContent-Length: %d\r\n\r\n%s\r\n" % (len(data), data)

    def _serve(self, h) -> None:  # noqa: ANN001 - BaseHTTPRequestHandler
        if self.mode == "404":
            h.send_error(404)
            return
        h.send_response(200)
        h.send_header("Content-Type", "multipart/x-mixed-replace; boundary=frame")
        h.end_headers()
        i = 0
        try:
            while not self._closing.is_set():
                if self.mode == "stall":
                    h.wfile.flush()
                    self._closing.wait(0.02)
                    continue
                h.wfile.write(self._part(i))
                h.wfile.flush()
                i += 1
                self._closing.wait(self.period)
        except OSError:  # the reader went away
            pass

    def down(self) -> None:
        self._closing.set()
        self._httpd.shutdown()
        self._httpd.server_close()
        self._thread.join(5)
        for t in self._handlers:
            t.join(5)
        alive = [t.name for t in self._handlers if t.is_alive()] + ([self._thread.name] if self._thread.is_alive() else [])
        self._handlers.clear()
        assert not alive, f"MJPEG server threads did not stop: {alive}"


class _Reader:
    """Runs a source's ``frames()`` in a thread, noting each frame's monotonic arrival and shape."""

    def __init__(self, source) -> None:  # noqa: ANN001
        self.source, self.stop_event, self.got = source, threading.Event(), []
        self.error: BaseException | None = None
        self.thread = threading.Thread(target=self._run, name="url-reader", daemon=True)
        self.thread.start()

    def _run(self) -> None:
        import time

        try:
            for f in self.source.frames(self.stop_event):
                self.got.append((time.monotonic(), f.image_bgr.shape))
        except BaseException as exc:  # noqa: BLE001 - reported by the test
            self.error = exc

    def wait_for(self, what: str, cond, timeout_s: float) -> float:  # noqa: ANN001
        """Seconds until ``cond()`` held; fails naming ``what`` after ``timeout_s``."""
        import time

        t0 = time.monotonic()
        while not cond():
            assert self.error is None, f"the source raised: {self.error!r}"
            assert time.monotonic() - t0 < timeout_s, f"{what}: not within {timeout_s} s ({self.source.counters})"
            time.sleep(0.02)
        return time.monotonic() - t0

    def stop(self, within_s: float = 5.0) -> float:
        import time

        t0 = time.monotonic()
        self.stop_event.set()
        self.thread.join(within_s)
        assert not self.thread.is_alive(), f"the source did not stop within {within_s} s"
        assert self.error is None, f"the source raised: {self.error!r}"
        return time.monotonic() - t0


@pytest.fixture
def mjpeg_server():  # noqa: ANN201
    server = _MjpegServer()
    yield server
    server.down()


def _url_source(server: _MjpegServer, **kw) -> UrlSource:  # noqa: ANN003
    kw = {"open_timeout_s": 1.0, "read_timeout_s": 1.0} | kw
    return UrlSource("NE", server.url("cam:s3cret@"), 5.0, (48, 64), **kw)


def test_url_source_reads_an_http_mjpeg_stream(mjpeg_server: _MjpegServer) -> None:
    reader = _Reader(_url_source(mjpeg_server))
    try:
        reader.wait_for("10 frames", lambda: len(reader.got) >= 10, 10.0)
    finally:
        reader.stop()
    assert {shape for _, shape in reader.got} == {(48, 64, 3)}
    c = reader.source.counters
    assert c.frames_skipped == 0 and c.reconnects == 0 and mjpeg_server.connections == 1


def test_url_source_reopens_a_stalled_stream_within_the_read_timeout(mjpeg_server: _MjpegServer) -> None:
    import time

    src = _url_source(mjpeg_server)
    reader = _Reader(src)
    try:
        reader.wait_for("first frames", lambda: len(reader.got) >= 5, 10.0)
        mjpeg_server.mode = "stall"  # the connection stays open, nothing more comes
        stalled_at = time.monotonic()
        took = reader.wait_for("reopen after the stall", lambda: src.counters.reconnects >= 1, 6.0)
        last_frame = reader.got[-1][0]
        assert took < 1.0 + 2.0, f"reopened {took:.1f} s into the stall; the read timeout is 1 s (FFmpeg's own: 30 s)"
        assert "reopening" in src.counters.last_error and "s3cret" not in src.counters.last_error
        # reopening a camera that answers but sends nothing gives up after the open timeout
        reader.wait_for("a failed open", lambda: "cannot open" in src.counters.last_error, 6.0)
        n = len(reader.got)
        mjpeg_server.mode = "ok"
        reader.wait_for("frames after the stall", lambda: len(reader.got) >= n + 5, 10.0)
        assert reader.got[n][0] > stalled_at and last_frame - stalled_at < 0.5
        mjpeg_server.mode = "stall"
        time.sleep(0.3)
        stop_s = reader.stop()  # a reader blocked in a stalled read stops within the read timeout
        assert stop_s < 1.0 + 1.5, f"stopping took {stop_s:.1f} s"
    finally:
        reader.stop()
    assert src.counters.reconnects >= 1


@pytest.mark.parametrize("fault", ["404", "refused"])
def test_url_source_that_cannot_connect_backs_off_and_says_why(mjpeg_server: _MjpegServer, fault: str,
                                                               caplog: pytest.LogCaptureFixture,
                                                               capfd: pytest.CaptureFixture) -> None:  # fmt: skip
    if fault == "404":
        mjpeg_server.mode = "404"
    else:
        mjpeg_server.down()
    src = _url_source(mjpeg_server)
    frames, cpu_s, _ = _run_for(src, 2.5)
    if fault == "refused":
        mjpeg_server.up()  # for the fixture's teardown
    c = src.counters
    assert frames == 0 and c.frames_in == 0
    assert 2 <= c.frames_skipped <= 4, f"opens at 0, 0.5, 1.5 s (back-off 0.5, 1, 2 s), got {c.frames_skipped}"
    assert c.last_error == f"cannot open {mjpeg_server.url('***@')}"
    assert cpu_s < 0.5, f"{cpu_s:.2f} s of CPU in 2.5 s: it spins"
    assert "cannot open http://***@127.0.0.1" in caplog.text
    assert "s3cret" not in caplog.text + "".join(capfd.readouterr()), "credentials must stay out of the logs"


def test_url_source_recovers_when_the_camera_comes_back(mjpeg_server: _MjpegServer) -> None:
    src = _url_source(mjpeg_server)
    reader = _Reader(src)
    try:
        reader.wait_for("first frames", lambda: len(reader.got) >= 5, 10.0)
        mjpeg_server.down()
        reader.wait_for("the break counted", lambda: src.counters.reconnects == 1, 5.0)
        reader.wait_for("a refused reopen counted", lambda: "cannot open" in src.counters.last_error, 5.0)
        n = len(reader.got)
        mjpeg_server.up()
        # the back-off is 0.5, 1, 2 s ... (at most 10 s) between opens
        reader.wait_for("frames after the camera came back", lambda: len(reader.got) >= n + 5, 8.0)
    finally:
        reader.stop()
    assert src.counters.reconnects == 1, "the break is one reconnect; the refused opens are skipped frames"
    assert mjpeg_server.connections == 2


@pytest.mark.parametrize(
    ("bad", "raw_mjpeg"),
    [
        ("garbage", True),
        ("header_cut", True),
        ("scan_cut", True),  # FFmpeg decodes it with the missing rows left from the previous frame
        ("garbage", False),  # FFmpeg fails that read and reads the next part fine
        ("header_cut", False),
    ],
)
def test_url_source_skips_and_counts_corrupt_parts(mjpeg_server: _MjpegServer, bad: str, raw_mjpeg: bool) -> None:
    mjpeg_server.bad, mjpeg_server.bad_every = bad, 4
    src = _url_source(mjpeg_server)
    src.raw_mjpeg = raw_mjpeg
    reader = _Reader(src)
    try:
        reader.wait_for("20 frames", lambda: len(reader.got) >= 20, 10.0)
    finally:
        reader.stop()
    c = src.counters
    assert c.reconnects == 0 and mjpeg_server.connections == 1, "a corrupt part is no reason to reconnect"
    assert c.frames_skipped >= 5, f"one part in 4 is bad: {c}"
    assert ("truncated JPEG" if bad == "scan_cut" else "") in c.last_error


def test_open_source_gives_a_url_source_the_sites_timeouts(tmp_path: Path) -> None:
    spec = StreamSource(kind="url", uri="rtsp://cam/live", open_timeout_s=3.0, read_timeout_s=2.0)
    src = open_source("NE", spec, lambda p: tmp_path / p)
    assert isinstance(src, UrlSource) and (src.open_timeout_s, src.read_timeout_s) == (3.0, 2.0)
    assert src._open_params()[1::2] == [3000, 2000]
    with pytest.raises(ValueError, match="read_timeout_s"):
        StreamSource(kind="url", uri="rtsp://cam/live", read_timeout_s=0)
