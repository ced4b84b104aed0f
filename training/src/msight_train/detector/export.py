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


def export_checkpoint(checkpoint: Path, path: Path, input_hw: tuple[int, int], use_ema: bool = True) -> Path:
    """Export a trainer checkpoint (EMA weights by default) at any input size, multiples of 32.

    The network is fully convolutional: the same weights serve 640 x 640 or 480 x 640 (a 1280 x 960
    frame letterboxed to 640 wide is 480 high, so the square input spends a quarter on padding).
    """
    from msight_train.detector.model import ModelConfig

    if input_hw[0] % 32 or input_hw[1] % 32:
        raise ValueError(f"input size must be multiples of 32, got {input_hw}")
    ckpt = torch.load(checkpoint, map_location="cpu", weights_only=False)
    state = ckpt["ema"] if use_ema and ckpt.get("ema") is not None else ckpt["model"]
    model = YOLOX(ModelConfig())
    model.load_state_dict(state)
    training = dict(json.loads(json.dumps(ckpt.get("config", {}), default=str)))
    meta = {"training": json.dumps({"checkpoint": str(checkpoint), "epochs_done": ckpt.get("epoch"),
                                    "train_minutes": round(ckpt.get("elapsed_s", 0.0) / 60, 1),
                                    "data": training.get("data"), "img_size": training.get("img_size"),
                                    "crop": training.get("crop"), "weights": "ema" if use_ema else "raw"})}  # fmt: skip
    return export_onnx(model.eval(), path, input_hw, meta)


def resize_input(src: Path, dst: Path, input_hw: tuple[int, int]) -> Path:
    """Re-declare an exported model's input as ``input_hw`` (multiples of 32), weights untouched.

    The export computes every reshape from the tensors' shapes and the network is fully
    convolutional, so the same graph runs at another size; its output equals a fresh export of the
    same weights at that size (test_export.py). Used to serve 1280 x 960 cameras at 480 x 640: the
    letterbox scale is the same 0.5 as at 640 x 640, without a quarter of the input spent on padding.
    """
    if input_hw[0] % 32 or input_hw[1] % 32:
        raise ValueError(f"input size must be multiples of 32, got {input_hw}")
    return _redeclare_input(src, dst, input_hw, {"input_hw": json.dumps(list(input_hw))})


def free_input_size(src: Path, dst: Path) -> Path:
    """Declare the input's height and width free (``height``, ``width``), weights untouched.

    The ``input_hw`` metadata stays: it is the whole frame's input, the scale the model sees
    objects at. The run-time detector then also runs windows of a frame at that scale (detection
    windows, docs/detector.md); at ``input_hw`` it gives the fixed file's output (test_export.py).
    """
    import onnx

    meta = {p.key: p.value for p in onnx.load(str(src), load_external_data=False).metadata_props}
    if "input_hw" not in meta:
        raise ValueError(f"{src} has no input_hw metadata: export it with msight_train.detector.export")
    return _redeclare_input(src, dst, None, {})


def _redeclare_input(src: Path, dst: Path, input_hw: tuple[int, int] | None, meta_update: dict[str, str]) -> Path:
    import onnx

    proto = onnx.load(str(src))
    dims = proto.graph.input[0].type.tensor_type.shape.dim
    for dim, size, name in zip(dims[2:], input_hw or (None, None), ("height", "width"), strict=True):
        dim.Clear()
        if size is None:
            dim.dim_param = name
        else:
            dim.dim_value = size
    out_dims = proto.graph.output[0].type.tensor_type.shape.dim
    out_dims[1].Clear()
    out_dims[1].dim_param = "anchors"  # follows the input size
    del proto.graph.value_info[:]  # shapes inferred for the old size
    meta = {p.key: p.value for p in proto.metadata_props}
    meta.update(meta_update)
    onnx.helper.set_model_props(proto, meta)
    onnx.checker.check_model(proto)
    onnx.save(proto, str(dst))
    return dst
