"""FastAPI dependencies as ``Annotated`` aliases, and the shared query parameters."""

from __future__ import annotations

from datetime import UTC, datetime
from typing import Annotated

from fastapi import Depends, HTTPException, Query
from starlette.requests import HTTPConnection

from msight_shared.contracts import ID_PATTERN, ObjectClass
from msight_trajectory_api.engine import BBox
from msight_trajectory_api.state import ApiState


def get_state(conn: HTTPConnection) -> ApiState:
    return conn.app.state.api  # type: ignore[no-any-return]


StateDep = Annotated[ApiState, Depends(get_state)]
SiteParam = Annotated[str, Query(pattern=ID_PATTERN, description="site id")]
TimeParam = Annotated[datetime, Query(description="ISO 8601 (UTC if no offset) or Unix seconds")]
OptTimeParam = Annotated[datetime | None, Query(description="ISO 8601 (UTC if no offset) or Unix seconds")]
FormatParam = Annotated[
    str | None,
    Query(pattern="^(json|geojson)$", description="json (default) or geojson; or send Accept: application/geo+json"),
]


def to_ns(value: datetime) -> int:
    if value.tzinfo is None:
        value = value.replace(tzinfo=UTC)
    return int(value.timestamp() * 1_000_000) * 1000


# The UTC span the archive's hour partitions can name (``datetime`` ends at years 1 and 9999): an
# offset can push a valid-looking local time outside it (0001-01-01T00:00+01:00).
FIRST_NS = to_ns(datetime(1, 1, 1, tzinfo=UTC))
LAST_NS = to_ns(datetime(9999, 12, 31, 23, tzinfo=UTC))  # the start of the last hour partition


def window_ns(start: datetime, end: datetime, max_window_s: float) -> tuple[int, int]:
    start_ns, end_ns = to_ns(start), to_ns(end)
    if not (FIRST_NS <= start_ns and end_ns <= LAST_NS):
        raise HTTPException(422, "start and end must lie within the years 1 to 9999, UTC")
    if end_ns <= start_ns:
        raise HTTPException(422, "end must be after start")
    if end_ns - start_ns > max_window_s * 1e9:
        raise HTTPException(
            422, f"window of {(end_ns - start_ns) / 1e9:.0f} s exceeds the maximum of {max_window_s:.0f} s"
        )
    return start_ns, end_ns


def parse_bbox(
    bbox: Annotated[str | None, Query(description="min_lon,min_lat,max_lon,max_lat (WGS84 degrees)")] = None,
) -> BBox | None:
    if bbox is None:
        return None
    try:
        return BBox.parse(bbox)
    except ValueError as exc:
        raise HTTPException(422, f"bbox: {exc}") from None


def parse_classes(
    object_class: Annotated[str | None, Query(alias="class", description="comma-separated object classes")] = None,
) -> tuple[str, ...]:
    if object_class is None:
        return ()
    wanted = tuple(sorted({c.strip() for c in object_class.split(",") if c.strip()}))
    known = {c.value for c in ObjectClass}
    unknown = [c for c in wanted if c not in known]
    if unknown or not wanted:
        raise HTTPException(422, f"class: unknown {unknown or object_class!r}; use one or more of {sorted(known)}")
    return wanted


BBoxDep = Annotated[BBox | None, Depends(parse_bbox)]
ClassesDep = Annotated[tuple[str, ...], Depends(parse_classes)]


def wants_geojson(fmt: str | None, accept: str | None) -> bool:
    if fmt is not None:
        return fmt == "geojson"
    return accept is not None and "application/geo+json" in accept
