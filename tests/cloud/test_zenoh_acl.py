"""deploy/zenoh/cloud-router.json5 on a real zenoh router (pure-Python router session) with usrpwd auth.

Shows both refusals: a third party cannot publish, an edge device cannot publish for another site;
and the positive controls that prove the observers would have seen those puts.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest
import zenoh
from cloudkit import Collector

from msight_cli.ports import free_ports
from msight_cloud_gateway.zenoh_acl import router_config
from msight_shared import keys
from msight_shared.presence import declare_presence, is_alive
from msight_shared.zenoh_config import ZenohSettings, ZenohUser, open_session

DEPLOY = Path(__file__).resolve().parents[2] / "deploy" / "zenoh" / "cloud-router.json5"
SITE, OTHER = "state-ellsworth", "example-site"
USERS = {"gateway": "gw-pass-123", "archiver": "ar-pass-123", "partner-1": "tp-pass-123",
         f"edge-{SITE}": "e1-pass-123", f"edge-{OTHER}": "e2-pass-123"}  # fmt: skip


def _strip_comments(text: str) -> str:
    return "\n".join(line for line in text.splitlines() if not line.lstrip().startswith("//"))


def test_deploy_file_is_the_generators_output():
    on_disk = json.loads(_strip_comments(DEPLOY.read_text()))
    generated = router_config(sites=[SITE, OTHER], third_party_users=["partner-1"], listen=["tcp/127.0.0.1:7448"],
                              dictionary_file="/config/zenoh-users.txt")  # fmt: skip
    assert on_disk == generated


def start_router(tmp_path, *, acl: bool):
    users = tmp_path / "users.txt"
    users.write_text("".join(f"{u}:{p}\n" for u, p in USERS.items()))
    (port,) = free_ports(1)
    endpoint = f"tcp/127.0.0.1:{port}"
    conf = zenoh.Config.from_file(str(DEPLOY))  # the deploy file itself, as zenoh parses it
    conf.insert_json5("listen/endpoints", json.dumps([endpoint]))
    conf.insert_json5("transport/auth/usrpwd/dictionary_file", json.dumps(str(users)))
    if not acl:
        conf.insert_json5("access_control/enabled", "false")
    return zenoh.open(conf), endpoint


@pytest.fixture
def acl_router(tmp_path):
    router, endpoint = start_router(tmp_path, acl=True)
    try:
        yield endpoint
    finally:
        router.close()


def test_control_without_the_acl_the_forged_puts_do_arrive(tmp_path):
    """The refusals below are the ACL's doing: with it disabled, the same puts are delivered."""
    router, endpoint = start_router(tmp_path, acl=False)
    observer, partner, edge = (
        client(endpoint, "gateway"),
        client(endpoint, "partner-1"),
        client(endpoint, f"edge-{SITE}"),
    )
    try:
        seen = Collector()
        observer.declare_subscriber("msight/**", seen)
        time.sleep(0.5)
        partner.put(keys.cloud_vehicles(SITE), b"forged-by-partner")
        edge.put(keys.vehicles(OTHER), b"other-site")
        assert received(seen, want=2) == 2
    finally:
        for session in (observer, partner, edge, router):
            session.close()


def client(endpoint: str, user: str, password: str | None = None):
    return open_session(ZenohSettings(mode="client", connect=[endpoint], connect_timeout_ms=3000,
                                      auth=ZenohUser(user=user, password=password or USERS[user])))  # fmt: skip


def received(collector: Collector, timeout_s: float = 2.0, want: int = 1) -> int:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and collector.count() < want:
        time.sleep(0.05)
    return collector.count()


def test_third_party_subscribes_but_cannot_publish(acl_router):
    gateway, partner = client(acl_router, "gateway"), client(acl_router, "partner-1")
    try:
        at_partner, at_gateway = Collector(), Collector()
        partner.declare_subscriber(keys.cloud_vehicles_all(), at_partner)
        gateway.declare_subscriber(keys.cloud_vehicles_all(), at_gateway)
        time.sleep(0.5)
        gateway.put(keys.cloud_vehicles(SITE), b"from-gateway")
        assert received(at_partner) == 1  # allowed: the third party receives the fan-out
        assert at_partner.payloads == [b"from-gateway"]
        partner.put(keys.cloud_vehicles(SITE), b"forged-by-partner")
        partner.put(keys.vehicles(SITE), b"forged-by-partner")
        time.sleep(1.0)
        assert at_gateway.payloads == [b"from-gateway"]  # refused: nothing the partner put got through
    finally:
        gateway.close()
        partner.close()


