"""Training loop: Adam, warm-up, a 10x learning-rate drop at two thirds, EMA, resumable checkpoints.

Contract: ``train(config)`` runs from ``out_dir/last.pt`` when ``config.resume`` is set (same
config otherwise), saves ``last.pt`` after every epoch and stops cleanly after the epoch that
crosses ``max_minutes`` (resume to go on). Data order and augmentation depend only on (seed,
epoch), so an interrupted and resumed run sees the same samples as an uninterrupted one.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import logging
import math
import platform
import time
from dataclasses import dataclass, field
from pathlib import Path

import torch
from torch.utils.data import DataLoader

from msight_edge_perception.detection.dataset import load_coco
from msight_train.detector.augment import AugmentConfig
from msight_train.detector.data import CocoDetection, collate
from msight_train.detector.export import export_onnx
from msight_train.detector.losses import yolox_loss
from msight_train.detector.model import YOLOX, ModelConfig

log = logging.getLogger(__name__)


@dataclass
class TrainConfig:
    """One training run. The paper: Adam, 150 epochs, lr 5e-5 dropped 10x at epoch 100, batch 8 (it
    fine-tuned pretrained weights); from scratch we keep Adam, weight decay 5e-4, batch 8 and the drop
    at 2/3, and start higher (1e-3) with a short warm-up, since nothing pretrained can be downloaded."""

    data: Path | list[Path]  # one COCO set, or several (their images concatenated, in order)
    out_dir: Path
    val_data: Path | None = None
    img_size: int = 640
    epochs: int = 150
    batch_size: int = 8
    lr: float = 1e-3  # higher learns faster from scratch but risks divergence in the first epochs
    weight_decay: float = 5e-4  # on conv weights only (not BatchNorm or biases)
    warmup_epochs: float = 1.0
    lr_drop_at: float = 2 / 3
    lr_drop_factor: float = 0.1
    l1_last_fraction: float = 0.1  # YOLOX adds the L1 loss for the last epochs (15 of 300)
    ema: bool = True
    max_images: int | None = None
    seed: int = 0
    device: str = "auto"
    threads: int | None = None
    cache: bool = False
    crop: int | None = None  # train on random crops of the letterboxed image: same object scale, less compute
    max_minutes: float | None = None
    resume: bool = False
    init_onnx: Path | None = None  # warm start from an exported model (see warmstart.py)
    log_every: int = 20
    augment: AugmentConfig = field(default_factory=AugmentConfig)

    @property
    def data_folders(self) -> list[Path]:
        return self.data if isinstance(self.data, list) else [self.data]

    def to_json(self) -> dict:
        return json.loads(json.dumps(dataclasses.asdict(self), default=str))  # paths, also in lists, as text


class ModelEMA:
    """Exponential moving average of the weights (decay ramps up over ``tau`` updates)."""

    def __init__(self, model: torch.nn.Module, decay: float = 0.9998, tau: float = 2000.0) -> None:
        self.module = copy.deepcopy(model).eval()
        self.decay, self.tau, self.updates = decay, tau, 0
        for p in self.module.parameters():
            p.requires_grad_(False)

    @torch.no_grad()
    def update(self, model: torch.nn.Module) -> None:
        self.updates += 1
        d = self.decay * (1 - math.exp(-self.updates / self.tau))
        msd = model.state_dict()
        for k, v in self.module.state_dict().items():
            if v.dtype.is_floating_point:
                v.mul_(d).add_(msd[k].detach(), alpha=1 - d)
            else:
                v.copy_(msd[k])


def pick_device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name.startswith("cuda") and not torch.cuda.is_available():
        raise ValueError("CUDA was asked for but no GPU is available")
    return torch.device(name)


def param_groups(model: torch.nn.Module, weight_decay: float) -> list[dict]:
    decay, no_decay = [], []
    for module in model.modules():
        for name, p in module.named_parameters(recurse=False):
            is_conv_weight = name == "weight" and isinstance(module, torch.nn.Conv2d)
            (decay if is_conv_weight else no_decay).append(p)
    return [{"params": decay, "weight_decay": weight_decay}, {"params": no_decay, "weight_decay": 0.0}]


def lr_at(cfg: TrainConfig, epoch: int, it: int, iters_per_epoch: int) -> float:
    """Quadratic warm-up over ``warmup_epochs``, then constant, then x ``lr_drop_factor`` from the drop epoch."""
    step = epoch * iters_per_epoch + it
    warm = max(1, int(cfg.warmup_epochs * iters_per_epoch))
    if step < warm:
        return cfg.lr * ((step + 1) / warm) ** 2
    return cfg.lr * (cfg.lr_drop_factor if epoch >= int(round(cfg.lr_drop_at * cfg.epochs)) else 1.0)


@dataclass
class _State:
    epoch: int = 0  # epochs completed
    elapsed_s: float = 0.0
    history: list = field(default_factory=list)


def _save(path: Path, model, ema, opt, state: _State, cfg: TrainConfig) -> None:  # noqa: ANN001
    tmp = path.with_suffix(".tmp")
    torch.save({"model": model.state_dict(), "ema": ema.module.state_dict() if ema else None,
                "ema_updates": ema.updates if ema else 0, "optimizer": opt.state_dict(),
                "epoch": state.epoch, "elapsed_s": state.elapsed_s, "history": state.history,
                "config": cfg.to_json()}, tmp)  # fmt: skip
    tmp.replace(path)  # atomic: a kill mid-save never leaves a broken last.pt


def _run_epoch(cfg, model, ema, opt, loader, device, epoch: int) -> dict:  # noqa: ANN001
    model.train()
    use_l1 = epoch >= cfg.epochs - max(1, math.ceil(cfg.l1_last_fraction * cfg.epochs))
    sums: dict[str, float] = {}
    t0, n_img = time.perf_counter(), 0
    for it, (images, targets) in enumerate(loader):
        for g in opt.param_groups:
            g["lr"] = lr_at(cfg, epoch, it, len(loader))
        images = images.to(device, non_blocking=True)
        with torch.autocast(device.type, enabled=device.type == "cuda"):
            levels = model(images)
        parts = yolox_loss([lv.float() for lv in levels], targets, model.config.num_classes, use_l1)
        opt.zero_grad(set_to_none=True)
        parts.total.backward()
        opt.step()
        if ema is not None:
            ema.update(model)
        n_img += images.shape[0]
        for k, v in parts.as_dict().items():
            sums[k] = sums.get(k, 0.0) + v
        if cfg.log_every and it % cfg.log_every == 0:
            log.info("epoch %d iter %d/%d loss %.3f (iou %.3f obj %.3f cls %.3f l1 %.3f) lr %.2e %.1f img/s", epoch + 1,
                     it, len(loader), parts.as_dict()["loss"], parts.iou, parts.obj, parts.cls, parts.l1,
                     opt.param_groups[0]["lr"], n_img / (time.perf_counter() - t0))  # fmt: skip
    n = max(1, len(loader))
    return {"epoch": epoch + 1, **{k: round(v / n, 4) for k, v in sums.items()},
            "img_per_s": round(n_img / (time.perf_counter() - t0), 2), "l1": use_l1}  # fmt: skip


def train(cfg: TrainConfig) -> dict:
    """Train (or resume), export ``model.onnx`` from the EMA weights, evaluate on ``val_data``; returns a summary."""
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    torch.manual_seed(cfg.seed)
    device = pick_device(cfg.device)
    cfg.out_dir.mkdir(parents=True, exist_ok=True)
    images = [im for folder in cfg.data_folders for im in load_coco(folder)][: cfg.max_images]
    dataset = CocoDetection(images, (cfg.img_size, cfg.img_size), cfg.augment, cfg.seed, cfg.cache, cfg.crop)
    model = YOLOX(ModelConfig())
    if cfg.init_onnx is not None and not (cfg.resume and (cfg.out_dir / "last.pt").is_file()):
        from msight_train.detector.warmstart import load_exported_onnx

        calib = torch.stack([dataset[i][0] for i in range(min(16, len(dataset)))])
        n = load_exported_onnx(model, cfg.init_onnx, calib)
        log.info("started from %s (%d convolutions, BatchNorms recalibrated on %d images)", cfg.init_onnx, n, len(calib))
    model = model.to(device)
    opt = torch.optim.Adam(param_groups(model, cfg.weight_decay), lr=cfg.lr)
    iters_per_epoch = math.ceil(len(dataset) / cfg.batch_size)
    ema = ModelEMA(model, tau=max(50.0, min(2000.0, cfg.epochs * iters_per_epoch / 5))) if cfg.ema else None
    state = _State()
    last = cfg.out_dir / "last.pt"
    if cfg.resume and last.is_file():
        ckpt = torch.load(last, map_location=device, weights_only=False)
        model.load_state_dict(ckpt["model"])
        opt.load_state_dict(ckpt["optimizer"])
        if ema is not None and ckpt["ema"] is not None:
            ema.module.load_state_dict(ckpt["ema"])
            ema.updates = ckpt["ema_updates"]
        state = _State(ckpt["epoch"], ckpt["elapsed_s"], ckpt["history"])
        log.info("resumed from %s after epoch %d", last, state.epoch)
    log.info("training on %d images, %d iters/epoch, device %s, %d torch threads", len(dataset), iters_per_epoch,
             device, torch.get_num_threads())  # fmt: skip
    start = time.perf_counter() - state.elapsed_s
    while state.epoch < cfg.epochs:
        dataset.set_epoch(state.epoch)
        gen = torch.Generator().manual_seed(cfg.seed * 100_003 + state.epoch)
        loader = DataLoader(dataset, cfg.batch_size, shuffle=True, generator=gen, collate_fn=collate, drop_last=False)
        row = _run_epoch(cfg, model, ema, opt, loader, device, state.epoch)
        state.epoch += 1
        state.elapsed_s = time.perf_counter() - start
        row["elapsed_s"] = round(state.elapsed_s, 1)
        state.history.append(row)
        log.info("epoch %d done: %s", state.epoch, row)
        _save(last, model, ema, opt, state, cfg)
        if cfg.max_minutes is not None and state.elapsed_s > cfg.max_minutes * 60 and state.epoch < cfg.epochs:
            log.info("time budget of %.1f min reached after epoch %d: stopping (resume to go on)", cfg.max_minutes, state.epoch)
            break
    return finish(cfg, ema.module if ema else model, state, len(dataset), str(device))


def finish(cfg: TrainConfig, model: YOLOX, state: _State, n_images: int, device: str) -> dict:
    meta = {"training": json.dumps({"images": n_images, "epochs_done": state.epoch, "epochs": cfg.epochs,
                                    "img_size": cfg.img_size, "crop": cfg.crop, "train_minutes": round(state.elapsed_s / 60, 1),
                                    "device": device, "machine": platform.processor() or platform.machine(),
                                    "data": ",".join(map(str, cfg.data_folders))})}  # fmt: skip
    onnx_path = export_onnx(model, cfg.out_dir / "model.onnx", (cfg.img_size, cfg.img_size), meta)
    summary = {"onnx": str(onnx_path), "epochs_done": state.epoch, "images": n_images,
               "train_minutes": round(state.elapsed_s / 60, 2), "history": state.history, "device": device}  # fmt: skip
    if cfg.val_data is not None:
        from msight_edge_perception.detection.evaluate import evaluate_model

        summary["val"] = evaluate_model(onnx_path, cfg.val_data, num_threads=cfg.threads or 2)
        log.info("validation: %s", summary["val"])
    (cfg.out_dir / "summary.json").write_text(json.dumps(summary, indent=2))
    return summary
