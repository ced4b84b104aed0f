"""append_whole: a record is written whole or not at all."""

from __future__ import annotations

import os
import resource
import signal

import pytest

from msight_shared.appends import TornAppend, append_whole


def test_a_record_is_appended_whole(tmp_path):
    path = tmp_path / "journal.jsonl"
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o640)
    try:
        append_whole(fd, b'{"a":1}\n', 0)
        append_whole(fd, b'{"b":2}\n', 8)
    finally:
        os.close(fd)
    assert path.read_bytes() == b'{"a":1}\n{"b":2}\n'


def test_a_write_that_fails_half_way_is_cut_back(tmp_path):
    """A file-size limit gives a real short write (disk full acts the same): the half record goes."""
    path = tmp_path / "journal.jsonl"
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o640)
    old_handler = signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    old_limit = resource.getrlimit(resource.RLIMIT_FSIZE)
    try:
        append_whole(fd, b"x" * 100 + b"\n", 0)
        resource.setrlimit(resource.RLIMIT_FSIZE, (150, old_limit[1]))
        with pytest.raises(OSError) as info:
            append_whole(fd, b"y" * 100 + b"\n", 101)
        assert not isinstance(info.value, TornAppend)
    finally:
        resource.setrlimit(resource.RLIMIT_FSIZE, old_limit)
        signal.signal(signal.SIGXFSZ, old_handler)
        os.close(fd)
    assert path.read_bytes() == b"x" * 100 + b"\n"


def test_a_failed_cut_says_the_file_is_torn(tmp_path):
    """On a descriptor that can neither write nor be truncated, the error says the file is torn."""
    fd = os.open(tmp_path / "ro", os.O_RDONLY | os.O_CREAT, 0o640)
    try:
        with pytest.raises(TornAppend, match="could not be cut back") as info:
            append_whole(fd, b"z\n", 0)
        assert isinstance(info.value, OSError) and isinstance(info.value.__cause__, OSError)
    finally:
        os.close(fd)
