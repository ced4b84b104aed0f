"""INT8 post-training quantization of the detector with onnxruntime.quantization (static, QDQ).

The head's last layers stay float: the output concatenates box offsets (unbounded) with
probabilities (0-1); one shared INT8 scale for both would wreck the scores. Calibration uses
letterboxed images exactly as inference sees them.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np

from msight_edge_perception.detection.letterbox import letterbox_into

log = logging.getLogger(__name__)

_PASS_THROUGH = {"Concat", "Reshape", "Transpose", "Sigmoid", "Flatten", "Squeeze", "Unsqueeze", "Identity"}


def output_tail_nodes(model) -> list[str]:  # noqa: ANN001 - onnx.ModelProto
    """Names of the nodes between the last convolutions and the output (and those convolutions)."""
    producer = {o: n for n in model.graph.node for o in n.output}
    tail: set[str] = set()
    stack = [o.name for o in model.graph.output]
    while stack:
        node = producer.get(stack.pop())
        if node is None or node.name in tail:
            continue
        tail.add(node.name)
        if node.op_type in _PASS_THROUGH:
            stack.extend(node.input)
    return sorted(tail)


class _Reader:
    """CalibrationDataReader over letterboxed images (duck-typed: get_next / rewind)."""

    def __init__(self, input_name: str, images: Sequence[np.ndarray], input_hw: tuple[int, int]) -> None:
        self.input_name, self.images, self.input_hw = input_name, list(images), input_hw
        self._it: Iterable | None = None
        self.rewind()

    def rewind(self) -> None:
        self._it = iter(self.images)

    def get_next(self) -> dict[str, np.ndarray] | None:
        img = next(self._it, None)  # type: ignore[arg-type]
        if img is None:
            return None
        buf = np.empty((1, 3, *self.input_hw), np.float32)
        letterbox_into(img, buf[0])
        return {self.input_name: buf}


def quantize_int8(fp32_path: Path, out_path: Path, calibration_images: Sequence[np.ndarray],
                  input_hw: tuple[int, int], per_channel: bool = True) -> Path:  # fmt: skip
    """Write an INT8 QDQ copy of ``fp32_path`` calibrated on ``calibration_images`` (BGR uint8)."""
    import onnx
    from onnxruntime.quantization import CalibrationMethod, QuantFormat, QuantType, quantize_static
    from onnxruntime.quantization.shape_inference import quant_pre_process

    if not calibration_images:
        raise ValueError("INT8 calibration needs at least one image")
    out_path.parent.mkdir(parents=True, exist_ok=True)
    pre = out_path.with_suffix(".pre.onnx")
    quant_pre_process(str(fp32_path), str(pre), skip_symbolic_shape=True)
    model = onnx.load(str(pre))
    exclude = output_tail_nodes(model)
    input_name = model.graph.input[0].name
    log.info("quantizing %s (%d calibration images), keeping %d tail nodes float", fp32_path, len(calibration_images), len(exclude))
    quantize_static(str(pre), str(out_path), _Reader(input_name, calibration_images, input_hw),
                    quant_format=QuantFormat.QDQ, per_channel=per_channel,
                    activation_type=QuantType.QUInt8, weight_type=QuantType.QInt8,
                    calibrate_method=CalibrationMethod.MinMax, nodes_to_exclude=exclude)  # fmt: skip
    pre.unlink(missing_ok=True)
    _copy_metadata(fp32_path, out_path)
    return out_path


def _copy_metadata(src: Path, dst: Path) -> None:
    """Carry the class names and training provenance over to the quantized file."""
    import onnx

    meta = {p.key: p.value for p in onnx.load(str(src), load_external_data=False).metadata_props}
    model = onnx.load(str(dst))
    have = {p.key for p in model.metadata_props}
    for key, value in meta.items():
        if key not in have:
            model.metadata_props.add(key=key, value=value)
    model.metadata_props.add(key="quantization", value="int8 static QDQ, per-channel weights, MinMax calibration")
    onnx.save(model, str(dst))
