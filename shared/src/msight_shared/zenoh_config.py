"""Build a zenoh session configuration from typed settings, in layers: file, fields, overrides.

Scouting (multicast and gossip) is off unless asked for, and listen endpoints are explicit, so a
process never exposes itself on an interface nobody chose. TLS, user/password and access-control
settings are passed through to zenoh unchanged (zenoh 1.x names).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

from pydantic import BaseModel, ConfigDict, Field

if TYPE_CHECKING:  # zenoh is imported lazily: the contracts must not need it
    import zenoh


class ZenohTls(BaseModel):
    model_config = ConfigDict(extra="forbid")
    root_ca_certificate: str | None = None
    listen_certificate: str | None = None
    listen_private_key: str | None = None
    connect_certificate: str | None = None
    connect_private_key: str | None = None
    enable_mtls: bool = False


class ZenohUser(BaseModel):
    model_config = ConfigDict(extra="forbid")
    user: str | None = None
    password: str | None = None
    dictionary_file: str | None = None  # router side: "user:password" lines


class ZenohSettings(BaseModel):
    """How a process joins zenoh. ``overrides`` maps dotted config paths to values (last layer)."""

    model_config = ConfigDict(extra="forbid")
    mode: Literal["peer", "client", "router"] = "client"
    connect: list[str] = Field(default_factory=list)
    listen: list[str] = Field(default_factory=list)
    scouting: bool = False
    connect_timeout_ms: int = Field(default=5000, ge=0)
    exit_on_failure: bool = True
    timestamping: bool = True
    config_file: Path | None = None  # a zenoh JSON5 file, first layer
    tls: ZenohTls | None = None
    auth: ZenohUser | None = None
    access_control: dict[str, Any] | None = None
    overrides: dict[str, Any] = Field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """The zenoh configuration as a plain dict (without the file layer)."""
        cfg: dict[str, Any] = {
            "mode": self.mode,
            "connect": {"endpoints": list(self.connect)},
            "listen": {"endpoints": list(self.listen)},
            "scouting": {
                "multicast": {"enabled": self.scouting},
                "gossip": {"enabled": self.scouting},
            },
            "timestamping": {"enabled": self.timestamping},
        }
        if self.connect:
            cfg["connect"]["timeout_ms"] = self.connect_timeout_ms
            cfg["connect"]["exit_on_failure"] = self.exit_on_failure
        if self.tls is not None:
            cfg.setdefault("transport", {}).setdefault("link", {})["tls"] = self.tls.model_dump(
                exclude_none=True
            )
        if self.auth is not None:
            cfg.setdefault("transport", {})["auth"] = {"usrpwd": self.auth.model_dump(exclude_none=True)}
        if self.access_control is not None:
            cfg["access_control"] = self.access_control
        return cfg

    def to_config(self) -> zenoh.Config:
        import zenoh

        if self.config_file is not None:
            conf = zenoh.Config.from_file(str(self.config_file))
            for key, value in _flatten(self.to_dict()):
                conf.insert_json5(key, json.dumps(value))
        else:
            conf = zenoh.Config.from_json5(json.dumps(self.to_dict()))
        for key, value in self.overrides.items():
            conf.insert_json5(key, json.dumps(value))
        return conf


def _flatten(tree: dict[str, Any], prefix: str = "") -> list[tuple[str, Any]]:
    out: list[tuple[str, Any]] = []
    for key, value in tree.items():
        path = f"{prefix}/{key}" if prefix else key
        if isinstance(value, dict) and value and key != "access_control":
            out.extend(_flatten(value, path))
        else:
            out.append((path, value))
    return out


def open_session(settings: ZenohSettings) -> zenoh.Session:
    """Open a zenoh session; raises ``zenoh.ZError`` when connecting fails."""
    import zenoh

    return zenoh.open(settings.to_config())
