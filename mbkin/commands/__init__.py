"""Subcommands of the ``mbkin`` command line (see :mod:`mbkin.cli`), and their shared argument types.

Lives here: one module per subcommand (``verify``, ``point``, ``view``, ``analyze``,
``bench``), each with ``HELP``, ``add_arguments(parser)`` and ``run(args) -> int``, and
the argparse types below. May import: the whole of mbkin (inside ``run``, so that
``mbkin --help`` stays fast), and the optional integrations (tqdm, Pinocchio, the
viewer). Nothing in mbkin imports this package but :mod:`mbkin.cli`.
"""

from __future__ import annotations

import argparse


def _integer(text: str, least: int, what: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
    if value < least:
        raise argparse.ArgumentTypeError(f"expected {what}, got {text}")
    return value


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1."""
    return _integer(text, 1, "a positive integer")


def seed_int(text: str) -> int:
    """argparse type: a random seed, an integer >= 0 (numpy's default_rng refuses negatives)."""
    return _integer(text, 0, "a non-negative integer seed")
