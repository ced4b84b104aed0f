"""The trajectory API's paging and rendering, on small hand-made tables (no storage needed)."""

from __future__ import annotations

import json

import pyarrow as pa
import pytest

from msight_trajectory_api.engine import BBox, hour_prefixes, paginate
from msight_trajectory_api.render import page_geojson, page_json, track_json

HOUR_NS = 3600 * 10**9


def points(rows: list[tuple]) -> pa.Table:
    cols = ["track_id", "object_class", "t_ns", "lat_deg", "lon_deg", "x_m", "y_m", "heading_deg", "speed_mps"]
    table = pa.table({c: [r[i] for r in rows] for i, c in enumerate(cols)})
    return table.sort_by([("track_id", "ascending"), ("t_ns", "ascending")])


ROWS = [
    (7, "car", 100, 42.123456789, -83.5, 1.234, 2.0, None, None),
    (7, "truck_bus_trailer", 200, 42.2, -83.6, 2.0, 3.0, 90.0, 5.0),
    (7, "car", 300, 42.3, -83.7, 3.0, 4.0, 91.25, 6.0),
    (9, "car", 150, 42.0, -83.0, 0.0, 0.0, 0.0, 0.0),
    (12, "motorcyclist_cyclist_pedestrian", 50, 41.0, -83.1, -1.0, -2.0, 359.9, 1.5),
]


def test_page_json_round_trips_values_nulls_and_majority_class():
    page, nxt = paginate(points(ROWS), after_track=None, limit=10)
    assert nxt is None
    doc = json.loads(page_json(site="s", start_ns=0, end_ns=1000, page=page, next_cursor=None))
    assert doc["count"] == 3 and [t["track_id"] for t in doc["trajectories"]] == [7, 9, 12]
    t7 = doc["trajectories"][0]
    assert t7["object_class"] == "car" and (t7["start_ns"], t7["end_ns"], t7["n_points"]) == (100, 300, 3)
    assert t7["points"]["t_ns"] == [100, 200, 300]
    assert t7["points"]["lat_deg"] == [42.1234568, 42.2, 42.3]  # rounded to 1e-7 deg
    assert t7["points"]["x_m"] == [1.23, 2.0, 3.0]
    assert t7["points"]["heading_deg"] == [None, 90.0, 91.2] or t7["points"]["heading_deg"] == [None, 90.0, 91.3]
    assert t7["points"]["speed_mps"][0] is None


def test_a_heading_that_rounds_to_360_is_sent_as_north():
    rows = [(3, "car", 100, 42.0, -83.0, 0.0, 0.0, 359.96, 1.0), (3, "car", 200, 42.0, -83.0, 0.0, 0.0, 359.94, 1.0),
            (3, "car", 300, 42.0, -83.0, 0.0, 0.0, None, 1.0)]  # fmt: skip
    page, _ = paginate(points(rows), after_track=None, limit=1)
    doc = json.loads(page_json(site="s", start_ns=0, end_ns=1000, page=page, next_cursor=None))
    assert doc["trajectories"][0]["points"]["heading_deg"] == [0.0, 359.9, None]


@pytest.mark.parametrize(("after", "limit", "ids", "more"), [
    (None, 1, [7], 7), (7, 1, [9], 9), (9, 1, [12], None), (None, 2, [7, 9], 9), (12, 5, [], None), (8, 5, [9, 12], None),
])  # fmt: skip
def test_pagination_table(after, limit, ids, more):
    page, nxt = paginate(points(ROWS), after_track=after, limit=limit)
    assert page.track_ids == ids and nxt == more


def test_geojson_linestring_and_point():
    page, _ = paginate(points(ROWS), after_track=None, limit=10)
    fc = json.loads(page_geojson(site="s", page=page, next_cursor=None))
    kinds = [f["geometry"]["type"] for f in fc["features"]]
    assert kinds == ["LineString", "Point", "Point"]
    assert fc["features"][0]["geometry"]["coordinates"][0] == [-83.5, 42.1234568]
    assert fc["features"][1]["geometry"]["coordinates"] == [-83.0, 42.0]
    single, _ = paginate(points(ROWS[3:4]), after_track=None, limit=1)
    assert json.loads(track_json("s", single))["site"] == "s"


@pytest.mark.parametrize(("text", "ok"), [
    ("-83.8,42.2,-83.6,42.4", True), ("-83.6,42.2,-83.8,42.4", False), ("1,2,3", False), ("x,1,2,3", False),
    ("-181,0,0,1", False), ("0,-91,1,0", False), ("nan,0,1,1", False),
])  # fmt: skip
def test_bbox_parsing(text, ok):
    if ok:
        assert BBox.parse(text).min_lon_deg == -83.8
    else:
        with pytest.raises(ValueError):
            BBox.parse(text)


@pytest.mark.parametrize(("start_ns", "end_ns", "n"), [
    (0, HOUR_NS, 1), (0, HOUR_NS + 1, 2), (HOUR_NS - 600 * 10**9, HOUR_NS + 600 * 10**9, 2), (10, 20, 1), (0, 24 * HOUR_NS, 24),
])  # fmt: skip
def test_only_the_hours_of_the_window_are_named(start_ns, end_ns, n):
    prefixes = hour_prefixes("trajectories", "s", start_ns, end_ns)
    assert len(prefixes) == n and prefixes[0] == "trajectories/site=s/date=1970-01-01/hour=00"
