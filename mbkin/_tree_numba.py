r"""Compiled kernel of :func:`mbkin._tree.forward` (private; needs numba).

The numpy code of :mod:`mbkin._tree` is the source of truth (the one the
Pinocchio tests check); this module computes the same recursion, term by term in
the same order, with one compiled loop over the samples: for each sample the
whole tree is walked step by step through a few hundred doubles of scratch that
stay in registers and L1, and each body's results are written once to the
sample-major outputs. The tests compare it with the numpy code on every joint
type and order (``tests/test_tree_numba.py``).

Importing this module raises ImportError when numba is missing; :mod:`mbkin._tree`
then keeps to numpy. ``MBKIN_NUMBA=0`` in the environment also selects numpy.
"""

from __future__ import annotations

import numpy as np
from numba import njit

# columns of the integer description of a step
(KIND, PARENT, OUT, IQ, IV, HAS_ROT, HAS_D, UNBOUNDED, ROTMODE, QROT, TMODE,
 TW0, TV0) = (0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 14)
NMETA = 17
# KIND: 0 screw, 1 other (directions = columns of A_c); ROTMODE: 0 A_c = A_P,
# 1 unit quaternion [x, y, z, w] at q[QROT:QROT + 4], 2 planar (cos, sin) at q[QROT:QROT + 2];
# TMODE: 0 no translation, 1 t = q[IQ:IQ + 3], 2 t = (q[IQ], q[IQ + 1], 0);
# TW0..TW0+2 / TV0..TV0+2: the row of the joint's v that multiplies direction l in omega / in d'
# (-1: none). Float constants per step: K (3, 11) (the numpy Step.KT transposed, zero-padded),
# then k_w, k_v.
NCONST = 35
_BINOM = np.array([[1.0, 0, 0, 0, 0], [1, 1, 0, 0, 0], [1, 2, 1, 0, 0], [1, 3, 3, 1, 0],
                   [1, 4, 6, 4, 1]])


def pack(steps):
    """Integer and float descriptions of the steps, ``(nsteps, NMETA)`` and ``(nsteps, NCONST)``."""
    from . import _tree

    meta = np.full((len(steps), NMETA), -1, dtype=np.int64)
    cst = np.zeros((len(steps), NCONST))
    for i, st in enumerate(steps):
        screw = st.kind == _tree.SCREW
        meta[i, :TW0] = (0 if screw else 1, st.parent, st.out, st.iq, st.iv, int(st.has_rot),
                         int(st.has_d), int(st.unbounded), 0, st.iq, 0)
        if not screw:
            if st.kind == _tree.FREE:
                meta[i, ROTMODE], meta[i, QROT], meta[i, TMODE] = 1, st.iq + 3, 1
            elif st.kind == _tree.SPHERICAL:
                meta[i, ROTMODE], meta[i, QROT] = 1, st.iq
            elif st.kind == _tree.PLANAR:
                meta[i, ROTMODE], meta[i, QROT], meta[i, TMODE] = 2, st.iq + 2, 2
            else:  # translation
                meta[i, TMODE] = 1
            for col, terms in ((TW0, st.terms_w), (TV0, st.terms_v)):
                for l, r, f in terms:
                    if f != 1.0:
                        raise ValueError("kernel: direction factors other than 1 are not supported")
                    meta[i, col + l] = r
        K = st.KT.T  # (3, ncols)
        cst[i, :3 * K.shape[1]].reshape(3, K.shape[1])[...] = K  # row-major (3, ncols) block
        cst[i, 33], cst[i, 34] = st.k_w, (st.k_v if screw else 0.0)
    return meta, cst


@njit(cache=True, nogil=True)
def _cross_sum(W, F, k, row, out):  # pragma: no cover - compiled
    # out = sum_j (C(k, j) W[j]) x F[k - j, row], the numpy _leibniz term order
    for j in range(k + 1):
        c = _BINOM[k, j]
        w0, w1, w2 = c * W[j, 0], c * W[j, 1], c * W[j, 2]
        x0, x1, x2 = F[k - j, row, 0], F[k - j, row, 1], F[k - j, row, 2]
        if j == 0:
            out[0] = w1 * x2 - w2 * x1
            out[1] = w2 * x0 - w0 * x2
            out[2] = w0 * x1 - w1 * x0
        else:
            out[0] += w1 * x2 - w2 * x1
            out[1] += w2 * x0 - w0 * x2
            out[2] += w0 * x1 - w1 * x0


