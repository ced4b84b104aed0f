"""Presence and vehicle lists through a real zenoh router."""

import json
import threading
import time

from msight_cli.bench_contracts import sample_list
from msight_shared import keys
from msight_shared.contracts import VehicleList
from msight_shared.presence import declare_presence, declare_status, is_alive
from msight_shared.zenoh_config import ZenohSettings, open_session


def test_presence_token_and_queryable(zenoh_router):
    with open_session(ZenohSettings(connect=[zenoh_router])) as a, open_session(ZenohSettings(connect=[zenoh_router])) as b:
        assert not is_alive(b, scope="s1", service="svc", timeout_s=0.3)
        p = declare_presence(a, scope="s1", service="svc", version="9")
        deadline = time.monotonic() + 5
        while not is_alive(b, scope="s1", service="svc", timeout_s=0.3):
            assert time.monotonic() < deadline
        replies = [r.ok.payload.to_bytes() for r in b.get(keys.alive_all("s1"), timeout=2) if r.ok]
        assert len(replies) == 1 and b'"service":"svc"' in replies[0]
        p.undeclare()
        time.sleep(0.3)
        assert not is_alive(b, scope="s1", service="svc", timeout_s=0.3)


def test_status_queryable_answers_counters_or_an_error(zenoh_router):
    """A status that fails to build comes back as a zenoh error reply, not as silence (zenoh drops
    the query whose callback raises, and the asker took the service for absent)."""
    counters = {"messages": 3}

    def build() -> dict:
        if counters["messages"] < 0:
            raise RuntimeError("counters torn")
        return dict(counters)

    key = keys.service_status("s1", "svc")
    with open_session(ZenohSettings(connect=[zenoh_router])) as a, open_session(ZenohSettings(connect=[zenoh_router])) as b:
        queryable = declare_status(a, key, build)
        try:
            deadline = time.monotonic() + 5
            replies = []
            while not replies:  # the router learns of the queryable within moments
                assert time.monotonic() < deadline
                replies = list(b.get(key, timeout=1.0))
            assert [json.loads(r.ok.payload.to_bytes()) for r in replies] == [{"messages": 3}]
            counters["messages"] = -1
            t0 = time.monotonic()
            replies = list(b.get(key, timeout=5.0))
            assert time.monotonic() - t0 < 4.0, "the failed query was not finished: the asker waited out its timeout"
            assert len(replies) == 1 and replies[0].ok is None
            assert replies[0].err.payload.to_string() == "status failed: counters torn"
        finally:
            queryable.undeclare()


def test_vehicle_list_crosses_the_router_intact(zenoh_router):
    vl = sample_list(30)
    got: list[VehicleList] = []
    done = threading.Event()

    def on_sample(sample):
        got.append(VehicleList.from_wire(sample.payload.to_bytes()))
        done.set()

    with open_session(ZenohSettings(connect=[zenoh_router])) as sub_s, open_session(ZenohSettings(connect=[zenoh_router])) as pub_s:
        sub = sub_s.declare_subscriber(keys.vehicles_all(), on_sample)
        pub = pub_s.declare_publisher(keys.vehicles("state-ellsworth"))
        deadline = time.monotonic() + 5
        while not done.is_set() and time.monotonic() < deadline:
            pub.put(vl.to_wire())
            done.wait(0.2)
        sub.undeclare()
    assert got and got[0] == vl
