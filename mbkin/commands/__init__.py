"""Subcommands of the ``mbkin`` command line (see :mod:`mbkin.cli`), and their shared argument types.

Lives here: one module per subcommand (``verify``, ``point``, ``view``, ``analyze``,
``bench``), each with ``HELP``, ``add_arguments(parser)`` and ``run(args) -> int``, and
the argparse types below. May import: the whole of mbkin (inside ``run``, so that
``mbkin --help`` stays fast), and the optional integrations (tqdm, Pinocchio, the
viewer). Nothing in mbkin imports this package but :mod:`mbkin.cli`.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable

#: The largest count any option takes (samples, steps, sizes ...): a run beyond it
#: would not fit in memory or time; the options bound themselves lower where needed.
MAX_COUNT = 10 ** 8


def _integer(text: str, least: int, what: str, most: int = MAX_COUNT,
             why: str = " (too large for memory or time)") -> int:
    try:
        value = int(text)
    except ValueError:
        # "1e6" is an integer written as a float: accepted when it is one
        try:
            f = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
        if not (f == f and abs(f) < 1e300 and f == int(f)):
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
        value = int(f)
    if value < least:
        raise argparse.ArgumentTypeError(f"expected {what}, got {text}")
    if value > most:
        raise argparse.ArgumentTypeError(f"expected {what}, got {text}{why}")
    return value


def positive_int(text: str) -> int:
    """argparse type: an integer 1 .. MAX_COUNT."""
    return _integer(text, 1, f"a positive integer <= {MAX_COUNT}")


def bounded_int(most: int, least: int = 1,
                why: str = " (too large for memory or time)") -> Callable[[str], int]:
    """argparse type: an integer in least .. most (``1e6`` accepted when it is an integer).

    `why` follows the message of a value above `most` (a count: memory or time).
    """
    def parse(text: str) -> int:
        return _integer(text, least, f"an integer {least} .. {most}", most, why)
    parse.__name__ = "integer"   # argparse names the type in its messages
    return parse


def finite_float(text: str) -> float:
    """argparse type: a finite real number (nan and inf refused)."""
    import math

    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def seed_int(text: str) -> int:
    """argparse type: a random seed, an integer >= 0 (numpy's default_rng refuses negatives)."""
    return _integer(text, 0, "a non-negative integer seed < 2^128", 2 ** 128 - 1)
