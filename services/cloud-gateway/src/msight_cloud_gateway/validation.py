"""Validation off the event loop: worker processes check lists against the wire contract.

``VehicleList.model_validate_json`` is most of the gateway's CPU per list (~0.15 ms for 30
objects with predictions), and it holds the GIL, so one process tops out at one core. With
``validation_workers >= 1`` request bodies are validated in separate processes (spawned, never
forked: the parent runs zenoh threads) while the event loop keeps doing I/O, dedup, the spool
and the zenoh puts. Workers return only what the gateway needs (site, seq, capture time); the
bytes that are spooled and published are the validated input lines themselves.

Raising ``validation_workers`` helps only while there is an idle core; each request pays one
inter-process round trip (~0.1-0.3 ms).
"""

from __future__ import annotations

import asyncio
import multiprocessing
from concurrent.futures import ProcessPoolExecutor
from typing import NamedTuple

from msight_cloud_gateway.parsing import BadInput, parse_json_batch, parse_one, split_ndjson


class ListMeta(NamedTuple):
    """The fields of a validated VehicleList that the gateway acts on."""

    site_id: str
    seq: int
    capture_time_ns: int


Item = tuple[ListMeta, bytes]
Answer = tuple  # ("ok", [(site, seq, capture_ns, payload | None)]) or ("bad", status, reason, message)


def validate_body(kind: str, body: bytes, max_lists: int) -> Answer:
    """Validate a body (``kind``: ndjson, json or one); runs in a worker, answers in plain tuples.

    A line forwarded as received comes back as None (no bytes pickled back); only a list that had
    to be re-serialised (JSON batches, multi-line messages) carries its new bytes.
    """
    try:
        if kind == "json":
            return (
                "ok",
                [(vl.site_id, vl.seq, vl.capture_time_ns, p) for vl, p in parse_json_batch(body, max_lists=max_lists)],
            )
        lines = split_ndjson(body, max_lists=max_lists) if kind == "ndjson" else [body.strip()]
        out = []
        for i, line in enumerate(lines):
            vl, payload = parse_one(line, f"line {i + 1}" if kind == "ndjson" else "")
            out.append((vl.site_id, vl.seq, vl.capture_time_ns, None if payload == line else payload))
        return ("ok", out)
    except BadInput as exc:
        return ("bad", exc.status_code, exc.reason, exc.message)


def _warm() -> int:
    return 1


class Validator:
    """Validates request bodies inline (``workers == 0``) or in a process pool."""

    def __init__(self, workers: int) -> None:
        self.workers = workers
        self._pool: ProcessPoolExecutor | None = None
        if workers > 0:
            self._pool = ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"))

    async def start(self) -> None:
        if self._pool is not None:  # import the contracts in every worker before the first request
            loop = asyncio.get_running_loop()
            await asyncio.gather(*(loop.run_in_executor(self._pool, _warm) for _ in range(self.workers)))

    async def validate(self, kind: str, body: bytes, *, max_lists: int) -> list[Item]:
        """Validated items of a body (``kind``: ndjson, json or one); raises BadInput."""
        if self._pool is None:
            answer = validate_body(kind, body, max_lists)
        else:
            answer = await asyncio.get_running_loop().run_in_executor(self._pool, validate_body, kind, body, max_lists)
        if answer[0] == "bad":
            _, status, reason, message = answer
            raise BadInput(status, reason, message)
        items = answer[1]
        lines: list[bytes] = []
        if any(p is None for *_, p in items):
            lines = split_ndjson(body, max_lists=max_lists) if kind == "ndjson" else [body.strip()]
        out: list[Item] = []
        for i, (site, seq, capture_ns, payload) in enumerate(items):
            out.append((ListMeta(site, seq, capture_ns), payload if payload is not None else lines[i]))
        return out

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)
