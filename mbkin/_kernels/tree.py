r"""Compiled twin of :func:`mbkin.robot.tree.forward` (private; needs numba).

The numpy code of :mod:`mbkin.robot.tree` is the source of truth; this module
computes the same recursion, term by term in the same order, with one compiled
loop over the samples: for each sample the whole tree is walked step by step
through a few hundred doubles of scratch that stay in registers and L1, and each
body's results are written once to the sample-major outputs. It reads the steps
as packed by :func:`mbkin.robot.tree.pack` (columns in :mod:`.tree_layout`) and
shares its Leibniz step, binomial table and quaternion rotation with the
constraint kernels (:mod:`.common`). The Pinocchio comparisons of
``tests/test_robot.py`` run on both (the ``kernel`` fixture of
``tests/conftest.py``), and ``tests/test_tree_numba.py`` compares the two on every
joint type and order.

Importing this module raises ImportError when numba is missing; the choice is
made by :func:`mbkin._kernels.compiled` only.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .._validate import EP_TOLERANCE, MOTION_INPUT_MAX
from . import pool as _pool
from .common import BINOM, leibniz_step, quat_rotation
from .tree_layout import (
    HAS_D,
    HAS_ROT,
    IQ,
    IV,
    KIND,
    KV,
    KW,
    OUT,
    PARENT,
    QROT,
    ROTMODE,
    TMODE,
    TV0,
    TW0,
    UNBOUNDED,
)

# flag a norm block for the caller's exact check a little before the tolerance (the two
# sums may round differently)
NORM_FLAG = EP_TOLERANCE * (1.0 - 1e-9)
FMAX = MOTION_INPUT_MAX  # inputs beyond (finite or not) are flagged: their products overflow


@njit(cache=True, nogil=True, fastmath={"contract"})
def forward_kernel(q, v1, v2, v3, v4, n, meta, cst, nb, pos, rot, lin, ang, lo, hi,
                   checks):  # pragma: no cover
    """Fill samples lo..hi-1 of pos (N, nb, 3), rot (N, nb, 3, 3), lin, ang (N, nb, n, 3).

    Per sample, slot 0 of the scratch is the world, slots 1..nb the bodies (copied
    to the outputs at the end of the sample), higher slots the intermediate frames
    of chained joints. Every sample is computed alone (no state carried from one
    to the next), so that any split of the samples between calls or threads gives
    the same bits.

    Returns the number of samples whose inputs need the caller's checks: a
    non-finite entry of q, v1..vn, or a unit-norm block ``checks[r] = (iq, width)``
    of q off 1 by more than (slightly less than) ``EP_TOLERANCE``. The caller then
    runs its exact numpy checks (which raise the typed error); the results of
    those samples are whatever the arithmetic gives.
    """
    nsteps = meta.shape[0]
    nslots = nb + 1
    for st in range(nsteps):
        nslots = max(nslots, meta[st, OUT] + 1)
    nv = v1.shape[1]
    wpos = np.zeros((nslots, 3))
    wrot = np.zeros((nslots, 3, 3))
    wlin = np.zeros((nslots, max(n, 1), 3))
    wang = np.zeros((nslots, max(n, 1), 3))
    for c in range(3):
        wrot[0, c, c] = 1.0
    V = np.zeros((4, nv))
    B = np.zeros((3, 4))  # the joint's constant columns mixed by q: [s-part | A_P or A_c-part]
    F = np.zeros((5, 3, 3))  # F[k, row]: k-th derivative of s (row 0), d (1), u (2)
    D = np.zeros((5, 3, 3))  # D[k, l]: k-th derivative of column l of A_c
    Rq = np.zeros((3, 3))
    nq = q.shape[1]
    nchecks = checks.shape[0]
    flagged = 0
    for i in range(lo, hi):
        # finite: every |x| <= the largest double (False for NaN and inf); independent
        # comparisons, no chain of additions
        fin = True
        for c in range(nq):
            fin &= abs(q[i, c]) <= FMAX
        if n > 0:
            for c in range(nv):
                V[0, c] = v1[i, c]
                fin &= abs(V[0, c]) <= FMAX
        if n > 1:
            for c in range(nv):
                V[1, c] = v2[i, c]
                fin &= abs(V[1, c]) <= FMAX
        if n > 2:
            for c in range(nv):
                V[2, c] = v3[i, c]
                fin &= abs(V[2, c]) <= FMAX
        if n > 3:
            for c in range(nv):
                V[3, c] = v4[i, c]
                fin &= abs(V[3, c]) <= FMAX
        bad = not fin
        for r in range(nchecks):
            ss = 0.0
            for c in range(checks[r, 0], checks[r, 0] + checks[r, 1]):
                ss += q[i, c] * q[i, c]
            if not abs(np.sqrt(ss) - 1.0) <= NORM_FLAG:  # also NaN
                bad = True
        if bad:
            flagged += 1
        for st in range(nsteps):
            lam = meta[st, PARENT]
            cs = meta[st, OUT]
            iq = meta[st, IQ]
            iv = meta[st, IV]
            has_rot = meta[st, HAS_ROT] == 1
            has_d = meta[st, HAS_D] == 1
            screw = meta[st, KIND] == 0
            if screw:
                th = 0.0
                co = 1.0
                si = 0.0
                if meta[st, UNBOUNDED] == 1:
                    co, si = q[i, iq], q[i, iq + 1]
                    if has_d:
                        th = np.arctan2(si, co)
                else:
                    th = q[i, iq]
                    if has_rot:
                        co, si = np.cos(th), np.sin(th)
                # constant columns K = [p | R_P a | R_P a a^T | R_P (I - a a^T) | R_P a~]
                # (3 x 11) or [p | R_P a | R_P] (3 x 5); A_c = A_l (K2 + cos K3 + sin K4)
                ncol = 11 if has_rot else 5
                for r in range(3):
                    B[r, 0] = cst[st, r * ncol]
                    B[r, 1] = cst[st, r * ncol + 1]
                    for c in range(3):
                        if has_rot:
                            Rq[r, c] = ((cst[st, r * ncol + 5 + c] * co + cst[st, r * ncol + 2 + c])
                                        + cst[st, r * ncol + 8 + c] * si)
                        else:
                            Rq[r, c] = cst[st, r * ncol + 2 + c]
                kv = cst[st, KV]
                for r in range(3):
                    a0, a1, a2 = wrot[lam, r, 0], wrot[lam, r, 1], wrot[lam, r, 2]
                    F[0, 0, r] = a0 * B[0, 0] + a1 * B[1, 0] + a2 * B[2, 0]  # s = A_l p
                    u = a0 * B[0, 1] + a1 * B[1, 1] + a2 * B[2, 1]  # the joint axis, world
                    F[0, 2, r] = u
                    if has_d:
                        F[0, 1, r] = u * (kv * th)
                    for c in range(3):
                        wrot[cs, r, c] = a0 * Rq[0, c] + a1 * Rq[1, c] + a2 * Rq[2, c]
            else:
                rm = meta[st, ROTMODE]
                qr = meta[st, QROT]
                if rm == 1:
                    R = quat_rotation(q[i, qr], q[i, qr + 1], q[i, qr + 2], q[i, qr + 3])
                    for r in range(3):
                        for c in range(3):
                            Rq[r, c] = R[3 * r + c]
                for r in range(3):
                    a0, a1, a2 = wrot[lam, r, 0], wrot[lam, r, 1], wrot[lam, r, 2]
                    F[0, 0, r] = a0 * cst[st, 0] + a1 * cst[st, 4] + a2 * cst[st, 8]  # s
                    for c in range(3):  # A_P = A_l R_P
                        B[r, 1 + c] = (a0 * cst[st, 1 + c] + a1 * cst[st, 5 + c]
                                       + a2 * cst[st, 9 + c])
                for r in range(3):
                    p0, p1, p2 = B[r, 1], B[r, 2], B[r, 3]
                    if rm == 1:
                        for c in range(3):
                            wrot[cs, r, c] = p0 * Rq[0, c] + p1 * Rq[1, c] + p2 * Rq[2, c]
                    elif rm == 2:
                        co, si = q[i, qr], q[i, qr + 1]
                        wrot[cs, r, 0] = p0 * co + p1 * si
                        wrot[cs, r, 1] = p1 * co - p0 * si
                        wrot[cs, r, 2] = p2
                    else:
                        wrot[cs, r, 0], wrot[cs, r, 1], wrot[cs, r, 2] = p0, p1, p2
                    if has_d:
                        if meta[st, TMODE] == 2:
                            F[0, 1, r] = p0 * q[i, iq] + p1 * q[i, iq + 1]
                        else:
                            F[0, 1, r] = p0 * q[i, iq] + p1 * q[i, iq + 1] + p2 * q[i, iq + 2]
                for l in range(3):
                    for c in range(3):
                        D[0, l, c] = wrot[cs, c, l]
            for c in range(3):
                wpos[cs, c] = wpos[lam, c] + F[0, 0, c]
                if has_d:
                    wpos[cs, c] += F[0, 1, c]
            # orders 1..n
            for k in range(n):
                s0 = s1 = s2 = 0.0  # d' source
                if screw:
                    # acc = sum_j C(k, j) u^(k - j) qdot^(j); w_c = w_l + k_w acc, d' source k_v acc
                    kw, kv = cst[st, KW], cst[st, KV]
                    a0 = F[k, 2, 0] * V[0, iv]
                    a1 = F[k, 2, 1] * V[0, iv]
                    a2 = F[k, 2, 2] * V[0, iv]
                    for j in range(1, k + 1):
                        g = BINOM[k, j] * V[j, iv]
                        a0 += F[k - j, 2, 0] * g
                        a1 += F[k - j, 2, 1] * g
                        a2 += F[k - j, 2, 2] * g
                    if has_rot:
                        wang[cs, k, 0] = a0 * kw + wang[lam, k, 0]
                        wang[cs, k, 1] = a1 * kw + wang[lam, k, 1]
                        wang[cs, k, 2] = a2 * kw + wang[lam, k, 2]
                    else:
                        for c in range(3):
                            wang[cs, k, c] = wang[lam, k, c]
                    s0, s1, s2 = a0 * kv, a1 * kv, a2 * kv
                else:
                    if k >= 1:
                        for l in range(3):
                            D[k, l, 0], D[k, l, 1], D[k, l, 2] = leibniz_step(wang, cs, D, l,
                                                                              k - 1, k)
                    for part in range(2):  # 0: omega terms, 1: d' terms
                        col0 = TW0 if part == 0 else TV0
                        a0 = a1 = a2 = 0.0
                        for j in range(k + 1):
                            for l in range(3):
                                r_ = meta[st, col0 + l]
                                if r_ >= 0:
                                    g = BINOM[k, j] * V[j, iv + r_]
                                    a0 += D[k - j, l, 0] * g
                                    a1 += D[k - j, l, 1] * g
                                    a2 += D[k - j, l, 2] * g
                        if part == 0:
                            if not has_rot:
                                a0 = a1 = a2 = 0.0
                            wang[cs, k, 0] = wang[lam, k, 0] + a0
                            wang[cs, k, 1] = wang[lam, k, 1] + a1
                            wang[cs, k, 2] = wang[lam, k, 2] + a2
                        else:
                            s0, s1, s2 = a0, a1, a2
                # F[k + 1] = Leibniz of the parent-fixed rows
                f0, f1, f2 = leibniz_step(wang, lam, F, 0, k, k + 1)
                F[k + 1, 0, 0], F[k + 1, 0, 1], F[k + 1, 0, 2] = f0, f1, f2
                if has_d:
                    e0, e1, e2 = leibniz_step(wang, lam, F, 1, k, k + 1)
                    e0, e1, e2 = e0 + s0, e1 + s1, e2 + s2
                    F[k + 1, 1, 0], F[k + 1, 1, 1], F[k + 1, 1, 2] = e0, e1, e2
                    wlin[cs, k, 0] = (wlin[lam, k, 0] + f0) + e0
                    wlin[cs, k, 1] = (wlin[lam, k, 1] + f1) + e1
                    wlin[cs, k, 2] = (wlin[lam, k, 2] + f2) + e2
                else:
                    wlin[cs, k, 0] = wlin[lam, k, 0] + f0
                    wlin[cs, k, 1] = wlin[lam, k, 1] + f1
                    wlin[cs, k, 2] = wlin[lam, k, 2] + f2
                if screw and k < n - 1:
                    F[k + 1, 2, 0], F[k + 1, 2, 1], F[k + 1, 2, 2] = leibniz_step(wang, lam, F, 2,
                                                                                  k, k + 1)
        for b in range(nb):
            for c in range(3):
                pos[i, b, c] = wpos[b + 1, c]
                for e in range(3):
                    rot[i, b, c, e] = wrot[b + 1, c, e]
            for k in range(n):
                for c in range(3):
                    lin[i, b, k, c] = wlin[b + 1, k, c]
                    ang[i, b, k, c] = wang[b + 1, k, c]
    return flagged


def forward(meta, cst, nbodies, q, V, out, checks=None):
    """Fill `out` as :func:`mbkin.robot.tree.forward` does, from :func:`mbkin.robot.tree.pack`'s descriptions.

    `out`: (pos, rot, lin, ang), C-contiguous float arrays (N, nb, 3), (N, nb, 3, 3),
    (N, nb, n, 3), (N, nb, n, 3) (see :func:`mbkin.robot.tree.empty_outputs`); returned.
    See :func:`forward_checked` for `checks`.
    """
    return forward_checked(meta, cst, nbodies, q, V, out, checks)[0]


def forward_checked(meta, cst, nbodies, q, V, out, checks=None):
    """:func:`forward`, and whether the inputs passed the kernel's own checks.

    Parameters
    ----------
    checks : int array (k, 2), optional
        ``(iq, width)`` of the unit-norm blocks of q (quaternions, (cos, sin) pairs).

    Returns
    -------
    out, ok
        `ok` is False when some sample has a non-finite input or a norm block off 1
        by about ``EP_TOLERANCE`` or more: the caller must then run its exact checks.

    Large batches are split into contiguous ranges of samples, one per thread
    (:func:`mbkin._kernels.threads.get_num_threads`, through :mod:`.pool`); each
    sample is computed by one call of the same compiled loop, so the numbers do not
    depend on the thread count.
    """
    n = len(V)
    N = q.shape[0]
    if n == 4:
        v1, v2, v3, v4 = _readonly(V[0]), _readonly(V[1]), _readonly(V[2]), _readonly(V[3])
    else:
        dummy = _dummy(V[0].shape[1] if n else 1)
        vs = [_readonly(x) for x in V] + [dummy] * (4 - n)
        v1, v2, v3, v4 = vs
    chk = _NO_CHECKS if checks is None else checks
    args = (_readonly(q), v1, v2, v3, v4, n, meta, cst, int(nbodies)) + tuple(out)
    work = N * meta.shape[0] * (n + 1)
    if work < _pool.MIN_WORK:
        flagged = forward_kernel(*args, 0, N, chk)
    else:
        flagged = _pool.run_ranges(lambda lo, hi: forward_kernel(*args, lo, hi, chk), N, work)
    return out, flagged == 0


_F64 = np.dtype(np.float64)  # builtin dtypes are singletons: `is` is the cheap exact test
_NO_CHECKS = np.zeros((0, 2), dtype=np.int64)
_DUMMIES: dict = {}


def _dummy(nv):
    # a (1, nv) zero array standing for the derivative levels not given
    d = _DUMMIES.get(nv)
    if d is None:
        d = np.zeros((1, nv))  # never written: the kernel reads levels 1..n only
        _DUMMIES[nv] = d
    return d


def _readonly(x):
    # inputs as writable C-contiguous float64 arrays (the one compiled signature; the kernel
    # does not write to them): passed through when they are, copied otherwise (e.g. broadcast
    # views, which are read-only)
    if type(x) is np.ndarray and x.dtype is _F64:
        f = x.flags
        if f.c_contiguous and f.writeable:
            return x
    return np.array(x, dtype=np.float64, order="C")


@njit(cache=True, nogil=True, fastmath={"contract"})
def point_kernel(pos, rot, lin, ang, b, Rp, s0, s1, s2, res):  # pragma: no cover
    r"""The motion of a point fixed in body `b` (frame slot b + 1), every sample.

    The point is ``p + R s`` in the body's joint frame (``Rp = [R | p]`` (3, 4): the
    placement of a Pinocchio frame on the joint; ``s = (s0, s1, s2)``: the offset in
    that frame). Twin of the numpy code of :meth:`mbkin.robot.RobotMotion.point`:
    :math:`u = A s_b`, :math:`r_P = r + u`, :math:`r_P^{(k+1)} = r^{(k+1)} + u^{(k+1)}`
    with :math:`u^{(k+1)} = \sum_j \binom{k}{j}\,\omega^{(j)}\times u^{(k-j)}`
    (:func:`mbkin.kinematics._vector_derivatives`). res (N, n + 1, 3): position, then the
    n derivatives.
    """
    N = pos.shape[0]
    n = lin.shape[2]
    U = np.empty((n + 1, 3))
    sb0 = Rp[0, 3] + ((Rp[0, 0] * s0 + Rp[0, 1] * s1) + Rp[0, 2] * s2)
    sb1 = Rp[1, 3] + ((Rp[1, 0] * s0 + Rp[1, 1] * s1) + Rp[1, 2] * s2)
    sb2 = Rp[2, 3] + ((Rp[2, 0] * s0 + Rp[2, 1] * s1) + Rp[2, 2] * s2)
    for i in range(N):
        for r in range(3):
            U[0, r] = (rot[i, b, r, 0] * sb0 + rot[i, b, r, 1] * sb1) + rot[i, b, r, 2] * sb2
            res[i, 0, r] = pos[i, b, r] + U[0, r]
        for k in range(n):
            x = 0.0
            y = 0.0
            z = 0.0
            for j in range(k + 1):
                f = BINOM[k, j]
                w0, w1, w2 = ang[i, b, j, 0], ang[i, b, j, 1], ang[i, b, j, 2]
                u0, u1, u2 = U[k - j, 0], U[k - j, 1], U[k - j, 2]
                x += f * (w1 * u2 - w2 * u1)
                y += f * (w2 * u0 - w0 * u2)
                z += f * (w0 * u1 - w1 * u0)
            U[k + 1, 0], U[k + 1, 1], U[k + 1, 2] = x, y, z
            res[i, k + 1, 0] = lin[i, b, k, 0] + x
            res[i, k + 1, 1] = lin[i, b, k, 1] + y
            res[i, k + 1, 2] = lin[i, b, k, 2] + z


def warm():
    """Compile :func:`forward_kernel` and :func:`point_kernel` for the argument types mbkin
    passes (on no samples), e.g. on :func:`mbkin._kernels.prefetch`'s background thread."""
    from .tree_layout import NCONST, NMETA

    z2 = np.zeros((0, 1))
    meta = np.zeros((0, NMETA), dtype=np.int64)
    cst = np.zeros((0, NCONST))
    outs = (np.empty((0, 1, 3)), np.empty((0, 1, 3, 3)), np.empty((0, 1, 1, 3)),
            np.empty((0, 1, 1, 3)))
    forward_kernel(z2, z2, z2, z2, z2, 1, meta, cst, 1, *outs, 0, 0, _NO_CHECKS)
    Rp = np.zeros((3, 4))
    Rp.flags.writeable = False
    point_kernel(*outs, 0, Rp, 0.0, 0.0, 0.0, np.empty((0, 2, 3)))
