"""argparse types for the numbers every ``msight`` command line takes, so that a bad value (0 Hz,
``nan`` seconds, port 70000) is an argument error with exit status 2: never a traceback deep in
the run, nor a run that silently means something else (``--for 0`` as "forever")."""

from __future__ import annotations

import argparse
import math
import os
from collections.abc import Callable
from pathlib import Path


def number(rule: str, ok: Callable[[float], bool], cast: Callable[[str], float] = float) -> Callable[[str], float]:
    """A type: ``cast(text)``, finite, and ``ok`` of it; ``rule`` says what ``ok`` asks, for the error."""

    def parse(text: str) -> float:
        try:
            value = cast(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not {'a whole' if cast is int else 'a'} number") from None
        if not (math.isfinite(value) and ok(value)):
            raise argparse.ArgumentTypeError(f"{text!r}: must be {rule}")
        return value

    return parse


def at_least(minimum: int) -> Callable[[str], int]:
    return number(f"a whole number >= {minimum}", lambda v: v >= minimum, int)  # type: ignore[return-value]


positive = number("a finite number > 0", lambda v: v > 0)
non_negative = number("a finite number >= 0", lambda v: v >= 0)
probability = number("a probability in [0, 1]", lambda v: 0 <= v <= 1)
port = number("a port, 1..65535", lambda v: 1 <= v <= 65535, int)


# Output paths are checked when the arguments are parsed: a folder that cannot be made would
# otherwise be a traceback at the end of a run of minutes.
def _folder_can_hold(folder: Path, text: str) -> None:
    base = folder.absolute()
    while not base.exists() and base != base.parent:
        base = base.parent
    if not base.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r}: {base} is not a folder")
    if not os.access(base, os.W_OK | os.X_OK):
        raise argparse.ArgumentTypeError(f"{text!r}: {base} is not writable")


def output_file(text: str, suffixes: tuple[str, ...] = ()) -> Path:
    """A file to write (its folder is made if missing); ``suffixes``: the extensions allowed."""
    path = Path(text)
    if suffixes and path.suffix.lower() not in suffixes:
        raise argparse.ArgumentTypeError(f"{text!r}: must end in {' or '.join(suffixes)}")
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r} is a folder, not a file")
    _folder_can_hold(path.parent, text)
    return path


def output_dir(text: str) -> Path:
    """A folder to write into (made if missing)."""
    path = Path(text)
    if path.exists() and not path.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r} is a file, not a folder")
    _folder_can_hold(path, text)
    return path
