import pytest

from msight_shared import keys


def test_key_layout():
    assert keys.vehicles("state-ellsworth") == "msight/state-ellsworth/vehicles"
    assert keys.camera_status("s1", "NE") == "msight/s1/cameras/NE/status"
    assert keys.alive("s1", "rsu-bridge") == "msight/s1/alive/rsu-bridge"
    assert keys.alive("cloud", "archiver") == "msight/cloud/alive/archiver"
    assert keys.cloud_vehicles("s1") == "msight/cloud/sites/s1/vehicles"
    assert keys.service_status("s1", "rsu-bridge") == "msight/s1/status/rsu-bridge"
    assert keys.site_of_cloud_vehicles(keys.cloud_vehicles("s1")) == "s1"


@pytest.mark.parametrize("bad", ["", "a/b", "*", "**", "a b", "cloud", "-x", "x" * 64, "$*"])
def test_site_ids_that_would_break_keys_are_refused(bad):
    with pytest.raises(ValueError):
        keys.vehicles(bad)


def test_wildcards_only_in_subscriber_helpers():
    assert "*" in keys.vehicles_all() and "*" in keys.cloud_vehicles_all()
    with pytest.raises(ValueError):
        keys.camera_status("s1", "*")
