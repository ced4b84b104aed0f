"""Configuration: defaults, environment overrides, and one-line errors with exit status 2."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from msight_rsu_bridge.main import main
from msight_rsu_bridge.settings import load_settings
from msight_shared.config_errors import ConfigError


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "rsu-bridge.yaml"
    path.write_text(text)
    return path


def test_defaults_and_relative_site(tmp_path: Path, site_path: Path) -> None:
    s = load_settings(write(tmp_path, f"site: {site_path.name}\n"))
    assert s.site == site_path.resolve()
    assert s.formats == ["sdsm"] and s.sdsm.psid == 0x8010 and s.bsm.psid == 0x20
    assert s.sdsm.channel == 183 and s.bsm.channel == 172 and s.rsus is None


def test_environment_fills_fields(tmp_path: Path, site_path: Path, monkeypatch) -> None:
    monkeypatch.setenv("MSIGHT_RSU_BRIDGE_SDSM__MAX_OBJECTS", "12")
    monkeypatch.setenv("MSIGHT_RSU_BRIDGE_FORMATS", '["sdsm","bsm"]')
    s = load_settings(write(tmp_path, f"site: {site_path}\n"))
    assert s.sdsm.max_objects == 12 and s.formats == ["sdsm", "bsm"]


def test_environment_overrides_the_file(tmp_path: Path, site_path: Path, monkeypatch) -> None:
    monkeypatch.setenv("MSIGHT_RSU_BRIDGE_SDSM__MAX_OBJECTS", "32")
    monkeypatch.setenv("MSIGHT_RSU_BRIDGE_STATUS_INTERVAL_S", "7")
    s = load_settings(write(tmp_path, f"site: {site_path}\nsdsm: {{max_objects: 10, psid: 1}}\nstatus_interval_s: 5\n"))
    assert s.sdsm.max_objects == 32 and s.status_interval_s == 7.0
    assert s.sdsm.psid == 1  # the file's other fields of the same block stay


@pytest.mark.parametrize(
    ("text", "field"),
    [
        ("site: x\nformats: [sdsm, cam]\n", "formats[1]"),
        ("site: x\nformats: [sdsm, sdsm]\n", "formats"),
        ("site: x\nsdsm: {psid: zz}\n", "sdsm.psid"),
        ("site: x\nsdsm: {max_objects: 300}\n", "sdsm.max_objects"),
        ("site: x\nbsm: {priority: 9}\n", "bsm.priority"),
        ("site: x\nsource_id: 123\n", "source_id"),
        ("site: x\nsdsm: {ref_semi_major_m: 1.0, ref_semi_minor_m: 2.0}\n", "sdsm.ref_semi_minor_m"),
        ("site: x\nsdsm: {ref_semi_minor_m: 2.0}\n", "sdsm.ref_semi_minor_m"),
        ("site: x\nrsus: [{name: a, host: h, port: 0}]\n", "rsus[0].port"),
        ("site: x\ncolour: red\n", "colour"),
        ("formats: [sdsm]\n", "site"),
        ("site: [\n", "<yaml>"),
        ("- a\n- b\n", "<root>"),
    ],
)
def test_bad_configs_name_the_field(tmp_path: Path, text: str, field: str) -> None:
    with pytest.raises(ConfigError) as exc:
        load_settings(write(tmp_path, text))
    assert exc.value.field == field


def test_main_exits_2_with_one_line(tmp_path: Path, capsys) -> None:
    assert main(["--config", str(write(tmp_path, "site: x\nbsm: {priority: 9}\n"))]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "bsm.priority" in err[0] and "Fix:" in err[0]


def test_main_exits_2_for_a_missing_site(tmp_path: Path, capsys) -> None:
    assert main(["--config", str(write(tmp_path, "site: /nonexistent/site.yaml\n"))]) == 2
    assert "file not found" in capsys.readouterr().err


def test_console_script_exits_2_for_a_missing_config(tmp_path: Path) -> None:
    proc = subprocess.run([sys.executable, "-m", "msight_rsu_bridge.main", "--config", str(tmp_path / "none.yaml")],
                          capture_output=True, text=True, timeout=60)  # fmt: skip
    assert proc.returncode == 2
    assert proc.stderr.strip().endswith("Fix: check the path") and len(proc.stderr.strip().splitlines()) == 1
