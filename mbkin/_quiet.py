"""Ctrl-C while the command line starts (private): imported first by ``mbkin/__init__``.

For ``python -m mbkin ...`` and the ``mbkin`` script only, Ctrl-C or SIGTERM while numpy
and the rest of mbkin load (nothing is written yet) exits 130 with mbkin's one line
instead of Python's KeyboardInterrupt traceback. :func:`mbkin.cli.main` replaces these
handlers with its own (which clean up the files being written). Imports only the
standard library; a program importing mbkin as a library is left alone.
"""

from __future__ import annotations

import os
import signal
import sys
from typing import Any


def _stop(signum: int, frame: Any) -> None:
    os.write(2, b"mbkin: interrupted\n")
    os._exit(130)


_stop.mbkin_quiet_start = True  # type: ignore[attr-defined]   # how cli.main knows it


def _command_line() -> bool:
    argv = list(getattr(sys, "orig_argv", []))
    m = argv.index("-m") if "-m" in argv else -1
    return ((m >= 0 and argv[m + 1:m + 2] == ["mbkin"])
            or os.path.basename(sys.argv[0] if sys.argv else "") == "mbkin")


if _command_line():
    for _sig in (signal.SIGINT, signal.SIGTERM):
        if signal.getsignal(_sig) is not signal.SIG_IGN:   # a background job's stays ignored
            signal.signal(_sig, _stop)
