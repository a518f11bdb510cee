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


@njit(cache=True, nogil=True, fastmath={"contract"})
def forward_kernel(q, v1, v2, v3, v4, n, meta, cst, nb, pos, rot, lin, ang):  # pragma: no cover
    """Fill pos (N, nb, 3), rot (N, nb, 3, 3), lin (N, nb, n, 3), ang (N, nb, n, 3).

    Per sample, slot 0 of the scratch is the world, slots 1..nb the bodies (copied
    to the outputs at the end of the sample), higher slots the intermediate frames
    of chained joints.
    """
    N = q.shape[0]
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
    for i in range(N):
        if n > 0:
            for c in range(nv):
                V[0, c] = v1[i, c]
        if n > 1:
            for c in range(nv):
                V[1, c] = v2[i, c]
        if n > 2:
            for c in range(nv):
                V[2, c] = v3[i, c]
        if n > 3:
            for c in range(nv):
                V[3, c] = v4[i, c]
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


def forward(meta, cst, nbodies, q, V, out):
    """Fill `out` as :func:`mbkin.robot.tree.forward` does, from :func:`mbkin.robot.tree.pack`'s descriptions.

    `out`: (pos, rot, lin, ang), C-contiguous float arrays (N, nb, 3), (N, nb, 3, 3),
    (N, nb, n, 3), (N, nb, n, 3) (see :func:`mbkin.robot.tree.empty_outputs`); returned.
    """
    n = len(V)
    nb = int(nbodies)
    nv = V[0].shape[1] if n else 1
    dummy = np.zeros((1, nv))
    vs = [_readonly(x) for x in V] + [dummy] * (4 - n)
    if n == 0:
        vs[0] = dummy
    forward_kernel(_readonly(q), *(_readonly(x) for x in vs), int(n), meta, cst, nb, *out)
    return out


def _readonly(x):
    # inputs as read-only C-contiguous float64 views: one compiled signature whether the
    # caller's arrays are writable or broadcast (read-only) views
    x = np.ascontiguousarray(x, dtype=float).view()
    x.flags.writeable = False
    return x
