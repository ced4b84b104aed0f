"""Object tracking and trajectory prediction (paper: Object Tracking, Future Trajectory Prediction).

``Tracker`` (SORT in site ENU with the predictor in the association loop) takes
``GroundDetections`` and returns ``TrackSet``; predictors share the ``MotionPredictor`` interface:
``OnnxPredictor`` (the transformer, onnxruntime), ``ConstantVelocity``, ``ConstantTurnRate``.
No torch here: the model arrives as an ONNX file.
"""

from msight_edge_perception.tracking.baselines import ConstantTurnRate, ConstantVelocity, MotionPredictor
from msight_edge_perception.tracking.detections import CLASSES, DEFAULT_SIZE_M, GroundDetections
from msight_edge_perception.tracking.factory import make_predictor, make_tracker
from msight_edge_perception.tracking.predictor import DEFAULT_MODEL, INT8_MODEL, OnnxPredictor, shipped_model
from msight_edge_perception.tracking.tracker import IdCounter, Tracker, TrackerConfig
from msight_edge_perception.tracking.tracks import TrackSet

__all__ = [
    "CLASSES",
    "DEFAULT_MODEL",
    "DEFAULT_SIZE_M",
    "ConstantTurnRate",
    "ConstantVelocity",
    "GroundDetections",
    "INT8_MODEL",
    "IdCounter",
    "MotionPredictor",
    "OnnxPredictor",
    "Tracker",
    "TrackerConfig",
    "TrackSet",
    "make_predictor",
    "make_tracker",
    "shipped_model",
]
