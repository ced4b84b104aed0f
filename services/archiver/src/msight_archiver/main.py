"""``msight-archiver --config FILE.yaml``: archive the cloud fan-out as Parquet until SIGTERM."""

from __future__ import annotations

import argparse
import logging
import os
import signal
import sys
import threading

from msight_archiver.settings import Settings
from msight_shared.config_errors import ConfigError


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="msight-archiver", description=__doc__)
    parser.add_argument("--config", required=True, help="archiver YAML (see docs/helpers/service-configs.md)")
    parser.add_argument("--healthcheck", action="store_true", help="exit 0 if the archiver's presence is on zenoh")
    args = parser.parse_args(argv)
    from msight_archiver.settings import load_settings

    try:
        settings = load_settings(args.config)
    except ConfigError as exc:
        sys.stderr.write(f"msight-archiver: {exc}\n")
        return 2
    if args.healthcheck:
        return healthcheck(settings)
    logging.basicConfig(level=settings.log_level.upper(), stream=sys.stderr,
                        format="%(asctime)s %(levelname)s %(name)s: %(message)s")  # fmt: skip
    from msight_archiver import __version__
    from msight_archiver.service import Archiver, make_s3_client
    from msight_shared.presence import declare_presence
    from msight_shared.zenoh_config import open_session

    log = logging.getLogger("msight_archiver")
    stop = threading.Event()

    def on_signal(*_: object) -> None:
        if not stop.is_set():
            _exit_after(settings.shutdown_timeout_s, log)
        stop.set()

    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, on_signal)
    archiver = Archiver(settings, s3=make_s3_client(settings))
    session = open_session(settings.zenoh)
    try:
        archiver.subscribe(session)
        presence = declare_presence(session, scope="cloud", service="archiver", version=__version__)
        log.info(
            "archiver ready: %s -> s3://%s/%s", "msight/cloud/sites/*/vehicles", settings.s3.bucket, settings.s3.prefix
        )
        stop.wait()
        presence.undeclare()
    finally:
        archiver.close(timeout_s=settings.shutdown_timeout_s / 2)
        session.close()
        log.info("archiver stopped: %s", archiver.stats)
    return 0


def _exit_after(deadline_s: float, log: logging.Logger) -> None:
    """A stop must end even when storage or the router died with us (``kill -9`` of ``msight up``
    takes them all down at once): past the deadline, exit. The journal on disk already holds every
    list that was not written out; the next start writes it."""

    def give_up() -> None:
        log.error("stop took over %.0f s (storage or zenoh unreachable); exiting, the journal keeps the rest", deadline_s)
        os._exit(1)

    timer = threading.Timer(deadline_s, give_up)
    timer.daemon = True
    timer.start()


def healthcheck(settings: Settings) -> int:
    """For Docker's HEALTHCHECK: 0 when the archiver's liveliness token is visible on zenoh."""
    from msight_shared.presence import is_alive
    from msight_shared.zenoh_config import open_session

    try:
        with open_session(settings.zenoh.model_copy(update={"connect_timeout_ms": 2000})) as session:
            return 0 if is_alive(session, scope="cloud", service="archiver", timeout_s=2.0) else 1
    except Exception:  # noqa: BLE001 - zenoh.ZError: router unreachable means unhealthy
        return 1


def run() -> None:
    sys.exit(main())
