"""Run-time object detection: YOLOX-nano through onnxruntime (never torch).

Light imports only here; the onnxruntime session lives in :mod:`.detector`.
"""

from msight_edge_perception.detection.classes import CLASS_NAMES, NUM_CLASSES
from msight_edge_perception.detection.detections import Detections
from msight_edge_perception.detection.letterbox import LetterboxInfo, letterbox

__all__ = ["CLASS_NAMES", "NUM_CLASSES", "Detections", "LetterboxInfo", "letterbox"]
