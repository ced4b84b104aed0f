"""Start training from an exported detector (the shipped ONNX) instead of from scratch.

The export folds every BatchNorm into the convolution before it, so an ONNX file holds
``W' = W * gamma / sigma`` and ``b' = beta - gamma * mu / sigma`` per BaseConv, and no BatchNorm.
Loading it: each ONNX Conv (graph order = forward order) goes into the torch Conv2d called in the
same place, and each BatchNorm after it is first made the identity plus ``b'`` (so the torch
model computes exactly the ONNX function), then given the statistics of its input measured on
training images: ``running_mean = m``, ``running_var = v``, ``weight = sqrt(v + eps)``,
``bias = m + b'``. That leaves eval mode exact and train mode (batch statistics close to m, v)
close to it, so fine-tuning goes on from where the file's training stopped.
"""

from __future__ import annotations

from pathlib import Path

import torch
from torch import nn

from msight_train.detector.model import YOLOX


def _conv_call_order(model: YOLOX, size: int = 64) -> list[nn.Conv2d]:
    order: list[nn.Conv2d] = []
    hooks = [m.register_forward_hook(lambda mod, *_: order.append(mod)) for m in model.modules()
             if isinstance(m, nn.Conv2d)]  # fmt: skip
    try:
        with torch.no_grad():
            model.eval()(torch.zeros(1, 3, size, size))
    finally:
        for h in hooks:
            h.remove()
    return order


def _bn_after(model: YOLOX) -> dict[nn.Conv2d, nn.BatchNorm2d]:
    """Each BaseConv's conv -> its BatchNorm (the head's prediction convs have none)."""
    pairs = {}
    for m in model.modules():
        if isinstance(getattr(m, "conv", None), nn.Conv2d) and isinstance(getattr(m, "bn", None), nn.BatchNorm2d):
            pairs[m.conv] = m.bn
    return pairs


@torch.no_grad()
def load_exported_onnx(model: YOLOX, onnx_path: Path, images: torch.Tensor) -> int:
    """Fill ``model`` from ``onnx_path``; ``images`` (B, 3, H, W, BGR 0-255) calibrate the
    BatchNorms. Returns the number of convolutions loaded; raises ValueError on any mismatch."""
    import onnx
    from onnx import numpy_helper

    graph = onnx.load(str(onnx_path)).graph
    weights = {i.name: numpy_helper.to_array(i) for i in graph.initializer}
    for node in graph.node:  # equal tensors are stored once, the others are Identity nodes of it
        if node.op_type == "Identity" and node.input[0] in weights:
            weights[node.output[0]] = weights[node.input[0]]
    onnx_convs = [n for n in graph.node if n.op_type == "Conv"]
    torch_convs = _conv_call_order(model)
    if len(onnx_convs) != len(torch_convs):
        raise ValueError(f"{onnx_path}: {len(onnx_convs)} convolutions, the model has {len(torch_convs)}")
    bn_of = _bn_after(model)
    folded_bias: dict[nn.BatchNorm2d, torch.Tensor] = {}
    for node, conv in zip(onnx_convs, torch_convs, strict=True):
        w = torch.from_numpy(weights[node.input[1]].copy())
        b = torch.from_numpy(weights[node.input[2]].copy()) if len(node.input) > 2 else torch.zeros(w.shape[0])
        if tuple(w.shape) != tuple(conv.weight.shape):
            raise ValueError(f"{node.name}: weight {tuple(w.shape)} vs the model's {tuple(conv.weight.shape)}")
        conv.weight.copy_(w)
        bn = bn_of.get(conv)
        if bn is None:
            if conv.bias is None:
                raise ValueError(f"{node.name}: a bias in the file, none in the model")
            conv.bias.copy_(b)
            continue
        bn.running_mean.zero_()
        bn.running_var.fill_(1.0 - bn.eps)
        bn.weight.fill_(1.0)
        bn.bias.copy_(b)
        folded_bias[bn] = b
    # One pass in eval mode (now exactly the file's function) to measure each BatchNorm's input.
    stats: dict[nn.BatchNorm2d, tuple[torch.Tensor, torch.Tensor]] = {}

    def record(bn: nn.BatchNorm2d, inputs: tuple[torch.Tensor, ...], _out: torch.Tensor) -> None:
        x = inputs[0].transpose(0, 1).flatten(1)
        stats[bn] = (x.mean(1), x.var(1))

    hooks = [bn.register_forward_hook(record) for bn in folded_bias]
    try:
        model.eval()(images.float())
    finally:
        for h in hooks:
            h.remove()
    for bn, b in folded_bias.items():
        mean, var = stats[bn]
        bn.running_mean.copy_(mean)
        bn.running_var.copy_(var)
        bn.weight.copy_(torch.sqrt(var + bn.eps))
        bn.bias.copy_(mean + b)
    return len(torch_convs)
