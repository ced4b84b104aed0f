"""Camera sources: recorded folders of frames, video files, network streams (OpenCV), the twin.

A source yields decoded frames with their capture time; a frame that cannot be decoded, is cut
short or has the wrong size is skipped and counted (at the source's pace), never raised to the
caller. A stream that breaks, or a video file that yields no frame, is reopened with a capped
back-off. ``ClockGuard`` checks each camera's capture clock
against the arrival clock, so a clock jump is reported and corrected instead of reaching the
tracker.

Source kinds (``msight_shared.site.StreamSource.kind``):

* ``folder``: ``uri`` a folder of images, replayed in name order at ``fps`` (looping if asked);
  capture times come from the names (``2023-12-19_11-00-00-034395.jpg``) and are continued
  across loops, so a looping replay looks like one continuous stream.
* ``video``: ``uri`` a video file, paced at ``fps``; capture time = arrival time.
* ``url``: ``uri`` an RTSP/HTTP(S) stream through OpenCV's FFmpeg backend, read as fast as it
  comes (the worker keeps the newest frames); reconnects after failures, and when opening or a
  read takes longer than ``open_timeout_s`` / ``read_timeout_s`` (a camera that stalled).
* ``twin``: the digital twin rendered live (``msight-sim`` must be installed); ``uri`` is
  ``seed=N[,start=S][,calibration=auto|plausible][,drift_days=D]``.
"""

from __future__ import annotations

import logging
import re
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Protocol

import numpy as np

from msight_shared.site import StreamSource

log = logging.getLogger(__name__)

IMAGE_SUFFIXES = {".jpg", ".jpeg", ".png", ".bmp"}
# Recorded footage names frames by capture time, e.g. 2023-12-19_11-00-00-034395.jpg.
_STAMP = re.compile(r"(\d{4})-(\d{2})-(\d{2})_(\d{2})-(\d{2})-(\d{2})-(\d{6})")
NS_PER_S = 1_000_000_000


_EPOCH = datetime(1970, 1, 1, tzinfo=UTC)


def utc_ns(when: datetime) -> int:
    """Nanoseconds since the epoch of an aware datetime, exactly (no float rounding of microseconds)."""
    return (when - _EPOCH) // timedelta(microseconds=1) * 1000


def capture_time_from_name(name: str) -> int | None:
    """Capture time (ns since epoch, UTC) encoded in a frame's file name, if any."""
    m = _STAMP.search(name)
    if not m:
        return None
    y, mo, d, h, mi, s, us = map(int, m.groups())
    try:
        return utc_ns(datetime(y, mo, d, h, mi, s, us, tzinfo=UTC))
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
    reconnects: int = 0
    last_frame_ns: int | None = None
    last_error: str = ""
    last_error_ns: int | None = None
    lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    def skipped(self, reason: str) -> None:
        with self.lock:
            self.frames_skipped += 1
            self.last_error = reason[:300]
            self.last_error_ns = time.time_ns()

    def delivered(self, now_ns: int) -> None:
        with self.lock:
            self.frames_in += 1
            self.last_frame_ns = now_ns


class Source(Protocol):
    camera_id: str
    counters: SourceCounters

    def frames(self, stop: threading.Event) -> Iterator[Frame]: ...


def decode_frame(data: bytes, expected_hw: tuple[int, int] | None) -> np.ndarray:
    """Decode an encoded image; ValueError when empty, corrupt, cut short or of the wrong size."""
    import cv2

    if not data:
        raise ValueError("empty frame")
    if data[:2] == b"\xff\xd8" and not _jpeg_ends_after_its_image(data):
        # libjpeg decodes a truncated file with a grey bottom and only a warning: refuse it here.
        raise ValueError("truncated JPEG (no end-of-image marker)")
    try:
        img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    except cv2.error as exc:  # e.g. a header declaring more pixels than OpenCV allows: not a frame either
        raise ValueError(f"frame could not be decoded ({getattr(exc, 'err', exc)})") from exc
    if img is None:
        raise ValueError("frame could not be decoded")
    check_frame(img, expected_hw)
    return img


