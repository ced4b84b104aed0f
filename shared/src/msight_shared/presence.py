"""Service presence on zenoh: a liveliness token (the live bit) and a queryable (the details).

``msight up`` and the docker healthchecks wait on the token; ``zenoh get msight/<site>/alive/*``
answers with one ``SitePresence`` per running service.
"""

from __future__ import annotations

import json
import logging
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from msight_shared import keys
from msight_shared.contracts import SitePresence

if TYPE_CHECKING:
    import zenoh

log = logging.getLogger(__name__)


@dataclass
class Presence:
    token: Any
    queryable: Any
    info: SitePresence

    def undeclare(self) -> None:
        for handle in (self.queryable, self.token):
            try:
                handle.undeclare()
            except Exception:  # already closed with its session
                pass


def declare_presence(session: zenoh.Session, *, scope: str, service: str, version: str) -> Presence:
    """Declare ``service`` alive under ``scope`` (a site id or ``"cloud"``) until undeclared."""
    key = keys.alive(scope, service)
    info = SitePresence(scope=scope, service=service, version=version, started_ns=time.time_ns(), pid=os.getpid())
    payload = info.to_wire()
    token = session.liveliness().declare_token(key)
    queryable = session.declare_queryable(key, lambda query: query.reply(key, payload))
    return Presence(token, queryable, info)


def is_alive(session: zenoh.Session, *, scope: str, service: str, timeout_s: float = 1.0) -> bool:
    """True when a liveliness token of ``service`` is visible from ``session``."""
    replies = session.liveliness().get(keys.alive(scope, service), timeout=timeout_s)
    return any(getattr(r, "ok", None) is not None for r in replies)


def answer_status(query: Any, key: str, build: Callable[[], dict]) -> None:
    """Answer one status query with ``build()`` as JSON, or, when building it fails, with a zenoh
    error (zenoh drops a query whose callback raises: the asker would see no service at all)."""
    try:
        try:
            payload = json.dumps(build())
        except Exception as exc:
            log.exception("status query on %s failed", key)
            query.reply_err(f"status failed: {exc}"[:300])
        else:
            query.reply(key, payload)
    finally:
        # Finish the query now: a logged traceback can keep it referenced, and the asker then
        # waits out its timeout (and gets a 'Timeout' error reply besides the real one).
        query.drop()


def declare_status(session: zenoh.Session, key: str, build: Callable[[], dict]) -> Any:
    """A queryable at ``key`` answering with a service's counters (``build()``); undeclare it to stop."""
    return session.declare_queryable(key, lambda query: answer_status(query, key, build))
