"""The archiver's journal (its durable copy of an open hour) reads back every list it holds."""

from __future__ import annotations

import os
import resource
import signal
import time

import pytest
from cloudkit import SITE_A, make_list

from msight_archiver.store import HourStore
from msight_shared.contracts import VehicleList


def test_a_list_with_a_bare_cr_survives_the_journal(tmp_path):
    """JSON allows CR as whitespace and the fan-out forwards lists as they were sent; the journal
    was split with bytes.splitlines(), which also splits at a CR, so such a list vanished from an
    hour reloaded after a restart (its rewrite then dropped it from the Parquet too)."""
    t_ns = (time.time_ns() // 3_600_000_000_000) * 3_600_000_000_000 + 10**9
    plain = make_list(SITE_A, 1, t_ns=t_ns)
    with_cr = make_list(SITE_A, 2, t_ns=t_ns + 10**9).to_wire().replace(b',"seq"', b',\r"seq"')
    store = HourStore(tmp_path, writer="test")
    store.add(plain, plain.to_wire())
    store.add(VehicleList.from_wire(with_cr), with_cr)
    store.close()

    again = HourStore(tmp_path, writer="test")
    entries = again.recover()
    assert sorted(seq for _, seq, _ in entries) == [1, 2]
    again.close()


def test_a_list_after_a_full_disk_survives_the_journal(tmp_path):
    """A write that fails half way (disk full) left half a line in the journal; the next list was
    appended to it, so both read back as one unreadable line and a list counted as archived
    vanished at the next start. The file-size limit gives a real short write, as a full disk does."""
    t_ns = (time.time_ns() // 3_600_000_000_000) * 3_600_000_000_000 + 10**9
    lists = [make_list(SITE_A, s, n_objects=3, t_ns=t_ns + s * 10**8) for s in range(3)]
    store = HourStore(tmp_path, writer="test")
    store.add(lists[0], lists[0].to_wire())
    line = len(lists[0].to_wire()) + 1
    soft, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
    old_handler = signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # EFBIG instead of a killed process
    try:
        resource.setrlimit(resource.RLIMIT_FSIZE, (line + line // 2, hard))
        with pytest.raises(OSError):
            store.add(lists[1], lists[1].to_wire())
    finally:
        resource.setrlimit(resource.RLIMIT_FSIZE, (soft, hard))
        signal.signal(signal.SIGXFSZ, old_handler)
    store.add(lists[2], lists[2].to_wire())  # the disk has room again
    store.close()

    again = HourStore(tmp_path, writer="test")
    assert sorted(seq for _, seq, _ in again.recover()) == [0, 2]
    again.close()


def _closed_hour(tmp_path, n: int = 3) -> tuple[HourStore, list[VehicleList]]:
    """A store with one hour of ``n`` lists that ended hours ago and is written out."""
    t_ns = (time.time_ns() // 3_600_000_000_000 - 3) * 3_600_000_000_000
    lists = [make_list(SITE_A, s, n_objects=2, t_ns=t_ns + s * 10**8) for s in range(n)]
    store = HourStore(tmp_path, writer="test")
    for vl in lists:
        store.add(vl, vl.to_wire())
    for h in store.dirty():
        h.dirty = False  # as after a flush
    return store, lists


def test_a_full_disk_while_closing_an_hour_keeps_it_and_the_next_start(tmp_path):
    """Closing an hour writes its index; a disk full there left a torn index (the next start then
    stopped at a ValueError, every start after it too) and dropped the hour from memory although
    its journal stayed in open/."""
    store, lists = _closed_hour(tmp_path)
    soft, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
    old_handler = signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    try:
        resource.setrlimit(resource.RLIMIT_FSIZE, (20, hard))  # the 48-byte index does not fit
        with pytest.raises(OSError):
            store.evict_closed(now_ns=time.time_ns(), grace_s=0.0)
    finally:
        resource.setrlimit(resource.RLIMIT_FSIZE, (soft, hard))
        signal.signal(signal.SIGXFSZ, old_handler)
    assert store.evict_closed(now_ns=time.time_ns(), grace_s=0.0) == 1  # retried once there is room
    store.close()

    again = HourStore(tmp_path, writer="test")
    assert sorted(seq for _, seq, _ in again.recover()) == [vl.seq for vl in lists]
    again.close()


def test_a_torn_or_empty_index_is_rebuilt_from_its_journal(tmp_path):
    """An index torn (or empty) by a crash stopped the next start (ValueError), or, empty, let a
    replayed list of that hour in a second time."""
    store, lists = _closed_hour(tmp_path)
    assert store.evict_closed(now_ns=time.time_ns(), grace_s=0.0) == 1
    store.close()
    (idx,) = (tmp_path / "done").glob("*.idx")
    for damaged in (idx.read_bytes()[:20], b""):
        idx.write_bytes(damaged)
        again = HourStore(tmp_path, writer="test")
        assert sorted(seq for _, seq, _ in again.recover()) == [vl.seq for vl in lists]
        again.close()


def test_other_files_in_the_journal_folders_are_left_alone(tmp_path):
    """A file there that the archiver did not write (an operator's copy, a note) stopped every
    start (ValueError from its name), and an old folder in done/ stopped the journal worker's
    pruning with IsADirectoryError, which ended that thread: nothing was archived after it."""
    store, lists = _closed_hour(tmp_path)
    store.close()
    (tmp_path / "open" / "notes.jsonl").write_text("copied by hand\n")
    (tmp_path / "open" / "site-a.jsonl").write_text("{}\n")
    (tmp_path / "done" / "backup.idx").write_bytes(b"\0" * 16)
    (tmp_path / "done" / "site-a.20000101T00.part-x-0.jsonl").mkdir()
    old = tmp_path / "done" / "old-folder"
    old.mkdir()
    os.utime(old, (0, 0))
    os.utime(tmp_path / "done" / "site-a.20000101T00.part-x-0.jsonl", (0, 0))

    again = HourStore(tmp_path, writer="test")
    assert sorted(seq for _, seq, _ in again.recover()) == [vl.seq for vl in lists]
    assert again.prune(retention_s=3600.0) == 0
    late = make_list(SITE_A, 99, n_objects=1, t_ns=946_684_800 * 10**9 + 10**9)  # 2000-01-01T00, beside the folder
    again.add(late, late.to_wire())
    again.close()
    assert (tmp_path / "open" / "notes.jsonl").read_text() == "copied by hand\n"
