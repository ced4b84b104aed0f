"""The twin's lane map: GeoJSON (WGS84, RFC 7946) in the site config -> typed ENU geometry.

Feature kinds (``properties.kind``): ``centre`` (roundabout centre, ring radii), ``node``
(network nodes: leg ends, ring entry/exit points), ``edge`` (carriageway centreline in travel
direction, ``lanes``, ``width_m``, ``from``/``to``, ``role`` ring/entry/exit), ``lane`` (lane
centreline, SUMO naming ``<edge>_<index>``, index 0 rightmost), ``central_island``, ``truck_apron``,
``circulating_roadway``, ``splitter_island``, ``crosswalk``, ``ped_path``, ``drivable_area``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import shapely
from shapely.geometry import shape
from shapely.geometry.base import BaseGeometry

from msight_shared.geodesy import EnuFrame
from msight_sim.geometry import FloatArray
from msight_sim.mapbuild import MAP_SCHEMA


class MapError(ValueError):
    """A map file that cannot be used (missing, wrong schema, inconsistent)."""


@dataclass(frozen=True)
class Edge:
    id: str
    from_node: str
    to_node: str
    xy: FloatArray  # centreline, site ENU metres, in travel direction
    lanes: int
    width_m: float
    role: str  # ring | entry | exit
    leg: str


@dataclass(frozen=True)
class Lane:
    id: str
    edge: str
    index: int
    xy: FloatArray
    width_m: float
    role: str
    leg: str


@dataclass
class RoadMap:
    """The map in site ENU metres."""

    centre_m: FloatArray
    inner_lane_radius_m: float
    outer_lane_radius_m: float
    ring_lane_width_m: float
    nodes: dict[str, tuple[FloatArray, str]]  # id -> (xy, role)
    edges: dict[str, Edge]
    lanes: dict[str, Lane]
    areas: dict[str, list[BaseGeometry]] = field(default_factory=dict)  # kind -> polygons
    ped_paths: dict[str, FloatArray] = field(default_factory=dict)

    @property
    def legs(self) -> list[str]:
        return sorted({e.leg for e in self.edges.values() if e.leg})


def _enu_transform(enu: EnuFrame):  # noqa: ANN202
    def fn(lonlat: np.ndarray) -> np.ndarray:
        return enu.to_enu(lonlat[:, 1], lonlat[:, 0])[:, :2]

    return fn


def load_map(path: Path, enu: EnuFrame) -> RoadMap:
    """Read and check a map; raises MapError naming the file and the problem."""
    try:
        doc = json.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise MapError(f"{path}: map not found (build it with `python -m msight_sim.mapbuild`)") from None
    except json.JSONDecodeError as exc:
        raise MapError(f"{path}: not JSON: {exc}") from None
    if doc.get("type") != "FeatureCollection" or doc.get("schema") != MAP_SCHEMA:
        raise MapError(f"{path}: not a twin map (expected a FeatureCollection with schema {MAP_SCHEMA!r})")
    o = doc.get("origin", {})
    if abs(o.get("lat_deg", 1e9) - enu.lat0_deg) > 1e-9 or abs(o.get("lon_deg", 1e9) - enu.lon0_deg) > 1e-9:
        raise MapError(f"{path}: built for origin {o}, the site's is ({enu.lat0_deg}, {enu.lon0_deg}): rebuild the map")
    fn = _enu_transform(enu)
    centre, nodes, edges, lanes, areas, peds = None, {}, {}, {}, {}, {}
    for i, f in enumerate(doc.get("features", [])):
        try:
            props = f["properties"]
            kind = props["kind"]
            geom = shapely.transform(shape(f["geometry"]), fn)
        except (KeyError, TypeError, ValueError) as exc:
            raise MapError(f"{path}: features[{i}] is malformed: {exc}") from None
        if kind == "centre":
            centre = (np.array(geom.coords[0]), props)
        elif kind == "node":
            nodes[props["id"]] = (np.array(geom.coords[0]), props["role"])
        elif kind == "edge":
            edges[props["id"]] = Edge(props["id"], props["from"], props["to"], np.array(geom.coords), int(props["lanes"]),
                                      float(props["width_m"]), props["role"], props["leg"])  # fmt: skip
        elif kind == "lane":
            lanes[props["id"]] = Lane(props["id"], props["edge"], int(props["index"]), np.array(geom.coords),
                                      float(props["width_m"]), props["role"], props["leg"])  # fmt: skip
        elif kind == "ped_path":
            peds[props["id"]] = np.array(geom.coords)
        else:
            areas.setdefault(kind, []).append(geom)
    if centre is None or not edges or not lanes:
        raise MapError(f"{path}: map lacks its centre, edges or lanes")
    for e in edges.values():
        if e.from_node not in nodes or e.to_node not in nodes:
            raise MapError(f"{path}: edge {e.id} refers to a node that is not in the map")
    c, p = centre
    return RoadMap(c, float(p["inner_lane_radius_m"]), float(p["outer_lane_radius_m"]), float(p["ring_lane_width_m"]),
                   nodes, edges, lanes, areas, peds)  # fmt: skip
