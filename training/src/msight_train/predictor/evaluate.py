"""FDE at 1.2 s (K = 3), lateral and longitudinal, of any predictor on held-out scenes (numpy).

Scored rows: cars and trucks whose six past positions are all recorded, whose step K is
recorded, and that are inside the evaluation area (50 m) at "now": the population the probe
trips measure. Errors are split along the *true* heading at t + 1.2 s, as the paper's metric
(``msight_edge_perception.metrics.lat_lon_errors``). Each predictor sees the same histories,
optionally with Gaussian position noise (the tracker's output is not the truth).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from msight_edge_perception.metrics import lat_lon_errors
from msight_train.predictor.dataset import Scenes

FloatArray = NDArray[np.float64]
# (past of one scene (N, n_past, 2)) -> mean (N, n_future, 2)
ScenePredictFn = Callable[[FloatArray], FloatArray]


def scored_rows(scenes: Scenes, step: int = 3, eval_radius_m: float = 50.0) -> NDArray[np.bool_]:
    now = scenes.past[:, -1]
    return ((scenes.n_real_past == scenes.past.shape[1]) & scenes.future_valid[:, step - 1]
            & (scenes.class_id <= 1) & (np.linalg.norm(now, axis=1) <= eval_radius_m))  # fmt: skip


def noisy_past(scenes: Scenes, noise_m: float, seed: int) -> FloatArray:
    rng = np.random.default_rng(seed)
    return scenes.past + (rng.normal(0.0, noise_m, scenes.past.shape) if noise_m > 0 else 0.0)


def fde(predict: ScenePredictFn, scenes: Scenes, *, noise_m: float = 0.0, step: int = 3, seed: int = 0,
        moving_only: bool = False) -> dict[str, float]:  # fmt: skip
    """Mean absolute lateral / longitudinal error at ``step`` (and the 2-D FDE and count)."""
    past = noisy_past(scenes, noise_m, seed)
    mean = np.zeros((len(past), scenes.future.shape[1], 2))
    for s in range(scenes.n_scenes):
        rows = slice(scenes.start[s], scenes.start[s + 1])
        mean[rows] = predict(past[rows])
    keep = scored_rows(scenes, step)
    if moving_only:
        keep &= np.linalg.norm(scenes.future[:, step - 1] - scenes.past[:, -1], axis=1) > 1.0
    est, true = mean[keep, step - 1], scenes.future[keep, step - 1]
    lat, lon = lat_lon_errors(est, true, scenes.future_heading_deg[keep, step - 1])
    return {"fde_lat_m": float(lat.mean()), "fde_lon_m": float(lon.mean()),
            "fde_m": float(np.linalg.norm(est - true, axis=1).mean()), "n": int(keep.sum())}  # fmt: skip


def mean_only(predict_rows: Callable[[FloatArray], tuple[FloatArray, FloatArray]]) -> ScenePredictFn:
    """Adapt a ``MotionPredictor.predict`` (-> mean, var) to the scene interface (-> mean); it is called
    with one whole scene at a time, so the transformer attends across that scene's objects."""
    return lambda past: predict_rows(past)[0]
