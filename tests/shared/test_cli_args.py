"""The shared argparse number types: a bad value is an ArgumentTypeError (argparse: exit 2)."""

from __future__ import annotations

import argparse

import pytest

from msight_shared import cli_args


@pytest.mark.parametrize(
    ("kind", "good", "bad"),
    [(cli_args.positive, ["0.5", "3"], ["0", "-1", "nan", "inf", "x"]),
     (cli_args.non_negative, ["0", "2.5"], ["-0.1", "nan"]),
     (cli_args.probability, ["0", "1", "0.25"], ["1.5", "-0.1", "nan"]),
     (cli_args.port, ["1", "65535"], ["0", "65536", "-1", "8080.5", "http"]),
     (cli_args.at_least(2), ["2", "3000"], ["1", "0", "2.5"])],
)  # fmt: skip
def test_number_types(kind, good, bad):
    for text in good:
        assert kind(text) == float(text)
    for text in bad:
        with pytest.raises(argparse.ArgumentTypeError):
            kind(text)


def test_whole_number_types_give_ints():
    assert isinstance(cli_args.port("8080"), int) and isinstance(cli_args.at_least(0)("5"), int)
