import socket
import subprocess
import sys
from pathlib import Path

import pytest

from msight_cli.main import build_parser
from msight_cli.ports import DuplicatePortError, PortInUseError, check_free, free_ports
from msight_cli.up import _ports

MSIGHT = str(Path(sys.executable).parent / "msight")


def _time_wait_port() -> int:
    """A port with no listener left but a connection in TIME_WAIT on it (its side closed first),
    as a server leaves it: SO_REUSEADDR, as uvicorn and zenoh set it (Linux needs both sides' flag)."""
    with socket.socket() as server:
        server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        server.bind(("127.0.0.1", 0))
        server.listen()
        port = server.getsockname()[1]
        client = socket.create_connection(("127.0.0.1", port))
        conn, _ = server.accept()
        conn.close()  # the server side closes first: TIME_WAIT stays on (127.0.0.1, port)
        client.recv(1)
        client.close()
    return port


def test_a_port_in_time_wait_is_free():
    check_free(_time_wait_port(), "gateway")


def test_a_listening_port_is_in_use():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        with pytest.raises(PortInUseError, match=rf"port {s.getsockname()[1]} .*already in use"):
            check_free(s.getsockname()[1], "gateway")


def _up_args(*argv: str):
    return build_parser().parse_args(["up", *argv])


def test_one_port_chosen_for_two_services_is_refused_naming_both_options():
    (port,) = free_ports(1)
    with pytest.raises(DuplicatePortError, match=rf"port {port} was chosen twice \(--cloud-zenoh-port and --gateway-port\)"):
        _ports(_up_args("--cloud-zenoh-port", str(port), "--gateway-port", str(port)))


def test_a_duplicate_port_exits_2_before_anything_starts(tmp_path):
    (port,) = free_ports(1)
    res = subprocess.run([MSIGHT, "up", "--api-port", str(port), "--s3-port", str(port), "--for", "1", "--run-dir", str(tmp_path)],
                         capture_output=True, text=True, timeout=60)  # fmt: skip
    assert res.returncode == 2 and "--api-port and --s3-port" in res.stderr and "Traceback" not in res.stderr
    assert not any(tmp_path.iterdir())


@pytest.mark.parametrize("value", ["0", "-1", "65536", "99999999", "http"])
def test_a_port_outside_1_65535_is_an_argument_error(capsys, value):
    with pytest.raises(SystemExit) as exc:
        _up_args("--gateway-port", value)
    assert exc.value.code == 2 and "error: argument --gateway-port" in capsys.readouterr().err
