"""ONNX export of the trajectory predictor, checked against torch with onnxruntime.

The graph's contract (read by ``msight_edge_perception.tracking.predictor``):
inputs ``past_enu_m`` float32 (B, N, n_past, 2) site-ENU metres, oldest first, and ``pad_mask``
bool (B, N), True for padding rows; outputs ``mean_enu_m`` float32 (B, N, n_future, 2) and
``var_enu_m2`` (B, N, n_future, 2). B and N are dynamic. Metadata keys ``n_past``, ``n_future``,
``dt_s`` and ``config`` (JSON) travel inside the file.

Weights are stored as float16 and cast to float32 when the session loads (``store_weights_fp16``):
the file is half the size (8.8 -> 4.4 MB) and the arithmetic stays float32.

    python -m msight_train.predictor.export --store-fp16 models/predictor.onnx   # convert in place
"""

from __future__ import annotations

import json
import logging
import warnings
from pathlib import Path

import numpy as np
import torch

from msight_train.predictor.model import PredictorConfig, TrajectoryPredictor

log = logging.getLogger(__name__)

INPUT_NAMES = ["past_enu_m", "pad_mask"]
OUTPUT_NAMES = ["mean_enu_m", "var_enu_m2"]


FP16_SUFFIX = "::fp16"  # the stored initializer of a weight whose float32 value a Cast node makes
FP16_MIN_ELEMENTS = 256  # smaller tensors (biases) stay float32: they are not worth a Cast
# How far float16 weights may move the means from the float32 model (measured: 3-10 mm).
FP16_DRIFT_MAX_M = 0.05


