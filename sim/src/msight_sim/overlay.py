"""Draw the lane map (and optionally SUMO lanes) over the basemap, for checking by eye."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from msight_shared.site import load_site
from msight_sim.basemap import load_basemap
from msight_sim.roadmap import load_map

_COLOURS = {"ring": (0, 255, 255), "entry": (0, 200, 0), "exit": (255, 80, 0)}


def draw_map_overlay(site_yaml: Path, map_path: Path, basemap_jpg: Path, out_png: Path,
                     extra_lines: dict[str, np.ndarray] | None = None, scale: float = 1.0) -> None:  # fmt: skip
    """Lanes (by role), areas (outlines) and ``extra_lines`` (ENU polylines, magenta) over the basemap."""
    import cv2

    enu = load_site(site_yaml).enu
    bm = load_basemap(basemap_jpg, enu)
    rm = load_map(map_path, enu)
    img = cv2.resize(bm.image_bgr, None, fx=scale, fy=scale, interpolation=cv2.INTER_CUBIC)

    def pts(xy: np.ndarray) -> np.ndarray:
        return np.round(bm.px_of(xy) * scale * 8).astype(np.int32).reshape(-1, 1, 2)

    for kind, polys in rm.areas.items():
        colour = {"splitter_island": (255, 0, 255), "crosswalk": (255, 255, 255), "central_island": (0, 128, 0)}.get(kind)
        if colour is None:
            continue
        for poly in polys:
            for g in getattr(poly, "geoms", [poly]):
                cv2.polylines(img, [pts(np.array(g.exterior.coords))], True, colour, 1, cv2.LINE_AA, shift=3)
    for lane in rm.lanes.values():
        cv2.polylines(img, [pts(lane.xy)], False, _COLOURS[lane.role], 1, cv2.LINE_AA, shift=3)
    for xy in (extra_lines or {}).values():
        cv2.polylines(img, [pts(xy)], False, (255, 0, 255), 1, cv2.LINE_AA, shift=3)
    for path in rm.ped_paths.values():
        cv2.polylines(img, [pts(path)], False, (0, 0, 255), 1, cv2.LINE_AA, shift=3)
    for xy, _ in rm.nodes.values():
        p = bm.px_of(xy) * scale
        cv2.circle(img, (int(p[0]), int(p[1])), 3, (0, 0, 255), -1)
    cv2.imwrite(str(out_png), img)