def test_third_party_sees_who_is_alive_but_cannot_fake_a_cloud_service(acl_router):
    """A liveliness token is a publication: a partner's token must not make the archiver look up."""
    gateway, archiver, partner = (
        client(acl_router, "gateway"),
        client(acl_router, "archiver"),
        client(acl_router, "partner-1"),
    )
    try:
        forged = partner.liveliness().declare_token(keys.alive("cloud", "archiver"))
        time.sleep(0.5)
        assert not is_alive(gateway, scope="cloud", service="archiver", timeout_s=1.0)  # refused
        forged.undeclare()
        presence = declare_presence(archiver, scope="cloud", service="archiver", version="test")  # kept: dropped = gone
        time.sleep(0.5)
        assert is_alive(gateway, scope="cloud", service="archiver", timeout_s=1.0)  # control: a real token is seen
        assert is_alive(partner, scope="cloud", service="archiver", timeout_s=1.0)  # allowed: who is up
        replies = partner.get(keys.alive_all("cloud"), timeout=1.0)
        assert sum(1 for r in replies if r.ok is not None) == 1  # allowed: the presence details
        presence.undeclare()
    finally:
        for session in (gateway, archiver, partner):
            session.close()


def test_edge_publishes_only_under_its_own_site(acl_router):
    archiver, edge = client(acl_router, "archiver"), client(acl_router, f"edge-{SITE}")
    try:
        seen = Collector()
        archiver.declare_subscriber("msight/**", seen)
        time.sleep(0.5)
        edge.put(keys.vehicles(SITE), b"own-site")
        assert received(seen) == 1  # allowed
        edge.put(keys.vehicles(OTHER), b"other-site")
        edge.put(keys.cloud_vehicles(OTHER), b"other-site-cloud")
        edge.put(keys.cloud_vehicles(SITE), b"bypass-the-gateway")
        time.sleep(1.0)
        assert seen.payloads == [b"own-site"]  # refused: another site, and the gateway's keys
        assert seen.keys == [keys.vehicles(SITE)]
    finally:
        archiver.close()
        edge.close()


@pytest.mark.parametrize("acl", [False, True], ids=["control-without-acl", "acl"])
def test_archiver_recovers_what_it_missed_from_the_gateways_cache(tmp_path, acl):
    """The archiver's advanced subscriber queries the gateway's publisher cache (zenoh-ext keys
    <key>/@adv/...); a '**' rule does not cover a '@' chunk, so the ACL must name them."""
    import zenoh.ext as zext

    from msight_cloud_gateway.fanout import Fanout

    router, endpoint = start_router(tmp_path, acl=acl)
    gateway = client(endpoint, "gateway")
    archiver = client(endpoint, "archiver")
    fanout = Fanout(gateway, cache_samples=100, express=False)
    try:
        for seq in range(3):
            fanout.publish(SITE, f"missed-{seq}".encode())  # the archiver is down
        time.sleep(0.3)
        seen = Collector()
        subscriber = zext.declare_advanced_subscriber(  # as msight_archiver.service subscribes
            archiver, keys.cloud_vehicles_all(), seen,
            history=zext.HistoryConfig(detect_late_publishers=True, max_samples=1000),
            recovery=zext.RecoveryConfig(heartbeat=True),
        )  # fmt: skip
        assert received(seen, timeout_s=5.0, want=3) == 3
        assert seen.payloads == [b"missed-0", b"missed-1", b"missed-2"]
        subscriber.undeclare()
    finally:
        fanout.close()
        for session in (archiver, gateway, router):
            session.close()


def test_wrong_password_cannot_connect(acl_router):
    with pytest.raises(zenoh.ZError):
        client(acl_router, "partner-1", password="wrong-password")


def test_example_third_party_subscriber_runs_under_the_acl(acl_router):
    import subprocess
    import sys

    from cloudkit import make_list, stop_pid

    example = Path(__file__).resolve().parents[2] / "examples" / "third_party_subscriber.py"
    proc = subprocess.Popen([sys.executable, str(example), "--connect", acl_router, "--user", "partner-1",
                             "--password", USERS["partner-1"], "--site", SITE, "--count", "3", "--seconds", "20"],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT)  # fmt: skip
    gateway = client(acl_router, "gateway")
    try:
        assert proc.stdout is not None
        assert proc.stdout.readline().startswith(b"subscribed to")
        time.sleep(0.5)
        for seq in range(3):
            gateway.put(keys.cloud_vehicles(SITE), make_list(SITE, seq, n_objects=2).to_wire())
        assert proc.wait(timeout=15) == 0
        lines = proc.stdout.read().decode().splitlines()
        assert [ln.split()[1] for ln in lines] == ["seq=0", "seq=1", "seq=2"]
    finally:
        stop_pid(proc)
        gateway.close()
