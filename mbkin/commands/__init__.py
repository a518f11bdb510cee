"""Subcommands of the ``mbkin`` command line (see :mod:`mbkin.cli`), and their shared argument types."""

from __future__ import annotations

import argparse


def _integer(text, least, what):
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
    if value < least:
        raise argparse.ArgumentTypeError(f"expected {what}, got {text}")
    return value


def positive_int(text):
    """argparse type: an integer >= 1."""
    return _integer(text, 1, "a positive integer")


def seed_int(text):
    """argparse type: a random seed, an integer >= 0 (numpy's default_rng refuses negatives)."""
    return _integer(text, 0, "a non-negative integer seed")
