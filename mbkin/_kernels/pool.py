"""Split a batch of samples across threads for a compiled ``nogil`` kernel (private; numba-free).

The compiled kernels release the GIL (``nogil=True``) and take a range of samples
``lo..hi``; :func:`run_ranges` cuts ``0..N`` into one contiguous range per thread
(:func:`mbkin._kernels.threads.get_num_threads`), runs the first range on the
calling thread and the others on a pool of Python threads kept for the process,
and sums what the calls return. Each sample is computed by one call of the same
compiled code whatever the split, so the results do not depend on the thread
count (``tests/test_threads.py``).

Python threads rather than numba's ``prange``: no parallel compilation (a
``parallel=True`` kernel compiles for seconds more on first use), no numba
threading layer (the default one refuses concurrent calls from several Python
threads, e.g. dask's threaded scheduler), and mbkin's own thread count applies
to every calling thread.
"""

from __future__ import annotations

import threading
from concurrent.futures import ThreadPoolExecutor

from . import threads as _threads

__all__ = ["MIN_WORK", "run_ranges"]

# below this much work (samples x steps x levels) a batch runs on the calling thread: a
# handoff to the pool costs some 10-50 us, about what a kernel does on 10^4 such units
MIN_WORK = 20000

_lock = threading.Lock()
_pool: list = []  # the ThreadPoolExecutor once made


def _executor():
    # one pool per process, sized for the most threads numba allows (idle threads cost nothing);
    # never shut down, so that concurrent callers can always submit
    with _lock:
        if not _pool:
            _pool.append(ThreadPoolExecutor(max_workers=max(1, _threads.max_threads() - 1),
                                            thread_name_prefix="mbkin-kernel"))
        return _pool[0]


def run_ranges(call, N, work=None):
    """Sum of ``call(lo, hi)`` over contiguous ranges covering ``0..N``, one per thread.

    Parameters
    ----------
    call : callable (int, int) -> int
        Runs the kernel on samples ``lo..hi-1`` (must release the GIL to run in parallel).
    N : int
        Number of samples.
    work : int, optional
        Work of the whole batch in the units of :data:`MIN_WORK`; each thread gets at
        least ``MIN_WORK / 2`` of it (default: one thread per sample allowed).
    """
    nt = _threads.get_num_threads()
    if work is not None:
        nt = min(nt, max(1, int(2 * work // MIN_WORK)))
    nt = max(1, min(nt, N))
    if nt == 1:
        return call(0, N)
    bounds = [N * k // nt for k in range(nt + 1)]
    ex = _executor()
    futures = [ex.submit(call, bounds[k], bounds[k + 1]) for k in range(1, nt)]
    total = call(bounds[0], bounds[1])
    for f in futures:
        total += f.result()
    return total
