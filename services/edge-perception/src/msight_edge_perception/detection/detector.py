"""The YOLOX-nano detector at run time: onnxruntime, the four cameras batched in one call.

Contract: build one :class:`OnnxDetector` per process (it checks the model and raises
:class:`ModelError` with a clear message when the file is missing, is not ONNX or does not match
the expected inputs), then call :meth:`OnnxDetector.detect_frames` once per frame set from one
thread. A bad frame (missing, empty, wrong dtype or size) never raises: it is skipped, counted in
that camera's :class:`DetectorCounters`, and its result carries the reason.

Detection windows: a model whose input height and width are declared free (the shipped file) can
look at only part of each frame, at the scale it sees the whole frame (its ``input_hw`` metadata):
``detect_frames(frames, windows)``, planned from the cameras' regions (``pipeline.WindowPlanner``).
Fewer pixels, same objects: a 1280 x 960 camera's regions fit 512 x 480 network pixels of 640 x 480.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from msight_edge_perception.detection.classes import CLASS_NAMES, NUM_CLASSES
from msight_edge_perception.detection.decode import Thresholds, num_anchors, postprocess
from msight_edge_perception.detection.detections import Detections
from msight_edge_perception.detection.letterbox import DetectionWindow, LetterboxInfo, letterbox_into, window_into

log = logging.getLogger(__name__)


class ModelError(RuntimeError):
    """The model file is missing, unreadable, or does not have the inputs/outputs this code expects."""


class DetectorSettings(BaseModel):
    """Detector configuration (a block of the service YAML)."""

    model_config = ConfigDict(extra="forbid")
    model_path: Path
    # Below this objectness x class probability a box is dropped: higher = fewer false alarms, more misses.
    confidence_threshold: Annotated[float, Field(ge=0.0, le=1.0)] = 0.25  # chosen on twin seed 8 (docs/edge-perception.md)
    # NMS overlap: higher keeps more of a dense queue but risks duplicate boxes on one vehicle.
    nms_iou_threshold: Annotated[float, Field(gt=0.0, le=1.0)] = 0.45
    max_detections: Annotated[int, Field(ge=1, le=5000)] = 300
    # onnxruntime intra-op threads; the edge box has few cores shared with alignment and tracking.
    num_threads: Annotated[int, Field(ge=1, le=64)] = 2
    # Busy-wait between parallel sections: a little lower latency on an idle, dedicated box, but it
    # burns the cores that alignment and tracking need, and under contention it made runs slower.
    spin_wait: bool = False
    # Frames of any other size are skipped (a camera reconfigured behind our back breaks calibration).
    expected_frame_hw: tuple[int, int] | None = None

    def thresholds(self) -> Thresholds:
        return Thresholds(self.confidence_threshold, self.nms_iou_threshold, self.max_detections)


@dataclass
class DetectorCounters:
    """Per-camera counts for the camera status message."""

    frames_detected: int = 0
    frames_skipped: int = 0
    last_error: str = ""


@dataclass(frozen=True)
class FrameResult:
    """One camera's outcome in a frame set: detections, or ``None`` with the reason it was skipped."""

    camera_id: str
    detections: Detections | None
    error: str = ""
    letterbox: LetterboxInfo | None = None


def _open_session(path: Path, num_threads: int, spin_wait: bool = False):  # noqa: ANN202 - ort types are not exported
    import onnxruntime as ort

    if not path.is_file():
        raise ModelError(f"detector model not found: {path}")
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = num_threads
    opts.inter_op_num_threads = 1
    opts.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    opts.log_severity_level = 3
    opts.add_session_config_entry("session.intra_op.allow_spinning", "1" if spin_wait else "0")
    try:
        return ort.InferenceSession(str(path), sess_options=opts, providers=["CPUExecutionProvider"])
    except Exception as exc:  # onnxruntime raises its own exception types for bad files
        raise ModelError(f"detector model {path} could not be loaded: {exc}") from exc


def _static_dim(dim: object) -> int | None:
    return dim if isinstance(dim, int) and dim > 0 else None


def _metadata_hw(meta: Mapping[str, str]) -> tuple[int, int] | None:
    try:
        hw = tuple(int(v) for v in json.loads(meta["input_hw"]))
    except (KeyError, ValueError, TypeError):
        return None
    return hw if len(hw) == 2 and all(v > 0 and v % 32 == 0 for v in hw) else None  # type: ignore[return-value]


