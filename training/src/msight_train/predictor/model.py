"""The paper's transformer trajectory predictor (torch; training only, never imported at run time).

Layout (paper, "Future Trajectory Prediction"): each object's last ``n_past`` = 6 positions
0.4 s apart, normalised in the site frame, go through a positional mapping with ``n_freq`` = L
frequencies, a linear layer to ``d_model`` = 256, ``n_layers`` = 4 post-norm transformer encoder
layers whose 8-head self-attention runs *across the objects of one scene* (one token per object,
so a vehicle can attend to the one it yields to), each with an MLP (FC-GELU-FC) and Add+Norm, then
two linear heads: the mean and the variance of ``n_future`` = 5 future positions.

Decisions beyond the paper (written down in docs/tracking.md):

* The graph takes raw site-ENU metres and returns metres / square metres: normalisation lives
  inside the model so the ONNX file is the whole contract and the runtime needs no constants.
* Features per object: the absolute positions divided by ``site_scale_m`` (the map: where the
  lanes are) and the displacements of the past positions from the last one divided by
  ``motion_scale_m`` (the motion); both go through the mapping.
* The mean head predicts a residual on a constant-velocity prior (least-squares velocity of the
  last ``prior_fit_points`` positions): the network learns curvature and speed changes instead of re-learning kinematics.
* Attention is written with plain matmuls (not ``nn.MultiheadAttention``) so the legacy ONNX
  exporter keeps the number of objects dynamic.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import torch
from torch import Tensor, nn


@dataclass(frozen=True)
class PredictorConfig:
    """Hyper-parameters. Defaults are the paper's where the paper gives one."""

    n_past: int = 6
    n_future: int = 5
    dt_s: float = 0.4
    n_freq: int = 6  # L: more frequencies resolve finer map detail but fit noise sooner
    d_model: int = 256
    n_layers: int = 4
    n_heads: int = 8
    d_ff: int = 512  # MLP width: wider fits better but costs run time linearly
    dropout: float = 0.0
    site_scale_m: float = 60.0  # positions / this ~ [-1, 1] over the evaluation area
    motion_scale_m: float = 12.0  # largest expected 2 s displacement / this ~ 1..3
    residual_scale_m: float = 2.0  # mean-head output unit: residual on the CV prior
    prior_fit_points: int = 3  # CV prior's velocity: LS over the last this many positions
    var_floor_m2: float = 1e-3

    def to_dict(self) -> dict[str, float | int]:
        return asdict(self)


def positional_mapping(x: Tensor, n_freq: int) -> Tensor:
    """(..., F) -> (..., F * (2L + 1)): (x, sin 2^0 pi x, cos 2^0 pi x, ..., sin 2^(L-1) pi x, cos ...)."""
    freqs = (2.0 ** torch.arange(n_freq, dtype=x.dtype, device=x.device)) * math.pi
    angles = x.unsqueeze(-1) * freqs  # (..., F, L)
    mapped = torch.cat([torch.sin(angles), torch.cos(angles)], dim=-1)  # (..., F, 2L)
    return torch.cat([x, mapped.flatten(-2)], dim=-1)


def least_squares_velocity(past_m: Tensor, dt_s: float) -> Tensor:
    """Velocity (m/s) of a straight-line fit through the positions: (B, N, T, 2) -> (B, N, 2)."""
    n_past = past_m.shape[-2]
    t = torch.arange(n_past, dtype=past_m.dtype, device=past_m.device) * dt_s
    t = t - t.mean()
    w = (t / (t * t).sum()).view(1, 1, n_past, 1)
    return (past_m * w).sum(dim=-2)


class SceneSelfAttention(nn.Module):
    """Multi-head self-attention across the objects of a scene, padding keys masked out."""

    def __init__(self, d_model: int, n_heads: int) -> None:
        super().__init__()
        if d_model % n_heads:
            raise ValueError(f"d_model {d_model} is not divisible by n_heads {n_heads}")
        self.n_heads = n_heads
        self.d_head = d_model // n_heads
        self.qkv = nn.Linear(d_model, 3 * d_model)
        self.out = nn.Linear(d_model, d_model)

    def forward(self, x: Tensor, key_bias: Tensor) -> Tensor:
        """x (B, N, D); key_bias (B, 1, 1, N): 0 for real objects, a large negative for padding."""
        b, n = x.shape[0], x.shape[1]
        qkv = self.qkv(x).reshape(b, n, 3, self.n_heads, self.d_head).permute(2, 0, 3, 1, 4)
        q, k, v = qkv[0], qkv[1], qkv[2]  # (B, H, N, Dh)
        scores = torch.matmul(q, k.transpose(-1, -2)) * (1.0 / math.sqrt(self.d_head)) + key_bias
        attn = torch.softmax(scores, dim=-1)
        y = torch.matmul(attn, v).transpose(1, 2).reshape(b, n, self.n_heads * self.d_head)
        return self.out(y)


