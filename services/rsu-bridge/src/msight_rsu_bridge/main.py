"""``msight-rsu-bridge --config FILE.yaml``: run the bridge until SIGTERM/SIGINT.

Exit status: 0 after a clean stop, 2 for a bad configuration (one line naming file, field, fix),
1 when zenoh cannot be reached. ``--healthcheck`` (container healthchecks) exits 0 when this
site's rsu-bridge presence is visible on zenoh, else 1.
"""

from __future__ import annotations

import argparse
import json
import logging
import signal
import sys
import threading
from collections.abc import Sequence
from importlib.metadata import PackageNotFoundError, version
from typing import TYPE_CHECKING

from msight_shared.config_errors import ConfigError

if TYPE_CHECKING:
    from msight_rsu_bridge.settings import Settings
    from msight_shared.site import SiteConfig

log = logging.getLogger("msight.rsu_bridge")


def _version() -> str:
    try:
        return version("msight-rsu-bridge")
    except PackageNotFoundError:
        return "0+unknown"


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="msight-rsu-bridge", description="VehicleList -> SDSM / Proxy-BSM -> RSU")
    parser.add_argument("--config", required=True, help="rsu-bridge YAML file")
    parser.add_argument("--healthcheck", action="store_true", help="exit 0 if a running instance is alive on zenoh")
    parser.add_argument("-v", "--verbose", action="store_true")
    args = parser.parse_args(argv)
    if args.healthcheck:
        return _healthcheck(args.config)
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.INFO, stream=sys.stderr,
                        format="%(asctime)s %(levelname)s %(name)s: %(message)s")  # fmt: skip
    from msight_rsu_bridge.settings import load_settings
    from msight_shared.site import load_site

    try:
        settings = load_settings(args.config)
        site = load_site(settings.site)
    except ConfigError as exc:
        sys.stderr.write(f"msight-rsu-bridge: error: {exc}\n")
        return 2
    stop = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.set())
    return serve(settings, site, stop)


def serve(settings: Settings, site: SiteConfig, stop: threading.Event) -> int:
    """Subscribe, declare presence, report status every ``status_interval_s`` until ``stop``."""
    import zenoh

    from msight_rsu_bridge.service import SERVICE, Bridge, status_key
    from msight_shared import keys
    from msight_shared.presence import declare_presence, declare_status
    from msight_shared.zenoh_config import open_session

    bridge = Bridge(settings, site)
    try:
        session = open_session(settings.zenoh)
    except zenoh.ZError as exc:
        log.error("cannot open zenoh session (%s): %s", settings.zenoh.connect or settings.zenoh.listen, exc)
        bridge.close()
        return 1
    try:
        key = keys.vehicles(site.id)
        subscriber = session.declare_subscriber(key, lambda sample: bridge.on_sample(sample.payload.to_bytes()))
        skey = status_key(site.id)
        queryable = declare_status(session, skey, bridge.status)
        presence = declare_presence(session, scope=site.id, service=SERVICE, version=_version())
        log.info("rsu-bridge ready: %s -> %s via %s", key, ",".join(settings.formats),
                 [f"{r.host}:{r.port}" for r in bridge.rsus] or "no RSU")  # fmt: skip
        while not stop.wait(settings.status_interval_s):
            log.info("status %s", json.dumps(bridge.status(), sort_keys=True))
        presence.undeclare()
        queryable.undeclare()
        subscriber.undeclare()
    finally:
        log.info("stopping; final status %s", json.dumps(bridge.status(), sort_keys=True))
        session.close()
        bridge.close()
    return 0


def _healthcheck(config: str) -> int:
    """For container healthchecks: is this site's rsu-bridge presence visible on zenoh?"""
    from msight_rsu_bridge.service import SERVICE
    from msight_rsu_bridge.settings import load_settings
    from msight_shared.presence import is_alive
    from msight_shared.site import load_site
    from msight_shared.zenoh_config import open_session

    try:
        settings = load_settings(config)
        site_id = load_site(settings.site).id
        with open_session(settings.zenoh.model_copy(update={"mode": "client"})) as session:
            return 0 if is_alive(session, scope=site_id, service=SERVICE, timeout_s=2.0) else 1
    except Exception as exc:  # any failure means "not healthy", said in one line
        sys.stderr.write(f"unhealthy: {exc}\n")
        return 1


def run() -> None:
    sys.exit(main())


if __name__ == "__main__":
    run()
