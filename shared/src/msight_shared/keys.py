"""Zenoh key expressions: the one place where they are spelt.

Producers use the concrete keys; wildcards (``*``) appear only in the ``*_all`` helpers, which are
for subscribers and queryables. Site, camera and service ids are validated so that no id can
smuggle a wildcard or a separator into a key.

Edge (roadside router):
    msight/<site>/vehicles                    VehicleList, ~2.5 Hz
    msight/<site>/cameras/<camera>/status     CameraStatus, ~1 Hz
    msight/<site>/alive/<service>             liveliness token + SitePresence queryable
    msight/<site>/status/<service>            queryable: the service's counters (JSON)
Cloud (cloud router, fan-out by the gateway):
    msight/cloud/sites/<site>/vehicles        VehicleList accepted by the gateway
    msight/cloud/alive/<service>              liveliness token + SitePresence queryable
"""

from __future__ import annotations

from msight_shared.contracts import is_identifier

ROOT = "msight"
CLOUD = "cloud"


def _check(kind: str, value: str) -> str:
    if not is_identifier(value) or (kind == "site" and value == CLOUD):
        raise ValueError(
            f"invalid {kind} id {value!r}: use 1-63 letters, digits, '-' or '_' "
            f"(starting with a letter or digit){'; ' + repr(CLOUD) + ' is reserved' if kind == 'site' else ''}"
        )
    return value


def vehicles(site: str) -> str:
    return f"{ROOT}/{_check('site', site)}/vehicles"


def vehicles_all() -> str:
    return f"{ROOT}/*/vehicles"


def camera_status(site: str, camera: str) -> str:
    return f"{ROOT}/{_check('site', site)}/cameras/{_check('camera', camera)}/status"


def camera_status_all(site: str) -> str:
    return f"{ROOT}/{_check('site', site)}/cameras/*/status"


def alive(scope: str, service: str) -> str:
    """Presence of ``service`` at an edge site, or in the cloud when ``scope`` is ``"cloud"``."""
    scope = scope if scope == CLOUD else _check("site", scope)
    return f"{ROOT}/{scope}/alive/{_check('service', service)}"


def alive_all(scope: str) -> str:
    scope = scope if scope == CLOUD else _check("site", scope)
    return f"{ROOT}/{scope}/alive/*"


def service_status(site: str, service: str) -> str:
    """Queryable where an edge service answers with its counters (messages, drops, clamps...)."""
    return f"{ROOT}/{_check('site', site)}/status/{_check('service', service)}"


def cloud_vehicles(site: str) -> str:
    return f"{ROOT}/{CLOUD}/sites/{_check('site', site)}/vehicles"


def cloud_vehicles_all() -> str:
    return f"{ROOT}/{CLOUD}/sites/*/vehicles"


def site_of_cloud_vehicles(key: str) -> str:
    """Inverse of ``cloud_vehicles``: the site id in a concrete fan-out key."""
    parts = key.split("/")
    if len(parts) != 5 or parts[:3] != [ROOT, CLOUD, "sites"] or parts[4] != "vehicles":
        raise ValueError(f"not a cloud vehicles key: {key!r}")
    return _check("site", parts[3])
