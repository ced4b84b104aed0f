"""Response bodies: JSON (columnar points per track) and GeoJSON (one LineString per track).

Bodies are built as plain lists and dumped once with ``json.dumps``: FastAPI's generic encoder
is several times slower for tens of thousands of points.
"""

from __future__ import annotations

import json
from typing import Any

from pydantic import BaseModel, Field

from msight_trajectory_api.engine import Track

GEOJSON = "application/geo+json"


class TrajectoryOut(BaseModel):
    """One track's points in the window, as parallel arrays (``points[c][i]`` is point i)."""

    track_id: int
    object_class: str
    start_ns: int
    end_ns: int
    n_points: int
    points: dict[str, list[float | int | None]] = Field(
        description="t_ns, lat_deg, lon_deg, x_m, y_m, heading_deg, speed_mps: equal-length arrays in time order"
    )


class TrajectoryPage(BaseModel):
    site: str
    start_ns: int
    end_ns: int
    count: int
    next_cursor: str | None
    trajectories: list[TrajectoryOut]


def _track_dict(t: Track) -> dict[str, Any]:
    times = t.columns["t_ns"]
    return {
        "track_id": t.track_id,
        "object_class": t.object_class,
        "start_ns": times[0],
        "end_ns": times[-1],
        "n_points": len(times),
        "points": t.columns,
    }


def _feature(t: Track, site: str) -> dict[str, Any]:
    coords = [[lon, lat] for lon, lat in zip(t.columns["lon_deg"], t.columns["lat_deg"], strict=True)]
    geometry = {"type": "LineString", "coordinates": coords} if len(coords) > 1 else {"type": "Point", "coordinates": coords[0]}
    times = t.columns["t_ns"]
    props = {"site": site, "track_id": t.track_id, "object_class": t.object_class, "start_ns": times[0],
             "end_ns": times[-1], "t_ns": times, "speed_mps": t.columns["speed_mps"],
             "heading_deg": t.columns["heading_deg"]}  # fmt: skip
    return {"type": "Feature", "id": f"{site}/{t.track_id}/{times[0]}", "geometry": geometry, "properties": props}


def page_json(*, site: str, start_ns: int, end_ns: int, tracks: list[Track], next_cursor: str | None) -> bytes:
    body = {"site": site, "start_ns": start_ns, "end_ns": end_ns, "count": len(tracks), "next_cursor": next_cursor,
            "trajectories": [_track_dict(t) for t in tracks]}  # fmt: skip
    return json.dumps(body, separators=(",", ":")).encode()


def page_geojson(*, site: str, tracks: list[Track], next_cursor: str | None) -> bytes:
    body = {"type": "FeatureCollection", "features": [_feature(t, site) for t in tracks], "next_cursor": next_cursor}
    return json.dumps(body, separators=(",", ":")).encode()


def track_json(site: str, track: Track) -> bytes:
    return json.dumps({"site": site, **_track_dict(track)}, separators=(",", ":")).encode()


def track_geojson(site: str, track: Track) -> bytes:
    return json.dumps(_feature(track, site), separators=(",", ":")).encode()
