"""Everything a request needs, built once in the app lifespan and hung on ``app.state.gw``."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from msight_cloud_gateway.auth import KeyRing
from msight_cloud_gateway.fanout import StreamHub
from msight_cloud_gateway.metrics import Metrics
from msight_cloud_gateway.service import Gateway
from msight_cloud_gateway.settings import Settings
from msight_cloud_gateway.storage import StorageLink
from msight_cloud_gateway.validation import Validator


@dataclass
class AppState:
    settings: Settings
    keyring: KeyRing
    metrics: Metrics
    gateway: Gateway | None = None
    hub: StreamHub | None = None
    storage: StorageLink | None = None
    validator: Validator | None = None
    session: Any = None
    ready: bool = False
    extras: dict[str, Any] = field(default_factory=dict)
