"""Build the roundabout's GeoJSON lane map from measurements on the georeferenced basemap.

The measurements (``STATE_ELLSWORTH``) were taken by eye on ``real-site/basemap/roundabout_large.jpg``
(1019 x 1019 px, about 0.182 m/px, OpenCV pixel convention) and checked by overlaying the result
on the basemap (``python -m msight_sim.mapbuild --overlay OUT.png``). Pixels are converted to WGS84
with ``BasemapGeoref`` and to site ENU with the site's ``EnuFrame``; the map stores WGS84 (RFC 7946)
and ``roadmap.load_map`` turns it back into site ENU metres.

Simplifications (documented in docs/twin.md): the two right-turn bypass lanes (north -> west,
east -> north) are not modelled; every leg has two entry and two exit lanes; lane widths are constant
per edge.
"""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from shapely.geometry import LineString, Point, Polygon, mapping
from shapely.ops import unary_union

from msight_sim.geometry import FloatArray, arc, clip_from_radius, cubic_bezier, offset_polyline, resample

MAP_SCHEMA = "msight-twin-map/1"


@dataclass(frozen=True)
class LegSpec:
    """One approach road. ``median_px``: (x_px, y_px, half_width_m) from the ring outward."""

    name: str
    median_px: tuple[tuple[float, float, float], ...]
    crosswalk_s_m: float  # distance along the median (from the ring edge) of the crosswalk centre
    entry_lanes: int = 2
    exit_lanes: int = 2


@dataclass(frozen=True)
class RoundaboutSpec:
    """Measured geometry of a two-lane roundabout (radii from the centre, metres)."""

    centre_px: tuple[float, float]
    island_radius_m: float  # grass of the central island
    apron_radius_m: float  # outer edge of the mountable truck apron (inner edge of the roadway)
    outer_radius_m: float  # outer edge of the circulating roadway
    leg_lane_width_m: float
    connect_radius_m: float  # leg lanes are straight beyond this radius, curved inside it
    entry_sweep_deg: float  # how far (counter-clockwise) past its end an entry curve meets the ring
    exit_sweep_deg: float  # how far before its start an exit curve leaves the ring
    legs: tuple[LegSpec, ...] = field(default_factory=tuple)

    @property
    def ring_lane_width_m(self) -> float:
        return (self.outer_radius_m - self.apron_radius_m) / 2.0

    @property
    def ring_mid_radius_m(self) -> float:
        return (self.outer_radius_m + self.apron_radius_m) / 2.0


# Measured on roundabout_large.jpg. Medians start at the circulating roadway's outer edge.
STATE_ELLSWORTH = RoundaboutSpec(
    centre_px=(531.0, 494.5),
    island_radius_m=10.8,
    apron_radius_m=15.3,
    outer_radius_m=25.0,
    leg_lane_width_m=3.6,
    connect_radius_m=31.0,
    entry_sweep_deg=14.0,
    exit_sweep_deg=14.0,
    legs=(
        LegSpec("N", ((532, 357, 4.3), (530, 300, 4.2), (525, 200, 3.6), (520, 130, 2.5), (512, 0, 2.2)), 16.0),
        LegSpec("W", ((396, 469, 3.2), (300, 474, 3.0), (150, 476, 1.2), (0, 478, 1.0)), 27.0),
        LegSpec("S", ((560, 628, 5.0), (585, 720, 3.0), (605, 800, 2.8), (650, 900, 2.8), (690, 1012, 2.5)), 37.0),
        LegSpec("E", ((668, 500, 3.6), (720, 498, 3.4), (800, 492, 2.0), (900, 482, 2.0), (1012, 472, 2.0)), 30.0),
    ),
)


@dataclass
class _Feature:
    kind: str
    geometry: object  # shapely geometry in site ENU metres
    props: dict[str, object] = field(default_factory=dict)