@njit(cache=True, nogil=True)
def forward_kernel(q, v1, v2, v3, v4, n, meta, cst, nb, pos, rot, lin, ang):  # pragma: no cover
    """Fill pos (N, nb, 3), rot (N, nb, 3, 3), lin (N, nb, n, 3), ang (N, nb, n, 3)."""
    N = q.shape[0]
    nsteps = meta.shape[0]
    nslots = 1
    for st in range(nsteps):
        nslots = max(nslots, meta[st, OUT] + 1)
    nv = v1.shape[1]
    wpos = np.zeros((nslots, 3))
    wrot = np.zeros((nslots, 3, 3))
    wlin = np.zeros((nslots, 4, 3))
    wang = np.zeros((nslots, 4, 3))
    for c in range(3):
        wrot[0, c, c] = 1.0
    V = np.zeros((4, nv))
    M = np.zeros((3, 11))
    F = np.zeros((5, 3, 3))  # F[k, row]: k-th derivative of s (row 0), d (1), u (2)
    D = np.zeros((5, 3, 3))  # D[k, l]: k-th derivative of column l of A_c
    tmp = np.zeros(3)
    acc = np.zeros(3)
    src = np.zeros(3)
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
            co_ = meta[st, OUT]
            iq = meta[st, IQ]
            iv = meta[st, IV]
            has_rot = meta[st, HAS_ROT] == 1
            has_d = meta[st, HAS_D] == 1
            screw = meta[st, KIND] == 0
            ncol = 4
            if screw:
                ncol = 11 if has_rot else 5
            # M = A_lam K: the step's constant columns in the world frame
            for r in range(3):
                a0, a1, a2 = wrot[lam, r, 0], wrot[lam, r, 1], wrot[lam, r, 2]
                for col in range(ncol):
                    M[r, col] = (a0 * cst[st, col] + a1 * cst[st, ncol + col]
                                 + a2 * cst[st, 2 * ncol + col])
            for c in range(3):
                F[0, 0, c] = M[c, 0]  # s = A_lam p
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
                for r in range(3):
                    for c in range(3):
                        if has_rot:
                            wrot[co_, r, c] = (M[r, 5 + c] * co + M[r, 2 + c]) + M[r, 8 + c] * si
                        else:
                            wrot[co_, r, c] = M[r, 2 + c]
                kv = cst[st, 34]
                for c in range(3):
                    F[0, 2, c] = M[c, 1]  # u, the joint axis
                    if has_d:
                        F[0, 1, c] = M[c, 1] * (kv * th)
            else:
                rm = meta[st, ROTMODE]
                qr = meta[st, QROT]
                if rm == 1:
                    x, y, z, w = q[i, qr], q[i, qr + 1], q[i, qr + 2], q[i, qr + 3]
                    xx, yy, zz = x * x, y * y, z * z
                    xy, xz, yz, xw, yw, zw = x * y, x * z, y * z, x * w, y * w, z * w
                    b00, b11, b22 = 1.0 - 2.0 * (yy + zz), 1.0 - 2.0 * (xx + zz), 1.0 - 2.0 * (xx + yy)
                    b01, b10 = 2.0 * (xy - zw), 2.0 * (xy + zw)
                    b02, b20 = 2.0 * (xz + yw), 2.0 * (xz - yw)
                    b12, b21 = 2.0 * (yz - xw), 2.0 * (yz + xw)
                    for r in range(3):
                        p0, p1, p2 = M[r, 1], M[r, 2], M[r, 3]
                        wrot[co_, r, 0] = p0 * b00 + p1 * b10 + p2 * b20
                        wrot[co_, r, 1] = p0 * b01 + p1 * b11 + p2 * b21
                        wrot[co_, r, 2] = p0 * b02 + p1 * b12 + p2 * b22
                elif rm == 2:
                    co, si = q[i, qr], q[i, qr + 1]
                    for r in range(3):
                        wrot[co_, r, 0] = M[r, 1] * co + M[r, 2] * si
                        wrot[co_, r, 1] = M[r, 2] * co - M[r, 1] * si
                        wrot[co_, r, 2] = M[r, 3]
                else:
                    for r in range(3):
                        for c in range(3):
                            wrot[co_, r, c] = M[r, 1 + c]
                if has_d:
                    t0, t1 = q[i, iq], q[i, iq + 1]
                    for c in range(3):
                        if meta[st, TMODE] == 2:
                            F[0, 1, c] = M[c, 1] * t0 + M[c, 2] * t1
                        else:
                            F[0, 1, c] = M[c, 1] * t0 + M[c, 2] * t1 + M[c, 3] * q[i, iq + 2]
                for l in range(3):
                    for c in range(3):
                        D[0, l, c] = wrot[co_, c, l]
            for c in range(3):
                wpos[co_, c] = wpos[lam, c] + F[0, 0, c]
                if has_d:
                    wpos[co_, c] += F[0, 1, c]
            # orders 1..n
            W = wang[lam]
            Wc = wang[co_]
            for k in range(n):
                if screw:
                    for c in range(3):
                        a_ = F[k, 2, c] * V[0, iv]
                        for j in range(1, k + 1):
                            a_ += F[k - j, 2, c] * (_BINOM[k, j] * V[j, iv])
                        acc[c] = a_
                        if has_rot:
                            Wc[k, c] = acc[c] * cst[st, 33] + W[k, c]
                        else:
                            Wc[k, c] = W[k, c]
                        src[c] = acc[c] * cst[st, 34]
                else:
                    if k >= 1:
                        for l in range(3):
                            _cross_sum(Wc, D, k - 1, l, tmp)
                            for c in range(3):
                                D[k, l, c] = tmp[c]
                    for part in range(2):  # 0: omega terms, 1: d' terms
                        col0 = TW0 if part == 0 else TV0
                        first = True
                        for j in range(k + 1):
                            for l in range(3):
                                r_ = meta[st, col0 + l]
                                if r_ < 0:
                                    continue
                                coef = _BINOM[k, j] * V[j, iv + r_]
                                for c in range(3):
                                    if first:
                                        acc[c] = D[k - j, l, c] * coef
                                    else:
                                        acc[c] += D[k - j, l, c] * coef
                                first = False
                        if part == 0:
                            for c in range(3):
                                Wc[k, c] = W[k, c] + acc[c] if has_rot else W[k, c]
                        else:
                            for c in range(3):
                                src[c] = acc[c]
                # F[k + 1] = Leibniz of the parent-fixed rows
                _cross_sum(W, F, k, 0, tmp)
                for c in range(3):
                    F[k + 1, 0, c] = tmp[c]
                if has_d:
                    _cross_sum(W, F, k, 1, tmp)
                    for c in range(3):
                        F[k + 1, 1, c] = tmp[c] + src[c]
                if screw and k < n - 1:
                    _cross_sum(W, F, k, 2, tmp)
                    for c in range(3):
                        F[k + 1, 2, c] = tmp[c]
                for c in range(3):
                    wlin[co_, k, c] = wlin[lam, k, c] + F[k + 1, 0, c]
                    if has_d:
                        wlin[co_, k, c] += F[k + 1, 1, c]
        for b in range(nb):
            for c in range(3):
                pos[i, b, c] = wpos[b + 1, c]
                for e in range(3):
                    rot[i, b, c, e] = wrot[b + 1, c, e]
            for k in range(n):
                for c in range(3):
                    lin[i, b, k, c] = wlin[b + 1, k, c]
                    ang[i, b, k, c] = wang[b + 1, k, c]


def forward(meta, cst, nbodies, q, V):
    """Same outputs as :func:`mbkin._tree.forward`, from :func:`pack`'s descriptions."""
    N, n = q.shape[0], len(V)
    nb = int(nbodies)
    pos, rot = np.empty((N, nb, 3)), np.empty((N, nb, 3, 3))
    lin, ang = np.empty((N, nb, n, 3)), np.empty((N, nb, n, 3))
    nv = V[0].shape[1] if n else 1
    dummy = np.zeros((1, nv))
    vs = [np.ascontiguousarray(x, dtype=float) for x in V] + [dummy] * (4 - n)
    if n == 0:
        vs[0] = dummy
    forward_kernel(np.ascontiguousarray(q, dtype=float), vs[0], vs[1], vs[2], vs[3], n, meta, cst,
                   nb, pos, rot, lin, ang)
    return pos, rot, lin, ang
