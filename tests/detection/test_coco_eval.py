"""The COCO AP evaluator: hand-made cases with known answers, then agreement with pycocotools."""

from __future__ import annotations

import contextlib
import io

import numpy as np
import pytest

from msight_edge_perception.detection.coco_eval import GroundTruth, Prediction, evaluate

NAMES = ["a", "b", "c"]


def gt(*boxes: tuple[list[float], int], crowd: list[bool] | None = None) -> GroundTruth:
    return GroundTruth(np.array([b for b, _ in boxes], float).reshape(-1, 4), [c for _, c in boxes], crowd or [])


def dt(*rows: tuple[list[float], int, float]) -> Prediction:
    return Prediction(np.array([b for b, _, _ in rows], float).reshape(-1, 4), [c for _, c, _ in rows],
                      [s for _, _, s in rows])  # fmt: skip


@pytest.mark.parametrize(
    ("gts", "dts", "ap50", "ap50_95"),
    [
        # exact hit
        ([gt(([0, 0, 10, 10], 0))], [dt(([0, 0, 10, 10], 0, 0.9))], 1.0, 1.0),
        # IoU 0.62: matched at 0.50, 0.55, 0.60 only
        ([gt(([0, 0, 10, 10], 0))], [dt(([0, 0, 10, 6.2], 0, 0.9))], 1.0, 0.3),
        # a false positive ranked first: precision 2/3 at every recall point
        ([gt(([0, 0, 10, 10], 0), ([20, 0, 30, 10], 0))],
         [dt(([50, 50, 60, 60], 0, 0.9), ([0, 0, 10, 10], 0, 0.8), ([20, 0, 30, 10], 0, 0.7))], 2 / 3, 2 / 3),
        # a false positive ranked second: 51 recall points at 1.0, 50 at 2/3
        ([gt(([0, 0, 10, 10], 0), ([20, 0, 30, 10], 0))],
         [dt(([0, 0, 10, 10], 0, 0.9), ([50, 50, 60, 60], 0, 0.8), ([20, 0, 30, 10], 0, 0.7))],
         (51 + 50 * 2 / 3) / 101, (51 + 50 * 2 / 3) / 101),
        # nothing detected
        ([gt(([0, 0, 10, 10], 0))], [dt()], 0.0, 0.0),
        # a wrong class is no hit
        ([gt(([0, 0, 10, 10], 0))], [dt(([0, 0, 10, 10], 1, 0.9))], 0.0, 0.0),
        # a detection on a crowd region is ignored, not a false positive
        ([gt(([0, 0, 10, 10], 0), ([40, 40, 80, 80], 0), crowd=[False, True])],
         [dt(([50, 50, 60, 60], 0, 0.95), ([0, 0, 10, 10], 0, 0.9))], 1.0, 1.0),
        # two images, one hit each
        ([gt(([0, 0, 10, 10], 0)), gt(([5, 5, 25, 25], 0))],
         [dt(([0, 0, 10, 10], 0, 0.5)), dt(([5, 5, 25, 25], 0, 0.6))], 1.0, 1.0),
    ],
)
def test_known_values(gts, dts, ap50, ap50_95) -> None:  # noqa: ANN001
    m = evaluate(gts, dts, NAMES)
    assert m["ap50"]["a"] == pytest.approx(ap50, abs=1e-6)
    assert m["ap50_95"]["a"] == pytest.approx(ap50_95, abs=1e-6)
    assert m["ap50"]["b"] is None and m["ap50"]["c"] is None  # no ground truth: undefined, not 0
    assert m["mean_ap50"] == pytest.approx(ap50, abs=1e-6)


def test_mismatched_lengths_raise() -> None:
    with pytest.raises(ValueError, match="ground-truth images"):
        evaluate([gt()], [], NAMES)


def random_case(seed: int) -> tuple[list[GroundTruth], list[Prediction]]:
    rng = np.random.default_rng(seed)
    gts, dts = [], []
    for _ in range(15):
        n = int(rng.integers(0, 7))
        xy = rng.uniform(0, 200, (n, 2))
        wh = rng.uniform(4, 60, (n, 2))
        boxes = np.concatenate([xy, xy + wh], 1)
        cls = rng.integers(0, 3, n)
        crowd = rng.random(n) < 0.1
        gts.append(GroundTruth(boxes, cls, crowd))
        keep = rng.random(n) < 0.8
        jit = boxes[keep] + rng.normal(0, 3, (int(keep.sum()), 4))
        jit[:, 2:] = np.maximum(jit[:, 2:], jit[:, :2] + 1)
        m = int(rng.integers(0, 4))
        fxy = rng.uniform(0, 200, (m, 2))
        fp = np.concatenate([fxy, fxy + rng.uniform(4, 40, (m, 2))], 1)
        dcls = np.concatenate([np.where(rng.random(int(keep.sum())) < 0.9, cls[keep], rng.integers(0, 3, int(keep.sum()))),
                               rng.integers(0, 3, m)])  # fmt: skip
        dts.append(Prediction(np.concatenate([jit, fp]), dcls, rng.random(len(dcls))))
    return gts, dts


