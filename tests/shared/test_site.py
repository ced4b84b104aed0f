from pathlib import Path

import pytest

from msight_shared.config_errors import ConfigError
from msight_shared.contracts import MAX_CAMERAS, VehicleList
from msight_shared.site import find_site, load_site

REPO = Path(__file__).resolve().parents[2]
GOOD = """
id: test-site
origin: {lat_deg: 42.0, lon_deg: -83.0}
cameras:
  - id: NE
    roi_enu_m: [[0, 0], [10, 0], [10, 10]]
"""


def test_repository_site_loads():
    site = load_site(REPO / "sites" / "state-ellsworth" / "site.yaml")
    assert site.id == "state-ellsworth" and {c.id for c in site.cameras} == {"NE", "NW", "SE", "SW"}
    assert site.enu.lat0_deg == pytest.approx(42.22941)
    assert [z.name for z in site.exclusion_zones] == ["central-island"]


@pytest.mark.parametrize(
    "text, field, fix",
    [
        (GOOD.replace("id: test-site", "id: bad/site"), "id", "correct"),
        (GOOD.replace("origin: {lat_deg: 42.0, lon_deg: -83.0}", "origin: {lat_deg: 142.0, lon_deg: -83.0}"), "origin.lat_deg", ""),
        (GOOD.replace("origin: {lat_deg: 42.0, lon_deg: -83.0}", "origin: {lat_deg: 42.0, lon_deg: -83.0, h_m: .inf}"), "origin.h_m", ""),
        (GOOD.replace("origin: {lat_deg: 42.0, lon_deg: -83.0}", "origin: {lat_deg: 42.0, lon_deg: -83.0, h_m: 1e300}"), "origin.h_m", ""),
        (GOOD.replace("[[0, 0], [10, 0], [10, 10]]", "[[0, 0], [10, 0], [20, 0]]"), "cameras[0].roi_enu_m", ""),
        (GOOD + "colour: red\n", "colour", "remove this field"),
        (GOOD.replace("origin: {lat_deg: 42.0, lon_deg: -83.0}\n", ""), "origin", "add this field"),
        ("id: [unclosed", "line", "YAML"),
        ("- just\n- a list\n", "<root>", "mapping"),
        (GOOD.replace("    roi_enu_m", "    calibration: nowhere.json\n    roi_enu_m"), "cameras[0].calibration", "path"),
        (GOOD + "exclusion_zones:\n  - polygon_enu_m: [[0, 0], [5, 0], [10, 0]]\n", "exclusion_zones[0].polygon_enu_m", ""),
        (GOOD + "exclusion_zones:\n  - polygon_enu_m: [[0, 0], [5, 0]]\n", "exclusion_zones[0].polygon_enu_m", ""),
        (GOOD + "exclusion_zones:\n  - polygon_enu_m: [[0, 0], [.inf, 0], [0, 5]]\n", "exclusion_zones[0].polygon_enu_m", ""),
        (GOOD + "exclusion_zones:\n  - polygon_enu_m: [[0, 0], [2e4, 0], [0, 5]]\n", "exclusion_zones[0].polygon_enu_m", ""),
    ],
)
def test_bad_site_files_name_file_field_and_fix(tmp_path, text, field, fix):
    path = tmp_path / "site.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError) as info:
        load_site(path)
    msg = str(info.value)
    assert str(path) in msg and info.value.field.startswith(field) and "Fix:" in msg
    assert fix.lower() in msg.lower()


def test_missing_file_and_unknown_site(tmp_path):
    with pytest.raises(ConfigError, match="file not found"):
        load_site(tmp_path / "nope.yaml")
    with pytest.raises(ConfigError, match="state-ellsworth"):
        find_site("no-such-site", REPO / "sites")


def test_environment_overrides_nested_fields(tmp_path):
    from pydantic import BaseModel

    from msight_shared.config_errors import load_yaml_model

    class Http(BaseModel):
        host: str
        port: int

    class Svc(BaseModel):
        http: Http
        secret: str = ""

    path = tmp_path / "svc.yaml"
    path.write_text("http: {host: 127.0.0.1, port: 80}\n")
    env = {"MSIGHT_SVC_HTTP__PORT": "8080", "MSIGHT_SVC_SECRET": "s3cr3t", "OTHER_X": "1"}
    cfg = load_yaml_model(path, Svc, env_prefix="MSIGHT_SVC_", environ=env)
    assert cfg.http.port == 8080 and cfg.http.host == "127.0.0.1" and cfg.secret == "s3cr3t"
    with pytest.raises(ConfigError, match="http.port"):
        load_yaml_model(path, Svc, env_prefix="MSIGHT_SVC_", environ={"MSIGHT_SVC_HTTP__PORT": "eighty"})


def test_site_file_that_is_not_utf8_is_a_config_error(tmp_path):
    path = tmp_path / "site.yaml"
    path.write_bytes(b"id: \xff\xfe\n")
    with pytest.raises(ConfigError) as info:
        load_site(path)
    assert info.value.field == "<file>" and "UTF-8" in info.value.problem


def _site_with_cameras(n: int) -> str:
    cams = "".join(f"  - id: C{i}\n    roi_enu_m: [[0, 0], [10, 0], [10, 10]]\n" for i in range(n))
    return GOOD.split("cameras:")[0] + "cameras:\n" + cams


def test_site_has_at_most_the_cameras_a_vehicle_list_can_name(tmp_path):
    path = tmp_path / "site.yaml"
    path.write_text(_site_with_cameras(MAX_CAMERAS))
    site = load_site(path)
    VehicleList(site_id=site.id, seq=0, capture_time_ns=1, perception_done_ns=1, publish_time_ns=1,
                cameras=[c.id for c in site.cameras])  # fmt: skip
    path.write_text(_site_with_cameras(MAX_CAMERAS + 1))
    with pytest.raises(ConfigError) as info:
        load_site(path)
    assert info.value.field == "cameras" and f"at most {MAX_CAMERAS}" in info.value.problem
