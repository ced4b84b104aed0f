"""``msight-trajectory-api --config FILE.yaml``: validate the config, then serve with uvicorn."""

from __future__ import annotations

import argparse
import logging
import sys

from msight_shared.config_errors import ConfigError


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="msight-trajectory-api", description=__doc__)
    parser.add_argument("--config", required=True, help="trajectory-api YAML (see docs/helpers/service-configs.md)")
    parser.add_argument("--healthcheck", action="store_true", help="exit 0 if the running API answers /healthz")
    args = parser.parse_args(argv)
    from msight_trajectory_api.settings import load_settings

    try:
        settings = load_settings(args.config)
    except ConfigError as exc:
        sys.stderr.write(f"msight-trajectory-api: {exc}\n")
        return 2
    if args.healthcheck:
        return healthcheck(settings.http.host, settings.http.port)
    logging.basicConfig(level=settings.log_level.upper(), stream=sys.stderr,
                        format="%(asctime)s %(levelname)s %(name)s: %(message)s")  # fmt: skip
    import uvicorn

    from msight_trajectory_api.app import create_app

    uvicorn.run(create_app(settings), host=settings.http.host, port=settings.http.port,
                log_level=settings.log_level.lower(), access_log=False, timeout_graceful_shutdown=2)  # fmt: skip
    return 0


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


def run() -> None:
    sys.exit(main())
