"""Presence and vehicle lists through a real zenoh router."""

import threading
import time

from msight_cli.bench_contracts import sample_list
from msight_shared import keys
from msight_shared.contracts import VehicleList
from msight_shared.presence import declare_presence, is_alive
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
