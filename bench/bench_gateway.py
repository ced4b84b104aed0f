"""Gateway load test on loopback: N edge connections push 30-object lists, a subscriber times the fan-out.

Processes (each its own): a zenoh router, SeaweedFS (``weed mini``, unless ``--no-s3``), the
gateway (``msight-cloud-gateway``: uvicorn), a zenoh subscriber that records ingest -> fan-out
latency, and the load generator (asyncio, raw HTTP/1.1 keep-alive or WebSocket). The generator
is open-loop: every connection sends ``rate / connections`` lists per second, in batches of
``--batch`` (HTTP) or one per message (WebSocket), for ``--seconds`` after a 2 s warm-up.

Latency = subscriber receive time - the list's ``publish_time_ns`` (stamped by the generator
right before sending), so it includes the HTTP/WebSocket hop, validation, spooling, the zenoh
put and the router hop. Bounded: at most ``--seconds`` + ~15 s of start-up and shut-down.

    .venv/bin/python bench/bench_gateway.py --mode http --rate 2000 --connections 50 --seconds 10
    .venv/bin/python bench/bench_gateway.py --mode ws --rate 2000
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import yaml

REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
WARMUP_S = 2.0


# --- payloads ---------------------------------------------------------------------------------
def template(site: str, n_objects: int) -> bytes:
    """A list's wire bytes with %d slots for seq and the three timestamps (pre-built once)."""
    from msight_shared.contracts import DetectedObject, Prediction, VehicleList

    objs = [
        DetectedObject(track_id=i, object_class="car", class_confidence=0.9, lat_deg=42.3 + i * 1e-5, lon_deg=-83.7,
                       x_m=1.5 * i, y_m=2.25, heading_deg=90.0, speed_mps=10.0, length_m=4.5, width_m=1.8,
                       cov_enu_m2=(0.25, 0.01, 0.25),
                       prediction=Prediction(mean_enu_m=[(1.5 * i + k, 2.25) for k in range(5)],
                                             var_enu_m2=[(0.1 * k, 0.1 * k) for k in range(5)]))
        for i in range(n_objects)
    ]  # fmt: skip
    vl = VehicleList(site_id=site, seq=123456789, capture_time_ns=111, perception_done_ns=222, publish_time_ns=333,
                     cameras=["cam-1"], objects=objs)  # fmt: skip
    wire = vl.to_wire()
    for old, new in ((b'"seq":123456789', b'"seq":%d'), (b'"capture_time_ns":111', b'"capture_time_ns":%d'),
                     (b'"perception_done_ns":222', b'"perception_done_ns":%d'), (b'"publish_time_ns":333', b'"publish_time_ns":%d')):  # fmt: skip
        assert wire.count(old) == 1
        wire = wire.replace(old, new)
    return wire


# --- roles ------------------------------------------------------------------------------------
def run_subscriber(router: str, out: Path, seconds: float) -> None:
    """Record (receive_ns - publish_time_ns) for every fan-out sample in the measuring window."""
    from msight_shared import keys
    from msight_shared.zenoh_config import ZenohSettings, open_session

    pattern = re.compile(rb'"publish_time_ns":(\d+)')
    lat_ns: list[int] = []
    counts = {"all": 0}
    window = {"start": 0, "end": 0}
    lock = threading.Lock()

    def on_sample(sample) -> None:
        now = time.time_ns()
        payload = sample.payload.to_bytes()
        match = pattern.search(payload)
        with lock:
            counts["all"] += 1
            if match and window["start"] <= now < window["end"]:
                lat_ns.append(now - int(match.group(1)))

    session = open_session(ZenohSettings(mode="client", connect=[router]))
    session.declare_subscriber(keys.cloud_vehicles_all(), on_sample)
    (out.parent / "subscriber.ready").write_text("1")
    start_file = out.parent / "start_ns"
    while not start_file.exists():
        time.sleep(0.01)
    window["start"] = int(start_file.read_text()) + int(WARMUP_S * 1e9)
    window["end"] = window["start"] + int(seconds * 1e9)
    while time.time_ns() < window["end"] + 2e9:
        time.sleep(0.1)
    session.close()
    with lock:
        out.write_text(
            json.dumps({"latency_ns": lat_ns, "received_total": counts["all"], "cpu_s": time.process_time()})
        )


