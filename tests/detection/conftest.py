from __future__ import annotations

from pathlib import Path

import pytest

from tests.detection.helpers import build_synthetic_model


@pytest.fixture(scope="session")
def synthetic_model(tmp_path_factory: pytest.TempPathFactory) -> Path:
    pytest.importorskip("onnx", reason="onnx builds the synthetic test model (pip install onnx)")
    return build_synthetic_model(tmp_path_factory.mktemp("model") / "synthetic.onnx")


@pytest.fixture(autouse=True)
def _one_torch_thread() -> None:
    """Two OpenMP threads on two shared cores stall badly under load (10-100x slower steps): use one."""
    import sys

    torch = sys.modules.get("torch")
    if torch is not None:
        torch.set_num_threads(1)
