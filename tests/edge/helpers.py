"""A small real ONNX detector for the service tests (no torch): it fires on strongly red cells.

YOLOX-shaped (``images`` (N, 3, 640, 640) -> ``output`` (N, anchors, 8)): per stride the image is
average-pooled to the grid and a 1x1 convolution gives dx = dy = 0, log_wh = 0 (a stride-sized box
at the cell), objectness logit = (R - (G + B) / 2 - 60) / 4 and class "car". On the twin's frames
that is a handful of red vehicles per camera, a realistic load, unlike a random-weight model.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

STRIDES = (8, 16, 32)


def build_red_detector(path: Path, input_hw: tuple[int, int] = (640, 640)) -> Path:
    import onnx
    from onnx import TensorProto, helper, numpy_helper

    c = 8
    w = np.zeros((c, 3, 1, 1), np.float32)
    b = np.zeros(c, np.float32)
    w[4, :, 0, 0] = np.array([-0.5, -0.5, 1.0]) / 4.0  # BGR input: R minus the mean of B and G
    b[4] = -60.0 / 4.0
    b[5] = 6.0  # class car
    b[6] = b[7] = -6.0
    inits = [numpy_helper.from_array(w, "w"), numpy_helper.from_array(b, "b"),
             numpy_helper.from_array(np.array([0, c, -1], np.int64), "shape3")]  # fmt: skip
    inits += [numpy_helper.from_array(np.array([v], np.int64), n) for n, v in (("s0", 0), ("s4", 4), ("s_end", 1 << 30), ("ax2", 2))]
    nodes, outs = [], []
    for s in STRIDES:
        nodes += [helper.make_node("AveragePool", ["images"], [f"p{s}"], kernel_shape=[s, s], strides=[s, s]),
                  helper.make_node("Conv", [f"p{s}", "w", "b"], [f"c{s}"]),
                  helper.make_node("Reshape", [f"c{s}", "shape3"], [f"r{s}"])]  # fmt: skip
        outs.append(f"r{s}")
    nodes += [helper.make_node("Concat", outs, ["cat"], axis=2), helper.make_node("Transpose", ["cat"], ["flat"], perm=[0, 2, 1]),
              helper.make_node("Slice", ["flat", "s0", "s4", "ax2"], ["reg"]),
              helper.make_node("Slice", ["flat", "s4", "s_end", "ax2"], ["logits"]),
              helper.make_node("Sigmoid", ["logits"], ["probs"]), helper.make_node("Concat", ["reg", "probs"], ["output"], axis=2)]  # fmt: skip
    graph = helper.make_graph(nodes, "red_yolox", [helper.make_tensor_value_info("images", TensorProto.FLOAT, ["batch", 3, *input_hw])],
                              [helper.make_tensor_value_info("output", TensorProto.FLOAT, ["batch", None, c])], inits)  # fmt: skip
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    model.metadata_props.add(key="class_names", value=json.dumps(["car", "truck_bus_trailer", "motorcyclist_cyclist_pedestrian"]))
    onnx.checker.check_model(model)
    onnx.save(model, str(path))
    return path
