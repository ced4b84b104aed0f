"""One place that turns a predictor name into a ready tracker (for the service's settings)."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from msight_edge_perception.tracking.baselines import ConstantTurnRate, ConstantVelocity, MotionPredictor
from msight_edge_perception.tracking.predictor import OnnxPredictor
from msight_edge_perception.tracking.tracker import IdCounter, Tracker, TrackerConfig

PredictorName = Literal["transformer", "ctrv", "cv"]


def make_predictor(name: PredictorName, model_path: Path | None = None, *, intra_op_threads: int = 1) -> MotionPredictor:
    """``transformer`` (the shipped ONNX model, ``shipped_model()``, unless ``model_path``), ``ctrv`` or ``cv``."""
    if name == "transformer":
        return OnnxPredictor(model_path, intra_op_threads=intra_op_threads)
    if name == "ctrv":
        return ConstantTurnRate()
    if name == "cv":
        return ConstantVelocity()
    raise ValueError(f"unknown predictor {name!r}: expected 'transformer', 'ctrv' or 'cv'")


def make_tracker(predictor: PredictorName = "transformer", *, config: TrackerConfig | None = None,
                 model_path: Path | None = None, id_counter: IdCounter | None = None) -> Tracker:  # fmt: skip
    """A tracker with the named predictor (its association mode comes from ``config``)."""
    return Tracker(config, predictor=make_predictor(predictor, model_path), id_counter=id_counter)