def _px_to_enu(xy_px: FloatArray, georef, enu) -> FloatArray:  # noqa: ANN001
    lat, lon = georef.pixel_to_wgs84(xy_px)
    return enu.to_enu(lat, lon)[..., :2]


def _angle(p: FloatArray, c: FloatArray) -> float:
    return math.atan2(p[1] - c[1], p[0] - c[0])


def _leg_edges(leg: LegSpec, spec: RoundaboutSpec, median: FloatArray, half: FloatArray, c: FloatArray,
               ) -> tuple[dict, dict, float, float]:  # fmt: skip
    """Entry and exit edge centrelines (travel direction) and the ring angles where they join."""
    w = spec.leg_lane_width_m
    r_mid, rc = spec.ring_mid_radius_m, spec.connect_radius_m
    # Entries are on the left of the outward median (right-hand traffic), exits on the right.
    entry_out = clip_from_radius(offset_polyline(median, half + leg.entry_lanes * w / 2), c, rc)
    exit_out = clip_from_radius(offset_polyline(median, -(half + leg.exit_lanes * w / 2)), c, rc)
    a_entry = _angle(entry_out[0], c) + math.radians(spec.entry_sweep_deg)
    a_exit = _angle(exit_out[0], c) - math.radians(spec.exit_sweep_deg)
    ccw = lambda a: np.array([-math.sin(a), math.cos(a)])  # noqa: E731
    ring_e = c + r_mid * np.array([math.cos(a_entry), math.sin(a_entry)])
    ring_x = c + r_mid * np.array([math.cos(a_exit), math.sin(a_exit)])
    inward = entry_out[0] - entry_out[1]
    outward = exit_out[1] - exit_out[0]
    entry_curve = cubic_bezier(entry_out[0], inward / np.hypot(*inward), ring_e, ccw(a_entry))
    exit_curve = cubic_bezier(ring_x, ccw(a_exit), exit_out[0], outward / np.hypot(*outward))
    entry = np.vstack([entry_out[::-1][:-1], entry_curve])
    exit_ = np.vstack([exit_curve[:-1], exit_out])
    return ({"id": f"{leg.name}_in", "xy": entry, "lanes": leg.entry_lanes},
            {"id": f"{leg.name}_out", "xy": exit_, "lanes": leg.exit_lanes}, a_entry, a_exit)  # fmt: skip


def _check_ring_order(nodes: list[tuple[float, str, str]]) -> None:
    """Counter-clockwise, each leg's exit must come right before its entry (else the legs overlap)."""
    roles = [r for _, _, r in nodes]
    start = roles.index("ring_exit")
    seq = [nodes[(start + i) % len(nodes)] for i in range(len(nodes))]
    for (_, a, ra), (_, b, rb) in zip(seq[::2], seq[1::2], strict=True):
        if ra != "ring_exit" or rb != "ring_entry" or a.split("_")[0] != b.split("_")[0]:
            raise ValueError(f"ring nodes out of order ({[n for _, n, _ in seq]}): reduce the sweeps or connect radius")


