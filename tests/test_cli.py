"""The command line: help, and one-line errors with exit 2 for user mistakes."""

import pytest

from mbkin.cli import SUBCOMMANDS, main


def test_help_lists_every_subcommand(capsys):
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    assert all(name in out for name in SUBCOMMANDS)


def test_no_command_prints_help_and_exits_2(capsys):
    assert main([]) == 2
    assert "COMMAND" in capsys.readouterr().out


@pytest.mark.parametrize("argv", [
    ["point", "panda", "panda_hand", "--seed", "-1"],
    ["verify", "double_pendulum", "--seed", "-5"],
    ["verify", "double_pendulum", "--samples", "0"],
    ["verify", "double_pendulum", "--samples", "many"],
    ["bench", "--samples", "0"],
])
def test_bad_numbers_are_usage_errors(argv, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and "expected" in err


def test_os_errors_are_one_line(monkeypatch, capsys):
    # any subcommand's OSError on a user path: one line, exit 2
    import mbkin.commands.verify as verify

    def fail(args):
        raise IsADirectoryError(21, "Is a directory", "/tmp")

    monkeypatch.setattr(verify, "run", fail)
    assert main(["verify"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["mbkin verify: error: Is a directory: '/tmp'"]
