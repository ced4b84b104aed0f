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
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    from msight_edge_perception.service import EdgeService
    from msight_edge_perception.settings import load_settings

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


def run() -> None:
    sys.exit(main())
