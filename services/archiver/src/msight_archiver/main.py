"""``msight-archiver --config FILE.yaml``: archive the cloud fan-out as Parquet until SIGTERM."""

from __future__ import annotations

import argparse
import logging
import signal
import sys
import threading

from msight_shared.config_errors import ConfigError


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="msight-archiver", description=__doc__)
    parser.add_argument("--config", required=True, help="archiver YAML (see docs/helpers/service-configs.md)")
    args = parser.parse_args(argv)
    from msight_archiver.settings import load_settings

    try:
        settings = load_settings(args.config)
    except ConfigError as exc:
        sys.stderr.write(f"msight-archiver: {exc}\n")
        return 2
    logging.basicConfig(level=settings.log_level.upper(), stream=sys.stderr,
                        format="%(asctime)s %(levelname)s %(name)s: %(message)s")  # fmt: skip
    from msight_shared.presence import declare_presence
    from msight_shared.zenoh_config import open_session

    from msight_archiver import __version__
    from msight_archiver.service import Archiver, make_s3_client

    log = logging.getLogger("msight_archiver")
    stop = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.set())
    archiver = Archiver(settings, s3=make_s3_client(settings))
    session = open_session(settings.zenoh)
    try:
        archiver.subscribe(session)
        presence = declare_presence(session, scope="cloud", service="archiver", version=__version__)
        log.info("archiver ready: %s -> s3://%s/%s", "msight/cloud/sites/*/vehicles", settings.s3.bucket, settings.s3.prefix)
        stop.wait()
        presence.undeclare()
    finally:
        archiver.close()
        session.close()
        log.info("archiver stopped: %s", archiver.stats)
    return 0


def run() -> None:
    sys.exit(main())
