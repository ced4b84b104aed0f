import json

from msight_shared.zenoh_config import ZenohSettings, ZenohTls, ZenohUser


def test_scouting_off_and_explicit_endpoints_by_default():
    d = ZenohSettings(connect=["tcp/127.0.0.1:7447"]).to_dict()
    assert d["mode"] == "client"
    assert d["scouting"]["multicast"]["enabled"] is False and d["scouting"]["gossip"]["enabled"] is False
    assert d["connect"]["endpoints"] == ["tcp/127.0.0.1:7447"] and d["listen"]["endpoints"] == []


def test_security_fields_pass_through():
    acl = {"enabled": True, "default_permission": "deny", "rules": [], "subjects": [], "policies": []}
    s = ZenohSettings(
        mode="router", listen=["tls/127.0.0.1:7448"],
        tls=ZenohTls(root_ca_certificate="/ca.pem", listen_certificate="/c.pem", listen_private_key="/k.pem", enable_mtls=True),
        auth=ZenohUser(user="edge-1", password="pw"), access_control=acl,
    )  # fmt: skip
    d = s.to_dict()
    assert d["transport"]["link"]["tls"]["enable_mtls"] is True
    assert d["transport"]["auth"]["usrpwd"] == {"user": "edge-1", "password": "pw"}
    assert d["access_control"] == acl


def test_config_builds_in_layers(tmp_path):
    f = tmp_path / "z.json5"
    f.write_text(json.dumps({"mode": "peer", "metadata": {"name": "from-file"}}))
    conf = ZenohSettings(mode="client", config_file=f, overrides={"metadata": {"name": "override"}}).to_config()
    assert json.loads(conf.get_json("mode")) == "client"  # fields beat the file
    assert json.loads(conf.get_json("metadata"))["name"] == "override"  # overrides beat fields