def _jpeg_scan_start(data: bytes) -> int | None:
    """Offset of a JPEG's first entropy-coded scan, walking the length-prefixed header segments
    from SOI (so an EXIF thumbnail's markers are skipped); None when the header is cut short."""
    pos = 2
    while pos + 4 <= len(data) and data[pos] == 0xFF:
        marker = data[pos + 1]
        if marker == 0xFF:  # fill byte before a marker
            pos += 1
        elif marker == 0x01 or 0xD0 <= marker <= 0xD7:  # markers without a length
            pos += 2
        elif marker == 0xD9:  # end of image before any scan
            return None
        else:
            pos += 2 + int.from_bytes(data[pos + 2:pos + 4], "big")
            if marker == 0xDA:
                return pos
    return None


def _jpeg_ends_after_its_image(data: bytes) -> bool:
    """An end-of-image marker after the first scan began (scan data cannot hold one: 0xFF is
    stuffed); padding or metadata may follow it. Only the last 64 bytes used to be searched."""
    scan = _jpeg_scan_start(data)
    return scan is not None and data.rfind(b"\xff\xd9", scan) >= 0


def check_frame(img: np.ndarray, expected_hw: tuple[int, int] | None) -> None:
    """ValueError unless ``img`` is a (H, W, 3) uint8 image of the expected size."""
    if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
        raise ValueError(f"frame must be (H, W, 3) uint8, got {img.shape} {img.dtype}")
    if expected_hw is not None and img.shape[:2] != tuple(expected_hw):
        raise ValueError(f"frame is {img.shape[1]}x{img.shape[0]}, expected {expected_hw[1]}x{expected_hw[0]}")


class _Pacer:
    """Sleeps so that successive frames are ``1 / fps`` apart (without drifting, without bursts)."""

    def __init__(self, fps: float) -> None:
        self.period = 1.0 / fps
        self.next_t = time.monotonic()

    def wait(self, stop: threading.Event) -> None:
        self.next_t += self.period
        now = time.monotonic()
        if self.next_t < now - self.period:  # fell behind (slow disk, CPU): do not burst to catch up
            self.next_t = now
        stop.wait(max(0.0, self.next_t - now))


class _RecordedPacer:
    """Due times of recorded frames: the origin's monotonic time plus the stamp's distance from the
    origin's stamp, so cameras sharing an origin keep their recorded phases.

    A step between successive stamps that is not forward by at most two periods (the recording's
    clock was set back, a gap, a repeated stamp) re-anchors the pacing one period after the previous
    frame: a jump costs one period, never the jump (a stamp an hour back made every later frame an
    hour overdue). So does a first stamp far ahead of the origin. The jump itself stays in the
    capture times, for ``ClockGuard`` to flag.
    """

    def __init__(self, origin_stamp_ns: int, origin_monotonic_s: float, period_s: float) -> None:
        self.period = period_s
        self._anchor = (origin_stamp_ns, origin_monotonic_s)
        self._prev: tuple[int, float] | None = None  # (stamp, due) of the previous frame

    def due(self, stamp_ns: int) -> float:
        """The monotonic time the frame stamped ``stamp_ns`` (the one after the previous call's) is due."""
        if self._prev is not None and not 0 < stamp_ns - self._prev[0] <= 2.0 * self.period * NS_PER_S:
            self._anchor = (stamp_ns, self._prev[1] + self.period)
        due = self._anchor[1] + (stamp_ns - self._anchor[0]) / NS_PER_S
        now = time.monotonic()
        if due - now > 2.0 * self.period:
            self._anchor = (stamp_ns, now + self.period)
            due = now + self.period
        self._prev = (stamp_ns, due)
        return due


