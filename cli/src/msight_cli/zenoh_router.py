"""A zenoh router as a plain Python process (``python -m msight_cli.zenoh_router``).

zenoh-python can open a session in router mode, so a local stack needs no zenohd binary. The
router listens only on the endpoints given, with scouting off, and runs until SIGTERM/SIGINT.
"""

from __future__ import annotations

import argparse
import json
import logging
import signal
import threading
from pathlib import Path

from msight_shared.zenoh_config import ZenohSettings, open_session

log = logging.getLogger("msight.zenoh_router")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Run a zenoh router session.")
    parser.add_argument("--listen", action="append", required=True, help="endpoint, e.g. tcp/127.0.0.1:7447")
    parser.add_argument("--config", type=Path, help="zenoh JSON5 file (e.g. with access_control) as first layer")
    parser.add_argument("--access-control", type=Path, help="JSON file with a zenoh access_control block")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    acl = json.loads(args.access_control.read_text()) if args.access_control else None
    settings = ZenohSettings(mode="router", listen=args.listen, config_file=args.config, access_control=acl)
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    with open_session(settings):
        log.info("zenoh router listening on %s", ", ".join(args.listen))
        stop.wait()
    log.info("zenoh router stopped")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
