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

from msight_train.predictor.model import TrajectoryPredictor

log = logging.getLogger(__name__)

INPUT_NAMES = ["past_enu_m", "pad_mask"]
OUTPUT_NAMES = ["mean_enu_m", "var_enu_m2"]


def export_onnx(model: TrajectoryPredictor, path: Path, *, extra_metadata: dict[str, str] | None = None) -> None:
    """Write ``model`` as ONNX (opset 17, dynamic batch and object count) and verify it."""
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


def verify_onnx(model: TrajectoryPredictor, path: Path, tol_m: float = 1e-3) -> float:
    """Compare onnxruntime with torch on scenes of several sizes with padding; returns the max error."""
    import onnxruntime as ort

    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    rng = np.random.default_rng(0)
    worst = 0.0
    for n in (1, 3, 50):
        past = (rng.normal(size=(1, n, model.cfg.n_past, 2)) * 20.0).astype(np.float32)
        pad = np.zeros((1, n), dtype=bool)
        if n > 1:
            pad[0, -1] = True
        mean_ort, var_ort = session.run(OUTPUT_NAMES, {"past_enu_m": past, "pad_mask": pad})
        with torch.no_grad():
            mean_t, var_t = model(torch.from_numpy(past), torch.from_numpy(pad))
        real = ~pad[0]
        err = max(float(np.abs(mean_ort[0, real] - mean_t.numpy()[0, real]).max()),
                  float(np.abs(var_ort[0, real] - var_t.numpy()[0, real]).max()))  # fmt: skip
        worst = max(worst, err)
    if worst > tol_m:
        raise RuntimeError(f"ONNX export differs from torch by {worst:.2e} (> {tol_m:.0e})")
    log.info("ONNX %s verified against torch: max abs difference %.2e", path, worst)
    return worst