def build_features(spec: RoundaboutSpec, georef, enu) -> list[_Feature]:  # noqa: ANN001
    """All map features in site ENU metres (shapely geometries)."""
    c = _px_to_enu(np.array([spec.centre_px], float), georef, enu)[0]
    feats: list[_Feature] = []
    r_mid, w_ring, w = spec.ring_mid_radius_m, spec.ring_lane_width_m, spec.leg_lane_width_m
    feats.append(_Feature("central_island", Point(c).buffer(spec.island_radius_m, 64), {"radius_m": spec.island_radius_m}))
    apron = Point(c).buffer(spec.apron_radius_m, 64).difference(Point(c).buffer(spec.island_radius_m, 64))
    feats.append(_Feature("truck_apron", apron, {"inner_radius_m": spec.island_radius_m, "outer_radius_m": spec.apron_radius_m}))
    ring_area = Point(c).buffer(spec.outer_radius_m, 96).difference(Point(c).buffer(spec.apron_radius_m, 96))
    feats.append(_Feature("circulating_roadway", ring_area, {"inner_radius_m": spec.apron_radius_m, "outer_radius_m": spec.outer_radius_m}))
    nodes: list[tuple[float, str, str]] = []  # (angle, node id, role)
    edges: list[dict] = []
    drivable = [ring_area]
    for leg in spec.legs:
        med_px = np.array([m[:2] for m in leg.median_px], float)
        half = np.array([m[2] for m in leg.median_px], float)
        median = _px_to_enu(med_px, georef, enu)
        entry, exit_, a_e, a_x = _leg_edges(leg, spec, median, half, c)
        for e, role in ((entry, "entry"), (exit_, "exit")):
            e.update(role=role, leg=leg.name, width_m=w)
            edges.append(e)
        nodes += [(a_e, f"{leg.name}_ring_in", "ring_entry"), (a_x, f"{leg.name}_ring_out", "ring_exit")]
        entry["from"], entry["to"] = f"{leg.name}_far_in", f"{leg.name}_ring_in"
        exit_["from"], exit_["to"] = f"{leg.name}_ring_out", f"{leg.name}_far_out"
        feats.append(_Feature("node", Point(entry["xy"][0]), {"id": entry["from"], "role": "leg_end"}))
        feats.append(_Feature("node", Point(exit_["xy"][-1]), {"id": exit_["to"], "role": "leg_end"}))
        # Splitter island: the median strip from the ring edge outward.
        left, right = offset_polyline(median, half), offset_polyline(median, -half)
        island = Polygon(np.vstack([left, right[::-1]])).difference(Point(c).buffer(spec.outer_radius_m + 0.5, 96))
        feats.append(_Feature("splitter_island", island, {"leg": leg.name}))
        # Crosswalk: a 3 m strip across both carriageways at crosswalk_s_m along the median.
        s = np.concatenate([[0], np.cumsum(np.hypot(*np.diff(median, axis=0).T))])
        p = np.array([np.interp(leg.crosswalk_s_m, s, median[:, i]) for i in (0, 1)])
        t = np.array([np.interp(leg.crosswalk_s_m + 1, s, median[:, i]) for i in (0, 1)]) - p
        t /= np.hypot(*t)
        n = np.array([-t[1], t[0]])
        reach_l = float(np.interp(leg.crosswalk_s_m, s, half)) + leg.entry_lanes * w + 0.5
        reach_r = float(np.interp(leg.crosswalk_s_m, s, half)) + leg.exit_lanes * w + 0.5
        a, b = p + n * reach_l, p - n * reach_r
        feats.append(_Feature("crosswalk", LineString([a, b]).buffer(1.5, cap_style="flat"), {"leg": leg.name, "width_m": 3.0}))
        # Pedestrian path: along the entry-side sidewalk, over the crosswalk, out along the exit side.
        far_l, far_r = a + t * 12.0 + n * 1.5, b + t * 12.0 - n * 1.5
        path = np.array([far_l, a + n * 1.5, a, b, b - n * 1.5, far_r])
        feats.append(_Feature("ped_path", LineString(path), {"id": f"{leg.name}_walk", "leg": leg.name}))
    nodes.sort()
    _check_ring_order(nodes)
    for _, nid, role in nodes:
        a = next(x for x, i, _ in nodes if i == nid)
        feats.append(_Feature("node", Point(c + r_mid * np.array([math.cos(a), math.sin(a)])), {"id": nid, "role": role}))
    for i, (a0, n0, _) in enumerate(nodes):
        a1, n1, _ = nodes[(i + 1) % len(nodes)]
        if a1 <= a0:
            a1 += 2 * math.pi
        edges.append({"id": f"ring_{n0}", "xy": arc(c, r_mid, a0, a1, 1.0), "lanes": 2, "role": "ring",
                      "leg": "", "from": n0, "to": n1, "width_m": w_ring})  # fmt: skip
    for e in edges:
        xy = resample(e["xy"], 1.0)
        props = {k: v for k, v in e.items() if k != "xy"}
        feats.append(_Feature("edge", LineString(xy), props))
        for i in range(e["lanes"]):
            # SUMO lane 0 is the rightmost: offset right of the centre by (lanes - 1 - 2 i) / 2 widths.
            off = -(e["lanes"] - 1 - 2 * i) * e["width_m"] / 2.0
            lane = offset_polyline(xy, off)
            feats.append(_Feature("lane", LineString(lane), {"id": f"{e['id']}_{i}", "edge": e["id"], "index": i,
                                                            "role": e["role"], "leg": e["leg"], "width_m": e["width_m"]}))  # fmt: skip
            if e["role"] != "ring":
                drivable.append(LineString(lane).buffer(e["width_m"] / 2 + 0.05, cap_style="flat"))
    area = unary_union(drivable)
    for f in feats:
        if f.kind == "splitter_island":
            area = area.difference(f.geometry)
    feats.append(_Feature("drivable_area", area, {}))
    feats.insert(0, _Feature("centre", Point(c), {"ring_lane_width_m": w_ring, "ring_mid_radius_m": r_mid,
                                                  "inner_lane_radius_m": r_mid - w_ring / 2,
                                                  "outer_lane_radius_m": r_mid + w_ring / 2}))  # fmt: skip
    return feats