class FolderSource:
    """Replays a folder of frames in name order at ``fps`` (looping if asked), like a live camera.

    The file list is read once; a file (or the whole folder) that disappears later is counted as a
    skipped frame each time it is due, so the camera turns ``down`` in its status and comes back
    by itself when the files do.
    """

    def __init__(self, camera_id: str, folder: Path, fps: float, loop: bool = True,
                 expected_hw: tuple[int, int] | None = None) -> None:  # fmt: skip
        self.camera_id, self.folder, self.fps, self.loop, self.expected_hw = camera_id, folder, fps, loop, expected_hw
        self.files = sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES) if folder.is_dir() else []
        if not self.files:
            raise FileNotFoundError(f"camera {camera_id}: no frames in {folder}")
        self.counters = SourceCounters()
        self._origin: tuple[int, float] | None = None
        self._shift_ns = 0  # added to every recorded stamp (``shift_stamps``)
        stamps = [capture_time_from_name(p.name) for p in self.files]
        self._stamps = stamps if all(s is not None for s in stamps) else None
        # One loop of the replay lasts from the first stamp to one recorded period past the last.
        self._loop_ns = 0
        if self._stamps is not None:
            steps = np.diff(np.asarray(self._stamps, dtype=np.int64))
            period = int(np.median(steps)) if len(steps) and np.median(steps) > 0 else int(NS_PER_S / fps)
            self._loop_ns = int(self._stamps[-1] - self._stamps[0]) + period

    def capture_ns(self, index: int, now_ns: int) -> int:
        """The name's stamp (plus ``shift_stamps``), continued across loops; the arrival time when
        names carry none."""
        if self._stamps is None:
            return now_ns
        n = len(self.files)
        return int(self._stamps[index % n]) + (index // n) * self._loop_ns + self._shift_ns

    def shift_stamps(self, offset_ns: int) -> None:
        """Move every recorded capture time by ``offset_ns`` (sources sharing one offset keep
        their recorded phases). Used to replay a recording on today's clock."""
        self._shift_ns = int(offset_ns)

    def replay_at_recorded_times(self, origin_stamp_ns: int, origin_monotonic_s: float) -> bool:
        """Pace by the names' stamps instead of ``fps``: frame k is due at ``origin_monotonic_s +
        (stamp_k - origin_stamp_ns)``. Sources sharing an origin keep their cameras' recorded phases
        (real cameras are not synchronised: their frames arrive spread over a frame period).
        False (nothing changes) when the names carry no stamps."""
        if self._stamps is None:
            return False
        self._origin = (origin_stamp_ns, origin_monotonic_s)
        return True

    @property
    def first_stamp_ns(self) -> int | None:
        return None if self._stamps is None else int(self._stamps[0]) + self._shift_ns

    def _due(self, index: int, pacer: _RecordedPacer) -> tuple[int, float]:
        """Recorded-time pacing: (index to read, monotonic time it is due). A replay that fell behind
        drops frames like a live camera (keeping its phase with the other cameras), each counted as
        skipped; at most one loop's worth per frame, so a slow disk cannot stall it."""
        due = pacer.due(self.capture_ns(index, 0))
        dropped = 0
        while time.monotonic() - due > 2.0 * pacer.period and dropped < len(self.files):
            self.counters.skipped(f"{self.files[index % len(self.files)].name}: replay fell behind the recording")
            dropped += 1
            index += 1
            if index >= len(self.files) and not self.loop:
                break
            due = pacer.due(self.capture_ns(index, 0))
        if dropped:
            log.warning("camera %s: replay fell behind, dropped %d frames", self.camera_id, dropped)
        return index, due

    def frames(self, stop: threading.Event) -> Iterator[Frame]:
        """Yield frames paced at ``fps`` (or at their recorded times) until ``stop`` is set (or the
        folder ends without loop)."""
        pacer = _Pacer(self.fps)
        recorded = None if self._origin is None else _RecordedPacer(*self._origin, pacer.period)
        index = 0
        while not stop.is_set():
            if recorded is not None:
                index, due = self._due(index, recorded)
                if index >= len(self.files) and not self.loop:
                    return
                stop.wait(max(0.0, due - time.monotonic()))
                if stop.is_set():
                    return
            path = self.files[index % len(self.files)]
            try:
                data = path.read_bytes()
                now = time.time_ns()  # the frame is "in" when its bytes are: decoding is our work
                img = decode_frame(data, self.expected_hw)
            except (OSError, ValueError) as exc:
                self.counters.skipped(f"{path.name}: {exc}")
                log.warning("camera %s: skipped %s: %s", self.camera_id, path.name, exc)
            else:
                self.counters.delivered(now)
                yield Frame(self.camera_id, img, self.capture_ns(index, now), now, index)
            index += 1
            if index >= len(self.files) and not self.loop:
                return
            if recorded is None:
                pacer.wait(stop)


class _CaptureSource:
    """Shared loop of the OpenCV sources: open, read, validate, reopen with back-off."""

    reopen_initial_s = 0.5
    reopen_max_s = 10.0

    def __init__(self, camera_id: str, uri: str, fps: float, expected_hw: tuple[int, int] | None) -> None:
        self.camera_id, self.uri, self.fps, self.expected_hw = camera_id, uri, fps, expected_hw
        self.counters = SourceCounters()

    def _open_params(self) -> list[int]:
        """``cv2.VideoCapture`` open parameters (property, value, ...)."""
        return []

    def _open(self):  # noqa: ANN202 - cv2.VideoCapture
        import cv2

        cap = cv2.VideoCapture(self.uri, cv2.CAP_FFMPEG, self._open_params())
        if not cap.isOpened():
            cap.release()
            raise OSError(f"cannot open {self._safe_uri()}")
        return cap

    def _safe_uri(self) -> str:
        """The URI without credentials (rtsp://user:pass@host -> rtsp://***@host) for logs and status."""
        return re.sub(r"//[^/@]*@", "//***@", self.uri)

    def _end_of_stream(self, cap, got_frames: bool) -> bool:  # noqa: ANN001
        """Called when a read fails; True = reopen (with the back-off). Subclasses decide (a file
        may loop); ``got_frames``: whether a read succeeded since the stream was opened or rewound."""
        return True

    def _pace(self, pacer: _Pacer, stop: threading.Event) -> None:
        pacer.wait(stop)

    def _image(self, img: np.ndarray) -> np.ndarray:
        """The frame a read gave, checked (ValueError when it cannot be used)."""
        check_frame(img, self.expected_hw)
        return img

    def frames(self, stop: threading.Event) -> Iterator[Frame]:
        backoff = self.reopen_initial_s
        index = 0
        pacer = _Pacer(self.fps)
        while not stop.is_set():
            try:
                cap = self._open()
            except OSError as exc:
                self.counters.skipped(str(exc))
                log.warning("camera %s: %s; retrying in %.1f s", self.camera_id, exc, backoff)
                stop.wait(backoff)
                backoff = min(backoff * 2.0, self.reopen_max_s)
                continue
            got_frames = read_any = False
            try:
                while not stop.is_set():
                    ok, img = cap.read()
                    if not ok or img is None:
                        if self._end_of_stream(cap, got_frames):
                            self._reopening(read_any)
                            break
                        got_frames = False  # rewound or skipped: no frame since, the next failure reopens
                        continue
                    got_frames = read_any = True
                    now = time.time_ns()  # arrival: before our decoding, as a folder frame's
                    try:
                        img = self._image(img)
                    except ValueError as exc:
                        self.counters.skipped(str(exc))
                        self._pace(pacer, stop)  # a stream of wrong frames must not spin a core
                        continue
                    backoff = self.reopen_initial_s
                    self.counters.delivered(now)
                    yield Frame(self.camera_id, img, now, now, index)
                    index += 1
                    self._pace(pacer, stop)
            finally:
                cap.release()
            stop.wait(backoff)
            backoff = min(backoff * 2.0, self.reopen_max_s)

    def _reopening(self, got_frames: bool) -> None:
        why = "read failed" if got_frames else "no frame could be read"
        self.counters.skipped(f"{self._safe_uri()}: {why}, reopening")
        with self.counters.lock:
            self.counters.reconnects += 1
        log.warning("camera %s: %s: %s, reopening", self.camera_id, self._safe_uri(), why)


class VideoSource(_CaptureSource):
    """A video file, paced at ``fps``, looping from the start when ``loop``."""

    def __init__(self, camera_id: str, path: Path, fps: float, loop: bool = True,
                 expected_hw: tuple[int, int] | None = None) -> None:  # fmt: skip
        if not path.is_file():
            raise FileNotFoundError(f"camera {camera_id}: no video file {path}")
        super().__init__(camera_id, str(path), fps, expected_hw)
        self.loop = loop
        self._ended = False

    def _end_of_stream(self, cap, got_frames: bool) -> bool:  # noqa: ANN001
        import cv2

        # a file that yielded nothing since the last rewind is reopened with the back-off: rewinding
        # it again and again spun a core forever
        return not (self.loop and got_frames and cap.set(cv2.CAP_PROP_POS_FRAMES, 0))

    def frames(self, stop: threading.Event) -> Iterator[Frame]:
        if not self.loop:
            yield from self._once(stop)
            return
        yield from super().frames(stop)

    def _once(self, stop: threading.Event) -> Iterator[Frame]:
        cap = self._open()
        pacer = _Pacer(self.fps)
        index, got_frames = 0, False
        try:
            while not stop.is_set():
                ok, img = cap.read()
                if not ok or img is None:
                    if not got_frames:  # else the camera just turns down, without a reason
                        self.counters.skipped(f"{self._safe_uri()}: no frame could be read")
                    return
                got_frames = True
                try:
                    check_frame(img, self.expected_hw)
                except ValueError as exc:
                    self.counters.skipped(str(exc))
                    pacer.wait(stop)
                    continue
                now = time.time_ns()
                self.counters.delivered(now)
                yield Frame(self.camera_id, img, now, now, index)
                index += 1
                pacer.wait(stop)
        finally:
            cap.release()


class UrlSource(_CaptureSource):
    """An RTSP/HTTP stream; frames are taken as they come (the camera sets the pace).

    Opening gives up after ``open_timeout_s``, a read after ``read_timeout_s``: FFmpeg's own limit
    is 30 s each, so a camera that kept its connection open but stopped sending froze the reader
    (and the service's stop) for 30 s before it reconnected. A failed read right after a good one
    is skipped and counted (FFmpeg fails the read of a part it cannot decode and reads the next one
    fine; reconnecting for it lost 0.5 s of frames each time); a second failure in a row reopens
    (after a timeout or a closed connection, the next read fails at once).

    An MJPEG stream is read as its JPEG parts and decoded here (``decode_frame``): FFmpeg decodes a
    part cut short with the rest of the picture left from the previous frame, and says nothing.
    """

    raw_mjpeg = True  # False: let FFmpeg decode MJPEG too

    def __init__(self, camera_id: str, uri: str, fps: float, expected_hw: tuple[int, int] | None = None,
                 open_timeout_s: float = 10.0, read_timeout_s: float = 5.0) -> None:  # fmt: skip
        super().__init__(camera_id, uri, fps, expected_hw)
        self.open_timeout_s, self.read_timeout_s = open_timeout_s, read_timeout_s
        self._raw = False

    def _open_params(self) -> list[int]:
        import cv2

        return [cv2.CAP_PROP_OPEN_TIMEOUT_MSEC, max(1, round(self.open_timeout_s * 1000)),
                cv2.CAP_PROP_READ_TIMEOUT_MSEC, max(1, round(self.read_timeout_s * 1000))]  # fmt: skip

    def _open(self):  # noqa: ANN202 - cv2.VideoCapture
        import cv2

        cap = super()._open()
        mjpeg = int(cap.get(cv2.CAP_PROP_FOURCC)) == cv2.VideoWriter_fourcc(*"MJPG")
        self._raw = self.raw_mjpeg and mjpeg and cap.set(cv2.CAP_PROP_FORMAT, -1)  # reads give the encoded part
        return cap

    def _image(self, img: np.ndarray) -> np.ndarray:
        return decode_frame(img.tobytes(), self.expected_hw) if self._raw else super()._image(img)

    def _end_of_stream(self, cap, got_frames: bool) -> bool:  # noqa: ANN001
        if got_frames:
            self.counters.skipped(f"{self._safe_uri()}: a frame could not be read, skipped")
            return False
        return True

    def _pace(self, pacer: _Pacer, stop: threading.Event) -> None:
        return None


@dataclass(frozen=True)
class TwinSpec:
    seed: int
    start_s: float = 0.0
    calibration: str = "auto"
    drift_days: float = 0.0

    @classmethod
    def parse(cls, uri: str) -> TwinSpec:
        """``seed=N[,start=S][,calibration=auto|plausible][,drift_days=D]``; ValueError names the problem."""
        fields: dict[str, str] = {}
        for part in uri.split(","):
            key, sep, value = part.strip().partition("=")
            if not sep or key not in ("seed", "start", "calibration", "drift_days"):
                raise ValueError(f"twin source {uri!r}: expected seed=N[,start=S][,calibration=auto|plausible][,drift_days=D]")
            fields[key] = value.strip()
        if "seed" not in fields:
            raise ValueError(f"twin source {uri!r}: seed=N is required")
        spec = cls(int(fields["seed"]), float(fields.get("start", 0.0)), fields.get("calibration", "auto"),
                   float(fields.get("drift_days", 0.0)))  # fmt: skip
        if spec.calibration not in ("auto", "plausible"):
            raise ValueError(f"twin source {uri!r}: calibration must be auto or plausible")
        return spec


class TwinSource:
    """The digital twin's view of one camera, rendered live at ``fps`` (frames as ``msight sim render``).

    ``geometry()`` is the camera model the twin renders with (the localizer should use it) and
    ``standard_image()`` the view at the calibration instant (the alignment reference).
    """

    def __init__(self, camera_id: str, site_yaml: Path, spec: StreamSource) -> None:
        try:
            from msight_sim.scene import Scene
        except ImportError as exc:
            raise FileNotFoundError(f"camera {camera_id}: the twin source needs msight-sim installed ({exc})") from exc
        self.camera_id, self.fps, self.loop = camera_id, spec.fps, spec.loop
        self.spec = TwinSpec.parse(spec.uri)
        self.scene = Scene.open(site_yaml, self.spec.seed, camera_ids=[camera_id], calibration=self.spec.calibration)
        self.counters = SourceCounters()

    def geometry(self):  # noqa: ANN201 - msight_shared.camera.FisheyeCamera
        return self.scene.rig[self.camera_id].geometry

    def standard_image(self) -> np.ndarray:
        from msight_sim.cameras import CALIBRATION_UTC

        r = self.scene.renderer(self.camera_id, CALIBRATION_UTC, drift_days_override=0.0)
        img, _ = r.render(self.scene.recording.state_at(0.0), np.random.default_rng([self.spec.seed, 99]), truth=False)
        return img

    def frames(self, stop: threading.Event) -> Iterator[Frame]:
        from msight_sim.streams import CAMERA_CLOCK_OFFSET_MS

        rec = self.scene.recording
        span = rec.duration_s - self.spec.start_s
        t0_utc = self.scene.clock(self.spec.start_s)
        renderer = self.scene.renderer(self.camera_id, t0_utc, drift_days_override=self.spec.drift_days)
        offset = timedelta(milliseconds=CAMERA_CLOCK_OFFSET_MS.get(self.camera_id, 0.0))
        pacer = _Pacer(self.fps)
        index = 0
        while not stop.is_set():
            loop, k = divmod(index, max(1, int(span * self.fps)))
            if loop and not self.loop:
                return
            t = self.spec.start_s + k / self.fps
            img, _ = renderer.render(rec.state_at(t), np.random.default_rng([self.spec.seed, index]), truth=False)
            now = time.time_ns()
            when = self.scene.clock(t) + offset + timedelta(seconds=loop * span)
            self.counters.delivered(now)
            yield Frame(self.camera_id, img, utc_ns(when), now, index)
            index += 1
            pacer.wait(stop)


# -- clock guard -----------------------------------------------------------------------------------


@dataclass
class ClockGuard:
    """Checks a camera's capture clock against this process's arrival clock.

    The offset ``capture - arrival`` of a healthy camera is constant up to jitter (recorded
    footage: years, a live camera: milliseconds). A frame whose offset moves by more than
    ``tolerance_s`` from the tracked offset (or whose capture time does not increase) is a clock
    jump: it is counted, said in the status, and its capture time is replaced by ``arrival +
    offset``. When ``rebase_after`` frames in a row agree on a new offset (the camera's clock was
    set), it is adopted: the times go on from the new clock at the camera's rate (for a clock set
    back, that is the one step back the corrected times take). ``follow`` is the share of each frame's deviation the tracked offset
    follows: it absorbs slow drift (a replay a little faster than recorded), not jumps.
    Raising ``tolerance_s`` hides small jumps; lowering it flags jitter of a loaded machine.
    """

    tolerance_s: float = 1.0
    rebase_after: int = 10
    follow: float = 1.0 / 16.0
    jumps: int = 0
    message: str = ""
    message_ns: int | None = None
    name: str = ""  # prefix of the messages, e.g. "camera NE: "
    _offset_ns: float | None = None
    _last_raw_ns: int | None = None
    _last_out_ns: int | None = None
    _pending: list[int] = field(default_factory=list)

    def correct(self, capture_ns: int, arrival_ns: int, now_ns: Callable[[], int] = time.time_ns) -> int:
        """The capture time to use for this frame (``capture_ns`` itself unless the clock jumped)."""
        offset = capture_ns - arrival_ns
        if self._offset_ns is None:
            self._offset_ns = float(offset)
        dev = offset - self._offset_ns
        increasing = self._last_raw_ns is None or capture_ns > self._last_raw_ns
        if abs(dev) <= self.tolerance_s * NS_PER_S and increasing:
            self._offset_ns += self.follow * dev
            self._pending.clear()
            self._last_raw_ns = capture_ns
            return self._emit(capture_ns)
        self.jumps += 1
        if self._pending and abs(offset - self._pending[-1]) > self.tolerance_s * NS_PER_S:
            self._pending.clear()  # only a run of frames that agree with each other can re-base
        self._pending.append(offset)
        if len(self._pending) >= self.rebase_after:
            self._offset_ns = float(np.median(self._pending))
            self.message = f"{self.name}capture clock re-based by {dev / NS_PER_S:+.3f} s after {len(self._pending)} consistent frames"
            self._pending.clear()
            self._last_raw_ns = capture_ns
            self._last_out_ns = None  # a clock set back is followed: forcing it up froze it for the whole jump
        else:
            self.message = f"{self.name}capture clock jumped by {dev / NS_PER_S:+.3f} s; using arrival time instead"
        self.message_ns = now_ns()
        log.warning("%s", self.message)
        return self._emit(int(arrival_ns + self._offset_ns))

    def _emit(self, t_ns: int) -> int:
        """Corrected times strictly increase, whatever the camera sent (a re-base onto a clock set
        back is the one step back)."""
        if self._last_out_ns is not None and t_ns <= self._last_out_ns:
            t_ns = self._last_out_ns + 1
        self._last_out_ns = t_ns
        return t_ns


def open_source(camera_id: str, spec: StreamSource, resolve: Callable[[str], Path],
                expected_hw: tuple[int, int] | None = None, site_yaml: Path | None = None) -> Source:  # fmt: skip
    """Build the source a site file describes (``resolve`` makes its paths absolute).

    Raises FileNotFoundError / ValueError with a message naming the camera when it cannot be built.
    """
    if spec.kind == "folder":
        return FolderSource(camera_id, resolve(spec.uri), spec.fps, spec.loop, expected_hw)
    if spec.kind == "video":
        return VideoSource(camera_id, resolve(spec.uri), spec.fps, spec.loop, expected_hw)
    if spec.kind == "url":
        if not re.match(r"^(rtsp|rtsps|http|https)://", spec.uri):
            raise ValueError(f"camera {camera_id}: url source must start with rtsp:// or http(s)://, got {spec.uri!r}")
        return UrlSource(camera_id, spec.uri, spec.fps, expected_hw, spec.open_timeout_s, spec.read_timeout_s)
    if spec.kind == "twin":
        if site_yaml is None:
            raise ValueError(f"camera {camera_id}: a twin source needs the site file")
        return TwinSource(camera_id, site_yaml, spec)
    raise ValueError(f"camera {camera_id}: source kind {spec.kind!r} is not supported")
