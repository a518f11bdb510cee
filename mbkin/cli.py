"""The ``mbkin`` command line: ``mbkin SUBCOMMAND ...`` and ``python -m mbkin ...``.

Each subcommand lives in ``mbkin/commands/<name>.py`` and provides ``HELP`` (one line),
``add_arguments(parser)`` and ``run(args) -> int``. Heavy imports stay inside ``run``.
User mistakes (:class:`~mbkin.MbkinError`) print one line and exit 2, never a traceback.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import signal
import sys
from collections.abc import Iterator, Sequence
from typing import Any, NoReturn

from .errors import MbkinError

SUBCOMMANDS = ("verify", "point", "view", "analyze", "check", "bench")
EXIT_INTERRUPTED = 130   # Ctrl-C (SIGINT) or SIGTERM, as a shell reports 128 + SIGINT
EXIT_BROKEN_PIPE = 141   # the reader of stdout has gone (`| head`), as a shell reports 128 + SIGPIPE


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line usage error on stderr (no usage block), exit 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


_signalled: list[int] = []   # the signals received while a command ran


def _raise_interrupt(signum: int, frame: Any) -> None:
    _signalled.append(signum)
    raise KeyboardInterrupt


@contextlib.contextmanager
def _terminate_as_interrupt() -> Iterator[None]:
    """SIGTERM raises KeyboardInterrupt while the command runs (so it cleans up as Ctrl-C).

    A SIGINT that the shell set to ignored (a background job of a script) stays ignored,
    as the shell asked; SIGTERM stops such a job. Only in the main thread.
    """
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    for sig, default in ((signal.SIGINT, signal.default_int_handler), (signal.SIGTERM, signal.SIG_DFL)):
        if getattr(signal.getsignal(sig), "mbkin_quiet_start", False):   # mbkin/__init__'s
            signal.signal(sig, default)
    old_term = signal.signal(signal.SIGTERM, _raise_interrupt)
    old_int = signal.getsignal(signal.SIGINT)
    if old_int is signal.default_int_handler:   # not when ignored (a background job)
        signal.signal(signal.SIGINT, _raise_interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old_term)
        if old_int is signal.default_int_handler:
            signal.signal(signal.SIGINT, old_int)


def build_parser() -> argparse.ArgumentParser:
    from . import __version__

    parser = _Parser(
        prog="mbkin",
        description="Multibody kinematics to jerk and snap in absolute coordinates, on Pinocchio models.",
    )
    parser.add_argument("--version", action="version", version=f"mbkin {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in SUBCOMMANDS:
        try:
            mod = importlib.import_module(f".commands.{name}", __package__)
        except ModuleNotFoundError as exc:
            if exc.name and exc.name.endswith(f"commands.{name}"):
                continue  # subcommand not shipped
            raise
        p = sub.add_parser(name, help=mod.HELP, description=mod.HELP)
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line with `argv` (default ``sys.argv[1:]``); returns the exit code.

    0 success, 1 a failed check (``mbkin verify``), 2 a user mistake (one line on
    stderr), 130 interrupted (Ctrl-C or SIGTERM), 141 stdout closed by its reader
    (``mbkin verify | head``: nothing more is printed).
    """
    try:
        with _terminate_as_interrupt():
            return _main(argv)
    except KeyboardInterrupt:
        return _interrupted(argv)
    except Exception:
        # the KeyboardInterrupt of a signal can surface as another error when it lands
        # inside an import or a library's cleanup (numba half imported: AttributeError)
        if _signalled:
            return _interrupted(argv)
        raise


def _interrupted(argv: Sequence[str] | None) -> int:
    name = " ".join(a for a in (sys.argv[1:2] if argv is None else list(argv)[:1]))
    print(f"mbkin{' ' + name if name else ''}: interrupted", file=sys.stderr)
    if argv is None:
        # the real command line (files already cleaned up): a KeyboardInterrupt that crossed
        # an import run by C code leaves Python set to kill itself with SIGINT at exit
        # (status -2, not 130; seen once in 18 interrupts), so leave here
        import os

        with contextlib.suppress(OSError, ValueError):   # a closed or broken stdout
            sys.stdout.flush()
            sys.stderr.flush()
        os._exit(EXIT_INTERRUPTED)
    return EXIT_INTERRUPTED


def _main(argv: Sequence[str] | None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version, or a usage error (argparse printed it)
        return exc.code if isinstance(exc.code, int) else 2
    if getattr(args, "_run", None) is None:   # no subcommand: the help, and one error line
        parser.print_help()
        print(f"mbkin: error: expected a command ({', '.join(SUBCOMMANDS)}); see mbkin --help",
              file=sys.stderr)
        return 2
    try:
        code = int(args._run(args) or 0)
        sys.stdout.flush()  # a block-buffered pipe gets the output here: let a closed one fail here
        return code
    except BrokenPipeError:  # `mbkin verify | head`: the reader has gone, say nothing more
        import os

        with contextlib.suppress(OSError):
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())  # Python's exit flush must not fail again
        return EXIT_BROKEN_PIPE
    except MbkinError as exc:
        print(f"mbkin {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # a path the user gave: a directory, no permission, disk full
        print(f"mbkin {args.command}: error: {exc.strerror or exc}"
              + (f": {exc.filename!r}" if exc.filename else ""), file=sys.stderr)
        return 2
    except MemoryError:
        print(f"mbkin {args.command}: error: not enough memory for this run; ask for fewer "
              "samples or steps", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
