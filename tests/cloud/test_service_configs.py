"""The config contract of ``msight up`` for the three cloud services: bad config -> exit 2, one line."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from msight_archiver.settings import load_settings as load_archiver
from msight_cloud_gateway.settings import load_settings as load_gateway
from msight_shared.config_errors import ConfigError
from msight_trajectory_api.settings import load_settings as load_api

BIN = Path(sys.executable).parent
S3 = {"endpoint": "http://127.0.0.1:9", "access_key": "AKIAREAL123", "secret_key": "real-secret-123"}
GOOD = {
    "cloud-gateway": {"zenoh": {"mode": "client", "connect": ["tcp/127.0.0.1:7447"]}, "http": {"host": "127.0.0.1", "port": 8080},
                      "s3": {**S3, "bucket": "msight-raw"}, "spool_dir": "/tmp/x", "edge_keys": [], "reader_keys_sha256": []},
    "archiver": {"zenoh": {"mode": "client", "connect": ["tcp/127.0.0.1:7447"]}, "s3": {**S3, "bucket": "msight-trajectories"},
                 "spool_dir": "/tmp/x"},
    "trajectory-api": {"http": {"host": "127.0.0.1", "port": 8081}, "s3": {**S3, "bucket": "msight-trajectories"}},
}  # fmt: skip
LOADERS = {"cloud-gateway": load_gateway, "archiver": load_archiver, "trajectory-api": load_api}

BAD = [
    ("cloud-gateway", {"http": {"host": "127.0.0.1", "port": 0}}, "http.port"),
    ("cloud-gateway", {"edge_keys": [{"site": "a", "key_sha256": "not-hex"}]}, "edge_keys[0].key_sha256"),
    ("cloud-gateway", {"s3": {**S3, "secret_key": "changeme"}}, "s3.secret_key"),
    # Reserved: its lists were acked and stored under site=cloud, but every fan-out of them failed.
    ("cloud-gateway", {"edge_keys": [{"site": "cloud", "key_sha256": "0" * 64}]}, "edge_keys[0].site"),
    ("cloud-gateway", {"typo_field": 1}, "typo_field"),
    ("archiver", {"flush_interval_s": -1}, "flush_interval_s"),
    ("archiver", {"s3": {"endpoint": "ftp://x", "access_key": "a1", "secret_key": "b1"}}, "s3.endpoint"),
    ("trajectory-api", {"max_limit": 0}, "max_limit"),
    ("trajectory-api", {"http": "nope"}, "http"),
    # A default above the maximum made every query that named no limit a 422 ("limit 500 exceeds").
    ("trajectory-api", {"default_limit": 500, "max_limit": 100}, "max_limit"),
]


@pytest.mark.parametrize("service", sorted(GOOD))
def test_the_keys_msight_up_writes_are_accepted(tmp_path, service):
    path = tmp_path / f"{service}.yaml"
    path.write_text(yaml.safe_dump(GOOD[service]))
    LOADERS[service](path)


@pytest.mark.parametrize(("service", "change", "field"), BAD)
def test_bad_config_exits_2_with_one_line_naming_file_and_field(tmp_path, service, change, field):
    path = tmp_path / f"{service}.yaml"
    path.write_text(yaml.safe_dump({**GOOD[service], **change}))
    with pytest.raises(ConfigError) as info:
        LOADERS[service](path)
    assert info.value.field == field
    proc = subprocess.run(
        [str(BIN / f"msight-{service}"), "--config", str(path)], capture_output=True, text=True, timeout=30
    )
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and str(path) in lines[0] and field in lines[0] and "Fix:" in lines[0]


def test_environment_overrides_the_file(tmp_path, monkeypatch):
    path = tmp_path / "gw.yaml"
    path.write_text(yaml.safe_dump(GOOD["cloud-gateway"]))
    monkeypatch.setenv("MSIGHT_CLOUD_GATEWAY_HTTP__PORT", "9123")
    monkeypatch.setenv("MSIGHT_CLOUD_GATEWAY_S3__SECRET_KEY", "from-the-env-123")
    s = load_gateway(path)
    assert s.http.port == 9123 and s.s3.secret_key.get_secret_value() == "from-the-env-123"
    assert s.s3.bucket == "msight-raw"  # the rest of the file's s3 block stays


@pytest.mark.parametrize("service", ["cloud-gateway", "trajectory-api"])
def test_healthcheck_fails_when_nothing_listens(tmp_path, service):
    from msight_cli.ports import free_ports

    cfg = {**GOOD[service], "http": {"host": "127.0.0.1", "port": free_ports(1)[0]}}
    path = tmp_path / f"{service}.yaml"
    path.write_text(yaml.safe_dump(cfg))
    proc = subprocess.run(
        [str(BIN / f"msight-{service}"), "--config", str(path), "--healthcheck"], capture_output=True, timeout=30
    )
    assert proc.returncode == 1
