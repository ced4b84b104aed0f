"""YOLOX-nano in torch: size pinned to the paper's model, output shapes, layout the runtime decodes."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch", reason="torch is the train extra: pip install torch==2.13.0")

from msight_edge_perception.detection.decode import anchor_grid, num_anchors  # noqa: E402
from msight_train.detector.losses import decode_levels  # noqa: E402
from msight_train.detector.model import YOLOX, ModelConfig, count_parameters, flatten_for_inference  # noqa: E402


def test_parameter_count_is_the_papers_nano() -> None:
    n = count_parameters(YOLOX())
    assert n == 897_144  # three classes; pinned so an accidental layer change shows up
    assert abs(n - 0.9e6) < 0.01e6
    assert abs(count_parameters(YOLOX(ModelConfig(num_classes=80))) - 0.91e6) < 0.005e6  # the official nano's 0.91 M


def test_flops_at_640() -> None:
    from torch.utils.flop_counter import FlopCounterMode

    with torch.no_grad(), FlopCounterMode(display=False) as counter:
        levels = YOLOX().eval()(torch.zeros(1, 3, 640, 640))
    assert 2.2e9 < counter.get_total_flops() < 2.6e9  # paper: 2.56 G with the 80-class head
    assert [tuple(lv.shape) for lv in levels] == [(1, 8, 80, 80), (1, 8, 40, 40), (1, 8, 20, 20)]


@pytest.mark.parametrize(("hw", "batch"), [((96, 160), 2), ((64, 64), 1)])
def test_output_shapes(hw: tuple[int, int], batch: int) -> None:
    model = YOLOX().eval()
    with torch.no_grad():
        levels = model(torch.zeros(batch, 3, *hw))
    assert [tuple(lv.shape) for lv in levels] == [(batch, 8, hw[0] // s, hw[1] // s) for s in (8, 16, 32)]
    flat = flatten_for_inference(levels)
    assert tuple(flat.shape) == (batch, num_anchors(hw), 8)
    assert float(flat[..., 4:].min()) >= 0 and float(flat[..., 4:].max()) <= 1


def test_initial_scores_start_at_the_prior() -> None:
    with torch.no_grad():
        flat = flatten_for_inference(YOLOX().eval()(torch.full((1, 3, 64, 64), 114.0)))
    assert float(flat[..., 4].mean()) == pytest.approx(0.01, abs=0.01)


def test_torch_decode_matches_the_runtime_grid() -> None:
    torch.manual_seed(0)
    with torch.no_grad():
        levels = YOLOX().eval()(torch.rand(1, 3, 64, 96) * 255)
        raw, boxes, grid, stride = decode_levels(levels)
    np_grid, np_stride = anchor_grid((64, 96))
    np.testing.assert_array_equal(grid.numpy(), np_grid)
    np.testing.assert_array_equal(stride.numpy(), np_stride)
    np.testing.assert_allclose(boxes[0, :, :2].numpy(), (raw[0, :, :2].numpy() + np_grid) * np_stride[:, None], rtol=1e-5)
