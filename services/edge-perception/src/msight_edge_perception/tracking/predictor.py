"""The learned trajectory predictor at run time: an ONNX file run by onnxruntime (no torch).

The file's contract is written by ``msight_train.predictor.export``: inputs ``past_enu_m``
float32 (1, N, n_past, 2) in site ENU metres and ``pad_mask`` bool (1, N), True = padding;
outputs ``mean_enu_m`` and ``var_enu_m2`` (1, N, n_future, 2). The model attends across all the
objects of a scene, so it is called once per frame with every track. With ``pad_multiple`` > 1
the scene is padded to a multiple of that many rows; the mask keeps the padding out of the
attention, so the real rows' answer depends on it only through float32 rounding (~1e-7 m).
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from msight_edge_perception.tracking.baselines import check_past

log = logging.getLogger(__name__)
FloatArray = NDArray[np.float64]

INPUTS = ("past_enu_m", "pad_mask")
OUTPUTS = ("mean_enu_m", "var_enu_m2")
DEFAULT_MODEL = Path(__file__).resolve().parents[1] / "models" / "predictor.onnx"  # the trained float file
# Its int8 copy (``msight_train.predictor.quantize``): about a quarter less time per call at 50
# objects; it moves the means at 1.2 s less than 1 cm of input noise moves the float file's.
INT8_MODEL = DEFAULT_MODEL.with_name("predictor_int8.onnx")


def shipped_model() -> Path:
    """The file the edge runs unless told otherwise: the int8 copy when it is there and was made
    from the float file beside it (its ``source_sha256``), else the float file. So a retrained
    float file never runs as a stale copy of the one before."""
    if not INT8_MODEL.is_file():
        return DEFAULT_MODEL
    key = tuple((str(p), p.stat().st_mtime_ns, p.stat().st_size) if p.is_file() else (str(p),)
                for p in (INT8_MODEL, DEFAULT_MODEL))  # fmt: skip
    if key not in _SHIPPED:  # decided once per pair of files: it loads the copy and hashes the float file
        _SHIPPED[key] = _int8_is_fresh()
    return INT8_MODEL if _SHIPPED[key] else DEFAULT_MODEL


_SHIPPED: dict[tuple, bool] = {}


def _int8_is_fresh() -> bool:
    import onnxruntime as ort

    from msight_edge_perception.geometry.workflow import sha256_of

    options = ort.SessionOptions()
    options.graph_optimization_level = ort.GraphOptimizationLevel.ORT_DISABLE_ALL  # only its metadata is read
    try:
        meta = ort.InferenceSession(str(INT8_MODEL), options, providers=["CPUExecutionProvider"]).get_modelmeta()
        source = meta.custom_metadata_map.get("source_sha256")
    except Exception as exc:  # noqa: BLE001 - onnxruntime raises its own types; any failure means: do not use it
        log.warning("%s unreadable (%s): running %s", INT8_MODEL.name, exc, DEFAULT_MODEL.name)
        return False
    if DEFAULT_MODEL.is_file() and source != sha256_of(DEFAULT_MODEL):
        log.warning("%s was not made from this %s (retrained since?): running the float file; "
                    "`python -m msight_train.predictor.quantize` makes a new copy", INT8_MODEL.name, DEFAULT_MODEL.name)  # fmt: skip
        return False
    return True


class OnnxPredictor:
    """A ``MotionPredictor`` backed by the exported transformer.

    ``intra_op_threads``: onnxruntime threads; 1 keeps a core free for the rest of the pipeline,
    2 cut the 50-object call by about a quarter on the 2-core edge box. ``pad_multiple``: rows the
    scene is padded to a multiple of (masked out of the attention; the real rows' answer moves by
    float32 rounding only). 1, no padding, is the cheapest: the cost is linear in the rows, and padding 9
    objects to 16 made the call 1.5x slower for the same answer.
    """

    name = "transformer"

    def __init__(self, path: Path | None = None, *, intra_op_threads: int = 1, pad_multiple: int = 1) -> None:
        import onnxruntime as ort

        path = shipped_model() if path is None else Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"predictor model not found: {path}")
        if pad_multiple < 1:
            raise ValueError(f"pad_multiple must be >= 1, got {pad_multiple}")
        options = ort.SessionOptions()
        options.intra_op_num_threads = intra_op_threads
        options.inter_op_num_threads = 1
        try:
            self._session = ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
        except Exception as exc:  # onnxruntime's own exception types (InvalidProtobuf, ...) are not RuntimeErrors
            raise ValueError(f"predictor model {path} could not be loaded: {exc}") from exc
        names_in = tuple(i.name for i in self._session.get_inputs())
        names_out = tuple(o.name for o in self._session.get_outputs())
        if names_in != INPUTS or names_out != OUTPUTS:
            raise ValueError(f"{path}: expected inputs {INPUTS} and outputs {OUTPUTS}, got {names_in}, {names_out}")
        meta = self._session.get_modelmeta().custom_metadata_map
        try:
            self.n_past = int(meta["n_past"])
            self.n_future = int(meta["n_future"])
            self.dt_s = float(meta["dt_s"])
        except (KeyError, ValueError) as exc:
            raise ValueError(f"{path}: metadata n_past / n_future / dt_s missing or malformed") from exc
        self.pad_multiple = pad_multiple
        self.metadata = dict(meta)
        self.path = path
        # Dynamic int8 quantises each MatMul input with one scale over the whole scene, so there
        # the rows also meet through rounding (~1 cm, far below the attention's own effect).
        self.quantized = "quantization" in meta
        log.info("predictor %s: n_past=%d n_future=%d dt=%.2fs", path, self.n_past, self.n_future, self.dt_s)

    def predict(self, past_enu_m: FloatArray) -> tuple[FloatArray, FloatArray]:
        past = check_past(past_enu_m, self.n_past)
        n = len(past)
        if n == 0:
            empty = np.zeros((0, self.n_future, 2))
            return empty, empty.copy()
        rows = -(-n // self.pad_multiple) * self.pad_multiple
        padded = np.zeros((1, rows, self.n_past, 2), dtype=np.float32)
        padded[0, :n] = past
        padded[0, n:] = past[0]  # finite, plausible filler; masked out of the attention anyway
        mask = np.ones((1, rows), dtype=bool)
        mask[0, :n] = False
        mean, var = self._session.run(list(OUTPUTS), {"past_enu_m": padded, "pad_mask": mask})
        return mean[0, :n].astype(np.float64), var[0, :n].astype(np.float64)
