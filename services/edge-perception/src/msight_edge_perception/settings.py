"""Settings of the edge-perception service (one YAML file, see docs/helpers/service-configs.md).

``msight up`` writes ``site``, ``zenoh`` and ``gateway``; every other block has defaults, so that
file alone runs the whole pipeline (shipped detector and predictor, the site's calibrations).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from msight_shared.config_errors import load_yaml_model
from msight_shared.zenoh_config import ZenohSettings

# Chosen together on twin seeds 8 and 9 (docs/edge-perception.md); the evaluation uses them too.
CONFIDENCE_THRESHOLD = 0.3
LOW_CONFIDENCE_THRESHOLD = 0.05


class GatewayUplink(BaseModel):
    """Where the lists are pushed to the cloud (store-and-forward); absent = roadside only."""

    model_config = ConfigDict(extra="forbid")
    url: str = Field(pattern=r"^https?://[^/]+")
    api_key: str = Field(min_length=16)
    spool_dir: Path
    # Bound of the on-disk queue while the gateway is unreachable; past it the oldest lists go.
    spool_max_mb: Annotated[float, Field(gt=0)] = 256.0


class DetectorBlock(BaseModel):
    """The detector (``detection.detector.DetectorSettings`` without the required model path)."""

    model_config = ConfigDict(extra="forbid")
    model_path: Path | None = None  # default: the model shipped in msight_edge_perception/models
    # Below this score a box is dropped: higher = fewer false alarms, more misses.
    confidence_threshold: Annotated[float, Field(ge=0.0, le=1.0)] = CONFIDENCE_THRESHOLD
    # Boxes from this score up to confidence_threshold only continue confirmed tracks (the
    # tracker's low-score stage, as in ByteTrack): fewer broken tracks on weak, far vehicles.
    # 0 = off (boxes below confidence_threshold are dropped).
    low_confidence_threshold: Annotated[float, Field(ge=0.0, le=1.0)] = LOW_CONFIDENCE_THRESHOLD
    nms_iou_threshold: Annotated[float, Field(gt=0.0, le=1.0)] = 0.45
    # onnxruntime threads: 2 uses both cores of the edge box for the one big call per cycle.
    num_threads: Annotated[int, Field(ge=1, le=64)] = 2
    # batched: one model call per cycle for all cameras, once every camera's frame is in (the
    # paper's). on_arrival: each camera's frame is detected as soon as it arrives, so with
    # unsynchronised cameras only the last one's detection is left when the set is complete
    # (lower latency); with cameras in lockstep both cost the same.
    mode: Literal["batched", "on_arrival"] = "batched"
    # Detect only the part of each frame that holds ground a detection of that camera can be kept on
    # (its region, the fusion band, the fallback range; planned from the calibration and the current
    # alignment). Same lists, fewer pixels: the real site's cameras need 512 x 480 of 640 x 480.
    # Needs a model with a free input size (the shipped one); false: whole frames.
    windows: bool = True

    @model_validator(mode="after")
    def _low_below_regular(self) -> DetectorBlock:
        if self.low_confidence_threshold and self.low_confidence_threshold >= self.confidence_threshold:
            raise ValueError(f"low_confidence_threshold ({self.low_confidence_threshold}) must be below "
                             f"confidence_threshold ({self.confidence_threshold}), or 0 to turn the low-score stage off")  # fmt: skip
        return self


class PredictorBlock(BaseModel):
    """Trajectory predictor in the tracker's association loop and in the published lists."""

    model_config = ConfigDict(extra="forbid")
    # transformer: the ONNX model (falls back to ctrv when the file is missing); cv / ctrv: kinematic.
    kind: Literal["transformer", "ctrv", "cv"] = "transformer"
    model_path: Path | None = None  # default: the model shipped in msight_edge_perception/models
    num_threads: Annotated[int, Field(ge=1, le=8)] = 1


