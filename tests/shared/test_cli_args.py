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


def test_output_paths_are_checked_before_the_run(tmp_path):
    """Were tracebacks (FileExistsError, NotADirectoryError) after the whole evaluation had run."""
    a_file = tmp_path / "a.txt"
    a_file.write_text("x")
    assert cli_args.output_file(str(tmp_path / "new" / "deeper" / "x.png")) == tmp_path / "new" / "deeper" / "x.png"
    assert cli_args.output_dir(str(tmp_path / "new")) == tmp_path / "new"
    assert cli_args.output_dir(str(tmp_path)) == tmp_path
    for bad in (a_file / "x.png", tmp_path):  # under a file; a folder, not a file
        with pytest.raises(argparse.ArgumentTypeError):
            cli_args.output_file(str(bad))
    for bad in (a_file, a_file / "out"):
        with pytest.raises(argparse.ArgumentTypeError):
            cli_args.output_dir(str(bad))
    with pytest.raises(argparse.ArgumentTypeError):
        cli_args.output_file(str(tmp_path / "x.txt"), (".png",))
