r"""One-sample entries of the compiled tree kernels, with few arguments (private; needs numba).

A call through numba's dispatcher costs some 60 ns per array argument (type
look-up and unboxing); :func:`~.tree.forward_kernel` takes 13 arrays, which on one
sample is as much as its arithmetic. :func:`forward_one` takes the inputs of one
sample as 1-d arrays, the robot's integer description as one array (`plan`, made
by :func:`one_plan`), its constants and scratch as one float array per thread
(`work`, :func:`one_work`) and all outputs as one flat array (`out`, laid out as
:func:`mbkin.robot.tree.empty_outputs` with N = 1); it carves the views inside the
compiled code and calls :func:`~.tree.forward_kernel` on them (the same compiled
loop: the same bits as a row of a batch). :func:`point_one` does the same for
:func:`~.tree_point.point_kernel`. Both have one explicit signature, so the
dispatcher refuses (TypeError) any argument that is not a writable C-contiguous
float64 array of the right dimension; the caller
(:mod:`mbkin.robot._fastpath`) then takes the general route. Shapes are checked
here: -1 when an input has the wrong length. They are compiled without numba's
reference counting (``_nrt=False``): the views cost nothing then (with it, some
60 ns each, 1 µs a call), and nothing here allocates (the scratch is of the
size :func:`~.tree.forward_kernel` needs, so it makes none either). Twin: the general route of
:meth:`mbkin.robot.Robot.motion` (``tests/test_robot_fast.py``). Imported on first use
through :func:`mbkin._kernels.tree.one_entries`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit, types

from .tree import forward_kernel
from .tree_layout import IV, LANES, NCONST, NMETA, NSCR, OUT, SLOT
from .tree_point import point_kernel

__all__ = ["forward_one", "point_one", "one_plan", "one_work", "HEAD"]

# plan[0:HEAD] = nq, nv, nb, nsteps, nchecks, nslots, nvr, 0 (the first sample: read from the
# array, so that forward_kernel is called with the int64 types of its one compiled signature,
# not with a literal 0, which would make numba compile a second version)
HEAD = 8
_F1 = types.Array(types.float64, 1, "C")
_F2 = types.Array(types.float64, 2, "C")
_I1 = types.Array(types.int64, 1, "C")
_RO2 = types.Array(types.float64, 2, "C", readonly=True)
_jit: Any = njit


def _a(nd, dtype=types.float64):
    return types.Array(dtype, nd, "C")


# The kernels called here are compiled first with their own options, for the one signature the
# Python callers use (that of warm()); compiled as callees of a function without reference
# counting they would inherit its options, which cannot allocate.
_FORWARD: Any = forward_kernel
_FORWARD.compile((_a(2),) * 5 + (types.int64, _a(2, types.int64), _a(2), types.int64, _a(3))
                 + (_a(4),) * 3 + (types.int64, types.int64, _a(2, types.int64), _a(3), _a(2),
                                   _a(3), _a(2)))
point_kernel.compile((_a(3), _a(4), _a(4), _a(4), types.int64, _RO2, types.float64,
                      types.float64, types.float64, _a(3)))


def one_plan(meta, checks, nb, nv, nq):
    """The int64 description of a robot for :func:`forward_one`: a head, meta, checks."""
    nslots = max(int(nb) + 1, int(meta[:, OUT].max(initial=0)) + 1)
    nvr = max(int(nv), int((meta[:, IV] + 6).max(initial=0)))
    head = [nq, nv, nb, meta.shape[0], checks.shape[0], nslots, nvr, 0]
    p = np.concatenate([np.array(head, dtype=np.int64), meta.ravel(), checks.ravel()])
    return np.ascontiguousarray(p, dtype=np.int64)


def one_work(p, cst):
    """A float array for :func:`forward_one` (one per thread): the constants, then the scratch."""
    nq, nslots, nvr = int(p[0]), int(p[5]), int(p[6])
    size = cst.size + nslots * SLOT * LANES + NSCR * LANES + nvr * 4 * LANES + nq * LANES
    w = np.empty(size)
    w[:cst.size] = cst.ravel()
    return w


@_jit(types.intp(_F1, _F1, _F1, _F1, _F1, types.intp, _I1, _F1, _F1), cache=True, nogil=True,
      _nrt=False)
def forward_one(q, v1, v2, v3, v4, n, p, w, out):  # pragma: no cover - compiled
    """One sample: q (nq,), v1..v4 (nv,) (levels above n: any (nv,) array, not read),
    into `out` ((12 + 6 n) nb,: pos, rot, lin, ang). Returns -1 for a wrong length, else
    :func:`~.tree.forward_kernel`'s count of samples that need the caller's checks."""
    nq, nv, nb, ns, nc, nslots, nvr = p[0], p[1], p[2], p[3], p[4], p[5], p[6]
    if q.shape[0] != nq or v1.shape[0] != nv or v2.shape[0] != nv or v3.shape[0] != nv \
            or v4.shape[0] != nv or out.shape[0] != (12 + 6 * n) * nb:
        return -1
    lo = p[7]
    i = HEAD
    meta = p[i:i + ns * NMETA].reshape((ns, NMETA))
    i += ns * NMETA
    checks = p[i:i + 2 * nc].reshape((nc, 2))
    j = ns * NCONST
    cst = w[:j].reshape((ns, NCONST))
    Sl = w[j:j + nslots * SLOT * LANES].reshape((nslots, SLOT, LANES))
    j += nslots * SLOT * LANES
    W = w[j:j + NSCR * LANES].reshape((NSCR, LANES))
    j += NSCR * LANES
    V = w[j:j + nvr * 4 * LANES].reshape((nvr, 4, LANES))
    j += nvr * 4 * LANES
    Q = w[j:j + nq * LANES].reshape((nq, LANES))
    a, b, c = 3 * nb, 12 * nb, (12 + 3 * n) * nb
    return forward_kernel(q.reshape((1, nq)), v1.reshape((1, nv)), v2.reshape((1, nv)),
                          v3.reshape((1, nv)), v4.reshape((1, nv)), n, meta, cst, nb,
                          out[:a].reshape((1, nb, 3)), out[a:b].reshape((1, nb, 3, 3)),
                          out[b:c].reshape((1, nb, n, 3)), out[c:].reshape((1, nb, n, 3)),
                          lo, lo + 1, checks, Sl, W, V, Q)


@_jit(types.none(_F1, types.intp, types.intp, types.intp, _RO2, types.float64, types.float64,
                 types.float64, _F2), cache=True, nogil=True, _nrt=False)
def point_one(out, nb, n, b, Rp, s0, s1, s2, res):  # pragma: no cover - compiled
    """:func:`~.tree_point.point_kernel` on the flat outputs of :func:`forward_one`;
    res (n + 1, 3): position, then the n derivatives."""
    a, c, d = 3 * nb, 12 * nb, (12 + 3 * n) * nb
    point_kernel(out[:a].reshape((1, nb, 3)), out[a:c].reshape((1, nb, 3, 3)),
                 out[c:d].reshape((1, nb, n, 3)), out[d:].reshape((1, nb, n, 3)), b, Rp,
                 s0, s1, s2, res.reshape((1, n + 1, 3)))
