"""``msight``: one entry point; subcommands are contributed through the ``msight.commands`` group.

An entry point named ``up`` adds ``msight up``; one named ``eval.geometry`` adds ``msight eval
geometry`` (the group ``eval`` is created on first use). Each entry point is a function
``register(parser: argparse.ArgumentParser) -> None`` that adds its arguments and calls
``parser.set_defaults(handler=fn)``, where ``fn(args) -> int`` is the exit status. Register
functions import nothing heavy: handlers import what they need when they run.
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Sequence
from importlib.metadata import entry_points

from msight_shared.config_errors import ConfigError

GROUP = "msight.commands"
GROUP_HELP = {
    "bench": "benchmarks",
    "eval": "evaluations that reproduce the paper's tables",
    "train": "train the project's models",
    "sim": "the digital twin",
    "v2x": "V2X message tools",
}

log = logging.getLogger("msight")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="msight", description="MSight roadside perception system.")
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    top = parser.add_subparsers(dest="command", metavar="COMMAND")
    groups: dict[str, argparse._SubParsersAction] = {}
    for ep in sorted(entry_points(group=GROUP), key=lambda e: e.name):
        try:
            register = ep.load()
        except Exception as exc:  # a broken plug-in must not take the whole CLI down
            log.warning("command %s from %s could not be loaded: %s", ep.name, ep.value, exc)
            continue
        name, _, sub = ep.name.partition(".")
        if sub:
            if name not in groups:
                gp = top.add_parser(name, help=GROUP_HELP.get(name, name))
                groups[name] = gp.add_subparsers(dest=f"{name}_command", metavar="COMMAND")
                gp.set_defaults(handler=lambda a, gp=gp: (gp.print_help(), 2)[1])
            target = groups[name].add_parser(sub, help=(register.__doc__ or "").strip().split("\n")[0])
        else:
            target = top.add_parser(name, help=(register.__doc__ or "").strip().split("\n")[0])
        register(target)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.INFO,
        format="%(asctime)s %(levelname)s %(name)s: %(message)s",
    )
    handler = getattr(args, "handler", None)
    if handler is None:
        parser.print_help()
        return 2
    try:
        return int(handler(args) or 0)
    except ConfigError as exc:
        sys.stderr.write(f"msight: error: {exc}\n")
        return 2
    except KeyboardInterrupt:
        return 130


def run() -> None:
    sys.exit(main())
