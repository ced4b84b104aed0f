"""The YOLOX loss: finite on empty images, and it goes down when overfitting a tiny batch."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch", reason="torch is the train extra: pip install torch==2.13.0")

from msight_train.detector.losses import iou_loss, yolox_loss  # noqa: E402
from msight_train.detector.model import YOLOX  # noqa: E402


def tiny_batch() -> tuple[torch.Tensor, list[torch.Tensor]]:
    img = np.full((2, 3, 96, 96), 114, np.float32)
    img[0, :, 20:44, 30:50] = [[[250]], [[40]], [[40]]]
    img[1, :, 50:90, 10:30] = [[[40]], [[250]], [[40]]]
    img[1, :, 10:20, 60:72] = [[[40]], [[40]], [[250]]]
    targets = [torch.tensor([[0.0, 40, 32, 20, 24]]), torch.tensor([[1.0, 20, 70, 20, 40], [2.0, 66, 15, 12, 10]])]
    return torch.from_numpy(img), targets


def test_iou_loss_values() -> None:
    torch.testing.assert_close(iou_loss(torch.tensor([[5.0, 5, 10, 10], [0, 0, 2, 2]]), torch.tensor([[5.0, 5, 10, 10], [1, 0, 2, 2]])),
                               torch.tensor([0.0, 1 - (1 / 3) ** 2]))  # fmt: skip


def test_empty_targets_give_objectness_only() -> None:
    torch.manual_seed(0)
    model = YOLOX()
    parts = yolox_loss(model(torch.full((2, 3, 64, 64), 114.0)), [torch.zeros(0, 5), torch.zeros(0, 5)], 3, use_l1=True)
    assert torch.isfinite(parts.total) and parts.num_fg == 0 and parts.iou == 0 and parts.cls == 0 and parts.obj > 0


def test_overfits_a_tiny_batch() -> None:
    torch.manual_seed(0)
    model = YOLOX()
    opt = torch.optim.Adam(model.parameters(), lr=5e-3)
    images, targets = tiny_batch()
    losses = []
    for step in range(60):
        parts = yolox_loss(model(images), targets, 3, use_l1=step >= 50)
        opt.zero_grad()
        parts.total.backward()
        opt.step()
        losses.append(parts.as_dict())
    assert losses[0]["num_fg"] > 0
    first = np.mean([r["loss"] - r["l1"] for r in losses[:3]])
    last = np.mean([r["loss"] - r["l1"] for r in losses[40:50]])  # BatchNorm on a batch of 2 is noisy: average
    assert last < 0.7 * first, (first, last)
    assert losses[-1]["l1"] > 0 and losses[0]["l1"] == 0
