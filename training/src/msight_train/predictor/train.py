"""Training loop of the trajectory predictor: bounded by wall time, best model by validation FDE.

Data: ``Scenes`` (see ``dataset``) split by time into train / validation / held-out test. Each
step samples ``batch_scenes`` scenes, pads them to the largest scene of the batch (the padding
mask keeps padded rows out of attention and loss), adds Gaussian noise of a per-scene random
std in [0, ``noise_max_m``] to the past positions (the tracker's output is noisy), and applies
the paper's loss. The learning rate warms up, then follows a cosine over the time budget.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import asdict, dataclass

import numpy as np
import torch

from msight_train.predictor.dataset import Scenes
from msight_train.predictor.evaluate import fde
from msight_train.predictor.model import PredictorConfig, TrajectoryPredictor, paper_loss

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class TrainConfig:
    max_minutes: float = 12.0  # wall-time budget of the loop (the CPU is shared: keep it short)
    max_steps: int = 200_000
    batch_scenes: int = 8  # small: on 2 shared cores more optimiser steps beat bigger batches
    lr: float = 4e-4
    weight_decay: float = 1e-4
    warmup_steps: int = 150
    noise_max_m: float = 0.3  # history noise std upper bound (m); 0 trains on clean truth only
    # Std upper bound (m) of one offset per object added to all its past positions: a tracker's
    # error is mostly a slowly varying bias (calibration, box placement), not white noise.
    offset_noise_max_m: float = 0.0
    eval_every: int = 250
    eval_scenes: int = 400  # validation scenes per evaluation (a fixed subset, for speed)
    seed: int = 0
    threads: int = 1  # torch threads: on a shared 2-core box, 2 threads thrash (10x slower per step)


def batch(scenes: Scenes, idx: np.ndarray, rng: np.random.Generator, noise_max_m: float,
          offset_noise_max_m: float = 0.0) -> dict[str, torch.Tensor]:  # fmt: skip
    """Pad the chosen scenes into tensors: past (B, N, T, 2), future, valid (B, N, K), pad (B, N)."""
    sizes = scenes.start[idx + 1] - scenes.start[idx]
    n = int(sizes.max())
    b = len(idx)
    t_past, k = scenes.past.shape[1], scenes.future.shape[1]
    past = np.zeros((b, n, t_past, 2), np.float32)
    future = np.zeros((b, n, k, 2), np.float32)
    valid = np.zeros((b, n, k), bool)
    pad = np.ones((b, n), bool)
    for j, s in enumerate(idx):
        rows = slice(scenes.start[s], scenes.start[s + 1])
        m = sizes[j]
        sigma = rng.uniform(0.0, noise_max_m) if noise_max_m > 0 else 0.0
        past[j, :m] = scenes.past[rows] + rng.normal(0.0, sigma, scenes.past[rows].shape)
        if offset_noise_max_m > 0:
            past[j, :m] += rng.normal(0.0, rng.uniform(0.0, offset_noise_max_m), (m, 1, 2))
        past[j, m:] = past[j, 0]  # finite filler, masked
        future[j, :m] = scenes.future[rows]
        valid[j, :m] = scenes.future_valid[rows]
        pad[j, :m] = False
    return {"past": torch.from_numpy(past), "future": torch.from_numpy(future),
            "valid": torch.from_numpy(valid), "pad": torch.from_numpy(pad)}  # fmt: skip


def scene_predict_fn(model: TrajectoryPredictor):
    """A ``ScenePredictFn`` running the torch model on one scene."""

    def predict(past: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            x = torch.from_numpy(past.astype(np.float32))[None]
            mean, _ = model(x, torch.zeros(1, len(past), dtype=torch.bool))
        return mean[0].numpy().astype(np.float64)

    return predict


def train(train_set: Scenes, val_set: Scenes, model_cfg: PredictorConfig | None = None,
          cfg: TrainConfig | None = None, init: TrajectoryPredictor | None = None) -> tuple[TrajectoryPredictor, dict]:  # fmt: skip
    """Train within the time budget (from ``init`` when given: fine-tuning); returns the best model
    (validation 2-D FDE, the starting point included) and a log."""
    cfg = cfg or TrainConfig()
    torch.manual_seed(cfg.seed)
    torch.set_num_threads(cfg.threads)
    rng = np.random.default_rng(cfg.seed)
    model = init if init is not None else TrajectoryPredictor(model_cfg)
    opt = torch.optim.AdamW(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    val_idx = np.sort(rng.choice(val_set.n_scenes, size=min(cfg.eval_scenes, val_set.n_scenes), replace=False))
    val_small = val_set.subset(val_idx)
    budget_s = cfg.max_minutes * 60.0
    t0 = time.monotonic()
    best: tuple[float, dict | None] = (math.inf, None)
    if init is not None:
        model.eval()
        start = fde(scene_predict_fn(model), val_small, noise_m=cfg.noise_max_m / 2)
        best = (start["fde_m"], {k: v.detach().clone() for k, v in model.state_dict().items()})
        log.info("starting point: %s", start)
    history = []
    step = 0
    while step < cfg.max_steps and time.monotonic() - t0 < budget_s:
        frac = (time.monotonic() - t0) / budget_s
        lr = cfg.lr * min(1.0, (step + 1) / cfg.warmup_steps) * 0.5 * (1.0 + math.cos(math.pi * min(frac, 1.0)))
        for group in opt.param_groups:
            group["lr"] = lr
        model.train()
        bt = batch(train_set, rng.integers(0, train_set.n_scenes, cfg.batch_scenes), rng, cfg.noise_max_m,
                   cfg.offset_noise_max_m)  # fmt: skip
        mean, var = model(bt["past"], bt["pad"])
        loss, l_mu, l_var = paper_loss(mean, var, bt["future"], bt["valid"])
        opt.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), 1.0)
        opt.step()
        step += 1
        if step % cfg.eval_every == 0:
            model.eval()
            val = fde(scene_predict_fn(model), val_small, noise_m=cfg.noise_max_m / 2)
            entry = {"step": step, "elapsed_s": round(time.monotonic() - t0, 1), "lr": lr, "loss": loss.item(),
                     "l_mu": l_mu.item(), "l_var": l_var.item(), **{f"val_{k}": v for k, v in val.items()}}  # fmt: skip
            history.append(entry)
            log.info("%s", entry)
            if val["fde_m"] < best[0]:
                best = (val["fde_m"], {k: v.detach().clone() for k, v in model.state_dict().items()})
    if best[1] is not None:
        model.load_state_dict(best[1])
    model.eval()
    return model, {"steps": step, "elapsed_s": round(time.monotonic() - t0, 1), "best_val_fde_m": best[0],
                   "train_config": asdict(cfg), "model_config": model.cfg.to_dict(), "history": history}  # fmt: skip
