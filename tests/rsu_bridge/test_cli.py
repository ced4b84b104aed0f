"""``msight v2x encode|decode`` and ``msight eval latency`` through the real ``msight`` command."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from .conftest import make_list, make_object, random_objects

MSIGHT = shutil.which("msight") or str(Path(sys.executable).with_name("msight"))
VECTOR_BSM = "00143d604043030280ffdbfba868b3584ec40824646400320032000c888fc834e37fff0aaa960fa0040d082408801148d693a431ad275c7c6b49d9e8d693b60e"


def msight(*args: str, stdin: bytes = b"", timeout: float = 120.0) -> subprocess.CompletedProcess[bytes]:
    return subprocess.run([MSIGHT, *args], input=stdin, capture_output=True, timeout=timeout)


def test_encode_then_decode_sdsm(site_path: Path, frame) -> None:
    vehicles = make_list(random_objects(frame, 60, 2), t_ns=time.time_ns())
    enc = msight("v2x", "encode", "--format", "sdsm", "--site", str(site_path), stdin=vehicles.to_wire())
    assert enc.returncode == 0, enc.stderr
    lines = enc.stdout.decode().split()
    assert len(lines) == 2 and all(line.startswith("0029") for line in lines)
    dec = msight("v2x", "decode", "-", "--objects", stdin="\n".join(lines).encode())
    assert dec.returncode == 0, dec.stderr
    objects = [o for line in dec.stdout.decode().splitlines() for o in json.loads(line)["objects"]]
    assert sorted(o["object_id"] for o in objects) == sorted(o.track_id & 0xFFFF for o in vehicles.objects)


def test_encode_bsm_and_decode_raw(frame) -> None:
    vehicles = make_list(
        [make_object(frame, 1, 0, 0), make_object(frame, 2, 3, 3, object_class="motorcyclist_cyclist_pedestrian")]
    )
    enc = msight("v2x", "encode", "--format", "bsm", stdin=vehicles.to_wire())
    assert enc.returncode == 0
    lines = enc.stdout.decode().split()
    assert len(lines) == 1 and lines[0].startswith("0014")
    dec = msight("v2x", "decode", lines[0])
    out = json.loads(dec.stdout)
    assert out["messageId"] == 20 and out["value"]["coreData"]["speed"] == 556


def test_decode_a_public_vector() -> None:
    out = json.loads(msight("v2x", "decode", VECTOR_BSM).stdout)
    assert (
        out["type"] == "BasicSafetyMessage"
        and out["value"]["partII"][0]["partII-Value"][0] == "SpecialVehicleExtensions"
    )


@pytest.mark.parametrize(
    ("args", "stdin", "code", "message"),
    [
        (("v2x", "encode", "--format", "sdsm"), b'{"x": 1}', 2, b"not a valid VehicleList"),
        (("v2x", "encode", "--format", "sdsm"), None, 2, b"needs --site"),
        (("v2x", "decode", "zz"), b"", 1, b"error"),
        (("v2x", "decode", "0029ff"), b"", 1, b"error"),
        # Were tracebacks: an infinite refPos (OverflowError), max-bytes 0 (ZeroDivisionError).
        (("v2x", "encode", "--format", "sdsm", "--ref-lat", "inf", "--ref-lon", "-83"), None, 2, b"refPos"),
        (("v2x", "encode", "--format", "sdsm", "--ref-lat", "42", "--ref-lon", "-83", "--max-bytes", "0"), None, 2,
         b"max_bytes"),
        # Were a ZeroDivisionError, a run that "succeeded" at -3 Hz, and a loss probability of 1.5.
        (("eval", "latency", "--rate-hz", "0"), b"", 2, b"--rate-hz"),
        (("eval", "latency", "--rate-hz", "-3"), b"", 2, b"--rate-hz"),
        (("eval", "latency", "--loss", "1.5"), b"", 2, b"--loss"),
        # Was a traceback (FileExistsError) after the whole 20 s run: the histogram's folder is a file.
        (("eval", "latency", "--out", "/dev/null/phase2.png"), b"", 2, b"--out"),
    ],
)
def test_bad_input_is_a_clear_error(args, stdin, code, message, frame) -> None:
    if stdin is None:
        stdin = make_list([make_object(frame, 1, 0, 0)]).to_wire()
    proc = msight(*args, stdin=stdin)
    assert proc.returncode == code and message in proc.stderr


def test_encode_rejects_nan(frame) -> None:
    payload = make_list([make_object(frame, 1, 1.25, 0)]).to_wire().replace(b'"x_m":1.25', b'"x_m":NaN')
    proc = msight("v2x", "encode", "--format", "bsm", stdin=payload)
    assert proc.returncode == 2 and proc.stdout == b""


def test_eval_latency_json_and_histogram(tmp_path: Path) -> None:
    out = tmp_path / "latency.png"
    proc = msight(
        "eval",
        "latency",
        "--duration-s",
        "2",
        "--objects",
        "20",
        "--formats",
        "sdsm,bsm",
        "--json",
        "--out",
        str(out),
        timeout=180,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    summary = json.loads(proc.stdout)
    assert summary["lost"] == 0 and summary["messages_sent"] > 0
    assert summary["messages_matched"] == summary["messages_received"] == summary["messages_sent"]
    assert 0 < summary["p50_ms"] <= summary["p90_ms"] <= summary["p99_ms"]
    assert out.stat().st_size > 10_000 and out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_listen_prints_decoded_objects_and_a_summary() -> None:
    import socket

    from .conftest import free_port

    port = free_port("udp")
    proc = subprocess.Popen([MSIGHT, "v2x", "listen", "--listen", f"127.0.0.1:{port}", "--duration-s", "4", "--print"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)  # fmt: skip
    try:
        time.sleep(2.0)  # the command loads every plug-in before it binds
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            for _ in range(3):
                s.sendto(bytes.fromhex(VECTOR_BSM), ("127.0.0.1", port))
                s.sendto(b"junk", ("127.0.0.1", port))
                time.sleep(0.2)
        out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    objects = [json.loads(line) for line in out.decode().splitlines()]
    assert objects and all(o["temp_id"] == "010c0c0a" and o["source"] == "bsm" for o in objects)
    summary = json.loads(err.decode().strip().splitlines()[-1])
    assert summary["stats"]["bsm"] == len(objects) and summary["stats"]["malformed"] == len(objects)
