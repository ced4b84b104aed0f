"""Appending one record to a journal, spool or queue file: all of its bytes, or none.

Every durable file of MSight (the edge uplink's queue, the gateway's spool, the archiver's hour
journals) holds one JSON line per record. A write that fails half way (disk full) must not leave
the half line behind: the next record would be glued to it and both read back as one unreadable
line (an acknowledged list lost). So a failed append is cut back to where it began.
"""

from __future__ import annotations

import os


class TornAppend(OSError):
    """The append failed and cutting it back failed too: the file now ends with a torn record."""


def append_whole(fd: int, data: bytes, size: int) -> None:
    """Write ``data`` at the end of the file open at ``fd`` (``O_APPEND``), whose length is ``size``.

    On failure the file is cut back to ``size`` and the write's ``OSError`` is raised; if the cut
    fails as well, ``TornAppend`` (an ``OSError``) is raised, from the write's error: the caller
    should stop appending to that file.
    """
    view = memoryview(data)
    try:
        while view:
            view = view[os.write(fd, view) :]
    except OSError as exc:
        try:
            os.ftruncate(fd, size)
        except OSError as cut_exc:
            raise TornAppend(cut_exc.errno, f"append failed ({exc}) and could not be cut back: {cut_exc}") from exc
        raise
