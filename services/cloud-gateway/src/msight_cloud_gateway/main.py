"""``msight-cloud-gateway --config FILE.yaml``: validate the config, then serve with uvicorn."""

from __future__ import annotations

import argparse
import logging
import sys
from typing import Any

from msight_shared.config_errors import ConfigError


def _parse(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="msight-cloud-gateway", description=__doc__)
    parser.add_argument("--config", required=True, help="gateway YAML (see docs/helpers/service-configs.md)")
    parser.add_argument("--healthcheck", action="store_true", help="exit 0 if the running gateway answers /healthz")
    return parser.parse_args(argv)


def healthcheck(host: str, port: int, timeout_s: float = 3.0) -> int:
    """For Docker's HEALTHCHECK: 0 when GET /healthz answers 200."""
    import urllib.error
    import urllib.request

    host = "127.0.0.1" if host in ("0.0.0.0", "::", "") else host
    try:
        with urllib.request.urlopen(f"http://{host}:{port}/healthz", timeout=timeout_s) as response:
            return 0 if response.status == 200 else 1
    except (urllib.error.URLError, OSError):
        return 1


def main(argv: list[str] | None = None) -> int:
    args = _parse(argv)
    from msight_cloud_gateway.settings import load_settings

    try:
        settings = load_settings(args.config)
    except ConfigError as exc:
        sys.stderr.write(f"msight-cloud-gateway: {exc}\n")
        return 2
    if args.healthcheck:
        return healthcheck(settings.http.host, settings.http.port)
    logging.basicConfig(
        level=settings.log_level.upper(), stream=sys.stderr, format="%(asctime)s %(levelname)s %(name)s: %(message)s"
    )
    import uvicorn

    from msight_cloud_gateway.app import create_app

    try:
        app = create_app(settings)
    except ValueError as exc:  # e.g. one key hash bound to two sites
        sys.stderr.write(f"msight-cloud-gateway: {args.config}: edge_keys: {exc}. Fix: give each key one site\n")
        return 2
    config = uvicorn.Config(
        app,
        host=settings.http.host,
        port=settings.http.port,
        loop="auto",
        http=_header_timeout_protocol(settings.header_timeout_s),
        ws=settings.ws_implementation,
        ws_max_size=settings.max_ws_message_bytes + 1024,
        log_level=settings.log_level.lower(),
        access_log=False,
        timeout_graceful_shutdown=1,  # then the lifespan flushes: all within the 5 s of SIGTERM
    )
    server = _server(app, config)
    server.run()
    return 0 if server.started else 3  # uvicorn.run's exit status when it could not start (port in use)


def _header_timeout_protocol(timeout_s: float) -> Any:
    """uvicorn's httptools protocol that closes a connection whose request headers are not all in
    ``timeout_s`` after it opened or its request began: uvicorn has no such timeout, and a client
    that sent part of a request line (no key needed) held its connection and descriptor for ever."""
    from uvicorn.protocols.http.httptools_impl import HttpToolsProtocol

    class Protocol(HttpToolsProtocol):
        _header_timer: Any = None

        def _arm(self) -> None:
            if self._header_timer is None:
                self._header_timer = self.loop.call_later(timeout_s, self._headers_too_slow)

        def _disarm(self) -> None:
            if self._header_timer is not None:
                self._header_timer.cancel()
                self._header_timer = None

        def _headers_too_slow(self) -> None:
            self._header_timer = None
            if not self.transport.is_closing():
                self.transport.close()

        def connection_made(self, transport: Any) -> None:
            super().connection_made(transport)
            self._arm()

        def connection_lost(self, exc: Exception | None) -> None:
            self._disarm()
            super().connection_lost(exc)

        def on_message_begin(self) -> None:
            self._arm()
            super().on_message_begin()

        def on_headers_complete(self) -> None:
            self._disarm()
            super().on_headers_complete()

    return Protocol


def _server(app: Any, config: Any) -> Any:
    """uvicorn's Server that ends the stream API's streams when it starts to shut down: an open
    SSE response would hold the graceful shutdown until its timeout, then be cut off."""
    import uvicorn

    class Server(uvicorn.Server):
        async def shutdown(self, sockets: Any = None) -> None:
            if (hub := app.state.gw.hub) is not None:
                hub.end_streams()
            await super().shutdown(sockets)

    return Server(config)


def run() -> None:
    sys.exit(main())
