from __future__ import annotations

from pathlib import Path

import pytest

from tests.detection.helpers import build_synthetic_model


@pytest.fixture(scope="session")
def synthetic_model(tmp_path_factory: pytest.TempPathFactory) -> Path:
    pytest.importorskip("onnx", reason="onnx builds the synthetic test model (pip install onnx)")
    return build_synthetic_model(tmp_path_factory.mktemp("model") / "synthetic.onnx")
