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
  (many time steps per call: Newton, factors, derivative levels).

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
from collections.abc import Iterator
from types import ModuleType

__all__ = ["KERNELS", "compiled", "enabled", "use", "active"]

KERNELS = {"tree": "mbkin._kernels.tree", "constraints": "mbkin._kernels.constraints",
           "sensitivity": "mbkin._kernels.sensitivity", "closed": "mbkin._kernels.closed"}
_CHOICES = ("auto", "compiled", "numpy")

_cache: dict = {}          # name -> module or None, as found under "auto"
_forced = ["auto"]         # the current choice (see use)


def enabled() -> bool:
    """False when ``MBKIN_NUMBA`` is set to 0, false, no or off."""
    return os.environ.get("MBKIN_NUMBA", "1").strip().lower() not in ("0", "false", "no", "off")


def _import(name: str) -> ModuleType:
    if name not in KERNELS:
        raise KeyError(f"kernel: expected one of {sorted(KERNELS)}, got {name!r}")
    return importlib.import_module(KERNELS[name])


def compiled(name: str) -> ModuleType | None:
    """The compiled kernel module `name` (``"tree"`` or ``"constraints"``), or None for numpy.

    Under ``use("compiled")`` the module is imported whatever the environment says
    (an ImportError then propagates: numba is a dependency); under ``use("numpy")``
    this is None. Otherwise the first call imports the module unless ``MBKIN_NUMBA``
    switches it off, and later calls return the same answer.
    """
    how = _forced[0]
    if how == "numpy":
        return None
    if how == "compiled":
        return _import(name)
    if name not in _cache:
        mod = None
        if enabled():
            try:
                mod = _import(name)
            except Exception:  # numba missing or broken: the numpy code is complete
                mod = None
        _cache[name] = mod
    return _cache[name]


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
