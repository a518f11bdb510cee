"""Large result blocks kept for the next call of the same size (private; numpy only).

Fresh memory from the system costs its page faults: the system hands out zeroed
pages, and zeroing them is about as slow as writing the results (measured on a
2-core VM: some 30 ns per body-sample of ``Robot.motion`` at order 4, when the
kernel itself takes about 60). A loop that calls ``robot.motion`` again and again
and drops each result before the next call would pay that every time, because
glibc returns blocks above 32 MiB to the system at once.

:func:`block` keeps the last :data:`NSLOTS` blocks it handed out (those of
:data:`MIN_BYTES` .. :data:`MAX_BYTES`) and hands one out again when nothing but
this module refers to it any more: every numpy view of a block holds a reference
to it, so a block is reused only once every result made from it is gone (CPython
reference counts; the check and the handing out are under one lock). Two slots
so that the usual loop ``mo = robot.motion(...)``, which still holds the previous
result while the next call runs, reuses every other block. The memory kept is at
most ``NSLOTS * MAX_BYTES``; :func:`release` drops it.
"""

from __future__ import annotations

import sys
import threading

import numpy as np

__all__ = ["MIN_BYTES", "MAX_BYTES", "NSLOTS", "block", "release"]

MIN_BYTES = 4 << 20    # below this, malloc keeps freed memory anyway
MAX_BYTES = 256 << 20  # larger blocks are not kept
NSLOTS = 2

_lock = threading.Lock()
_slots: list = []      # the blocks kept, oldest first
# references to a free block while _take looks at it: the list, the loop variable and
# getrefcount's own argument
_FREE_REFS = 3


def _take(size):
    for b in _slots:
        if b.size == size and sys.getrefcount(b) == _FREE_REFS:
            return b
    return None


def block(size: int) -> np.ndarray:
    """An uninitialised float64 array of `size` entries, a kept one when one is free.

    The contents are whatever the last user left (the caller overwrites them).
    """
    nbytes = 8 * int(size)
    if not MIN_BYTES <= nbytes <= MAX_BYTES:
        return np.empty(size)
    with _lock:
        b = _take(size)
        if b is None:
            b = np.empty(size)
            _slots.append(b)
            if len(_slots) > NSLOTS:
                del _slots[0]
        return b


def release() -> None:
    """Forget the kept blocks (their memory goes back once no result uses it)."""
    with _lock:
        _slots.clear()
