"""SimOTA on hand-made cases: centre prior, dynamic k, one box per anchor."""

from __future__ import annotations

import pytest

torch = pytest.importorskip("torch", reason="torch is the train extra: pip install torch==2.13.0")

from msight_train.detector.simota import box_iou_cxcywh, center_prior, dynamic_k_matching, simota_assign  # noqa: E402


def grid_4x4(stride: float = 8.0) -> tuple[torch.Tensor, torch.Tensor]:
    ys, xs = torch.meshgrid(torch.arange(4.0), torch.arange(4.0), indexing="ij")
    xy = (torch.stack([xs, ys], -1).reshape(-1, 2) + 0.5) * stride  # cell centres 4, 12, 20, 28
    return xy, torch.full((16,), stride)


def assign(gt: list[list[float]], classes: list[int], preds: torch.Tensor, cls_logit: float = 2.0):  # noqa: ANN201
    xy, st = grid_4x4()
    a = preds.shape[0]
    cls = torch.full((a, 3), -4.0)
    cls[:, 0] = cls_logit
    return simota_assign(torch.tensor(gt), torch.tensor(classes), preds, cls, torch.zeros(a), xy, st, 3)


def test_iou() -> None:
    iou = box_iou_cxcywh(torch.tensor([[5.0, 5, 10, 10]]), torch.tensor([[5.0, 5, 10, 10], [10, 5, 10, 10], [50, 50, 2, 2]]))
    torch.testing.assert_close(iou, torch.tensor([[1.0, 1 / 3, 0.0]]))


def test_center_prior_is_1_5_strides() -> None:
    xy, st = grid_4x4()
    inside = center_prior(torch.tensor([[16.0, 16, 16, 16]]), xy, st)[0].reshape(4, 4)
    assert inside.nonzero().tolist() == [[1, 1], [1, 2], [2, 1], [2, 2]]  # |12 - 16| < 12 but |28 - 16| = 12 is not


def test_perfect_predictions_take_all_candidates() -> None:
    preds = torch.tensor([[16.0, 16, 16, 16]]).repeat(16, 1)
    a = assign([[16.0, 16, 16, 16]], [0], preds)
    assert sorted(a.fg_mask.nonzero().flatten().tolist()) == [5, 6, 9, 10]  # k = sum of IoUs = 4
    assert a.matched_gt.tolist() == [0, 0, 0, 0] and a.matched_classes.tolist() == [0, 0, 0, 0]
    torch.testing.assert_close(a.matched_ious, torch.ones(4))


def test_dynamic_k_is_one_for_poor_predictions() -> None:
    preds = torch.tensor([[16.0, 16, 16, 16]]).repeat(16, 1)
    preds[:, 2:] = 6.0  # IoU 36/256 each: sum of 4 is 0.56 -> k = 1
    preds[10, 2:] = 8.0  # a little better: the one chosen
    a = assign([[16.0, 16, 16, 16]], [0], preds)
    assert a.fg_mask.nonzero().flatten().tolist() == [10]


def test_an_anchor_claimed_twice_goes_to_the_cheaper_box() -> None:
    cost = torch.tensor([[1.0, 5.0, 9.0], [2.0, 1.0, 9.0]])
    ious = torch.tensor([[0.9, 0.9, 0.0], [0.9, 0.9, 0.0]])  # k = 1 (0.9 + 0.9 + 0 -> 1) each -> no conflict
    m = dynamic_k_matching(cost, ious)
    assert m.int().tolist() == [[1, 0, 0], [0, 1, 0]]
    ious2 = torch.tensor([[0.9, 0.9, 0.4], [0.9, 0.9, 0.4]])  # k = 2 each: anchors 0 and 1 both claimed twice
    m2 = dynamic_k_matching(cost, ious2)
    assert m2.int().tolist() == [[1, 0, 0], [0, 1, 0]] and int(m2.sum(0).max()) == 1


def test_far_anchors_never_assigned_and_no_boxes_means_background() -> None:
    preds = torch.tensor([[16.0, 16, 16, 16]]).repeat(16, 1)
    a = assign([[4.0, 4, 8, 8]], [1], preds)
    assert a.num_fg >= 1 and set(a.fg_mask.nonzero().flatten().tolist()) <= {0, 1, 4, 5}
    assert a.matched_classes.tolist() == [1] * a.num_fg
    empty = assign(torch.zeros(0, 4).tolist(), [], preds)
    assert empty.num_fg == 0 and len(empty.matched_gt) == 0
