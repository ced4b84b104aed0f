"""``GET /v1/tracks/{site}/{track_id}``: one track's trajectory (default: the last 24 hours)."""

from __future__ import annotations

import time
from datetime import UTC, datetime, timedelta
from typing import Annotated

from fastapi import APIRouter, Header, HTTPException, Path, Response

from msight_shared.contracts import ID_PATTERN
from msight_trajectory_api.deps import FormatParam, OptTimeParam, StateDep, wants_geojson, window_ns
from msight_trajectory_api.engine import ObjectUnreadable, StorageUnavailable, paginate
from msight_trajectory_api.engine import Query as TrajQuery
from msight_trajectory_api.render import GEOJSON, TrajectoryOut, track_geojson, track_json

router = APIRouter(tags=["tracks"])


@router.get(
    "/v1/tracks/{site}/{track_id}",
    summary="One track's points in [start, end) (default: the last track_default_window_s)",
    response_model=TrajectoryOut,
    responses={200: {"content": {GEOJSON: {}}}, 404: {}, 422: {}, 502: {}, 503: {}},
)
def get_track(
    state: StateDep,
    site: Annotated[str, Path(pattern=ID_PATTERN)],
    track_id: Annotated[int, Path(ge=0, lt=2**32)],
    start: OptTimeParam = None,
    end: OptTimeParam = None,
    format: FormatParam = None,
    accept: Annotated[str | None, Header()] = None,
) -> Response:
    s = state.settings
    end = end or datetime.now(tz=UTC)
    try:
        start = start or end - timedelta(seconds=s.track_default_window_s)
    except OverflowError:  # end within the default window of year 1
        raise HTTPException(422, "end is too early for the default window; give start too") from None
    start_ns, end_ns = window_ns(start, end, max(s.max_window_s, s.track_default_window_s))
    t0 = time.perf_counter()
    try:
        table, skipped = state.store.points(TrajQuery(site=site, start_ns=start_ns, end_ns=end_ns, track_id=track_id))
    except StorageUnavailable as exc:
        state.metrics.queries.labels("tracks", "unavailable").inc()
        raise HTTPException(503, f"trajectory storage unavailable: {exc}") from None
    except ObjectUnreadable as exc:
        state.metrics.queries.labels("tracks", "unreadable").inc()
        raise HTTPException(502, f"an archived trajectory object could not be read: {exc}") from None
    if skipped:
        state.metrics.skipped.inc(skipped)
    page, _ = paginate(table, after_track=None, limit=1)
    state.metrics.latency.labels("tracks").observe(time.perf_counter() - t0)
    if not len(page):
        state.metrics.queries.labels("tracks", "not_found").inc()
        raise HTTPException(404, f"no points of track {track_id} at {site} in the window")
    state.metrics.queries.labels("tracks", "ok").inc()
    if wants_geojson(format, accept):
        return Response(track_geojson(site, page), media_type=GEOJSON)
    return Response(track_json(site, page), media_type="application/json")
