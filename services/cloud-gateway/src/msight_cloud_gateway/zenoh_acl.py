"""The cloud zenoh router's access control, built from the list of sites and users.

Subjects are told apart by their user name (zenoh ``transport.auth.usrpwd``), default deny:

- cloud services (``gateway``, ``archiver``, ...): everything, both directions;
- third parties: may declare subscribers on ``msight/cloud/sites/*/vehicles`` and receive those
  puts, and ask who is alive under ``msight/cloud/alive/*``; they can publish nothing;
- edge device ``edge-<site>``: may put only under ``msight/<site>/**`` (for a deployment where the
  edge joins zenoh directly; in MSight's own stack the edge reaches the cloud through the gateway).

``deploy/zenoh/cloud-router.json5`` is this function's output for the demo sites; the test
checks that the two agree and that a real router enforces it.
"""

from __future__ import annotations

import json
from typing import Any

from msight_shared import keys

CLOUD_SERVICES = ("gateway", "archiver", "trajectory-api")


def edge_user(site: str) -> str:
    return f"edge-{site}"


def build_acl(
    *, sites: list[str], third_party_users: list[str], service_users: list[str] | None = None
) -> dict[str, Any]:
    """The ``access_control`` block (zenoh 1.x syntax)."""
    services = list(service_users or CLOUD_SERVICES)
    for site in sites:
        keys.vehicles(site)  # validates the id
    rules: list[dict[str, Any]] = [
        {"id": "cloud-services", "permission": "allow", "flows": ["ingress", "egress"],
         "messages": ["put", "delete", "declare_subscriber", "query", "declare_queryable", "reply",
                      "liveliness_token", "declare_liveliness_subscriber", "liveliness_query"],
         # '**' never matches a '@' chunk: the advanced publishers' caches, heartbeats and
         # liveliness (zenoh-ext, <key>/@adv/...) that the archiver recovers from need their own.
         "key_exprs": ["**", "**/@adv/**"]},
        {"id": "third-party-subscribe", "permission": "allow", "flows": ["ingress"],
         "messages": ["declare_subscriber"], "key_exprs": [keys.cloud_vehicles_all()]},
        {"id": "third-party-receive", "permission": "allow", "flows": ["egress"],
         "messages": ["put"], "key_exprs": [keys.cloud_vehicles_all()]},
        # Ask who is alive (ingress) and receive the tokens and replies (egress); never the other
        # way round: a token or reply of a third party would fake a cloud service's presence.
        {"id": "third-party-presence-ask", "permission": "allow", "flows": ["ingress"],
         "messages": ["liveliness_query", "declare_liveliness_subscriber", "query"],
         "key_exprs": [keys.alive_all("cloud")]},
        {"id": "third-party-presence-receive", "permission": "allow", "flows": ["egress"],
         "messages": ["liveliness_token", "reply"], "key_exprs": [keys.alive_all("cloud")]},
    ]  # fmt: skip
    subjects: list[dict[str, Any]] = [
        {"id": "cloud-services", "usernames": services},
        {"id": "third-parties", "usernames": list(third_party_users)},
    ]
    policies: list[dict[str, Any]] = [
        {"rules": ["cloud-services"], "subjects": ["cloud-services"]},
        {
            "rules": [
                "third-party-subscribe",
                "third-party-receive",
                "third-party-presence-ask",
                "third-party-presence-receive",
            ],
            "subjects": ["third-parties"],
        },
    ]
    for site in sites:
        rules.append({"id": f"edge-{site}-publish", "permission": "allow", "flows": ["ingress"],
                      "messages": ["put", "delete"], "key_exprs": [f"msight/{site}/**"]})  # fmt: skip
        subjects.append({"id": f"edge-{site}", "usernames": [edge_user(site)]})
        policies.append({"rules": [f"edge-{site}-publish"], "subjects": [f"edge-{site}"]})
    return {"enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects, "policies": policies}


def router_config(
    *, sites: list[str], third_party_users: list[str], listen: list[str], dictionary_file: str
) -> dict[str, Any]:
    """A whole router configuration: loopback-safe defaults, user/password auth, the ACL."""
    return {
        "mode": "router",
        "listen": {"endpoints": listen},
        "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}},
        "timestamping": {"enabled": True},
        "transport": {"auth": {"usrpwd": {"dictionary_file": dictionary_file}}},
        "access_control": build_acl(sites=sites, third_party_users=third_party_users),
    }


def render_json5(config: dict[str, Any], header: str) -> str:
    """JSON (valid JSON5) with a comment header."""
    comment = "".join(f"// {line}\n" if line else "//\n" for line in header.splitlines())
    return comment + json.dumps(config, indent=2) + "\n"
