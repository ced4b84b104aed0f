"""YOLOX training loss: 5 x IoU loss + objectness BCE + class BCE (+ L1 on raw offsets late in training).

Targets come from SimOTA per image. All terms are summed over anchors and divided by the number
of foreground anchors in the batch, as YOLOX does.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F

from msight_train.detector.model import STRIDES
from msight_train.detector.simota import box_iou_cxcywh, simota_assign

IOU_WEIGHT = 5.0


@dataclass
class LossParts:
    total: torch.Tensor
    iou: float
    obj: float
    cls: float
    l1: float
    num_fg: float

    def as_dict(self) -> dict[str, float]:
        return {"loss": float(self.total.detach()), "iou": self.iou, "obj": self.obj, "cls": self.cls,
                "l1": self.l1, "num_fg": self.num_fg}  # fmt: skip


def anchors_for(levels: list[torch.Tensor], strides: tuple[int, ...] = STRIDES) -> tuple[torch.Tensor, torch.Tensor]:
    """(A, 2) grid cells (x, y) and (A,) strides matching the flattened order of the levels."""
    grids, ss = [], []
    for lv, s in zip(levels, strides, strict=True):
        h, w = lv.shape[-2:]
        yv, xv = torch.meshgrid(torch.arange(h, device=lv.device), torch.arange(w, device=lv.device), indexing="ij")
        grids.append(torch.stack([xv, yv], -1).reshape(-1, 2).float())
        ss.append(torch.full((h * w,), float(s), device=lv.device))
    return torch.cat(grids), torch.cat(ss)


def decode_levels(levels: list[torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """Raw levels -> (raw (B, A, 5 + C), boxes cxcywh (B, A, 4) in pixels, grid, stride)."""
    raw = torch.cat([lv.flatten(start_dim=2) for lv in levels], dim=2).permute(0, 2, 1)
    grid, stride = anchors_for(levels)
    xy = (raw[..., :2] + grid) * stride[:, None]
    wh = torch.exp(raw[..., 2:4].clamp(max=20.0)) * stride[:, None]
    return raw, torch.cat([xy, wh], -1), grid, stride


def iou_loss(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """1 - IoU^2 per pair (YOLOX's "iou" loss), cxcywh."""
    iou = torch.diagonal(box_iou_cxcywh(pred, target)) if len(pred) else pred.new_zeros(0)
    return 1 - iou**2


def yolox_loss(levels: list[torch.Tensor], targets: list[torch.Tensor], num_classes: int, use_l1: bool = False) -> LossParts:
    """``targets[i]``: (n_i, 5) rows ``class, cx, cy, w, h`` in input pixels for image i."""
    raw, boxes, grid, stride = decode_levels(levels)
    anchor_xy = (grid + 0.5) * stride[:, None]
    obj_t = torch.zeros(raw.shape[:2], device=raw.device)
    fg_masks, cls_t, reg_t, l1_t = [], [], [], []
    for i, t in enumerate(targets):
        t = t.to(raw.device)
        a = simota_assign(t[:, 1:5], t[:, 0], boxes[i].detach(), raw[i, :, 5:].detach(), raw[i, :, 4].detach(),
                          anchor_xy, stride, num_classes)  # fmt: skip
        fg_masks.append(a.fg_mask)
        obj_t[i] = a.fg_mask.float()
        if a.num_fg:
            cls_t.append(F.one_hot(a.matched_classes, num_classes).float() * a.matched_ious[:, None])
            gt = t[a.matched_gt, 1:5]
            reg_t.append(gt)
            s = stride[a.fg_mask][:, None]
            l1_t.append(torch.cat([gt[:, :2] / s - grid[a.fg_mask], torch.log(gt[:, 2:] / s + 1e-8)], 1))
    fg = torch.stack(fg_masks)
    num_fg = max(float(fg.sum()), 1.0)
    loss_obj = F.binary_cross_entropy_with_logits(raw[..., 4], obj_t, reduction="sum") / num_fg
    if cls_t:
        loss_iou = iou_loss(boxes[fg], torch.cat(reg_t)).sum() / num_fg
        loss_cls = F.binary_cross_entropy_with_logits(raw[..., 5:][fg], torch.cat(cls_t), reduction="sum") / num_fg
        loss_l1 = F.l1_loss(raw[..., :4][fg], torch.cat(l1_t), reduction="sum") / num_fg if use_l1 else raw.new_zeros(())
    else:
        loss_iou = loss_cls = loss_l1 = raw.new_zeros(())
    total = IOU_WEIGHT * loss_iou + loss_obj + loss_cls + loss_l1
    return LossParts(total, float(loss_iou.detach()), float(loss_obj.detach()), float(loss_cls.detach()),
                     float(loss_l1.detach()), float(fg.sum()))
