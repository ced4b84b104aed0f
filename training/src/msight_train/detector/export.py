"""Export the trained model to ONNX with the metadata the run-time detector checks."""

from __future__ import annotations

import copy
import json
import warnings
from pathlib import Path

import torch
from msight_edge_perception.detection.classes import CLASS_NAMES

from msight_train.detector.model import STRIDES, YOLOX, ExportModel

OPSET = 17
PREPROCESSING = "letterbox: resize keeping aspect, paste top-left on fill 114; BGR 0-255 float32 NCHW, no mean/std"
OUTPUT_LAYOUT = "(N, anchors, 5 + C): dx, dy, log_w, log_h (raw), objectness, class probabilities; strides 8/16/32"


def export_onnx(model: YOLOX, path: Path, input_hw: tuple[int, int], metadata: dict[str, str] | None = None) -> Path:
    """Write ``path`` (dynamic batch, fixed H x W) and check it with onnx.checker."""
    import onnx

    net = ExportModel(copy.deepcopy(model).cpu().eval())
    path.parent.mkdir(parents=True, exist_ok=True)
    dummy = torch.zeros(1, 3, *input_hw)
    with warnings.catch_warnings(), torch.no_grad():
        warnings.simplefilter("ignore")  # the legacy exporter announces its own deprecation
        torch.onnx.export(net, (dummy,), str(path), dynamo=False, opset_version=OPSET, input_names=["images"],
                          output_names=["output"], dynamic_axes={"images": {0: "batch"}, "output": {0: "batch"}},
                          do_constant_folding=True)  # fmt: skip
    proto = onnx.load(str(path))
    meta = {"class_names": json.dumps(list(CLASS_NAMES)), "input_hw": json.dumps(list(input_hw)),
            "strides": json.dumps(list(STRIDES)), "preprocessing": PREPROCESSING, "output_layout": OUTPUT_LAYOUT,
            "architecture": "YOLOX-nano (depth 0.33, width 0.25, depthwise), msight_train.detector"}  # fmt: skip
    meta.update(metadata or {})
    for key, value in meta.items():
        proto.metadata_props.add(key=key, value=str(value))
    onnx.checker.check_model(proto)
    onnx.save(proto, str(path))
    return path
