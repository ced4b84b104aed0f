"""``GET /v1/trajectories``: tracks of one site in a time window, optionally in a bbox and of some classes."""

from __future__ import annotations

import time
from typing import Annotated

from fastapi import APIRouter, Header, HTTPException, Query, Response

from msight_trajectory_api import cursor as cursors
from msight_trajectory_api.deps import (
    BBoxDep,
    ClassesDep,
    FormatParam,
    SiteParam,
    StateDep,
    TimeParam,
    wants_geojson,
    window_ns,
)
from msight_trajectory_api.engine import ObjectUnreadable, StorageUnavailable, paginate
from msight_trajectory_api.engine import Query as TrajQuery
from msight_trajectory_api.render import GEOJSON, TrajectoryPage, page_geojson, page_json

router = APIRouter(tags=["trajectories"])


@router.get(
    "/v1/trajectories",
    summary="Trajectories of one site in [start, end), paged by track id",
    response_model=TrajectoryPage,
    responses={200: {"content": {GEOJSON: {}}}, 422: {}, 502: {}, 503: {}},
)
def get_trajectories(
    state: StateDep,
    site: SiteParam,
    start: TimeParam,
    end: TimeParam,
    bbox: BBoxDep,
    classes: ClassesDep,
    limit: Annotated[int | None, Query(ge=1, description="tracks per page")] = None,
    cursor: Annotated[str | None, Query(max_length=200, description="next_cursor of the previous page")] = None,
    format: FormatParam = None,
    accept: Annotated[str | None, Header()] = None,
) -> Response:
    s = state.settings
    limit = limit or s.default_limit
    if limit > s.max_limit:
        raise HTTPException(422, f"limit {limit} exceeds the maximum of {s.max_limit}")
    start_ns, end_ns = window_ns(start, end, s.max_window_s)
    parts = (site, start_ns, end_ns, bbox, classes)
    try:
        after = cursors.decode(cursor, parts) if cursor else None
    except ValueError as exc:
        raise HTTPException(422, f"cursor: {exc}") from None
    # The cursor is part of the scan's filter: a later page reads only the tracks after it.
    query = TrajQuery(site=site, start_ns=start_ns, end_ns=end_ns, bbox=bbox, classes=classes, after_track=after,
                      max_tracks=limit)  # fmt: skip
    t0 = time.perf_counter()
    try:
        table, skipped = state.store.points(query)
    except StorageUnavailable as exc:
        state.metrics.queries.labels("trajectories", "unavailable").inc()
        raise HTTPException(503, f"trajectory storage unavailable: {exc}") from None
    except ObjectUnreadable as exc:
        state.metrics.queries.labels("trajectories", "unreadable").inc()
        raise HTTPException(502, f"an archived trajectory object could not be read: {exc}") from None
    if skipped:
        state.metrics.skipped.inc(skipped)
    page, last = paginate(table, after_track=after, limit=limit)
    next_cursor = cursors.encode(last, parts) if last is not None else None
    state.metrics.latency.labels("trajectories").observe(time.perf_counter() - t0)
    state.metrics.queries.labels("trajectories", "ok").inc()
    if wants_geojson(format, accept):
        return Response(page_geojson(site=site, page=page, next_cursor=next_cursor), media_type=GEOJSON)
    body = page_json(site=site, start_ns=start_ns, end_ns=end_ns, page=page, next_cursor=next_cursor)
    return Response(body, media_type="application/json")
