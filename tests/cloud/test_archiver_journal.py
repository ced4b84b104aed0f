"""The archiver's journal (its durable copy of an open hour) reads back every list it holds."""

from __future__ import annotations

import time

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
    store = HourStore(tmp_path, prefix="p", writer="test", object_exists=lambda key: False)
    store.add(plain, plain.to_wire())
    store.add(VehicleList.from_wire(with_cr), with_cr)
    store.close()

    again = HourStore(tmp_path, prefix="p", writer="test", object_exists=lambda key: False)
    entries = again.recover()
    assert sorted(seq for _, seq, _ in entries) == [1, 2]
    again.close()
