"""Fixtures for the rsu-bridge tests: a site file, VehicleList factories, a real zenoh router.

Everything binds 127.0.0.1 on free ports (port 0) and every process or thread started here is
stopped in a ``finally``.
"""

from __future__ import annotations

import math
import random
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from msight_shared.contracts import DetectedObject, VehicleList
from msight_shared.geodesy import EnuFrame

ORIGIN = (42.2294100, -83.7389700)
SITE_ID = "test-site"
T0_NS = 1_765_000_000_000_000_000  # 2025-12-06, a fixed instant for deterministic tests


@pytest.fixture()
def site_path(tmp_path: Path) -> Path:
    from msight_rsu_bridge.phase2 import write_site

    return write_site(tmp_path, SITE_ID)


@pytest.fixture()
def frame() -> EnuFrame:
    return EnuFrame(*ORIGIN)


def make_object(frame: EnuFrame, track_id: int, x_m: float, y_m: float, **kw: Any) -> DetectedObject:
    lat, lon, _ = frame.to_wgs84([x_m, y_m])
    fields: dict[str, Any] = {
        "track_id": track_id, "object_class": "car", "class_confidence": 0.87, "lat_deg": float(lat), "lon_deg": float(lon),
        "x_m": x_m, "y_m": y_m, "heading_deg": 123.456, "speed_mps": 11.11, "length_m": 4.61, "width_m": 1.87,
        "cov_enu_m2": (0.25, 0.05, 0.16),
    }  # fmt: skip
    fields.update(kw)
    return DetectedObject(**fields)


def make_list(objects: list[DetectedObject], seq: int = 0, t_ns: int = T0_NS, site_id: str = SITE_ID) -> VehicleList:
    return VehicleList(site_id=site_id, seq=seq, capture_time_ns=t_ns - 40_000_000, perception_done_ns=t_ns - 5_000_000,
                       publish_time_ns=t_ns, objects=objects)  # fmt: skip


def random_objects(frame: EnuFrame, n: int, seed: int, *, spread_m: float = 150.0) -> list[DetectedObject]:
    rng = random.Random(seed)
    classes = ("car", "truck_bus_trailer", "motorcyclist_cyclist_pedestrian")
    out = []
    for _ in range(n):
        var_e, var_n = rng.uniform(0.0, 4.0), rng.uniform(0.0, 4.0)
        cov = rng.uniform(-0.9, 0.9) * math.sqrt(var_e * var_n)
        out.append(make_object(
            frame, rng.randrange(0, 2**32), rng.uniform(-spread_m, spread_m), rng.uniform(-spread_m, spread_m),
            object_class=rng.choice(classes), class_confidence=rng.random(),
            heading_deg=rng.choice([None, rng.uniform(0.0, 359.999)]), speed_mps=rng.choice([None, rng.uniform(0.0, 60.0)]),
            length_m=rng.choice([None, rng.uniform(0.3, 20.0)]), width_m=rng.uniform(0.3, 3.0), cov_enu_m2=(var_e, cov, var_n),
        ))  # fmt: skip
    return out


def free_port(kind: str = "tcp") -> int:
    import socket

    from msight_rsu_bridge.phase2 import free_port as _free

    return _free(socket.SOCK_STREAM if kind == "tcp" else socket.SOCK_DGRAM)


@pytest.fixture()
def zenoh_router() -> Iterator[tuple[Any, int]]:
    """A pure-Python zenoh session in router mode on a free loopback port: (session, port)."""
    from msight_shared.zenoh_config import ZenohSettings, open_session

    port = free_port()
    session = open_session(ZenohSettings(mode="router", listen=[f"tcp/127.0.0.1:{port}"]))
    try:
        yield session, port
    finally:
        session.close()