def pycocotools_ap(gts: list[GroundTruth], dts: list[Prediction]) -> tuple[np.ndarray, np.ndarray]:
    from pycocotools.coco import COCO
    from pycocotools.cocoeval import COCOeval

    images, anns, res = [], [], []
    for i, (g, d) in enumerate(zip(gts, dts, strict=True)):
        images.append({"id": i + 1, "width": 300, "height": 300})
        for b, c, cr in zip(g.xyxy, g.class_id, g.iscrowd, strict=True):
            w, h = b[2] - b[0], b[3] - b[1]
            anns.append({"id": len(anns) + 1, "image_id": i + 1, "category_id": int(c) + 1, "iscrowd": int(cr),
                         "bbox": [b[0], b[1], w, h], "area": w * h})  # fmt: skip
        for b, c, s in zip(d.xyxy, d.class_id, d.score, strict=True):
            res.append({"image_id": i + 1, "category_id": int(c) + 1, "score": float(s),
                        "bbox": [b[0], b[1], b[2] - b[0], b[3] - b[1]]})  # fmt: skip
    with contextlib.redirect_stdout(io.StringIO()):
        coco = COCO()
        coco.dataset = {"images": images, "annotations": anns, "categories": [{"id": k + 1, "name": n} for k, n in enumerate(NAMES)]}
        coco.createIndex()
        ev = COCOeval(coco, coco.loadRes(res), "bbox")
        ev.evaluate()
        ev.accumulate()
    p = ev.eval["precision"][:, :, :, 0, 2]  # T, R, K at area "all", 100 detections
    ap50 = np.array([p[0, :, k][p[0, :, k] > -1].mean() if (p[0, :, k] > -1).any() else np.nan for k in range(3)])
    ap = np.array([p[:, :, k][p[:, :, k] > -1].mean() if (p[:, :, k] > -1).any() else np.nan for k in range(3)])
    return ap50, ap


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_agrees_with_pycocotools(seed: int) -> None:
    pytest.importorskip("pycocotools", reason="pycocotools is the reference for this cross-check (pip install pycocotools)")
    gts, dts = random_case(seed)
    ours = evaluate(gts, dts, NAMES)
    ref50, ref = pycocotools_ap(gts, dts)
    for k, name in enumerate(NAMES):
        assert ours["ap50"][name] == pytest.approx(ref50[k], abs=1e-6)
        assert ours["ap50_95"][name] == pytest.approx(ref[k], abs=1e-6)


def test_recall_breakdown_by_row_and_size() -> None:
    """Hand-made: one image 100 px tall, a found box at the top rim, a missed one in the middle."""
    from msight_edge_perception.detection.coco_eval import recall_breakdown

    gt = GroundTruth([[10, 0, 50, 4], [10, 40, 70, 70], [80, 90, 90, 99]], [0, 0, 1])
    pr = Prediction([[10, 0, 50, 5], [12, 42, 70, 70], [80, 90, 90, 99]], [0, 0, 1], [0.9, 0.2, 0.5])
    out = recall_breakdown([gt], [pr], [100], ["car", "truck"], confidence=0.3)
    car = out["car"]
    assert out["boxes"] == 3 and car["boxes"] == 2 and car["recall"] == 0.5
    assert car["by_centre_row"]["0-0.0625"] == {"boxes": 1, "recall": 1.0}  # the rim box, found
    assert car["by_centre_row"]["0.25-0.75"] == {"boxes": 1, "recall": 0.0}  # scored 0.2: below the point
    assert car["by_area_px2"]["0-500"]["boxes"] == 1 and car["by_area_px2"]["1500-inf"]["recall"] == 0.0
    assert out["truck"]["by_centre_row"]["0.9375-1"] == {"boxes": 1, "recall": 1.0}  # the bottom band is closed
    wrong_class = recall_breakdown([gt], [Prediction(pr.xyxy, [1, 1, 0], pr.score)], [100], ["car", "truck"], confidence=0.3)
    assert wrong_class["car"]["recall"] == 0.0 and wrong_class["truck"]["recall"] == 0.0
