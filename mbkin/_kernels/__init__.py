"""The switch for mbkin's compiled kernels (private).

Kernels live in modules that import numba (:mod:`mbkin._kernels.tree`,
:mod:`mbkin._kernels.constraints`); each has a complete numpy twin that is the
tested source of truth. A kernel module is looked up once, on first use, so
``import mbkin`` never imports numba. ``MBKIN_NUMBA=0`` (or false/no/off) in the
environment, or a numba that fails to import, selects numpy.
"""

from __future__ import annotations

import importlib
import os


def enabled():
    """False when ``MBKIN_NUMBA`` is set to 0, false, no or off."""
    return os.environ.get("MBKIN_NUMBA", "1").strip().lower() not in ("0", "false", "no", "off")


def load(cache, module):
    """The kernel `module` (absolute name), or None; `cache` is the caller's one-slot list."""
    if not cache:
        mod = None
        if enabled():
            try:
                mod = importlib.import_module(module)
            except Exception:  # numba missing or broken: the numpy code is complete
                mod = None
        cache.append(mod)
    return cache[0]