class EncoderLayer(nn.Module):
    """Post-norm encoder layer: Add+Norm(self-attention), Add+Norm(MLP = FC-GELU-FC)."""

    def __init__(self, cfg: PredictorConfig) -> None:
        super().__init__()
        self.attn = SceneSelfAttention(cfg.d_model, cfg.n_heads)
        self.norm1 = nn.LayerNorm(cfg.d_model)
        self.mlp = nn.Sequential(nn.Linear(cfg.d_model, cfg.d_ff), nn.GELU(), nn.Linear(cfg.d_ff, cfg.d_model))
        self.norm2 = nn.LayerNorm(cfg.d_model)
        self.drop = nn.Dropout(cfg.dropout)

    def forward(self, x: Tensor, key_bias: Tensor) -> Tensor:
        x = self.norm1(x + self.drop(self.attn(x, key_bias)))
        return self.norm2(x + self.drop(self.mlp(x)))


class TrajectoryPredictor(nn.Module):
    """past_enu_m (B, N, n_past, 2), pad_mask (B, N) True = padding -> mean (B, N, K, 2) m, var m^2."""

    def __init__(self, cfg: PredictorConfig | None = None) -> None:
        super().__init__()
        self.cfg = cfg = cfg or PredictorConfig()
        n_features = (2 * cfg.n_past + 2 * (cfg.n_past - 1)) * (2 * cfg.n_freq + 1)
        self.embed = nn.Linear(n_features, cfg.d_model)
        self.layers = nn.ModuleList(EncoderLayer(cfg) for _ in range(cfg.n_layers))
        self.mean_head = nn.Linear(cfg.d_model, 2 * cfg.n_future)
        self.var_head = nn.Linear(cfg.d_model, 2 * cfg.n_future)
        steps = torch.arange(1, cfg.n_future + 1, dtype=torch.float32) * cfg.dt_s
        self.register_buffer("future_t_s", steps.view(1, 1, cfg.n_future, 1), persistent=False)
        nn.init.zeros_(self.mean_head.weight)
        nn.init.zeros_(self.mean_head.bias)

    def features(self, past_enu_m: Tensor) -> Tensor:
        cfg = self.cfg
        last = past_enu_m[:, :, -1:, :]
        absolute = (past_enu_m / cfg.site_scale_m).flatten(-2)
        motion = ((past_enu_m[:, :, :-1, :] - last) / cfg.motion_scale_m).flatten(-2)
        return positional_mapping(torch.cat([absolute, motion], dim=-1), cfg.n_freq)

    def forward(self, past_enu_m: Tensor, pad_mask: Tensor) -> tuple[Tensor, Tensor]:
        cfg = self.cfg
        b, n = past_enu_m.shape[0], past_enu_m.shape[1]
        key_bias = pad_mask.to(past_enu_m.dtype).reshape(b, 1, 1, n) * -1e9
        h = self.embed(self.features(past_enu_m))
        for layer in self.layers:
            h = layer(h, key_bias)
        last = past_enu_m[:, :, -1:, :]
        velocity = least_squares_velocity(past_enu_m[:, :, -cfg.prior_fit_points :, :], cfg.dt_s).unsqueeze(-2)
        prior = last + velocity * self.future_t_s
        residual = self.mean_head(h).reshape(b, n, cfg.n_future, 2) * cfg.residual_scale_m
        var = nn.functional.softplus(self.var_head(h)).reshape(b, n, cfg.n_future, 2) + cfg.var_floor_m2
        return prior + residual, var


def paper_loss(
    mean_m: Tensor, var_m2: Tensor, target_m: Tensor, valid: Tensor, scale_m: float = 1.0
) -> tuple[Tensor, Tensor, Tensor]:
    """The paper's loss: l(mu) + ((x - mu_x)^2 - s_x^2)^2 + ((y - mu_y)^2 - s_y^2)^2, per valid step.

    ``valid`` (B, N, K) marks future steps that exist (objects leave the scene). Errors are taken in
    units of ``scale_m`` so the fourth-power variance term stays well conditioned; the variance
    terms see the squared error detached, so the variance head learns the error without pulling
    the mean. Returns (total, mean term, variance term), each averaged over valid steps.
    """
    err = (target_m - mean_m) / scale_m
    sq = err * err
    var = var_m2 / (scale_m * scale_m)
    weight = valid.to(mean_m.dtype)
    count = weight.sum().clamp_min(1.0)
    l_mu = (sq.sum(-1) * weight).sum() / count
    l_var = (((sq.detach() - var) ** 2).sum(-1) * weight).sum() / count
    return l_mu + l_var, l_mu, l_var
