"""How many threads mbkin's compiled kernels use (``mbkin.set_num_threads``, ``MBKIN_NUM_THREADS``).

The count is mbkin's own setting, kept here without importing numba (so that
``import mbkin`` and :func:`set_num_threads` stay cheap); a kernel module, which
has imported numba already, calls :func:`apply` before a parallel loop so that
numba runs it on that many threads. numba's own setting is per calling thread
(a thread that numba has not seen starts at ``NUMBA_NUM_THREADS``), which is why
it is applied at every call rather than once.

Default: every usable core (numba's ``NUMBA_NUM_THREADS``: the environment
variable when set, else the cores this process may run on), or
``MBKIN_NUM_THREADS`` when set. Results do not depend on the count: the kernels
split samples, never sums, across threads.
"""

from __future__ import annotations

import os
import sys

import numpy as np

from ..errors import InputError

__all__ = ["set_num_threads", "get_num_threads", "max_threads", "apply"]

ENV = "MBKIN_NUM_THREADS"
_requested: list[int] = []   # the count set by set_num_threads (one slot), else empty


def max_threads() -> int:
    """The most threads numba can run: ``NUMBA_NUM_THREADS``, else the usable cores."""
    env = os.environ.get("NUMBA_NUM_THREADS", "").strip()
    if env.isdigit() and int(env) >= 1:
        return int(env)
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def _check(n, what):
    hi = max_threads()
    try:   # an array has __index__ but refuses it unless 0-d
        k = None if isinstance(n, (bool, np.bool_)) else int(n.__index__())
    except (AttributeError, TypeError):
        k = None
    if k is None:
        raise InputError(f"{what}: expected an integer number of threads in 1..{hi}, "
                         f"got {n!r} ({type(n).__name__})")
    if not 1 <= k <= hi:
        raise InputError(f"{what}: expected a number of threads in 1..{hi} (the usable cores, "
                         f"or NUMBA_NUM_THREADS), got {k}")
    return k


def _from_env():
    raw = os.environ.get(ENV)
    if raw is None or not raw.strip():
        return None
    try:
        val = int(raw.strip())
    except ValueError:
        raise InputError(f"{ENV}: expected an integer number of threads in 1..{max_threads()}, "
                         f"got {raw!r}") from None
    return _check(val, ENV)


def set_num_threads(n: int) -> None:
    """Set the number of threads of mbkin's compiled kernels.

    Parameters
    ----------
    n : int
        1 .. the usable cores (numba's ``NUMBA_NUM_THREADS``). Overrides the
        environment variable ``MBKIN_NUM_THREADS`` for the rest of the process.

    Raises
    ------
    InputError
        `n` is not an integer or outside 1 .. the usable cores.

    Notes
    -----
    Results are identical for any `n`: the kernels split the samples between
    threads and every sample is computed by the same code. With the numpy
    kernels (``MBKIN_NUMBA=0``) the setting has no effect.
    """
    k = _check(n, "n")
    _requested[:] = [k]
    if "numba" in sys.modules:   # kernels already loaded: the calling thread follows at once
        apply()


def get_num_threads() -> int:
    """Threads the compiled kernels use: :func:`set_num_threads`'s, else ``MBKIN_NUM_THREADS``,
    else every usable core.

    Raises
    ------
    InputError
        ``MBKIN_NUM_THREADS`` is set to something other than 1 .. the usable cores.
    """
    if _requested:
        return _requested[0]
    env = _from_env()
    return max_threads() if env is None else env


def apply() -> int:
    """For kernel modules (numba imported): run numba's parallel loops of the calling thread on
    :func:`get_num_threads` threads; returns that count."""
    import numba

    k = min(get_num_threads(), numba.config.NUMBA_NUM_THREADS)  # type: ignore[attr-defined]
    if numba.get_num_threads() != k:
        numba.set_num_threads(k)
    return k
