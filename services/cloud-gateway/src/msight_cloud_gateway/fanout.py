"""Fan-out on the cloud zenoh, and the in-process hub that feeds the third-party stream API.

Every accepted list is put on ``keys.cloud_vehicles(site)`` by one advanced publisher per site,
declared on first use and reused. Its cache (``fanout_cache_samples`` per site) and publisher
detection let a subscriber that was down (the archiver restarting) query what it missed; its
heartbeat lets subscribers notice and recover a gap while running.

The stream API does not tap the ingest path: it subscribes the fan-out like any other consumer
(``StreamHub``, one subscriber per site while someone streams it), so what a third party
sees is exactly what is on zenoh.
"""

from __future__ import annotations

import asyncio
import logging
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from msight_shared import keys

log = logging.getLogger(__name__)


class Fanout:
    """Publishers per site on one zenoh session. ``publish`` is called from the event loop."""

    def __init__(self, session: Any, *, cache_samples: int, express: bool) -> None:
        self._session = session
        self._cache_samples = cache_samples
        self._express = express
        self._publishers: dict[str, Any] = {}

    def _publisher(self, site: str) -> Any:
        import zenoh
        import zenoh.ext as zext

        pub = self._publishers.get(site)
        if pub is None:
            pub = zext.declare_advanced_publisher(
                self._session,
                keys.cloud_vehicles(site),
                encoding=zenoh.Encoding.APPLICATION_JSON,
                express=self._express,
                congestion_control=zenoh.CongestionControl.BLOCK,  # never drop an accepted list
                reliability=zenoh.Reliability.RELIABLE,
                cache=zext.CacheConfig(max_samples=self._cache_samples),
                sample_miss_detection=zext.MissDetectionConfig(heartbeat=1.0),
                publisher_detection=True,
            )
            self._publishers[site] = pub
        return pub

    def publish(self, site: str, payload: bytes) -> None:
        self._publisher(site).put(payload)

    def close(self) -> None:
        for pub in self._publishers.values():
            try:
                pub.undeclare()
            except Exception as exc:  # zenoh raises its own ZError; the session may be gone  # noqa: BLE001
                log.debug("undeclare publisher: %s", exc)
        self._publishers.clear()


END_OF_STREAM = b""  # never a list: the stream routes end on it


@dataclass(eq=False)
class StreamClient:
    site: str
    queue: asyncio.Queue[bytes]
    dropped: int = 0
    on_drop: Callable[[], None] | None = field(default=None, repr=False)

    def offer(self, payload: bytes) -> None:
        """Called on the event loop; a slow client loses its oldest list, never blocks the hub."""
        if self.queue.full():
            self.queue.get_nowait()
            self.dropped += 1
            if self.on_drop is not None:
                self.on_drop()
        self.queue.put_nowait(payload)


class StreamHub:
    """Per-site zenoh subscribers on the fan-out, declared while a stream client wants that site.

    Subscribing only on demand keeps the gateway from receiving its own fan-out back (12 KB per
    list) when nobody streams: that alone cost a tenth of a core at 1,000 lists/s.
    """

    def __init__(self, session: Any, loop: asyncio.AbstractEventLoop, *, queue_max: int) -> None:
        self._session = session
        self._loop = loop
        self._queue_max = queue_max
        self._clients: dict[str, set[StreamClient]] = {}
        self._subscribers: dict[str, Any] = {}
        self._lock = threading.Lock()

    def register(self, site: str, on_drop: Callable[[], None] | None = None) -> StreamClient:
        """Called on the event loop; ValueError for a site that has no fan-out key (nothing registered)."""
        key = keys.cloud_vehicles(site)
        client = StreamClient(site, asyncio.Queue(maxsize=self._queue_max), on_drop=on_drop)
        with self._lock:
            self._clients.setdefault(site, set()).add(client)
            first = site not in self._subscribers
        if first:
            try:
                sub = self._session.declare_subscriber(key, lambda s: self._on_sample(site, s))
            except BaseException:
                self.unregister(client)  # else a ghost that every later list of the site is offered to
                raise
            with self._lock:
                self._subscribers[site] = sub
        return client

    def unregister(self, client: StreamClient) -> None:
        sub = None
        with self._lock:
            group = self._clients.get(client.site)
            if group is not None:
                group.discard(client)
                if not group:
                    del self._clients[client.site]
                    sub = self._subscribers.pop(client.site, None)
        if sub is not None:
            _undeclare(sub)

    def end_streams(self) -> None:
        """Called on the event loop when the server shuts down: each stream ends after what it has
        queued (``END_OF_STREAM``), so that an open response does not hold the graceful shutdown."""
        with self._lock:
            clients = [c for group in self._clients.values() for c in group]
        for client in clients:
            client.offer(END_OF_STREAM)

    def _on_sample(self, site: str, sample: Any) -> None:
        """zenoh thread: hand the bytes to the loop, which fans them out to the site's clients."""
        with self._lock:
            targets = tuple(self._clients.get(site, ()))
        if targets:
            self._loop.call_soon_threadsafe(_deliver, targets, sample.payload.to_bytes())

    def close(self) -> None:
        with self._lock:
            subs = list(self._subscribers.values())
            self._subscribers.clear()
        for sub in subs:
            _undeclare(sub)


def _undeclare(handle: Any) -> None:
    try:
        handle.undeclare()
    except Exception as exc:  # noqa: BLE001 - zenoh's ZError, session already closed
        log.debug("undeclare stream subscriber: %s", exc)


def _deliver(targets: tuple[StreamClient, ...], payload: bytes) -> None:
    for client in targets:
        client.offer(payload)
