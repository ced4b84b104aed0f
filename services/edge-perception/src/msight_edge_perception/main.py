"""``msight-edge-perception --config FILE``: run the roadside perception service."""

from __future__ import annotations

import argparse
import logging
import signal
import sys
import threading
from pathlib import Path

from msight_shared.config_errors import ConfigError


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="msight-edge-perception", description=__doc__)
    parser.add_argument("--config", type=Path, required=True, help="service settings YAML")
    parser.add_argument("--healthcheck", action="store_true", help="exit 0 if a running instance is alive on zenoh")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    from msight_edge_perception.service import EdgeService
    from msight_edge_perception.settings import load_settings

    if args.healthcheck:
        return _healthcheck(args.config)
    try:
        service = EdgeService(load_settings(args.config))
    except ConfigError as exc:
        sys.stderr.write(f"msight-edge-perception: error: {exc}\n")
        return 2
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    service.run(stop)
    return 0


def _healthcheck(config: Path) -> int:
    """For container healthchecks: is this site's edge-perception presence visible on zenoh?"""
    from msight_edge_perception.settings import load_settings
    from msight_shared.presence import is_alive
    from msight_shared.site import load_site
    from msight_shared.zenoh_config import open_session

    try:
        settings = load_settings(config)
        site_id = load_site(settings.site).id
        with open_session(settings.zenoh.model_copy(update={"mode": "client"})) as session:
            return 0 if is_alive(session, scope=site_id, service="edge-perception", timeout_s=2.0) else 1
    except Exception as exc:  # any failure means "not healthy", said in one line
        sys.stderr.write(f"unhealthy: {exc}\n")
        return 1


def run() -> None:
    sys.exit(main())