def _to_wgs84(geom, enu):  # noqa: ANN001, ANN202
    """Round-tripped coordinates: ENU metres -> (lon, lat) at 1e-9 degrees (0.1 mm)."""
    import shapely

    def fn(xy: np.ndarray) -> np.ndarray:
        lat, lon, _ = enu.to_wgs84(xy)
        return np.column_stack([np.round(lon, 9), np.round(lat, 9)])

    return shapely.transform(geom, fn)


def features_to_geojson(feats: list[_Feature], enu, basemap_name: str) -> dict:  # noqa: ANN001
    out = []
    for f in feats:
        out.append({"type": "Feature", "geometry": mapping(_to_wgs84(f.geometry, enu)), "properties": {"kind": f.kind, **f.props}})
    return {
        "type": "FeatureCollection",
        "schema": MAP_SCHEMA,
        "origin": {"lat_deg": enu.lat0_deg, "lon_deg": enu.lon0_deg, "h_m": enu.h0_m},
        "source": f"traced on {basemap_name} (see msight_sim.mapbuild.STATE_ELLSWORTH)",
        "features": out,
    }


def write_map(site_yaml: Path, basemap_jpg: Path, out: Path, spec: RoundaboutSpec = STATE_ELLSWORTH) -> dict:
    from msight_shared.site import load_site
    from msight_sim.basemap import load_basemap_georef

    enu = load_site(site_yaml).enu
    georef = load_basemap_georef(basemap_jpg)
    doc = features_to_geojson(build_features(spec, georef, enu), enu, basemap_jpg.name)
    tmp = out.with_suffix(".tmp")
    tmp.write_text(json.dumps(doc, separators=(",", ":")) + "\n", encoding="utf-8")
    tmp.replace(out)
    return doc


def main(argv: list[str] | None = None) -> int:
    """Rebuild sites/state-ellsworth/map.geojson (and optionally an overlay PNG for checking)."""
    from msight_sim.paths import default_basemap, default_site_yaml

    ap = argparse.ArgumentParser(description=main.__doc__)
    ap.add_argument("--site", type=Path, default=default_site_yaml())
    ap.add_argument("--basemap", type=Path, default=default_basemap())
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--overlay", type=Path, default=None, help="also draw the map over the basemap into this PNG")
    args = ap.parse_args(argv)
    out = args.out or args.site.parent / "map.geojson"
    write_map(args.site, args.basemap, out)
    if args.overlay:
        from msight_sim.overlay import draw_map_overlay

        draw_map_overlay(args.site, out, args.basemap, args.overlay)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
