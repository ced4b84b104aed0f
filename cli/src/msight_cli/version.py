"""``msight version``: the versions of every installed MSight distribution."""

from __future__ import annotations

import argparse
import sys
from importlib.metadata import distributions


def register(parser: argparse.ArgumentParser) -> None:
    """Print the installed MSight packages and their versions."""
    parser.set_defaults(handler=_run)


def _run(args: argparse.Namespace) -> int:
    rows = sorted(
        (d.metadata["Name"], d.version)
        for d in distributions()
        if (d.metadata["Name"] or "").lower().startswith("msight")
    )
    for name, version in rows:
        sys.stdout.write(f"{name} {version}\n")
    return 0
