"""Trajectory API query latency over 24 hours of one site (2.5 Hz, 30 objects) in a real SeaweedFS.

Writes 24 site-hours in the archiver's exact layout and format (msight_archiver.trajectories:
hive partitions site/date/hour, sorted by (track_id, t_ns), zstd, 16384-row groups), 30 tracks
alive at any time, each 60 s long (6.48 M points), starts ``msight-trajectory-api`` in its own
process with the read-only identity, then times ``GET /v1/trajectories`` for random 10-minute
windows, one request at a time, end to end (HTTP client to parsed JSON). Bounded: ~1 min.

    .venv/bin/python bench/bench_trajectory_query.py --queries 40
"""

from __future__ import annotations

import argparse
import json
import os
import random
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pyarrow as pa
import yaml

REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
HOUR_NS = 3600 * 10**9
SITE = "bench-site"


def synth_hour(hour_start_ns: int, *, rate_hz: float = 2.5, concurrent: int = 30, life_s: float = 60.0) -> pa.Table:
    """One site-hour of points: ``concurrent`` tracks alive at once, a new id every life_s/concurrent s."""
    from msight_archiver.trajectories import SCHEMA

    dt_ns = int(1e9 / rate_hz)
    times = np.arange(hour_start_ns, hour_start_ns + HOUR_NS, dt_ns, dtype=np.int64)
    spacing_ns = int(life_s * 1e9 / concurrent)
    first_id = (hour_start_ns - int(life_s * 1e9)) // spacing_ns + 1
    t_parts, id_parts = [], []
    for k in range(concurrent + 1):
        ids = (times - k * spacing_ns) // spacing_ns
        alive = (ids >= first_id) & ((times - ids * spacing_ns) < life_s * 1e9)
        t_parts.append(times[alive])
        id_parts.append(ids[alive])
    t, tid = np.concatenate(t_parts), np.concatenate(id_parts)
    age_s = (t - tid * spacing_ns) / 1e9
    n = len(t)
    x, y = -300.0 + 10.0 * age_s, (tid % 7) * 3.5
    f32 = np.float32
    table = pa.table({
        "track_id": tid, "t_ns": t, "seq": (t - hour_start_ns) // dt_ns,
        "object_class": np.array(["car", "truck_bus_trailer", "motorcyclist_cyclist_pedestrian"])[tid % 3],
        "class_confidence": np.full(n, 0.9, f32), "lat_deg": 42.3 + y / 111_000.0, "lon_deg": -83.7 + x / 82_000.0,
        "x_m": x, "y_m": y, "heading_deg": np.full(n, 90.0, f32), "speed_mps": np.full(n, 10.0, f32),
        "length_m": np.full(n, 4.5, f32), "width_m": np.full(n, 1.8, f32), "var_e_m2": np.full(n, 0.2, f32),
        "cov_en_m2": np.zeros(n, f32), "var_n_m2": np.full(n, 0.2, f32),
    }, schema=SCHEMA)  # fmt: skip
    return table.sort_by([("track_id", "ascending"), ("t_ns", "ascending")])