async def _http_edge(
    port: int, site: str, key: str, tpl: bytes, per_s: float, batch: int, stop_ns: int, stats: dict
) -> None:
    reader, writer = await asyncio.open_connection("127.0.0.1", port)
    head = (f"POST /v1/sites/{site}/vehicle-lists HTTP/1.1\r\nHost: 127.0.0.1\r\nX-API-Key: {key}\r\n"
            "Content-Type: application/x-ndjson\r\nContent-Length: %d\r\n\r\n").encode()  # fmt: skip
    seq = 0
    interval_s = batch / per_s
    next_t = time.monotonic() + (hash(site) % 1000) / 1000.0 * interval_s  # spread the connections
    while time.time_ns() < stop_ns:
        delay = next_t - time.monotonic()
        if delay > 0:
            await asyncio.sleep(delay)
        next_t += interval_s
        t = time.time_ns()
        body = b"".join(tpl % (seq + i, t, t, t) + b"\n" for i in range(batch))
        seq += batch
        writer.write(head % len(body) + body)
        status_line = await reader.readline()
        length = 0
        while (line := await reader.readline()) not in (b"\r\n", b""):
            if line.lower().startswith(b"content-length:"):
                length = int(line.split(b":")[1])
        await reader.readexactly(length)
        ok = status_line.split(b" ")[1] == b"200"
        stats["sent" if ok else "errors"] += batch
    writer.close()


async def _ws_edge(port: int, site: str, key: str, tpl: bytes, per_s: float, stop_ns: int, stats: dict) -> None:
    from websockets.asyncio.client import connect

    async with connect(f"ws://127.0.0.1:{port}/v1/ingest", additional_headers={"X-API-Key": key},
                       compression=None, max_queue=None) as ws:  # fmt: skip

        async def acks() -> None:
            async for message in ws:
                stats[
                    "sent"
                    if b'"accepted"' in (message if isinstance(message, bytes) else message.encode())
                    else "errors"
                ] += 1

        reader = asyncio.create_task(acks())
        seq = 0
        interval_s = 1.0 / per_s
        next_t = time.monotonic() + (hash(site) % 1000) / 1000.0 * interval_s
        while time.time_ns() < stop_ns:
            delay = next_t - time.monotonic()
            if delay > 0:
                await asyncio.sleep(delay)
            next_t += interval_s
            t = time.time_ns()
            await ws.send(tpl % (seq, t, t, t))  # binary frame: no UTF-8 round trip
            seq += 1
        await asyncio.sleep(0.5)
        reader.cancel()


def run_load(args: argparse.Namespace, port: int, keys_: list[tuple[str, str]], out: Path) -> None:
    try:
        import uvloop

        uvloop.install()
    except ImportError:
        pass
    tpls = {site: template(site, args.objects) for site, _ in keys_}
    stats = {"sent": 0, "errors": 0}
    start_ns = time.time_ns()
    (out.parent / "start_ns").write_text(str(start_ns))
    stop_ns = start_ns + int((WARMUP_S + args.seconds) * 1e9)
    per_s = args.rate / args.connections

    async def main() -> None:
        if args.mode == "http":
            jobs = [_http_edge(port, s, k, tpls[s], per_s, args.batch, stop_ns, stats) for s, k in keys_]
        else:
            jobs = [_ws_edge(port, s, k, tpls[s], per_s, stop_ns, stats) for s, k in keys_]
        await asyncio.gather(*jobs)

    asyncio.run(main())
    out.write_text(json.dumps({**stats, "elapsed_s": (time.time_ns() - start_ns) / 1e9, "cpu_s": time.process_time()}))


