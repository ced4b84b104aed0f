"""Spool and idempotency window: recovery from every crash point, in-process (no services needed)."""

from __future__ import annotations

import errno
import json
import os
import time

import pytest
from cloudkit import SITE_A, make_list

from msight_cloud_gateway import spool as spool_module
from msight_cloud_gateway.dedup import SeqWindow, Verdict
from msight_cloud_gateway.spool import SegmentName, Spool, read_index

MINUTE_NS = 60 * 10**9


def spool(tmp_path, boot="b1", **kw) -> Spool:
    return Spool(tmp_path, boot=boot, max_segment_bytes=kw.get("max_bytes", 10**8), max_open=kw.get("max_open", 8))


def test_crash_with_open_segment_and_torn_line_recovers_every_whole_list(tmp_path):
    s = spool(tmp_path)
    t = (time.time_ns() // MINUTE_NS - 5) * MINUTE_NS
    for seq in range(10):
        vl = make_list(SITE_A, seq, n_objects=1, t_ns=t + seq)
        s.append(SITE_A, vl.capture_time_ns, seq, vl.to_wire())
    (path,) = list(s.open_dir.glob("*.jsonl"))
    with open(path, "ab") as fh:
        fh.write(b'{"schema_version":1,"site_id":"site-a","seq":10,')  # killed mid-write
    s2 = spool(tmp_path, boot="b2")  # the next start (the first never closed anything)
    entries = s2.recover()
    assert sorted(seq for _, seq, _ in entries) == list(range(10))
    ready = s2.ready_segments()
    assert len(ready) == 1 and ready[0].read_bytes().count(b"\n") == 10 and ready[0].read_bytes().endswith(b"\n")
    assert [seq for seq, _ in read_index(ready[0].with_suffix(".idx"))] == list(range(10))


def test_uploaded_but_not_deleted_is_uploaded_again_not_lost(tmp_path):
    s = spool(tmp_path)
    t = (time.time_ns() // MINUTE_NS - 5) * MINUTE_NS
    s.append(SITE_A, t, 1, make_list(SITE_A, 1, n_objects=1, t_ns=t).to_wire())
    s.close_all()
    (seg,) = s.ready_segments()
    os.replace(seg.with_suffix(".idx"), s.done_dir / seg.with_suffix(".idx").name)  # crash inside mark_uploaded
    s2 = spool(tmp_path, boot="b2")
    assert [seq for _, seq, _ in s2.recover()] == [1]
    assert s2.ready_segments() == [seg] and seg.with_suffix(".idx").exists()


def disk_full_after(monkeypatch, n_bytes: int) -> None:
    """The next write gets ``n_bytes`` onto the disk, then ENOSPC; later writes work (space freed)."""
    real_write = os.write
    budget = [n_bytes]

    def write(fd: int, data) -> int:
        if budget[0] is None:
            return real_write(fd, data)
        if budget[0] == 0:
            budget[0] = None
            raise OSError(errno.ENOSPC, "No space left on device")
        n = real_write(fd, bytes(data[: budget[0]]))
        budget[0] -= n
        return n

    monkeypatch.setattr(spool_module.os, "write", write)


@pytest.mark.parametrize("torn_bytes", [0, 30])
def test_a_failed_write_leaves_no_torn_bytes_for_the_resend_to_stick_to(tmp_path, monkeypatch, torn_bytes):
    s = spool(tmp_path)
    t = (time.time_ns() // MINUTE_NS - 5) * MINUTE_NS
    wire = [make_list(SITE_A, seq, n_objects=1, t_ns=t + seq).to_wire() for seq in range(3)]
    s.append(SITE_A, t, 0, wire[0])
    disk_full_after(monkeypatch, torn_bytes)
    with pytest.raises(OSError):
        s.append(SITE_A, t + 1, 1, wire[1])  # the request fails: the edge resends seq 1
    s.append(SITE_A, t + 1, 1, wire[1])
    s.append(SITE_A, t + 2, 2, wire[2])
    s.close_all()
    (seg,) = s.ready_segments()
    assert [json.loads(line)["seq"] for line in seg.read_bytes().splitlines()] == [0, 1, 2]
    assert [seq for seq, _ in read_index(seg.with_suffix(".idx"))] == [0, 1, 2]


def test_a_failed_first_write_leaves_no_empty_segment(tmp_path, monkeypatch):
    s = spool(tmp_path)
    t = (time.time_ns() // MINUTE_NS - 5) * MINUTE_NS
    disk_full_after(monkeypatch, 10)
    with pytest.raises(OSError):
        s.append(SITE_A, t, 0, make_list(SITE_A, 0, n_objects=1, t_ns=t).to_wire())
    assert s.pending() == (0, 0) and not any(s.open_dir.iterdir())
    assert s.close_all() == 0


def test_segments_split_by_site_minute_and_size(tmp_path):
    line = make_list(SITE_A, 0, n_objects=1).to_wire()
    s = spool(tmp_path, max_bytes=3 * (len(line) + 1))
    t = (time.time_ns() // MINUTE_NS - 5) * MINUTE_NS
    for seq in range(7):
        s.append(SITE_A, t, seq, line)  # 3 per part: parts 0, 1 closed, 2 open
    s.append(SITE_A, t + MINUTE_NS, 7, line)
    s.append("site-b", t, 0, line)
    s.close_all()
    names = sorted(
        (SegmentName.parse(p.stem) for p in s.ready_segments()), key=lambda n: (n.site, n.minute_label, n.part)
    )
    assert [(n.site, n.part) for n in names] == [
        ("site-a", 0),
        ("site-a", 1),
        ("site-a", 2),
        ("site-a", 0),
        ("site-b", 0),
    ]
    assert len({n.minute_label for n in names if n.site == SITE_A}) == 2
    keys = {n.object_key("raw") for n in names}
    assert len(keys) == 5  # every part its own object


def test_close_due_waits_for_the_minute_to_end_and_go_idle(tmp_path):
    s = spool(tmp_path)
    now = time.time_ns()
    s.append(SITE_A, now, 1, b"{}")
    assert s.close_due(now_ns=now, grace_s=0.0, idle_s=0.0) == 0  # its minute is not over
    later = (now // MINUTE_NS + 1) * MINUTE_NS + 10**9
    assert s.close_due(now_ns=later, grace_s=5.0, idle_s=0.0) == 0  # within the grace
    assert s.close_due(now_ns=later, grace_s=0.5, idle_s=3600.0) == 0  # written too recently
    assert s.close_due(now_ns=later, grace_s=0.5, idle_s=0.0) == 1


@pytest.mark.parametrize(("ops", "expected"), [
    ([("add", 1, 10), ("check", 1, 10)], (Verdict.DUPLICATE, False)),
    ([("add", 1, 10), ("check", 1, 11)], (Verdict.NEW, True)),  # the seq reused (edge restarted): stored
    ([("add", 1, 10), ("add", 1, 11), ("check", 1, 10)], (Verdict.DUPLICATE, False)),  # both remembered
    ([("add", 1, 10), ("check", 2, 10)], (Verdict.NEW, False)),
    ([("add", s, s) for s in range(5)] + [("check", 0, 0)], (Verdict.NEW, False)),  # evicted: capacity 4
    ([("add", s, s) for s in range(5)] + [("check", 1, 1)], (Verdict.DUPLICATE, False)),
])  # fmt: skip
def test_seq_window(ops, expected):
    w = SeqWindow(4)
    verdict = None
    for op, seq, cap in ops:
        if op == "add":
            w.add(SITE_A, seq, cap)
        else:
            verdict = w.check(SITE_A, seq, cap)
    assert verdict == expected
    assert w.check("other-site", 1, 10) == (Verdict.NEW, False)


def two_segments(tmp_path) -> Spool:
    """Two closed segments of three lists each, the first one uploaded (its index in done/)."""
    s = spool(tmp_path)
    t = (time.time_ns() // MINUTE_NS - 5) * MINUTE_NS
    for seq in range(6):
        s.append(SITE_A, t + (seq // 3) * MINUTE_NS, seq, make_list(SITE_A, seq, n_objects=1, t_ns=t).to_wire())
    s.close_all()
    s.mark_uploaded(s.ready_segments()[0])
    return s


@pytest.mark.parametrize(("folder", "keep_bytes", "expected_seqs"), [
    ("ready", 7, [0, 1, 2, 3, 4, 5]),  # rebuilt from its segment
    ("ready", 24, [0, 1, 2, 3, 4, 5]),  # a whole int64 too few
    ("ready", 0, [0, 1, 2, 3, 4, 5]),
    ("done", 3, [3, 4, 5]),  # skipped: only the idempotency window loses it
])  # fmt: skip
def test_a_corrupt_index_does_not_stop_the_start(tmp_path, folder, keep_bytes, expected_seqs):
    two_segments(tmp_path)
    (idx,) = (tmp_path / folder).glob("*.idx")
    idx.write_bytes(idx.read_bytes()[:keep_bytes])
    s2 = spool(tmp_path, boot="b2")
    assert sorted(seq for _, seq, _ in s2.recover()) == expected_seqs
    (ready,) = s2.ready_segments()
    assert [seq for seq, _ in read_index(ready.with_suffix(".idx"))] == [3, 4, 5]


def test_a_stray_file_is_left_alone_and_leftover_temporaries_are_removed(tmp_path):
    s = two_segments(tmp_path)
    (seg,) = s.ready_segments()
    for name in ("a-stray.jsonl", "notes.jsonl", "x.y.z.jsonl", "x.y.z.w.jsonl", "a.idx"):
        (s.ready_dir / name).write_text("{}\n")
    (s.open_dir / "b-stray.jsonl").write_text("{}\n")
    tmp = s.ready_dir / f"{seg.stem}.idx.tmp"
    tmp.write_bytes(b"x" * 5)
    s2 = spool(tmp_path, boot="b2")
    assert sorted(seq for _, seq, _ in s2.recover()) == list(range(6))
    assert s2.ready_segments() == [seg] and s2.pending()[0] == 1
    assert not tmp.exists()
    assert sorted(p.name for p in s2.ready_dir.iterdir()) == sorted(
        ["a-stray.jsonl", "notes.jsonl", "x.y.z.jsonl", "x.y.z.w.jsonl", "a.idx", seg.name, f"{seg.stem}.idx"]
    )
    assert (s2.open_dir / "b-stray.jsonl").exists()


@pytest.mark.parametrize(
    "stem", ["a-stray", "s.20250101T0000.b", "s.2025.b.00000", "s.20250101T0000.b.x", ".20250101T0000.b.00001"]
)
def test_segment_name_parse_refuses_what_is_not_a_segment(stem):
    with pytest.raises(ValueError, match="not a segment name"):
        SegmentName.parse(stem)


def test_a_segment_being_closed_is_still_pending(tmp_path, monkeypatch):
    """A segment is closed outside the lock (fsync, index, rename into ready/). ``pending`` read
    0 in that window, and the gateway's spool gauge told a waiter all was in storage while the
    segment had not even reached ready/ (a restart test then found its last lists missing)."""
    import threading

    s = spool(tmp_path)
    t = (time.time_ns() // MINUTE_NS - 5) * MINUTE_NS
    vl = make_list(SITE_A, 1, n_objects=1, t_ns=t)
    s.append(SITE_A, vl.capture_time_ns, 1, vl.to_wire())
    entered, release = threading.Event(), threading.Event()
    real_fsync = os.fsync

    def slow_fsync(fd: int) -> None:  # holds the close in its window, as a slow disk does
        entered.set()
        release.wait(5)
        real_fsync(fd)

    monkeypatch.setattr(spool_module.os, "fsync", slow_fsync)
    closer = threading.Thread(target=s.close_all)
    closer.start()
    try:
        assert entered.wait(5)
        assert s.pending()[0] >= 1, "a segment on its way to ready/ was not pending"
    finally:
        release.set()
        closer.join(5)
    assert s.pending()[0] == 1 and len(s.ready_segments()) == 1
