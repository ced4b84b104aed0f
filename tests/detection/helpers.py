"""Test helpers: a small real ONNX detector built without torch, and COCO sets written to disk."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np

STRIDES = (8, 16, 32)


def build_synthetic_model(path: Path, input_hw: tuple[int, int] = (64, 64), num_classes: int = 3,
                          batch: int | str = "batch", class_names: list[str] | None = None,
                          out_channels: int | None = None, free_size_of: tuple[int, int] | None = None) -> Path:  # fmt: skip
    """A YOLOX-shaped ONNX model (images -> (N, anchors, 5 + C)) whose output depends on the pixels.

    Per stride: average-pool the image to the grid, a 1x1 conv gives per cell dx = dy = 0, log_wh = 0
    (a stride-sized box at the cell), objectness logit = (B + G + R - 450) / 15 (bright cells fire),
    class logits from the colour (bluish (255, 200, 200) -> class 0, greenish -> 1, reddish -> 2).
    ``free_size_of``: declare the input's H and W free, with this whole-frame size as metadata.
    """
    import onnx
    from onnx import TensorProto, helper, numpy_helper

    c = out_channels or 5 + num_classes
    w = np.zeros((c, 3, 1, 1), np.float32)
    b = np.zeros(c, np.float32)
    w[4, :, 0, 0] = 1 / 15.0
    b[4] = -30.0
    for k in range(min(num_classes, 3, c - 5)):
        w[5 + k, :, 0, 0] = -0.05
        w[5 + k, k, 0, 0] = 0.1  # B, G, R channel k
    inits = [numpy_helper.from_array(w, "w"), numpy_helper.from_array(b, "b")]
    nodes, level_outs = [], []
    for s in STRIDES:
        nodes += [helper.make_node("AveragePool", ["images"], [f"p{s}"], kernel_shape=[s, s], strides=[s, s]),
                  helper.make_node("Conv", [f"p{s}", "w", "b"], [f"c{s}"]),
                  helper.make_node("Reshape", [f"c{s}", "shape3"], [f"r{s}"])]  # fmt: skip
        level_outs.append(f"r{s}")
    inits.append(numpy_helper.from_array(np.array([0, c, -1], np.int64), "shape3"))
    inits += [numpy_helper.from_array(np.array([v], np.int64), n) for n, v in
              (("s0", 0), ("s4", 4), ("s_end", 1 << 30), ("ax2", 2))]  # fmt: skip
    nodes += [helper.make_node("Concat", level_outs, ["cat"], axis=2),
              helper.make_node("Transpose", ["cat"], ["flat"], perm=[0, 2, 1]),
              helper.make_node("Slice", ["flat", "s0", "s4", "ax2"], ["reg"]),
              helper.make_node("Slice", ["flat", "s4", "s_end", "ax2"], ["logits"]),
              helper.make_node("Sigmoid", ["logits"], ["probs"]),
              helper.make_node("Concat", ["reg", "probs"], ["output"], axis=2)]  # fmt: skip
    graph = helper.make_graph(nodes, "synthetic_yolox",
                              [helper.make_tensor_value_info("images", TensorProto.FLOAT,
                                                             [batch, 3, *(("height", "width") if free_size_of else input_hw)])],
                              [helper.make_tensor_value_info("output", TensorProto.FLOAT, [batch, None, c])], inits)  # fmt: skip
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    names = class_names if class_names is not None else ["car", "truck_bus_trailer", "motorcyclist_cyclist_pedestrian"]
    model.metadata_props.add(key="class_names", value=json.dumps(names))
    if free_size_of:
        model.metadata_props.add(key="input_hw", value=json.dumps(list(free_size_of)))
    onnx.checker.check_model(model)
    onnx.save(model, str(path))
    return path


def gray_image(h: int = 96, w: int = 128) -> np.ndarray:
    return np.full((h, w, 3), 100, np.uint8)


def image_with_box(xyxy: tuple[int, int, int, int], color_bgr: tuple[int, int, int], h: int = 96, w: int = 128) -> np.ndarray:
    img = gray_image(h, w)
    x1, y1, x2, y2 = xyxy
    img[y1:y2, x1:x2] = color_bgr
    return img


def write_coco(root: Path, samples: list[tuple[np.ndarray, list[tuple[list[float], int]]]],
               categories: list[tuple[int, str]] | None = None) -> Path:  # fmt: skip
    """Write images/ + annotations.json; samples are (image, [(xyxy, category_id), ...])."""
    (root / "images").mkdir(parents=True, exist_ok=True)
    cats = categories or [(1, "car"), (2, "truck"), (3, "other")]
    doc: dict = {"images": [], "annotations": [], "categories": [{"id": i, "name": n} for i, n in cats]}
    ann_id = 1
    for i, (img, boxes) in enumerate(samples):
        name = f"{i:05d}.png"
        cv2.imwrite(str(root / "images" / name), img)
        doc["images"].append({"id": i + 1, "file_name": name, "width": img.shape[1], "height": img.shape[0]})
        for (x1, y1, x2, y2), cat in boxes:
            doc["annotations"].append({"id": ann_id, "image_id": i + 1, "category_id": cat, "iscrowd": 0,
                                       "bbox": [x1, y1, x2 - x1, y2 - y1], "area": (x2 - x1) * (y2 - y1)})  # fmt: skip
            ann_id += 1
    (root / "annotations.json").write_text(json.dumps(doc))
    return root
