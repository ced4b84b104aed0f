"""The validator's contract: what comes back for each kind of body, inline and in a worker pool."""

from __future__ import annotations

import asyncio
import json

import pytest
from cloudkit import SITE_A, make_list, ndjson

from msight_cloud_gateway.parsing import BadInput
from msight_cloud_gateway.validation import ListMeta, Validator


def run(workers: int, kind: str, body: bytes, max_lists: int = 10):
    async def go():
        v = Validator(workers)
        try:
            await v.start()
            return await v.validate(kind, body, max_lists=max_lists)
        finally:
            await v.aclose()

    return asyncio.run(go())


@pytest.mark.parametrize("workers", [0, 1])
def test_ndjson_lines_are_forwarded_as_received(workers):
    lists = [make_list(SITE_A, s, n_objects=2) for s in (5, 6)]
    items = run(workers, "ndjson", b"\n" + ndjson(lists) + b"\n\n")
    assert [m for m, _ in items] == [
        ListMeta(SITE_A, 5, lists[0].capture_time_ns),
        ListMeta(SITE_A, 6, lists[1].capture_time_ns),
    ]
    assert [p for _, p in items] == [vl.to_wire() for vl in lists]


@pytest.mark.parametrize("workers", [0, 1])
def test_a_pretty_printed_message_is_reserialised_to_one_line(workers):
    vl = make_list(SITE_A, 9, n_objects=1)
    pretty = json.dumps(json.loads(vl.to_wire()), indent=2).encode()
    ((meta, payload),) = run(workers, "one", pretty)
    assert meta.seq == 9 and b"\n" not in payload and json.loads(payload) == json.loads(vl.to_wire())


@pytest.mark.parametrize("workers", [0, 1])
@pytest.mark.parametrize(("kind", "body", "status"), [
    ("ndjson", b"", 422), ("ndjson", b"{]", 422), ("json", b'{"lists": "x"}', 422), ("one", b"[]", 422),
    ("ndjson", ndjson([make_list(SITE_A, s, n_objects=0) for s in range(11)]), 413),
])  # fmt: skip
def test_bad_bodies_raise_bad_input(workers, kind, body, status):
    with pytest.raises(BadInput) as info:
        run(workers, kind, body)
    assert info.value.status_code == status and info.value.message


def test_a_killed_worker_costs_at_most_its_pending_bodies_and_is_replaced():
    import os
    import signal

    body = ndjson([make_list(SITE_A, 1, n_objects=2)])

    async def go():
        v = Validator(1)
        await v.start()
        try:
            (old,) = v.pids()
            os.kill(old, signal.SIGKILL)
            try:  # written before the death was noticed: 503 (the edge resends), else validated
                await v.validate("ndjson", body, max_lists=10)
            except BadInput as exc:
                assert exc.status_code == 503
            for _ in range(200):
                if v.pids() and v.pids()[0] != old:
                    break
                await asyncio.sleep(0.05)
            (new,) = v.pids()
            assert new != old
            ((meta, _),) = await v.validate("ndjson", body, max_lists=10)
            assert meta.seq == 1
            return new
        finally:
            await v.aclose()

    new = asyncio.run(go())
    with pytest.raises(ProcessLookupError):  # aclose stopped the replacement too
        os.kill(new, 0)


def test_workers_outlive_a_group_sigterm_and_end_when_the_gateway_closes_them():
    import os
    import signal

    body = ndjson([make_list(SITE_A, 2, n_objects=2)])

    async def go():
        v = Validator(1)
        await v.start()
        try:
            (pid,) = v.pids()
            os.kill(pid, signal.SIGTERM)  # what ``msight up`` sends to the gateway's process group
            await asyncio.sleep(0.3)
            assert v.pids() == [pid]  # not dead, not replaced
            ((meta, _),) = await v.validate("ndjson", body, max_lists=10)
            assert meta.seq == 2
            return pid
        finally:
            await v.aclose()

    pid = asyncio.run(go())
    with pytest.raises(ProcessLookupError):  # stdin closed: it ended
        os.kill(pid, 0)


def test_a_slow_stream_client_loses_its_oldest_lists_only():
    from msight_cloud_gateway.fanout import StreamClient

    drops: list[int] = []
    client = StreamClient("s", asyncio.Queue(maxsize=3), on_drop=lambda: drops.append(1))
    for i in range(5):
        client.offer(b"%d" % i)
    got = [client.queue.get_nowait() for _ in range(client.queue.qsize())]
    assert got == [b"2", b"3", b"4"] and client.dropped == 2 and len(drops) == 2


def test_a_replacement_started_while_closing_does_not_outlive_aclose():
    """A worker dies just before the gateway stops: its replacement, still starting when aclose
    runs, is stopped too (it was left running, unseen by aclose, for as long as the gateway lived)."""
    import os
    import signal

    async def go():
        others = children(os.getpid())  # e.g. the session's SeaweedFS
        v = Validator(1)
        await v.start()
        (old,) = v.pids()
        os.kill(old, signal.SIGKILL)
        for _ in range(200):  # the replacement's process exists, still importing
            if children(os.getpid()) - others - {old}:
                break
            await asyncio.sleep(0.01)
        fresh = children(os.getpid()) - others - {old}
        assert fresh, "no replacement was started"
        await v.aclose()
        return fresh

    for pid in asyncio.run(go()):
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)


def children(pid: int) -> set[int]:
    from pathlib import Path

    return {int(c) for task in Path(f"/proc/{pid}/task").iterdir() for c in (task / "children").read_text().split()}