def export_onnx(model: TrajectoryPredictor, path: Path, *, extra_metadata: dict[str, str] | None = None,
                fp16_weights: bool = True) -> None:  # fmt: skip
    """Write ``model`` as ONNX (opset 17, dynamic batch and object count) and verify it against torch.

    The edge runs an int8 copy of this file, written and checked by ``quantize.write_int8_copy``.
    """
    import onnx

    cfg = model.cfg
    model = model.eval()
    past = torch.randn(1, 7, cfg.n_past, 2) * 20.0
    pad = torch.zeros(1, 7, dtype=torch.bool)
    pad[0, -2:] = True
    path.parent.mkdir(parents=True, exist_ok=True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the legacy exporter's deprecation notice
        torch.onnx.export(
            model,
            (past, pad),
            str(path),
            dynamo=False,
            opset_version=17,
            input_names=INPUT_NAMES,
            output_names=OUTPUT_NAMES,
            dynamic_axes={name: {0: "batch", 1: "objects"} for name in INPUT_NAMES + OUTPUT_NAMES},
        )
    proto = onnx.load(str(path))
    meta = {"n_past": str(cfg.n_past), "n_future": str(cfg.n_future), "dt_s": str(cfg.dt_s),
            "config": json.dumps(cfg.to_dict())} | (extra_metadata or {})  # fmt: skip
    for key, value in meta.items():
        entry = proto.metadata_props.add()
        entry.key, entry.value = key, value
    onnx.checker.check_model(proto)
    onnx.save(proto, str(path))
    verify_onnx(model, path)
    if fp16_weights:
        store_weights_fp16(path)
        # The file must be exactly the model with float16-rounded weights (tight), and those
        # weights must stay close to the float32 model (loose: rounding, not a bug).
        verify_onnx(rounded_to_fp16(model), path)
        drift = verify_onnx(model, path, tol_m=FP16_DRIFT_MAX_M, var_rel_tol=0.05)
        log.info("float16 weights move the means by at most %.1f mm", drift * 1000)


def rounded_to_fp16(model: TrajectoryPredictor) -> TrajectoryPredictor:
    """A copy whose weights are what ``store_weights_fp16`` keeps (float16 values, as float32)."""
    import copy

    out = copy.deepcopy(model)
    with torch.no_grad():
        for p in out.parameters():
            if p.numel() >= FP16_MIN_ELEMENTS:
                p.copy_(p.half().float())
    return out.eval()


def store_weights_fp16(path: Path, min_elements: int = FP16_MIN_ELEMENTS) -> int:
    """Store the float32 initializers of ``path`` (those of at least ``min_elements``) as float16,
    each followed by a Cast back to float32 under its old name; inputs and outputs stay float32.
    Rewrites the file; returns how many initializers were converted."""
    import onnx
    from onnx import TensorProto, helper, numpy_helper

    proto = onnx.load(str(path))
    graph = proto.graph
    kept, casts = [], []
    for init in graph.initializer:
        value = numpy_helper.to_array(init)
        if init.data_type != TensorProto.FLOAT or value.size < min_elements:
            kept.append(init)
            continue
        if not np.all(np.abs(value) < 6.0e4):  # float16's range
            raise ValueError(f"{path}: weight {init.name} does not fit float16")
        kept.append(numpy_helper.from_array(value.astype(np.float16), init.name + FP16_SUFFIX))
        casts.append(helper.make_node("Cast", [init.name + FP16_SUFFIX], [init.name], to=TensorProto.FLOAT,
                                      name=f"{init.name}/fp16_to_fp32"))  # fmt: skip
    del graph.initializer[:]
    graph.initializer.extend(kept)
    nodes = list(graph.node)
    del graph.node[:]
    graph.node.extend(casts + nodes)
    onnx.checker.check_model(proto)
    onnx.save(proto, str(path))
    return len(casts)


def _initializers(proto) -> dict[str, np.ndarray]:  # noqa: ANN001 - an onnx ModelProto
    """Every initializer by the name the graph uses it under (float16-stored ones as float32)."""
    from onnx import numpy_helper

    init = {i.name: numpy_helper.to_array(i) for i in proto.graph.initializer}
    for node in proto.graph.node:
        if node.op_type == "Cast" and node.input[0].endswith(FP16_SUFFIX) and node.input[0] in init:
            init[node.output[0]] = init.pop(node.input[0]).astype(np.float32)
    return init


def plausible_histories(rng: np.random.Generator, n: int, n_past: int, dt_s: float) -> np.ndarray:
    """(1, n, n_past, 2) smooth histories like the site's: on circles of 10-30 m around the
    centre at 0-12 m/s, some standing. Random noise would test the graph far off its data."""
    radius = rng.uniform(10.0, 30.0, n)
    rate = rng.uniform(-12.0, 12.0, n) / radius
    a0 = rng.uniform(0.0, 2 * np.pi, n)
    t = (np.arange(n_past) - (n_past - 1)) * dt_s
    a = a0[:, None] + rate[:, None] * t[None, :]
    past = np.stack([radius[:, None] * np.cos(a), radius[:, None] * np.sin(a)], axis=-1)
    return past[None].astype(np.float32)


def verify_onnx(model: TrajectoryPredictor, path: Path, tol_m: float = 1e-3, var_rel_tol: float = 1e-3) -> float:
    """Compare onnxruntime with torch on plausible scenes of several sizes with padding.

    Means must agree within ``tol_m`` metres, variances within ``var_rel_tol`` of their value
    (+ ``tol_m``^2). Returns the largest mean difference.
    """
    import onnxruntime as ort

    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    rng = np.random.default_rng(0)
    worst_mean, worst_var = 0.0, 0.0
    for n in (1, 3, 50):
        past = plausible_histories(rng, n, model.cfg.n_past, model.cfg.dt_s)
        pad = np.zeros((1, n), dtype=bool)
        if n > 1:
            pad[0, -1] = True
        mean_ort, var_ort = session.run(OUTPUT_NAMES, {"past_enu_m": past, "pad_mask": pad})
        with torch.no_grad():
            mean_t, var_t = model(torch.from_numpy(past), torch.from_numpy(pad))
        real = ~pad[0]
        worst_mean = max(worst_mean, float(np.abs(mean_ort[0, real] - mean_t.numpy()[0, real]).max()))
        rel = np.abs(var_ort[0, real] - var_t.numpy()[0, real]) / (var_t.numpy()[0, real] + tol_m**2)
        worst_var = max(worst_var, float(rel.max()))
    if worst_mean > tol_m or worst_var > var_rel_tol:
        raise RuntimeError(f"ONNX {path} differs from torch: means by {worst_mean:.2e} m (tolerance {tol_m:.0e}), "
                           f"variances by {worst_var:.1%} (tolerance {var_rel_tol:.1%})")  # fmt: skip
    log.info("ONNX %s verified against torch: means within %.2e m, variances within %.2f %%", path, worst_mean, 100 * worst_var)
    return worst_mean


def onnx_config(path: Path) -> PredictorConfig:
    """The ``PredictorConfig`` stored in an exported file's metadata."""
    import onnx

    meta = {p.key: p.value for p in onnx.load(str(path)).metadata_props}
    if "config" not in meta:
        raise ValueError(f"{path}: no 'config' metadata: not exported by msight_train")
    return PredictorConfig(**json.loads(meta["config"]))


def load_onnx_weights(model: TrajectoryPredictor, path: Path) -> TrajectoryPredictor:
    """Load the weights of an exported predictor back into ``model`` (same config), to fine-tune
    the shipped model on new data without a separate checkpoint format.

    Biases and norms keep their parameter names in the export; a linear layer's weight is stored
    transposed as the second input of the ``MatMul`` node named after the module
    (``/layers.0/attn/qkv/MatMul`` -> ``layers.0.attn.qkv.weight``, ``/layers.0/mlp/mlp.0/MatMul`` ->
    ``layers.0.mlp.0.weight``).
    """
    import onnx

    proto = onnx.load(str(path))
    init = _initializers(proto)
    state = {}
    for node in proto.graph.node:
        if node.op_type == "MatMul" and node.input[1] in init and node.name.endswith("/MatMul"):
            parts: list[str] = []
            for seg in node.name.strip("/").removesuffix("/MatMul").split("/"):
                if parts and seg.startswith(parts[-1] + "."):  # a Sequential child: "mlp" / "mlp.0"
                    parts[-1] = seg
                else:
                    parts.append(seg)
            state[f"{'.'.join(parts)}.weight"] = torch.from_numpy(init[node.input[1]].T.copy())
    for name, value in init.items():
        if not name.startswith("onnx::"):
            state[name] = torch.from_numpy(value.copy())
    expected = set(model.state_dict())
    if set(state) != expected:
        raise ValueError(f"{path}: weights do not match the model: missing {sorted(expected - set(state))[:4]}, "
                         f"unexpected {sorted(set(state) - expected)[:4]}")  # fmt: skip
    model.load_state_dict(state)
    return model


def main(argv: list[str] | None = None) -> int:
    """``--store-fp16 FILE``: convert a shipped predictor in place and report how far it moved."""
    import argparse
    import sys

    import onnxruntime as ort

    parser = argparse.ArgumentParser(prog="python -m msight_train.predictor.export")
    parser.add_argument("--store-fp16", type=Path, required=True, metavar="FILE")
    args = parser.parse_args(argv)
    path: Path = args.store_fp16
    cfg = onnx_config(path)
    rng = np.random.default_rng(0)
    scenes = [plausible_histories(rng, n, cfg.n_past, cfg.dt_s) for n in (1, 3, 50)]
    before = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    ref = [before.run(OUTPUT_NAMES, {"past_enu_m": p, "pad_mask": np.zeros(p.shape[:2], bool)}) for p in scenes]
    size_before = path.stat().st_size
    n = store_weights_fp16(path)
    after = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    worst = 0.0
    for past, (mean_ref, _) in zip(scenes, ref, strict=True):
        mean, _ = after.run(OUTPUT_NAMES, {"past_enu_m": past, "pad_mask": np.zeros(past.shape[:2], bool)})
        worst = max(worst, float(np.abs(mean - mean_ref).max()))
    sys.stdout.write(f"{path}: {n} weights as float16, {size_before / 1e6:.1f} -> {path.stat().st_size / 1e6:.1f} MB, "
          f"means moved by at most {worst * 1000:.2f} mm on plausible scenes\n")
    if worst > FP16_DRIFT_MAX_M:
        raise SystemExit(f"means moved by {worst:.3f} m > {FP16_DRIFT_MAX_M} m")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
