"""SimOTA label assignment (YOLOX): which anchors learn which ground-truth box.

Per image: anchors whose centre lies within 1.5 strides of a box's centre are candidates; the
cost of pairing a box with an anchor is its class BCE + 3 x (-log IoU); each box takes its k
cheapest anchors where k = sum of its 10 best IoUs (at least 1); an anchor claimed by several
boxes keeps only the cheapest. Boxes are ``cxcywh`` in input pixels.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F

CENTER_RADIUS = 1.5
IOU_COST_WEIGHT = 3.0
OUTSIDE_COST = 1e6
TOPK_CANDIDATES = 10


def box_iou_cxcywh(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """(n, 4) x (m, 4) cxcywh -> (n, m) IoU."""
    a_tl, a_br = a[:, None, :2] - a[:, None, 2:] / 2, a[:, None, :2] + a[:, None, 2:] / 2
    b_tl, b_br = b[None, :, :2] - b[None, :, 2:] / 2, b[None, :, :2] + b[None, :, 2:] / 2
    wh = (torch.min(a_br, b_br) - torch.max(a_tl, b_tl)).clamp(min=0)
    inter = wh[..., 0] * wh[..., 1]
    union = a[:, None, 2] * a[:, None, 3] + b[None, :, 2] * b[None, :, 3] - inter
    return inter / union.clamp(min=1e-12)


def center_prior(gt_cxcywh: torch.Tensor, anchor_xy: torch.Tensor, anchor_stride: torch.Tensor) -> torch.Tensor:
    """(G, A) bool: anchor cell centre within ``CENTER_RADIUS`` strides of the box centre.

    ``anchor_xy`` are the pixel centres of the anchor cells, ``(grid + 0.5) * stride``.
    """
    r = CENTER_RADIUS * anchor_stride[None, :]
    dx = (anchor_xy[None, :, 0] - gt_cxcywh[:, None, 0]).abs()
    dy = (anchor_xy[None, :, 1] - gt_cxcywh[:, None, 1]).abs()
    return (dx < r) & (dy < r)


@dataclass
class Assignment:
    """Result for one image: ``fg_mask (A,)``, and for the foreground anchors in order, the matched box
    index, its class and the IoU of the prediction with it (the soft class target)."""

    fg_mask: torch.Tensor
    matched_gt: torch.Tensor
    matched_classes: torch.Tensor
    matched_ious: torch.Tensor

    @property
    def num_fg(self) -> int:
        return int(self.fg_mask.sum())


def dynamic_k_matching(cost: torch.Tensor, ious: torch.Tensor) -> torch.Tensor:
    """(G, A') cost and IoU -> (G, A') 0/1 matching; every anchor keeps at most one box."""
    matching = torch.zeros_like(cost, dtype=torch.bool)
    k_cand = min(TOPK_CANDIDATES, ious.shape[1])
    topk_ious, _ = torch.topk(ious, k_cand, dim=1)
    dynamic_ks = topk_ious.sum(1).int().clamp(min=1).tolist()
    for g, k in enumerate(dynamic_ks):
        _, idx = torch.topk(cost[g], k=min(k, cost.shape[1]), largest=False)
        matching[g, idx] = True
    multiple = matching.sum(0) > 1
    if multiple.any():
        best = cost[:, multiple].argmin(0)
        matching[:, multiple] = False
        matching[best, multiple.nonzero(as_tuple=True)[0]] = True
    return matching


@torch.no_grad()
def simota_assign(gt_cxcywh: torch.Tensor, gt_classes: torch.Tensor, pred_cxcywh: torch.Tensor,
                  cls_logits: torch.Tensor, obj_logits: torch.Tensor, anchor_xy: torch.Tensor,
                  anchor_stride: torch.Tensor, num_classes: int) -> Assignment:  # fmt: skip
    """Assign one image's G boxes among its A anchors (see module docstring)."""
    a = pred_cxcywh.shape[0]
    device = pred_cxcywh.device
    if gt_cxcywh.shape[0] == 0:
        empty = torch.zeros(0, dtype=torch.long, device=device)
        return Assignment(torch.zeros(a, dtype=torch.bool, device=device), empty, empty, torch.zeros(0, device=device))
    in_center = center_prior(gt_cxcywh, anchor_xy, anchor_stride)
    fg_cand = in_center.any(0)
    if not fg_cand.any():  # a box smaller and off every cell centre: fall back to the nearest anchors
        fg_cand = torch.ones(a, dtype=torch.bool, device=device)
    geometry = in_center[:, fg_cand]
    ious = box_iou_cxcywh(gt_cxcywh, pred_cxcywh[fg_cand].float())
    probs = (cls_logits[fg_cand].float().sigmoid() * obj_logits.reshape(-1, 1)[fg_cand].float().sigmoid()).sqrt()
    onehot = F.one_hot(gt_classes.long(), num_classes).float()
    cls_cost = F.binary_cross_entropy(probs[None].expand(len(gt_classes), -1, -1),
                                      onehot[:, None].expand(-1, probs.shape[0], -1), reduction="none").sum(-1)  # fmt: skip
    cost = cls_cost + IOU_COST_WEIGHT * -torch.log(ious + 1e-8) + OUTSIDE_COST * (~geometry).float()
    matching = dynamic_k_matching(cost, ious)
    fg_sub = matching.any(0)
    fg_mask = fg_cand.clone()
    fg_mask[fg_cand] = fg_sub
    matched_gt = matching[:, fg_sub].float().argmax(0)
    matched_ious = (matching.float() * ious).sum(0)[fg_sub]
    return Assignment(fg_mask, matched_gt, gt_classes[matched_gt].long(), matched_ious)