def _wait(predicate, what: str, timeout_s: float = 30.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            raise TimeoutError(f"{what} did not start")
        time.sleep(0.1)


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout=8)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def _cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _iso(ns: int) -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%S", time.gmtime(ns // 10**9)) + f".{ns % 10**9 // 1000:06d}Z"


def run(args: argparse.Namespace) -> dict:
    import httpx

    from msight_archiver.trajectories import partition_prefix, to_parquet_bytes
    from msight_cli.ports import free_ports
    from msight_cli.seaweed import PORT_NAMES, SeaweedPlan, create_buckets, s3_client, s3_ready

    work = Path(tempfile.mkdtemp(prefix="bench-traj-"))
    procs: list[subprocess.Popen] = []
    log = open(work / "procs.log", "ab")
    try:
        api_port, *ports = free_ports(1 + len(PORT_NAMES) + 3)
        plan = SeaweedPlan(work / "weed" / "data", ports[0], dict(zip(PORT_NAMES, ports[1:], strict=False)))
        argv = plan.argv(plan.write_config()) + [f"-admin.port={ports[-2]}", f"-admin.port.grpc={ports[-1]}"]
        procs.append(subprocess.Popen(argv, stdout=log, stderr=log))
        _wait(lambda: s3_ready(plan.endpoint, plan.identities["admin"]), "weed")
        create_buckets(plan.endpoint, plan.identities["admin"])
        writer = s3_client(plan.endpoint, plan.identities["archiver"])
        day0 = (time.time_ns() // HOUR_NS - 25) * HOUR_NS
        t0 = time.perf_counter()
        rows = 0
        for h in range(24):
            table = synth_hour(day0 + h * HOUR_NS)
            rows += table.num_rows
            key = partition_prefix("trajectories", SITE, (day0 + h * HOUR_NS) // HOUR_NS) + "part-archiver-0.parquet"
            writer.put_object(
                Bucket="msight-trajectories", Key=key, Body=to_parquet_bytes(table, row_group_rows=16_384)
            )
        gen_s = time.perf_counter() - t0
        c = plan.identities["trajectory-api"]
        cfg = {"http": {"host": "127.0.0.1", "port": api_port}, "log_level": "WARNING",
               "s3": {"endpoint": plan.endpoint, "access_key": c.access_key, "secret_key": c.secret_key,
                      "bucket": "msight-trajectories"}}  # fmt: skip
        (work / "api.yaml").write_text(yaml.safe_dump(cfg))
        procs.append(
            subprocess.Popen(
                [str(BIN / "msight-trajectory-api"), "--config", str(work / "api.yaml")], stdout=log, stderr=log
            )
        )
        url = f"http://127.0.0.1:{api_port}"

        def up() -> bool:
            try:
                return httpx.get(f"{url}/healthz", timeout=1).status_code == 200
            except httpx.HTTPError:
                return False

        _wait(up, "trajectory-api")
        rng = random.Random(7)
        results = {}
        api_pid = procs[-1].pid
        with httpx.Client(timeout=30) as client:
            for limit in args.limits:
                times_ms, parse_ms, points, tracks = [], [], [], []
                cpu0 = None
                for i in range(args.queries + 2):  # the first two warm the footer cache and connections
                    start = day0 + rng.randrange(0, 24 * 3600 - 600) * 10**9
                    params = {"site": SITE, "start": _iso(start), "end": _iso(start + 600 * 10**9), "limit": limit}
                    if i == 2:
                        cpu0 = _cpu_s(api_pid)
                    a = time.perf_counter()
                    r = client.get(f"{url}/v1/trajectories", params=params)  # returns with the whole body read
                    b = time.perf_counter()
                    body = r.json()
                    assert r.status_code == 200, r.text
                    if i >= 2:
                        times_ms.append((b - a) * 1000)
                        parse_ms.append((time.perf_counter() - b) * 1000)
                        points.append(sum(t["n_points"] for t in body["trajectories"]))
                        tracks.append(body["count"])
                q = statistics.quantiles(times_ms, n=20)
                results[f"limit={limit}"] = {"p50_ms": round(statistics.median(times_ms), 1), "p95_ms": round(q[18], 1),
                                             "max_ms": round(max(times_ms), 1), "tracks_per_page": round(statistics.mean(tracks), 1),
                                             "points_per_page": round(statistics.mean(points)),
                                             "server_cpu_ms_per_query": round((_cpu_s(api_pid) - cpu0) * 1000 / args.queries, 1),
                                             "client_json_parse_p50_ms": round(statistics.median(parse_ms), 1)}  # fmt: skip
        return {"rows_total": rows, "hours": 24, "generate_and_upload_s": round(gen_s, 1), "queries": args.queries,
                "window_s": 600, "results": results, "loadavg_1min": os.getloadavg()[0]}  # fmt: skip
    finally:
        for proc in reversed(procs):
            _stop(proc)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--queries", type=int, default=40)
    p.add_argument("--limits", type=int, nargs="+", default=[100, 1000], help="tracks per page to time")
    p.add_argument("--json", type=Path)
    args = p.parse_args()
    if not 5 <= args.queries <= 500:
        p.error("5 <= --queries <= 500")
    result = run(args)
    text = json.dumps(result, indent=2)
    print(text)
    if args.json:
        args.json.write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
