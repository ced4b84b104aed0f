"""``msight version``: the versions of every installed MSight distribution."""

from __future__ import annotations

import argparse
import sys
from importlib.metadata import distributions


def register(parser: argparse.ArgumentParser) -> None:
    """Print the installed MSight packages and their versions."""
    parser.set_defaults(handler=_run)


def _run(args: argparse.Namespace) -> int:
    # One line per distribution: an editable install's metadata can be found twice (the
    # site-packages dist-info and an egg-info beside the source); the first on sys.path is the one
    # importlib.metadata.version() reports.
    found: dict[str, tuple[str, str]] = {}
    for d in distributions():
        name = d.metadata["Name"] or ""
        if name.lower().startswith("msight"):
            found.setdefault(name.lower().replace("_", "-"), (name, d.version))
    for name, version in sorted(found.values()):
        sys.stdout.write(f"{name} {version}\n")
    return 0