# --- orchestration ----------------------------------------------------------------------------
def _wait(predicate, what: str, timeout_s: float = 30.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            raise TimeoutError(f"{what} did not start")
        time.sleep(0.05)


def _cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _children(pid: int) -> list[int]:
    """Direct children of ``pid`` (the gateway's validation workers)."""
    out: list[int] = []
    for task in Path(f"/proc/{pid}/task").glob("*/children"):
        out += [int(c) for c in task.read_text().split()]
    return out


def _histogram_quantiles(metrics: str, name: str, qs: tuple[float, ...]) -> dict[str, float]:
    """Upper bucket bounds (ms) holding the given quantiles of a Prometheus histogram (per request)."""
    buckets = [
        (float(m.group(1)), float(m.group(2))) for m in re.finditer(name + r'_bucket\{le="([^"]+)"\} (\S+)', metrics)
    ]
    total = buckets[-1][1] if buckets else 0.0
    out = {}
    for q in qs:
        bound = next((le for le, c in buckets if total and c >= q * total), float("inf"))
        out[f"p{int(q * 100)}"] = bound * 1000.0
    return out


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout=8)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def orchestrate(args: argparse.Namespace) -> dict:
    import httpx

    sys.path.insert(0, str(REPO / "cli" / "src"))
    from msight_cli.ports import free_ports, is_listening
    from msight_cli.seaweed import PORT_NAMES, SeaweedPlan, create_buckets, s3_ready
    from msight_cloud_gateway.auth import hash_key

    work = Path(tempfile.mkdtemp(prefix="bench-gw-"))
    procs: list[subprocess.Popen] = []
    try:
        router_port, gw_port, *weed_ports = free_ports(3 + len(PORT_NAMES) + 2)
        router = f"tcp/127.0.0.1:{router_port}"
        log = open(work / "procs.log", "ab")
        procs.append(
            subprocess.Popen(
                [sys.executable, "-m", "msight_cli.zenoh_router", "--listen", router], stdout=log, stderr=log
            )
        )
        _wait(lambda: is_listening(router_port), "router")
        plan = SeaweedPlan(work / "weed" / "data", weed_ports[0], dict(zip(PORT_NAMES, weed_ports[1:], strict=False)))
        s3 = {
            "endpoint": f"http://127.0.0.1:{weed_ports[0]}",
            "access_key": "gatewaybench",
            "secret_key": "not-used-no-s3",
            "bucket": "msight-raw",
        }
        if not args.no_s3:
            cfg = plan.write_config()
            argv = plan.argv(cfg) + [f"-admin.port={weed_ports[-2]}", f"-admin.port.grpc={weed_ports[-1]}"]
            procs.append(subprocess.Popen(argv, stdout=log, stderr=log))
            _wait(lambda: s3_ready(plan.endpoint, plan.identities["admin"]), "weed")
            create_buckets(plan.endpoint, plan.identities["admin"])
            c = plan.identities["gateway"]
            s3 = {
                "endpoint": plan.endpoint,
                "access_key": c.access_key,
                "secret_key": c.secret_key,
                "bucket": "msight-raw",
            }
        edges = [(f"site-{i:03d}", f"bench-edge-key-{i:03d}-{os.getpid()}") for i in range(args.connections)]
        gw_cfg = {"zenoh": {"mode": "client", "connect": [router]}, "http": {"host": "127.0.0.1", "port": gw_port},
                  "s3": s3, "spool_dir": str(work / "spool"), "log_level": "WARNING",
                  "edge_keys": [{"site": s, "key_sha256": hash_key(k)} for s, k in edges],
                  **json.loads(args.gateway_extra)}  # fmt: skip
        (work / "gw.yaml").write_text(yaml.safe_dump(gw_cfg))
        gw = subprocess.Popen(
            [str(BIN / "msight-cloud-gateway"), "--config", str(work / "gw.yaml")], stdout=log, stderr=log
        )
        procs.append(gw)

        def gw_ready() -> bool:
            try:
                return httpx.get(f"http://127.0.0.1:{gw_port}/healthz", timeout=1).status_code == 200
            except httpx.HTTPError:
                return False

        _wait(gw_ready, "gateway")
        me = [sys.executable, str(Path(__file__).resolve())]
        common = ["--mode", args.mode, "--rate", str(args.rate), "--connections", str(args.connections),
                  "--seconds", str(args.seconds), "--batch", str(args.batch), "--objects", str(args.objects)]  # fmt: skip
        sub = subprocess.Popen(
            [*me, "--role", "subscriber", "--router", router, "--out", str(work / "sub.json"), *common],
            stdout=log,
            stderr=log,
        )
        procs.append(sub)
        _wait(lambda: (work / "subscriber.ready").exists(), "subscriber")
        time.sleep(0.5)
        keys_file = work / "keys.json"
        keys_file.write_text(json.dumps(edges))
        others = {"router": procs[0].pid, **({"weed": procs[1].pid} if not args.no_s3 else {})}
        others_cpu0 = {k: _cpu_s(pid) for k, pid in others.items()}
        workers = _children(gw.pid)
        workers_cpu0 = {w: _cpu_s(w) for w in workers}
        cpu0, t0 = _cpu_s(gw.pid), time.monotonic()
        load = subprocess.run([*me, "--role", "load", "--port", str(gw_port), "--keys", str(keys_file),
                               "--out", str(work / "load.json"), *common], stdout=log, stderr=log,
                              timeout=args.seconds + 60)  # fmt: skip
        gw_cpu_s, wall_s = _cpu_s(gw.pid) - cpu0, time.monotonic() - t0
        workers_cpu_s = sum(_cpu_s(w) - c for w, c in workers_cpu0.items() if Path(f"/proc/{w}").exists())
        others_cores = {k: round((_cpu_s(pid) - others_cpu0[k]) / wall_s, 2) for k, pid in others.items()}
        sub.wait(timeout=30)
        metrics = httpx.get(f"http://127.0.0.1:{gw_port}/metrics", timeout=5).text
        if load.returncode != 0:
            raise RuntimeError((work / "procs.log").read_text()[-3000:])
        lres = json.loads((work / "load.json").read_text())
        sres = json.loads((work / "sub.json").read_text())
        lat = sorted(sres["latency_ns"])

        def pct(p: float) -> float:
            return round(lat[min(len(lat) - 1, int(p / 100 * len(lat)))] / 1e6, 2) if lat else float("nan")

        internal = _histogram_quantiles(metrics, "msight_gateway_ingest_to_fanout_seconds", (0.5, 0.99))
        accepted = sum(
            float(m.group(1))
            for m in re.finditer(r'msight_gateway_lists_total\{.*outcome="accepted".*\} (\S+)', metrics)
        )
        return {
            "mode": args.mode, "connections": args.connections, "objects": args.objects,
            "batch": args.batch if args.mode == "http" else 1, "target_rate": args.rate, "s3": not args.no_s3,
            "measured_s": args.seconds,
            "fanout_rate_per_s": round(len(lat) / args.seconds, 1),
            "accepted_total": int(accepted), "load_sent": lres["sent"], "load_errors": lres["errors"],
            "received_total": sres["received_total"],
            "latency_ms": {"p50": pct(50), "p95": pct(95), "p99": pct(99), "max": pct(100)},
            "gateway_internal_ms_bucket_upper": internal,
            "gateway_cpu_cores": round(gw_cpu_s / wall_s, 2),
            "validation_workers_cpu_cores": round(workers_cpu_s / wall_s, 2),
            "other_cpu_cores": {**others_cores, "load_generator": round(lres["cpu_s"] / lres["elapsed_s"], 2),
                                "subscriber": round(sres["cpu_s"] / wall_s, 2)},
            "gateway_extra": json.loads(args.gateway_extra),
            "loadavg_1min_after": os.getloadavg()[0],
        }  # fmt: skip
    finally:
        for proc in reversed(procs):
            _stop(proc)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--mode", choices=["http", "ws"], default="http")
    p.add_argument("--rate", type=float, default=2000.0, help="lists per second, all connections together")
    p.add_argument("--connections", type=int, default=50)
    p.add_argument("--seconds", type=float, default=10.0, help="measured seconds (after a 2 s warm-up)")
    p.add_argument("--batch", type=int, default=5, help="lists per HTTP request")
    p.add_argument("--objects", type=int, default=30)
    p.add_argument("--no-s3", action="store_true", help="no SeaweedFS: the gateway spools only")
    p.add_argument("--json", type=Path, help="also write the result here")
    p.add_argument(
        "--gateway-extra", default="{}", help="JSON merged into the gateway config, e.g. '{\"fanout_express\": false}'"
    )
    p.add_argument(
        "--role", choices=["orchestrate", "subscriber", "load"], default="orchestrate", help=argparse.SUPPRESS
    )
    p.add_argument("--router", help=argparse.SUPPRESS)
    p.add_argument("--port", type=int, help=argparse.SUPPRESS)
    p.add_argument("--keys", type=Path, help=argparse.SUPPRESS)
    p.add_argument("--out", type=Path, help=argparse.SUPPRESS)
    args = p.parse_args()
    if not 1 <= args.seconds <= 60 or not 1 <= args.connections <= 500:
        p.error("keep it bounded: 1 <= --seconds <= 60, 1 <= --connections <= 500")
    if args.role == "subscriber":
        run_subscriber(args.router, args.out, args.seconds)
        return 0
    if args.role == "load":
        run_load(args, args.port, [tuple(x) for x in json.loads(args.keys.read_text())], args.out)
        return 0
    result = orchestrate(args)
    text = json.dumps(result, indent=2)
    print(text)
    if args.json:
        args.json.write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
