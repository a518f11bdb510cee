"""The compiled kernels and the one switch between them and numpy (private).

What lives here
---------------
- :mod:`.common`: the compiled building blocks shared by every kernel: the
  binomial table :data:`~.common.BINOM`, one Leibniz step
  :func:`~.common.leibniz_step` and one Euler-parameter / quaternion rotation
  (:func:`~.common.ep_rotation`, :func:`~.common.quat_rotation`);
- :mod:`.tree`: the twin of :func:`mbkin.robot.tree.forward` (robot motion);
- :mod:`.constraints`: the twin of the body state, vector table and rotational
  Jacobian entries of :mod:`mbkin.constraints.primitives`;
- :mod:`.sensitivity`: the twin of :func:`mbkin.robot.sensitivity.partials` (the
  partial derivatives of a point's or frame's motion);
- :mod:`.closed`: the twin of the dense path of :func:`mbkin.analysis.analyze`
  (many time steps per call: Newton, factors, derivative levels);
- :mod:`.rank`: the twin of the front loop and substitutions of
  :class:`mbkin._rank.RankFactor` (the sparse rank-revealing LU).

Each compiled module mirrors a numpy function that is the tested source of truth
(its docstring names it). This package may import numpy and, inside the kernel
modules only, numba; nothing else in mbkin imports numba.

The switch
----------
:func:`compiled` is the only place in mbkin that decides between a compiled
kernel and the numpy code: callers do ``kern = compiled("tree")`` and take the
numpy path when it is None. A kernel module is imported on first use (``import
mbkin`` never imports numba) and remembered. ``MBKIN_NUMBA=0`` (or false/no/off)
in the environment, or a numba that fails to import, selects numpy.
:func:`use` forces one side for a block of code (the tests run the reference
comparisons on both through it).
"""

from __future__ import annotations

import contextlib
import importlib
import os
import threading
import time
from collections.abc import Iterator
from types import ModuleType

__all__ = ["KERNELS", "compiled", "enabled", "use", "active", "prefetch"]

KERNELS = {"tree": "mbkin._kernels.tree", "constraints": "mbkin._kernels.constraints",
           "sensitivity": "mbkin._kernels.sensitivity", "closed": "mbkin._kernels.closed",
           "rank": "mbkin._kernels.rank"}
_CHOICES = ("auto", "compiled", "numpy")

_cache: dict = {}          # name -> module or None, as found under "auto"
_forced = ["auto"]         # the current choice (see use)
_warming: dict = {}        # name -> the background thread of prefetch
SMALL_WORK = 50_000        # jobs below this (some 5 ms on numpy) do not wait for a compilation
GRACE = 1.0                # [s] ... during the first GRACE seconds of it; then they wait too
_started: dict = {}        # name -> time.monotonic() when prefetch started its thread


_OFF = ("0", "false", "no", "off")
_ON = ("", "1", "true", "yes", "on")


def enabled() -> bool:
    """False when ``MBKIN_NUMBA`` is set to 0, false, no or off; True for 1, true, yes, on
    (or unset, or empty).

    Raises
    ------
    InputError
        Any other value (a typo such as ``MBKIN_NUMBA=of`` must not leave numba on unsaid).
    """
    raw = os.environ.get("MBKIN_NUMBA", "1")
    value = raw.strip().lower()
    if value not in _OFF + _ON:
        from ..errors import InputError

        raise InputError(f"MBKIN_NUMBA: expected 0, false, no, off (numpy kernels) or 1, true, "
                         f"yes, on (numba), got {raw!r}")
    return value not in _OFF


def _import(name: str) -> ModuleType:
    if name not in KERNELS:
        raise KeyError(f"kernel: expected one of {sorted(KERNELS)}, got {name!r}")
    return importlib.import_module(KERNELS[name])


def compiled(name: str, work: int | None = None) -> ModuleType | None:
    """The compiled kernel module `name` (``"tree"`` or ``"constraints"``), or None for numpy.

    Under ``use("compiled")`` the module is imported whatever the environment says
    (an ImportError then propagates: numba is a dependency); under ``use("numpy")``
    this is None. Otherwise the first call imports the module unless ``MBKIN_NUMBA``
    switches it off, and later calls return the same answer.

    Parameters
    ----------
    work : int, optional
        The size of the caller's job in the units of :data:`SMALL_WORK` (for the tree:
        samples x steps x levels). A job smaller than :data:`SMALL_WORK` does not wait
        for a kernel that is still being compiled in the background (see
        :func:`prefetch`): it gets None and runs on numpy, the reference (same numbers
        to ~1e-15). Without `work`, or for a larger job, the call waits for the
        compilation (or imports the kernel itself).
    """
    how = _forced[0]
    if how == "numpy":
        return None
    if how == "compiled":
        return _import(name)
    if name in _cache:
        return _cache[name]
    th = _warming.get(name)
    if th is not None and th.is_alive():
        # a caller in a tight loop of small jobs holds the GIL and starves the compiling
        # thread (measured: 6 s of numpy calls at 1.3 ms instead of ~1 s of warm-up), so the
        # numpy stand-in is for the first GRACE seconds only
        if work is not None and work < SMALL_WORK and \
                time.monotonic() - _started.get(name, 0.0) < GRACE:
            return None
        th.join()
        if name in _cache:
            return _cache[name]
    mod = None
    if enabled():
        try:
            mod = _import(name)
        except Exception:  # numba missing or broken: the numpy code is complete
            mod = None
    _cache[name] = mod
    return _cache[name]


def prefetch(name: str) -> None:
    """Start importing and compiling kernel `name` on a background thread (once per process).

    Compiling the kernels on a fresh install takes seconds (numba caches them on disk
    for later processes, ``cache=True``); meanwhile small jobs run on numpy
    (:func:`compiled` with a small `work`) and large ones wait. The thread runs at a
    lower scheduling priority and does not keep the process alive; a kernel module may
    define ``warm()``, which compiles its functions for the argument types mbkin passes.
    ``MBKIN_NUMBA=0`` or a forced :func:`use` makes this a no-op.
    """
    if name in _cache or name in _warming or _forced[0] != "auto" or not enabled():
        return
    th = threading.Thread(target=_warm, args=(name,), name=f"mbkin-compile-{name}", daemon=True)
    _warming[name] = th
    _started[name] = time.monotonic()
    th.start()


def _warm(name):
    try:
        try:
            os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), 10)  # this thread only
        except (AttributeError, OSError):  # pragma: no cover - not Linux
            pass
        mod = _import(name)
        warm = getattr(mod, "warm", None)
        if warm is not None:
            warm()
    except Exception:  # numba missing or broken: numpy
        mod = None
    _cache.setdefault(name, mod)


def active(name: str) -> str:
    """``"compiled"`` or ``"numpy"``: what :func:`compiled` selects for `name` right now."""
    return "numpy" if compiled(name) is None else "compiled"


@contextlib.contextmanager
def use(which: str) -> Iterator[str]:
    """Force the compiled kernels or the numpy code inside a ``with`` block.

    Parameters
    ----------
    which : {"compiled", "numpy", "auto"}
        ``"auto"`` restores the default choice (environment and numba import).

    Yields the choice; the previous one is restored on exit. Not thread-safe: meant
    for tests and benchmarks.
    """
    if which not in _CHOICES:
        raise ValueError(f"which: expected one of {_CHOICES}, got {which!r}")
    if which == "compiled":
        for name in KERNELS:
            _import(name)  # fail here, not in the middle of the block
    before = _forced[0]
    _forced[0] = which
    try:
        yield which
    finally:
        _forced[0] = before
