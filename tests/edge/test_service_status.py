"""The edge service's status queryable (``EdgeService.status`` and its zenoh callback)."""

from __future__ import annotations

import json
import sys
import threading
from pathlib import Path

import pytest

from msight_edge_perception.service import EdgeService
from msight_edge_perception.settings import EdgeSettings
from msight_shared.presence import answer_status

SITE = Path(__file__).resolve().parents[2] / "sites" / "state-ellsworth" / "site.yaml"
STAGES = ("detect", "localize", "fuse", "track", "predict", "encode", "latency", "frame_age", "skew")


@pytest.fixture(scope="module")
def service() -> EdgeService:
    return EdgeService(EdgeSettings(site=SITE))


def test_status_is_json_while_the_cycle_thread_adds_stages(service: EdgeService) -> None:
    """The cycle thread adds a stage's key the first time it runs (latency, frame_age and skew come
    with the first frames); a query then iterating the totals raised 'dictionary changed size'."""
    errors: list[BaseException] = []
    done = threading.Event()

    def query() -> None:
        while not done.is_set():
            try:
                json.dumps(service.status())
            except Exception as exc:  # noqa: BLE001 - reported by the test
                errors.append(exc)
                return

    old = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)
    t = threading.Thread(target=query, daemon=True)
    t.start()
    try:
        totals = service.counters.stage_totals_ms
        for _ in range(5000):
            totals.clear()  # each round adds every key anew, as the first cycles do
            for k in STAGES:
                totals[k] = totals.get(k, 0.0) + 1.0
            if errors:
                break
    finally:
        done.set()
        t.join(5)
        sys.setswitchinterval(old)
        service.counters.stage_totals_ms.clear()
    assert not errors, errors[0]


class _Query:
    def __init__(self) -> None:
        self.ok: list[tuple[str, str]] = []
        self.err: list[str] = []

    def reply(self, key: str, payload: str) -> None:
        self.ok.append((key, payload))

    def reply_err(self, payload: str) -> None:
        self.err.append(payload)

    def drop(self) -> None:
        self.dropped = True


def test_a_status_that_fails_is_answered_as_an_error(service: EdgeService) -> None:
    q = _Query()
    answer_status(q, "msight/s/status/edge-perception", service.status)
    assert len(q.ok) == 1 and json.loads(q.ok[0][1])["site"] == "state-ellsworth" and not q.err

    def broken() -> dict:
        raise RuntimeError("boom")

    q = _Query()
    answer_status(q, "msight/s/status/edge-perception", broken)  # zenoh dropped the query when this raised
    assert not q.ok and q.err == ["status failed: boom"]