class OnnxDetector:
    """YOLOX-nano through onnxruntime; see the module docstring for the contract."""

    def __init__(self, settings: DetectorSettings) -> None:
        self.settings = settings
        self.thresholds = settings.thresholds()
        self.session = _open_session(settings.model_path, settings.num_threads, settings.spin_wait)
        # input_hw: the full-frame input (the scale the model was trained at); resizable: a free H x W
        self.input_name, self.input_hw, self.fixed_batch, self.resizable = self._check_input()
        self.output_name = self.session.get_outputs()[0].name
        self._check_metadata()
        self._buffers: dict[tuple[int, tuple[int, int]], np.ndarray] = {}
        self._sizes_ok: set[tuple[int, int]] = set()
        self.counters: dict[str, DetectorCounters] = {}
        self._check_output(self.input_hw)

    # -- model contract -------------------------------------------------------------------------
    def _check_input(self) -> tuple[str, tuple[int, int], int | None, bool]:
        inputs = self.session.get_inputs()
        if len(inputs) != 1:
            raise ModelError(f"{self.settings.model_path}: expected 1 input, found {len(inputs)}")
        inp = inputs[0]
        shape = inp.shape
        if inp.type != "tensor(float)" or len(shape) != 4 or shape[1] != 3:
            raise ModelError(f"{self.settings.model_path}: input must be float (N, 3, H, W), got {inp.type} {shape}")
        h, w = _static_dim(shape[2]), _static_dim(shape[3])
        if h is None and w is None:  # free size: the full-frame size comes from the metadata
            hw = _metadata_hw(self.session.get_modelmeta().custom_metadata_map)
            if hw is None:
                raise ModelError(f"{self.settings.model_path}: a free input size needs input_hw metadata (multiples of 32)")
            return inp.name, hw, _static_dim(shape[0]), True
        if h is None or w is None or h % 32 or w % 32:
            raise ModelError(f"{self.settings.model_path}: input H and W must be fixed multiples of 32, got {shape}")
        return inp.name, (h, w), _static_dim(shape[0]), False

    def _check_metadata(self) -> None:
        meta = self.session.get_modelmeta().custom_metadata_map
        if "class_names" in meta:
            try:
                names = tuple(json.loads(meta["class_names"]))
            except (ValueError, TypeError) as exc:
                raise ModelError(f"{self.settings.model_path}: bad class_names metadata: {exc}") from exc
            if names != CLASS_NAMES:
                raise ModelError(f"{self.settings.model_path}: model classes {names} != expected {CLASS_NAMES}")

    def _check_output(self, input_hw: tuple[int, int]) -> None:
        """Run one blank image: the output must be (1, anchors, 5 + classes)."""
        try:
            raw = self.session.run([self.output_name], {self.input_name: self._batch(1, input_hw)})[0]
        except Exception as exc:  # onnxruntime's own exception types
            raise ModelError(f"{self.settings.model_path}: does not run at input {input_hw}: {exc}") from exc
        expected = (1, num_anchors(input_hw), 5 + NUM_CLASSES)
        if raw.shape != expected:
            raise ModelError(f"{self.settings.model_path}: output shape {raw.shape} at input {input_hw}, expected {expected}")

    def _batch(self, n: int, input_hw: tuple[int, int]) -> np.ndarray:
        buf = self._buffers.get((n, input_hw))
        if buf is None:
            buf = np.full((n, 3, *input_hw), 114.0, np.float32)
            self._buffers[(n, input_hw)] = buf
        return buf

    # -- windows --------------------------------------------------------------------------------
    def check_windows(self, windows: Mapping[str, DetectionWindow]) -> None:
        """Raise ModelError unless the model can run every window: the input size is free (or the
        window's is the fixed one), a multiple of 32, and one blank run at it gives the right output."""
        for cam, win in windows.items():
            hw = tuple(win.input_hw)
            if hw != self.input_hw and not self.resizable:
                raise ModelError(f"{self.settings.model_path}: fixed input {self.input_hw}; camera {cam}'s window needs {hw}")
            if hw[0] % 32 or hw[1] % 32:
                raise ModelError(f"camera {cam}: window input {hw} is not a multiple of 32")
            if hw not in self._sizes_ok and hw != self.input_hw:
                self._check_output(hw)  # type: ignore[arg-type]
                self._sizes_ok.add(hw)  # type: ignore[arg-type]

    # -- frames ---------------------------------------------------------------------------------
    def _frame_problem(self, image: object) -> str:
        if image is None:
            return "no frame"
        if not isinstance(image, np.ndarray):
            return f"frame is {type(image).__name__}, not an image array"
        if image.size == 0:
            return "empty frame"
        if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
            return f"frame must be (H, W, 3) uint8 BGR, got shape {image.shape} dtype {image.dtype}"
        if image.shape[0] < 32 or image.shape[1] < 32:
            return f"frame is too small: {image.shape[1]}x{image.shape[0]}"
        exp = self.settings.expected_frame_hw
        if exp is not None and tuple(image.shape[:2]) != tuple(exp):
            return f"frame is {image.shape[1]}x{image.shape[0]}, expected {exp[1]}x{exp[0]}"
        return ""

    def run_raw(self, batch: np.ndarray) -> np.ndarray:
        """The bare model call on a prepared (n, 3, H, W) batch -> (n, anchors, 5 + C)."""
        if self.fixed_batch is None or self.fixed_batch == batch.shape[0]:
            return self.session.run([self.output_name], {self.input_name: batch})[0]
        return np.concatenate([self.session.run([self.output_name], {self.input_name: batch[i:i + 1]})[0]
                               for i in range(batch.shape[0])])  # fmt: skip

    def detect_frames(self, frames: Mapping[str, object],
                      windows: Mapping[str, DetectionWindow] | None = None) -> dict[str, FrameResult]:  # fmt: skip
        """Detect on every camera's frame in one batched model call; bad frames are skipped and counted.

        ``windows``: the part of a camera's frame to look at (checked by :meth:`check_windows`);
        a camera without one, or whose frame is not the size its window was planned for, is looked
        at whole. Boxes come back in whole-frame pixels either way.
        """
        use: dict[str, DetectionWindow | None] = dict(windows or {})
        results: dict[str, FrameResult] = {}
        good: list[str] = []
        for cam, image in frames.items():
            problem = self._frame_problem(image)
            if problem:
                results[cam] = self._skip(cam, problem)
            else:
                good.append(cam)
        groups: dict[tuple[int, int], list[str]] = {}  # one model call per input size (all cameras alike: one)
        for cam in good:
            win = use.get(cam)
            if win is not None and not win.fits(frames[cam].shape[:2]):  # type: ignore[attr-defined]
                use[cam] = win = None  # planned for frames of another size: look at it whole
            groups.setdefault(self.input_hw if win is None else tuple(win.input_hw), []).append(cam)  # type: ignore[arg-type]
        for input_hw, cams in groups.items():
            self._detect_group(frames, use, cams, input_hw, results)
        return results

    def _detect_group(self, frames: Mapping[str, object], windows: Mapping[str, DetectionWindow | None], cams: list[str],
                      input_hw: tuple[int, int], results: dict[str, FrameResult]) -> None:  # fmt: skip
        batch = self._batch(len(cams), input_hw)
        infos: list[LetterboxInfo | None] = []
        for i, cam in enumerate(cams):
            win = windows.get(cam)
            try:
                infos.append(letterbox_into(frames[cam], batch[i]) if win is None else window_into(frames[cam], win, batch[i]))  # type: ignore[arg-type]
            except ValueError as exc:  # a frame the letterbox refuses: skip, do not crash
                infos.append(None)
                results[cam] = self._skip(cam, f"detection window: {exc}")
        if all(info is None for info in infos):
            return
        raw = self.run_raw(batch)
        for i, cam in enumerate(cams):
            info = infos[i]
            if info is None:
                continue
            try:
                dets = postprocess(raw[i], info, input_hw, self.thresholds)
            except ValueError as exc:  # non-finite model output and the like: skip, do not crash
                results[cam] = self._skip(cam, f"post-processing failed: {exc}")
                continue
            self.counters.setdefault(cam, DetectorCounters()).frames_detected += 1
            results[cam] = FrameResult(cam, dets, "", info)

    def detect(self, image_bgr: np.ndarray) -> Detections:
        """One image; raises ValueError (with the reason) when the frame is unusable."""
        result = self.detect_frames({"_": image_bgr})["_"]
        if result.detections is None:
            raise ValueError(result.error)
        return result.detections

    def _skip(self, cam: str, reason: str) -> FrameResult:
        c = self.counters.setdefault(cam, DetectorCounters())
        c.frames_skipped += 1
        c.last_error = reason
        log.warning("camera %s: frame skipped by the detector: %s", cam, reason)
        return FrameResult(cam, None, reason)
