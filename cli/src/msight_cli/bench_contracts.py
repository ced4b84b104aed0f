"""Measure the wire format on a realistic VehicleList (every optional field filled)."""

from __future__ import annotations

import random
import statistics
import time

from msight_shared.contracts import DetectedObject, ObjectClass, Prediction, VehicleList


def sample_list(n_objects: int, seed: int = 0) -> VehicleList:
    rng = random.Random(seed)
    classes = list(ObjectClass)
    objects = [
        DetectedObject(
            track_id=i, object_class=classes[i % 3], class_confidence=rng.uniform(0.5, 1.0),
            lat_deg=42.2294 + rng.uniform(-4e-4, 4e-4), lon_deg=-83.739 + rng.uniform(-5e-4, 5e-4),
            x_m=rng.uniform(-50, 50), y_m=rng.uniform(-50, 50), heading_deg=rng.uniform(0, 359.9),
            speed_mps=rng.uniform(0, 15), length_m=4.6, width_m=1.9, cov_enu_m2=(0.09, 0.01, 0.12),
            prediction=Prediction(
                mean_enu_m=[(rng.uniform(-50, 50), rng.uniform(-50, 50)) for _ in range(5)],
                var_enu_m2=[(0.1 * k, 0.12 * k) for k in range(1, 6)],
            ),
        )
        for i in range(n_objects)
    ]  # fmt: skip
    t = time.time_ns()
    return VehicleList(site_id="state-ellsworth", seq=1, capture_time_ns=t, perception_done_ns=t + 30_000_000,
                       publish_time_ns=t + 31_000_000, cameras=["NE", "NW", "SE", "SW"], objects=objects)  # fmt: skip


def _quantile(values: list[float], q: float) -> float:
    return statistics.quantiles(values, n=100)[int(q * 100) - 1]


def measure(n_objects: int = 50, runs: int = 3000) -> dict[str, float | int]:
    vl = sample_list(n_objects)
    wire = vl.to_wire()
    enc, dec, both = [], [], []
    for _ in range(runs):
        t0 = time.perf_counter()
        b = vl.to_wire()
        t1 = time.perf_counter()
        VehicleList.from_wire(b)
        t2 = time.perf_counter()
        enc.append(t1 - t0)
        dec.append(t2 - t1)
        both.append(t2 - t0)
    ms = 1e3
    return {
        "objects": n_objects, "bytes": len(wire), "runs": runs,
        "encode_p50_ms": statistics.median(enc) * ms, "decode_p50_ms": statistics.median(dec) * ms,
        "roundtrip_p50_ms": statistics.median(both) * ms, "roundtrip_p90_ms": _quantile(both, 0.9) * ms,
    }  # fmt: skip
