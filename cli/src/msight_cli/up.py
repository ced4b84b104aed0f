"""``msight up``: the whole MSight stack on one machine, without Docker.

Two zenoh routers (roadside and cloud, pure-Python router sessions), SeaweedFS (``weed mini``)
as S3, and the five services as child processes, each logging to ``<run>/logs/<name>.log``.
The cloud router runs as in the compose deployment: user/password login and default-deny access
control (``msight gateway zenoh-acl``), one generated password per cloud service and one for
third-party readers, written to ``<run>/config`` (mode 0600) and shown at start-up.
Children start in dependency order and each must be healthy before the next starts. If a child
dies, ``msight up`` names it, shows its last log lines and stops the rest: a partial stack
misbehaves silently, and restarts belong to the deployment (docker compose restart policies).
"""

from __future__ import annotations

import argparse
import fcntl
import hashlib
import json
import logging
import os
import secrets
import signal
import sys
import time
from datetime import UTC, datetime
from importlib.metadata import entry_points
from pathlib import Path
from typing import Any

import yaml

from msight_cli.ports import DuplicatePortError, PortInUseError, check_free, free_ports, is_listening
from msight_cli.private import write_private
from msight_cli.seaweed import PORT_NAMES, RAW_BUCKET, TRAJECTORY_BUCKET, SeaweedPlan, create_buckets, s3_ready
from msight_cli.stack import Child, ChildFailed, Stack, StopFlag
from msight_shared import cli_args
from msight_shared.site import SiteConfig, find_site, load_site

log = logging.getLogger("msight.up")

EDGE_SERVICES = ("rsu-bridge", "edge-perception")
CLOUD_ZENOH_SERVICES = ("archiver",)
PORT_OPTIONS = {"zenoh_edge": "--zenoh-port", "zenoh_cloud": "--cloud-zenoh-port", "gateway": "--gateway-port",
                "api": "--api-port", "s3": "--s3-port"}  # fmt: skip
THIRD_PARTY_USER = "reader"  # the cloud router's login for third-party subscribers


def repo_root() -> Path:
    """The repository this (editable) install lives in: the first parent holding ``sites/``."""
    for parent in Path(__file__).resolve().parents:
        if (parent / "sites").is_dir():
            return parent
    return Path.cwd()


class RunDirError(RuntimeError):
    """The run folder cannot be used: another ``msight up`` holds it, or it cannot be created."""


def new_run_dir(base: Path, now: datetime | None = None) -> Path:
    """A fresh folder under ``base`` named by the UTC time, ``-1``, ``-2``... when that second's is taken.

    The folder is created here (``mkdir`` without ``exist_ok`` is the atomic claim), so two
    ``msight up`` started in the same second get two folders.
    """
    stamp = (now or datetime.now(UTC)).strftime("%Y%m%dT%H%M%SZ")
    base.mkdir(parents=True, exist_ok=True)
    for n in range(1000):
        candidate = base / (stamp if n == 0 else f"{stamp}-{n}")
        try:
            candidate.mkdir()
        except FileExistsError:
            continue
        return candidate
    raise RunDirError(f"no free run folder name under {base} for {stamp}")


