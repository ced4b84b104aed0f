import subprocess
import sys
from pathlib import Path

import pytest

from msight_cli.main import main
from msight_cli.ports import free_ports

MSIGHT = str(Path(sys.executable).parent / "msight")


def test_help_lists_installed_commands(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    out = capsys.readouterr().out
    for cmd in ("up", "version", "bench"):
        assert cmd in out


def test_version_lists_packages(capsys):
    assert main(["version"]) == 0
    out = capsys.readouterr().out
    assert "msight-shared 0.1.0" in out and "msight 0.1.0" in out


def test_version_prints_a_distribution_found_twice_once(capsys, monkeypatch, tmp_path):
    # An editable install leaves an egg-info beside the source as well as the dist-info.
    for where in ("site-packages", "src"):
        info = tmp_path / where / "msight_dupe-9.9.dist-info"
        info.mkdir(parents=True)
        (info / "METADATA").write_text("Metadata-Version: 2.1\nName: msight-dupe\nVersion: 9.9\n")
        monkeypatch.syspath_prepend(str(tmp_path / where))
    assert main(["version"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines.count("msight-dupe 9.9") == 1
    assert len(lines) == len(set(lines))


def test_bench_contracts_reports_a_p50():
    out = subprocess.run([MSIGHT, "bench", "contracts", "--runs", "300", "--json"], capture_output=True, text=True, check=True)
    import json

    result = json.loads(out.stdout)
    assert result["objects"] == 50 and 0 < result["roundtrip_p50_ms"] < 50


def test_bad_site_config_exits_2_with_one_line(tmp_path):
    bad = tmp_path / "site.yaml"
    bad.write_text("id: x\norigin: {lat_deg: 42, lon_deg: -83}\ncameras: []\n")
    res = subprocess.run([MSIGHT, "up", "--site", str(bad), "--for", "1"], capture_output=True, text=True, timeout=60)
    assert res.returncode == 2
    assert "Traceback" not in res.stderr
    assert str(bad) in res.stderr and "cameras" in res.stderr and "Fix:" in res.stderr


def test_port_in_use_is_named(tmp_path):
    import socket

    (port,) = free_ports(1)
    with socket.socket() as s:
        s.bind(("127.0.0.1", port))
        s.listen()
        res = subprocess.run([MSIGHT, "up", "--gateway-port", str(port), "--for", "1", "--run-dir", str(tmp_path)],
                             capture_output=True, text=True, timeout=60)  # fmt: skip
    assert res.returncode == 2 and f"port {port}" in res.stderr and "Traceback" not in res.stderr


@pytest.mark.parametrize("runs", ["0", "1", "-5"])
def test_bench_contracts_needs_two_runs(capsys, runs):
    from msight_cli.main import build_parser

    with pytest.raises(SystemExit) as exc:
        build_parser().parse_args(["bench", "contracts", "--runs", runs])
    assert exc.value.code == 2 and "error: argument --runs" in capsys.readouterr().err


def test_a_run_folder_that_cannot_be_created_exits_2_without_a_traceback(tmp_path):
    (tmp_path / "file").write_text("")
    res = subprocess.run([MSIGHT, "up", "--run-dir", str(tmp_path / "file" / "run"), "--for", "1"],
                         capture_output=True, text=True, timeout=60)  # fmt: skip
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert "msight: error: cannot create the run folder" in res.stderr
