"""ONNX export of the trajectory predictor, checked against torch with onnxruntime.

The graph's contract (read by ``msight_edge_perception.tracking.predictor``):
inputs ``past_enu_m`` float32 (B, N, n_past, 2) site-ENU metres, oldest first, and ``pad_mask``
bool (B, N), True for padding rows; outputs ``mean_enu_m`` float32 (B, N, n_future, 2) and
``var_enu_m2`` (B, N, n_future, 2). B and N are dynamic. Metadata keys ``n_past``, ``n_future``,
``dt_s`` and ``config`` (JSON) travel inside the file.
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


def export_onnx(model: TrajectoryPredictor, path: Path, *, extra_metadata: dict[str, str] | None = None) -> None:
    """Write ``model`` as ONNX (opset 17, dynamic batch and object count) and verify it against torch.

    (Tried and not shipped: onnxruntime's dynamic int8 quantisation cut the 50-object call's CPU
    time from 3.3 to 2.0 ms with the held-out FDE unchanged at 1 mm, but moved single predictions
    by up to 0.6 m on synthetic ring scenes.)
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
    from onnx import numpy_helper

    proto = onnx.load(str(path))
    init = {i.name: numpy_helper.to_array(i) for i in proto.graph.initializer}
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
