"""Response bodies: JSON (columnar points per track) and GeoJSON (one LineString per track).

Bodies are assembled from per-track number text that Arrow formatted (see ``engine.Page``):
FastAPI's generic encoder, or even ``json.dumps`` of Python floats, is several times slower for
tens of thousands of points.
"""

from __future__ import annotations

import json

from pydantic import BaseModel, Field

from msight_trajectory_api.engine import POINT_COLUMNS, Page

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


def _track_json(page: Page, i: int) -> str:
    pts = ",".join(f'"{c}":[{page.text[c][i]}]' for c in POINT_COLUMNS)
    return (f'{{"track_id":{page.track_ids[i]},"object_class":{json.dumps(page.classes[i])},'
            f'"start_ns":{page.start_ns[i]},"end_ns":{page.end_ns[i]},"n_points":{page.counts[i]},"points":{{{pts}}}}}')  # fmt: skip


def _feature_json(page: Page, i: int, site: str) -> str:
    if page.counts[i] > 1:
        geometry = f'{{"type":"LineString","coordinates":[{page.coords_text[i]}]}}'
    else:
        geometry = f'{{"type":"Point","coordinates":{page.coords_text[i]}}}'
    props = (f'{{"site":{json.dumps(site)},"track_id":{page.track_ids[i]},"object_class":{json.dumps(page.classes[i])},'
             f'"start_ns":{page.start_ns[i]},"end_ns":{page.end_ns[i]},"t_ns":[{page.text["t_ns"][i]}],'
             f'"speed_mps":[{page.text["speed_mps"][i]}],"heading_deg":[{page.text["heading_deg"][i]}]}}')  # fmt: skip
    fid = json.dumps(f"{site}/{page.track_ids[i]}/{page.start_ns[i]}")
    return f'{{"type":"Feature","id":{fid},"geometry":{geometry},"properties":{props}}}'


def page_json(*, site: str, start_ns: int, end_ns: int, page: Page, next_cursor: str | None) -> bytes:
    tracks = ",".join(_track_json(page, i) for i in range(len(page)))
    head = (f'{{"site":{json.dumps(site)},"start_ns":{start_ns},"end_ns":{end_ns},"count":{len(page)},'
            f'"next_cursor":{json.dumps(next_cursor)},"trajectories":[')  # fmt: skip
    return (head + tracks + "]}").encode()


def page_geojson(*, site: str, page: Page, next_cursor: str | None) -> bytes:
    features = ",".join(_feature_json(page, i, site) for i in range(len(page)))
    return f'{{"type":"FeatureCollection","features":[{features}],"next_cursor":{json.dumps(next_cursor)}}}'.encode()


def track_json(site: str, page: Page) -> bytes:
    return f'{{"site":{json.dumps(site)},{_track_json(page, 0)[1:]}'.encode()


def track_geojson(site: str, page: Page) -> bytes:
    return _feature_json(page, 0, site).encode()
