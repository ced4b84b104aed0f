"""The paper's perception metrics (detection, tracking, prediction) for probe trips.

``evaluate_trips({name: (TruthTrajectory, [PerceivedFrame, ...])})`` returns a JSON-ready dict
with ``overall`` (mean over trips, as the paper's tables), ``pooled`` and ``per_trip`` metrics:
``fn_rate``, ``fp_rate``, ``lat_error_m``, ``lon_error_m``, ``id_switches``,
``longest_track_pct``, ``mota``, and for prediction ``pred_fp_rate``, ``fde_lat_m``, ``fde_lon_m``.
"""

from msight_edge_perception.metrics.probe import (
    MetricsConfig,
    PerceivedFrame,
    TripCounts,
    TruthTrajectory,
    count_trip,
    evaluate_trips,
    expected_timestamps,
    frames_from_vehicle_lists,
    lat_lon_errors,
)

__all__ = [
    "MetricsConfig",
    "PerceivedFrame",
    "TripCounts",
    "TruthTrajectory",
    "count_trip",
    "evaluate_trips",
    "expected_timestamps",
    "frames_from_vehicle_lists",
    "lat_lon_errors",
]