def lock_run_dir(run_dir: Path) -> int:
    """Create ``run_dir`` and hold an exclusive lock on ``<run_dir>/msight-up.lock``; returns its fd.

    The lock lasts as long as the fd is open (closed on exit, also on a crash or ``kill -9``), and
    the file names the holder's pid, for the refusal a second ``msight up`` on the folder gets.
    """
    try:
        run_dir.mkdir(parents=True, exist_ok=True)
        fd = os.open(run_dir / "msight-up.lock", os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as exc:
        raise RunDirError(f"cannot create the run folder {run_dir}: {exc.strerror or exc}") from None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        holder = os.read(fd, 32).decode(errors="replace").strip() or "?"
        os.close(fd)
        raise RunDirError(
            f"run folder {run_dir} is in use by another msight up (pid {holder}): stop it or choose another --run-dir"
        ) from None
    os.ftruncate(fd, 0)
    os.write(fd, f"{os.getpid()}\n".encode())
    return fd


def register(parser: argparse.ArgumentParser) -> None:
    """Run the whole stack on this machine (zenoh, SeaweedFS, all services) until Ctrl-C."""
    parser.add_argument("--site", default="state-ellsworth", help="site id under sites/, or a site.yaml path")
    parser.add_argument("--sites-dir", type=Path, default=None, help="folder of site configs (default: the repo's sites/)")
    parser.add_argument("--for", dest="duration_s", type=cli_args.positive, default=None, help="stop after this many seconds")
    parser.add_argument("--run-dir", type=Path, default=None, help="where logs, data and configs go (default .msight/runs/<time>)")
    parser.add_argument("--zenoh-port", type=cli_args.port, default=None, help="roadside zenoh router port (default: a free one)")
    parser.add_argument("--cloud-zenoh-port", type=cli_args.port, default=None)
    parser.add_argument("--gateway-port", type=cli_args.port, default=None)
    parser.add_argument("--api-port", type=cli_args.port, default=None, help="trajectory API port")
    parser.add_argument("--s3-port", type=cli_args.port, default=None)
    parser.add_argument("--start-timeout", type=cli_args.positive, default=90.0, help="seconds each child may take to become healthy")
    parser.set_defaults(handler=run)


def _ports(args: argparse.Namespace) -> dict[str, int]:
    chosen = {
        "zenoh_edge": args.zenoh_port, "zenoh_cloud": args.cloud_zenoh_port,
        "gateway": args.gateway_port, "api": args.api_port, "s3": args.s3_port,
    }  # fmt: skip
    by_port: dict[int, str] = {}
    for name, port in chosen.items():
        if port is None:
            continue
        if port in by_port:
            raise DuplicatePortError(port, PORT_OPTIONS[by_port[port]], PORT_OPTIONS[name])
        by_port[port] = name
        check_free(port, name)
    names = [n for n, p in chosen.items() if p is None] + list(PORT_NAMES) + ["rsu_emulator", "vehicle"]
    auto = dict(zip(names, free_ports(len(names)), strict=True))
    return {**auto, **{n: p for n, p in chosen.items() if p is not None}}


def _http_ok(url: str) -> bool:
    import httpx

    return httpx.get(url, timeout=1.0).status_code == 200


def _sha256(text: str) -> str:
    return hashlib.sha256(text.encode()).hexdigest()


def _write_yaml(path: Path, doc: dict[str, Any]) -> Path:
    return write_private(path, yaml.safe_dump(doc, sort_keys=False))


def _has_command(name: str) -> bool:
    return any(ep.name == name for ep in entry_points(group="msight.commands"))


class _ZenohProbe:
    """One client session per router, opened lazily, for liveliness health checks."""

    def __init__(self, logins: dict[int, dict[str, str]] | None = None) -> None:
        self.sessions: dict[int, Any] = {}
        self.logins = logins or {}  # port -> {"user", "password"} where the router wants a login

    def alive(self, port: int, scope: str, service: str) -> bool:
        from msight_shared.presence import is_alive
        from msight_shared.zenoh_config import ZenohSettings, ZenohUser, open_session

        if port not in self.sessions:
            login = self.logins.get(port)
            self.sessions[port] = open_session(ZenohSettings(mode="client", connect=[f"tcp/127.0.0.1:{port}"],
                                                             auth=ZenohUser(**login) if login else None))  # fmt: skip
        return is_alive(self.sessions[port], scope=scope, service=service, timeout_s=0.5)

    def close(self) -> None:
        for s in self.sessions.values():
            s.close()
        self.sessions.clear()


def run(args: argparse.Namespace) -> int:
    sites_dir = args.sites_dir or repo_root() / "sites"
    site_path = find_site(args.site, sites_dir)
    site = load_site(site_path)  # ConfigError -> exit 2 with file, field and fix
    try:
        ports = _ports(args)
    except PortInUseError as exc:
        sys.stderr.write(f"msight: error: {exc}\n")
        return 2
    try:
        run_dir = (args.run_dir or new_run_dir(Path(".msight/runs"))).resolve()
        lock_fd = lock_run_dir(run_dir)
    except (RunDirError, OSError) as exc:
        sys.stderr.write(f"msight: error: {exc}\n")
        return 2
    try:
        return _run_locked(args, site, site_path, ports, run_dir)
    finally:
        os.close(lock_fd)


def _run_locked(args: argparse.Namespace, site: SiteConfig, site_path: Path, ports: dict[str, int], run_dir: Path) -> int:
    logs, conf = run_dir / "logs", run_dir / "config"
    for d in (logs, conf, run_dir / "spool"):
        d.mkdir(parents=True, exist_ok=True)

    stop = _stop_on_signals()

    py = sys.executable
    bindir = Path(py).parent
    zen_edge = {"mode": "client", "connect": [f"tcp/127.0.0.1:{ports['zenoh_edge']}"]}
    cloud_endpoint = f"tcp/127.0.0.1:{ports['zenoh_cloud']}"
    cloud_logins = {user: secrets.token_urlsafe(18) for user in ("gateway", "archiver", THIRD_PARTY_USER)}
    cloud_router_config = _cloud_router_config(conf, site.id, cloud_endpoint, cloud_logins)

    def zen_cloud(user: str) -> dict[str, Any]:
        return {"mode": "client", "connect": [cloud_endpoint], "auth": {"user": user, "password": cloud_logins[user]}}

    weed = SeaweedPlan(run_dir / "s3" / "data", ports["s3"], {n: ports[n] for n in PORT_NAMES})
    s3_config = weed.write_config()
    ids = weed.identities
    edge_key, reader_key = secrets.token_urlsafe(24), secrets.token_urlsafe(24)
    gateway_url = f"http://127.0.0.1:{ports['gateway']}"
    api_url = f"http://127.0.0.1:{ports['api']}"

    def s3(who: str, bucket: str) -> dict[str, str]:
        return {"endpoint": weed.endpoint, "access_key": ids[who].access_key, "secret_key": ids[who].secret_key, "bucket": bucket}

    configs = {
        "cloud-gateway": {
            "zenoh": zen_cloud("gateway"), "http": {"host": "127.0.0.1", "port": ports["gateway"]},
            "s3": s3("gateway", RAW_BUCKET), "spool_dir": str(run_dir / "spool" / "gateway"),
            "edge_keys": [{"site": site.id, "key_sha256": _sha256(edge_key)}],
            "reader_keys_sha256": [_sha256(reader_key)],
        },
        "archiver": {"zenoh": zen_cloud("archiver"), "s3": s3("archiver", TRAJECTORY_BUCKET), "spool_dir": str(run_dir / "spool" / "archiver")},
        "trajectory-api": {"http": {"host": "127.0.0.1", "port": ports["api"]}, "s3": s3("trajectory-api", TRAJECTORY_BUCKET)},
        "rsu-bridge": {"site": str(site_path.resolve()), "zenoh": zen_edge, "rsus": [{"name": "emulator", "host": "127.0.0.1", "port": ports["rsu_emulator"]}]},
        "edge-perception": {
            "site": str(site_path.resolve()), "zenoh": zen_edge,
            "gateway": {"url": gateway_url, "api_key": edge_key, "spool_dir": str(run_dir / "spool" / "edge")},
        },
    }  # fmt: skip
    paths = {name: _write_yaml(conf / f"{name}.yaml", doc) for name, doc in configs.items()}

    reader_login = {"user": THIRD_PARTY_USER, "password": cloud_logins[THIRD_PARTY_USER]}
    probe = _ZenohProbe({ports["zenoh_cloud"]: reader_login})
    stack = Stack()

    def child(name: str, argv: list[str], ready, listens: str = "") -> Child:  # noqa: ANN001
        return Child(name, argv, ready, logs / f"{name}.log", listens)

    def service(name: str, ready, listens: str = "") -> Child:  # noqa: ANN001
        return child(name, [str(bindir / f"msight-{name}"), "--config", str(paths[name])], ready, listens)

    plan: list[Child] = [
        child("zenoh-edge", [py, "-m", "msight_cli.zenoh_router", "--listen", f"tcp/127.0.0.1:{ports['zenoh_edge']}"],
              lambda: is_listening(ports["zenoh_edge"]), f"tcp/127.0.0.1:{ports['zenoh_edge']} (roadside pub/sub)"),
        child("zenoh-cloud", [py, "-m", "msight_cli.zenoh_router", "--listen", cloud_endpoint, "--config", str(cloud_router_config)],
              lambda: is_listening(ports["zenoh_cloud"]), f"{cloud_endpoint} (cloud fan-out; login required)"),
        child("seaweedfs", weed.argv(s3_config), lambda: s3_ready(weed.endpoint, ids["admin"]), f"{weed.endpoint} (S3)"),
        service("cloud-gateway", lambda: _http_ok(f"{gateway_url}/healthz"), f"{gateway_url} (ingest, stream; docs at /docs)"),
        service("archiver", lambda: probe.alive(ports["zenoh_cloud"], "cloud", "archiver")),
        service("trajectory-api", lambda: _http_ok(f"{api_url}/healthz"), f"{api_url} (trajectories; docs at /docs)"),
    ]  # fmt: skip
    if _has_command("v2x.emulate"):
        plan.append(child("rsu-emulator",
                          [str(bindir / "msight"), "v2x", "emulate", "--listen", f"127.0.0.1:{ports['rsu_emulator']}",
                           "--forward", f"127.0.0.1:{ports['vehicle']}"],
                          lambda: True, f"udp/127.0.0.1:{ports['rsu_emulator']} (Immediate Forward) -> udp/127.0.0.1:{ports['vehicle']}"))  # fmt: skip
    plan += [
        service("rsu-bridge", lambda: probe.alive(ports["zenoh_edge"], site.id, "rsu-bridge")),
        service("edge-perception", lambda: probe.alive(ports["zenoh_edge"], site.id, "edge-perception")),
    ]
    status = 0
    try:
        for c in plan:
            if stop.is_set() or not stack.start(c, timeout_s=args.start_timeout, stop=stop):
                break
            if c.name == "seaweedfs":
                create_buckets(weed.endpoint, ids["admin"])
        probe.close()
        endpoints = {c.name: c.listens for c in plan if c.listens}
        endpoints["edge_api_key"] = f"see {paths['edge-perception']}"
        write_private(  # holds the reader stream key and zenoh password
            run_dir / "endpoints.json",
            json.dumps({**endpoints, "reader_key": reader_key, "zenoh_reader": reader_login}, indent=2),
        )
        if not stop.is_set():
            _print_ready(site.id, plan, run_dir, reader_key, site_path, reader_login)
        deadline = time.monotonic() + args.duration_s if args.duration_s is not None else None
        while not stop.is_set():
            dead = stack.first_dead()
            if dead is not None:
                raise ChildFailed(dead.name, f"died (status {dead.proc.returncode if dead.proc else '?'})", dead.log_path)
            if deadline is not None and time.monotonic() >= deadline:
                break
            stop.wait(0.5)
        if stack.first_dead() is None and len(stack.children) == len(plan):
            sys.stdout.write(_flow_summary(site.id, ports["zenoh_edge"], gateway_url))
    except ChildFailed as exc:
        sys.stderr.write(f"msight: error: {exc}\nmsight: stopping the rest of the stack\n")
        status = 1
    finally:
        probe.close()
        stack.stop()
    sys.stdout.write(f"stack stopped; logs in {logs}\n")
    return status


def _flow_summary(site_id: str, edge_port: int, gateway_url: str) -> str:
    """What went through the stack, from the services' own counters, printed before it stops: the
    edge's lists, the RSU bridge's messages, the gateway's accepted lists. A part that does not
    answer is said so; the summary never stops the stop."""
    lines = ["", "what went through the stack in this run:"]
    try:
        status = _edge_statuses(site_id, edge_port)
    except Exception as exc:  # noqa: BLE001 - zenoh raises its own types; the stop goes on
        status = {}
        log.warning("no status from the edge router: %s", exc)
    edge, bridge = status.get("edge-perception"), status.get("rsu-bridge")
    lines.append(f"  edge-perception: {edge['published']} vehicle lists published in {edge['cycles']} cycles"
                 f", {edge['cycle_errors']} failed" if edge else "  edge-perception: no status answer")  # fmt: skip
    if bridge:
        sent = ", ".join(f"{n} {kind.upper()}" for kind, n in sorted(bridge["messages"].items())) or "no messages"
        lines.append(f"  rsu-bridge: {bridge['lists_in']} lists in, {sent} sent as {bridge['datagrams_sent']} "
                     f"Immediate Forward datagrams, {bridge['drops']} dropped")  # fmt: skip
    else:
        lines.append("  rsu-bridge: no status answer")
    accepted = _gateway_counter(gateway_url, "msight_gateway_lists_total", site_id, "accepted")
    lines.append(f"  cloud-gateway: {accepted:.0f} lists accepted from the edge" if accepted is not None
                 else "  cloud-gateway: no metrics answer")  # fmt: skip
    return "\n".join(lines) + "\n\n"


def _edge_statuses(site_id: str, edge_port: int) -> dict[str, dict]:
    from msight_shared import keys
    from msight_shared.zenoh_config import ZenohSettings, open_session

    out: dict[str, dict] = {}
    with open_session(ZenohSettings(mode="client", connect=[f"tcp/127.0.0.1:{edge_port}"])) as session:
        for service in ("edge-perception", "rsu-bridge"):
            for reply in session.get(keys.service_status(site_id, service), timeout=2.0):
                if reply.ok is not None:
                    out[service] = json.loads(reply.ok.payload.to_bytes())
    return out


def _gateway_counter(gateway_url: str, name: str, site_id: str, outcome: str) -> float | None:
    """One sample of the gateway's Prometheus text; 0 when the counter has no such sample yet."""
    import httpx

    try:
        text = httpx.get(f"{gateway_url}/metrics", timeout=2.0).text
    except httpx.HTTPError:
        return None
    for line in text.splitlines():
        if line.startswith(f"{name}{{") and f'site="{site_id}"' in line and f'outcome="{outcome}"' in line:
            return float(line.rsplit(" ", 1)[1])
    return 0.0


def _stop_on_signals() -> StopFlag:
    """A flag that SIGTERM and SIGINT (Ctrl-C) set: the stack then stops in order."""
    stop = StopFlag()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    return stop


def _cloud_router_config(conf: Path, site_id: str, endpoint: str, logins: dict[str, str]) -> Path:
    """The cloud router's configuration (auth + ACL, as compose's) and its users file, both 0600."""
    import subprocess

    users = write_private(conf / "zenoh-cloud-users.txt", "".join(f"{user}:{password}\n" for user, password in logins.items()))
    argv = [str(Path(sys.executable).parent / "msight"), "gateway", "zenoh-acl", "--site", site_id,
            "--third-party", THIRD_PARTY_USER, "--listen", endpoint, "--users-file", str(users)]  # fmt: skip
    # Its own session, as the children's: a Ctrl-C now is for msight up (a clean stop), not for it.
    out = subprocess.run(argv, capture_output=True, text=True, check=True, start_new_session=True).stdout
    return write_private(conf / "zenoh-cloud.json5", out)


def _print_ready(
    site_id: str, plan: list[Child], run_dir: Path, reader_key: str, site_path: Path, reader_login: dict[str, str]
) -> None:
    out = [f"MSight is up for site {site_id} ({site_path})", ""]
    width = max(len(c.name) for c in plan)
    for c in plan:
        out.append(f"  {c.name:<{width}}  pid {c.pid:<7} {c.listens}")
    out += [
        "",
        f"  run folder: {run_dir} (logs/, config/, s3/, spool/)",
        f"  third-party stream key (read-only): {reader_key}",
        f"  third-party zenoh login (subscribe only): {reader_login['user']} / {reader_login['password']}",
        "  Ctrl-C stops everything.",
        "",
    ]
    sys.stdout.write("\n".join(out))
    sys.stdout.flush()