class FusionBlock(BaseModel):
    model_config = ConfigDict(extra="forbid")
    # How far past its region a camera still contributes (more overlap to merge, but far detections).
    margin_m: Annotated[float, Field(ge=0.0, le=30.0)] = 4.0
    # Largest distance between two cameras' estimates of one vehicle (fewer doubles vs merged neighbours).
    gate_m: Annotated[float, Field(gt=0.0, le=10.0)] = 2.5
    # A detection outside its camera's region still counts within this range of the camera when no
    # fused object is near (the region's owner missed it); 0 = the paper's strict split.
    fallback_range_m: Annotated[float, Field(ge=0.0, le=150.0)] = 50.0


class AlignmentBlock(BaseModel):
    model_config = ConfigDict(extra="forbid")
    enabled: bool = True
    # Seconds between updates per camera (None: the camera's alignment file, default 30 s).
    interval_s: Annotated[float, Field(gt=0.0, le=3600.0)] | None = None
    # First update as soon as this many frames were buffered (sooner = less time on the identity).
    first_update_after_s: Annotated[float, Field(ge=0.0, le=600.0)] = 10.0


class ClockBlock(BaseModel):
    model_config = ConfigDict(extra="forbid")
    # A capture clock that moves by more than this against arrival is a jump (see sources.ClockGuard).
    jump_tolerance_s: Annotated[float, Field(gt=0.0, le=3600.0)] = 1.0
    # Frames of one cycle further apart than this (capture time) are not fused together.
    max_skew_s: Annotated[float, Field(gt=0.0, le=5.0)] = 0.25
    # How long a cycle waits for each live camera's next frame (then goes on without the late ones).
    max_set_wait_s: Annotated[float, Field(ge=0.0, le=5.0)] = 0.3
    # A longer gap between cycles (all cameras out) resets the tracker instead of coasting on.
    tracker_reset_gap_s: Annotated[float, Field(gt=0.0, le=60.0)] = 3.0


class EdgeSettings(BaseModel):
    model_config = ConfigDict(extra="forbid")
    site: Path
    zenoh: ZenohSettings = Field(default_factory=ZenohSettings)
    gateway: GatewayUplink | None = None
    # Camera status period: shorter shows faults sooner but costs a message per camera per period.
    status_period_s: Annotated[float, Field(gt=0.05, le=60.0)] = 1.0
    # A camera with no frame for this long is "down"; too short flags jitter, too long hides faults.
    camera_timeout_s: Annotated[float, Field(gt=0.0, le=300.0)] = 3.0
    # Vehicle list rate (the paper runs at 2.5 Hz).
    cycle_hz: Annotated[float, Field(gt=0.0, le=30.0)] = 2.5
    # Folder sources whose file names carry capture times: replay them at their recorded times
    # (keeping the cameras' relative phases, as live unsynchronised cameras), or at each source's fps.
    replay: Literal["recorded", "fps"] = "recorded"
    # Capture times of a recorded-time replay: "wall" moves the whole recording (one offset for
    # every camera, so their phases stay) to start now, as a live site would stamp it, so SDSM
    # times, archive partitions and trajectory queries refer to today; "recorded" keeps the names'
    # own times (reprocessing a recording next to other data of its day).
    replay_clock: Literal["wall", "recorded"] = "wall"
    # Real-footage folder the calibration files' reference images are relative to (default ../shared/real-site).
    data_root: Path | None = None
    detector: DetectorBlock = Field(default_factory=DetectorBlock)
    predictor: PredictorBlock = Field(default_factory=PredictorBlock)
    fusion: FusionBlock = Field(default_factory=FusionBlock)
    alignment: AlignmentBlock = Field(default_factory=AlignmentBlock)
    clock: ClockBlock = Field(default_factory=ClockBlock)


def load_settings(path: Path) -> EdgeSettings:
    return load_yaml_model(path, EdgeSettings, env_prefix="MSIGHT_EDGE_PERCEPTION_")
