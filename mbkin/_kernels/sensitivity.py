r"""Compiled twin of :func:`mbkin.robot.sensitivity.partials` (private; needs numba).

The numpy code of :mod:`mbkin.robot.sensitivity` is the reference (its docstring
has the maths); this module computes the same quantities with one compiled loop
over the samples. Per sample: the point's levels :math:`p^{(0..n)}`, then for each
column of the Jacobian that moves the point its direction's levels (the Leibniz
recursion) and :math:`J_c^{(0..n)}`, then :math:`K^{(0..n-1)}`, the Lie-group
terms of the free-flyer, spherical and planar joints, and the partials, written
once to the outputs. ``tests/test_sensitivity.py`` compares the two on every
joint type and order.

:func:`partials` splits a large batch into contiguous ranges of samples, one per
thread (:func:`mbkin.set_num_threads`, through :func:`.pool.run_ranges`, as the
tree kernel does); each sample is computed by the same compiled code whatever the
split, so the numbers do not depend on the thread count (``tests/test_threads.py``).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from . import pool as _pool
from .common import BINOM as _BINOM
from .common import leibniz_step


@njit(inline="always")
def _lie_matrix(kind, V, lvl, i, iv, MA, MC):  # pragma: no cover - compiled
    # M = (-ad_w)^T of the joint's algebra, w = V[i, iv:iv + m] (V: input level lvl + 1; see
    # lie_algebra_matrix), into MA[lvl], MC[lvl] as
    # 3x3 blocks: free flyer M = [[MA, 0], [MC, MA]] (MA = skew(omega), MC = skew(nu));
    # spherical MA = skew(omega); planar MA = [[0, -w, 0], [w, 0, 0], [-ny, nx, 0]]
    if kind == 3:
        w, nx, ny = V[i, iv + 2], V[i, iv], V[i, iv + 1]
        MA[lvl, 0, 0], MA[lvl, 0, 1], MA[lvl, 0, 2] = 0.0, -w, 0.0
        MA[lvl, 1, 0], MA[lvl, 1, 1], MA[lvl, 1, 2] = w, 0.0, 0.0
        MA[lvl, 2, 0], MA[lvl, 2, 1], MA[lvl, 2, 2] = -ny, nx, 0.0
        return
    o = 3 if kind == 1 else 0
    a, b, c = V[i, iv + o], V[i, iv + o + 1], V[i, iv + o + 2]
    MA[lvl, 0, 0], MA[lvl, 0, 1], MA[lvl, 0, 2] = 0.0, -c, b
    MA[lvl, 1, 0], MA[lvl, 1, 1], MA[lvl, 1, 2] = c, 0.0, -a
    MA[lvl, 2, 0], MA[lvl, 2, 1], MA[lvl, 2, 2] = -b, a, 0.0
    if kind == 1:
        a, b, c = V[i, iv], V[i, iv + 1], V[i, iv + 2]
        MC[lvl, 0, 0], MC[lvl, 0, 1], MC[lvl, 0, 2] = 0.0, -c, b
        MC[lvl, 1, 0], MC[lvl, 1, 1], MC[lvl, 1, 2] = c, 0.0, -a
        MC[lvl, 2, 0], MC[lvl, 2, 1], MC[lvl, 2, 2] = -b, a, 0.0


@njit(inline="always")
def _row_times_PT(src, s0, iv, free, PA, PC, jl, pr, ps, g, dst, d0, r, dv):  # pragma: no cover
    # dst[d0, r, dv:dv+m] += g * src[s0, r, iv:iv+m] P^T with P = P_pr^(ps) of Lie joint jl:
    # [[A, 0], [C, A]] (free flyer) or A, A = PA[jl, pr, ps], C = PC[jl, pr, ps]
    x0, x1, x2 = src[s0, r, iv], src[s0, r, iv + 1], src[s0, r, iv + 2]
    for c in range(3):
        dst[d0, r, dv + c] += g * (PA[jl, pr, ps, c, 0] * x0 + PA[jl, pr, ps, c, 1] * x1
                                   + PA[jl, pr, ps, c, 2] * x2)
    if free:
        y0, y1, y2 = src[s0, r, iv + 3], src[s0, r, iv + 4], src[s0, r, iv + 5]
        for c in range(3):
            dst[d0, r, dv + 3 + c] += g * ((PC[jl, pr, ps, c, 0] * x0 + PC[jl, pr, ps, c, 1] * x1
                                            + PC[jl, pr, ps, c, 2] * x2)
                                           + (PA[jl, pr, ps, c, 0] * y0 + PA[jl, pr, ps, c, 1] * y1
                                              + PA[jl, pr, ps, c, 2] * y2))


@njit(cache=True, nogil=True, fastmath={"contract"})
def partials_kernel(pos, rot, lin, ang, v1, v2, v3, v4, n, slot, s_body, rows, on, carrier,
                    origin, e, alpha, beta, lie, Jd, G, lo, hi):  # pragma: no cover - compiled
    """Fill samples lo..hi-1 of Jd (max(n, 1), N, rows, nv) and G (n (n + 1) / 2, N, rows, nv);
    see the numpy twin. Returns the number of samples filled.

    pos, rot, lin, ang: every slot 1..ns-1 (index slot - 1), sample-major; v1 .. v4
    (N, nv) the inputs v, a, jerk, snap (levels past n are not read); on: the columns
    that move `slot`; lie (nl, 3): its Lie-group joints (kind, first v index, nv). Every sample is computed from its own inputs only
    (the work arrays are rewritten before they are read), so any split of 0..N into
    ranges gives the same numbers.
    """
    nv = e.shape[0]
    nn = max(n, 1)
    J = np.zeros((n + 1, 6, nv))  # J^(s); columns off the support stay zero
    K = np.zeros((nn, 6, nv))
    p = np.zeros((n + 1, 3))
    uL = np.zeros((n + 1, 1, 3))  # levels of u = A_b s, as leibniz_step's u[level, 0, c]
    dL = np.zeros((n + 1, 1, 3))  # levels of a column's direction
    dLw = dL.reshape(1, n + 1, 3)  # the same, as leibniz_step's w[0, level, c]
    rel = np.zeros((n + 1, 1, 3))  # levels of p - o_c
    Wb = np.zeros((nn, 3))
    Wb3 = Wb.reshape(1, nn, 3)
    Wf = np.zeros((1, nn, 3))  # the carrier frame's angular levels
    nl = lie.shape[0]
    MA = np.zeros((nn, 3, 3))
    MC = np.zeros((nn, 3, 3))
    PA = np.zeros((max(nl, 1), n + 1, n + 1, 3, 3))  # P_r^(s) of each Lie-group joint, blocks
    PC = np.zeros((max(nl, 1), n + 1, n + 1, 3, 3))
    H = np.zeros(((n + 1) * (n + 1), 6, 6))  # H[r (n + 1) + t, row, joint column] = D^t(K P_r^T)
    for i in range(lo, hi):
        b = slot - 1
        # the point: p = r_b + u, u = A_b s (body-fixed)
        for c in range(3):
            x = 0.0
            for d in range(3):
                x += rot[i, b, c, d] * s_body[i, d] if b >= 0 else (s_body[i, d] if c == d else 0.0)
            uL[0, 0, c] = x
        for k in range(n):
            for c in range(3):
                Wb[k, c] = ang[i, b, k, c] if b >= 0 else 0.0
        for k in range(n):
            uL[k + 1, 0, 0], uL[k + 1, 0, 1], uL[k + 1, 0, 2] = leibniz_step(Wb3, 0, uL, 0, k, k + 1)
        for s in range(n + 1):
            for c in range(3):
                base = 0.0
                if b >= 0:
                    base = pos[i, b, c] if s == 0 else lin[i, b, s - 1, c]
                p[s, c] = base + uL[s, 0, c]
        # the columns: J_c = [alpha d + beta d x (p - o); beta d]
        for ci in range(on.shape[0]):
            col = on[ci]
            f = carrier[col] - 1
            o = origin[col] - 1
            for c in range(3):
                x = 0.0
                if f >= 0:
                    for d in range(3):
                        x += rot[i, f, c, d] * e[col, d]
                else:
                    x = e[col, c]
                dL[0, 0, c] = x
            for k in range(n):
                for c in range(3):
                    Wf[0, k, c] = ang[i, f, k, c] if f >= 0 else 0.0
            for k in range(n):
                dL[k + 1, 0, 0], dL[k + 1, 0, 1], dL[k + 1, 0, 2] = leibniz_step(Wf, 0, dL, 0, k, k + 1)
            al, be = alpha[col], beta[col]
            for s in range(n + 1 if be != 0.0 else 0):
                for c in range(3):
                    oc = 0.0
                    if o >= 0:
                        oc = pos[i, o, c] if s == 0 else lin[i, o, s - 1, c]
                    rel[s, 0, c] = p[s, c] - oc
            for s in range(n + 1):
                t0 = t1 = t2 = 0.0
                if be != 0.0:  # sum_t C(s, t) d^(t) x rel^(s-t)
                    t0, t1, t2 = leibniz_step(dLw, 0, rel, 0, s, s + 1)
                J[s, 0, col] = al * dL[s, 0, 0] + be * t0
                J[s, 1, col] = al * dL[s, 0, 1] + be * t1
                J[s, 2, col] = al * dL[s, 0, 2] + be * t2
                if rows == 6:
                    J[s, 3, col] = be * dL[s, 0, 0]
                    J[s, 4, col] = be * dL[s, 0, 1]
                    J[s, 5, col] = be * dL[s, 0, 2]
            # K^(u) = J^(u+1) - [0; sum_t C(u, t) w^(t) x J_w^(u-t)]
            for u in range(n):
                for r in range(rows):
                    K[u, r, col] = J[u + 1, r, col]
                if rows == 6:
                    for t in range(u + 1):
                        g = _BINOM[u, t]
                        w0, w1, w2 = Wb[t, 0], Wb[t, 1], Wb[t, 2]
                        x0, x1, x2 = J[u - t, 3, col], J[u - t, 4, col], J[u - t, 5, col]
                        K[u, 3, col] -= g * (w1 * x2 - w2 * x1)
                        K[u, 4, col] -= g * (w2 * x0 - w0 * x2)
                        K[u, 5, col] -= g * (w0 * x1 - w1 * x0)
        # Lie-group joints: P_1 = M, P_{r+1}^(s) = sum_t C(s, t) P_r^(t) M^(s-t) - P_r^(s+1),
        # and K^(u) += sum_t C(u, t) J^(t) P_1^(u-t)^T
        for jl in range(nl):
            kind, iv = lie[jl, 0], lie[jl, 1]
            free = kind == 1
            for s in range(n):
                X = v1 if s == 0 else (v2 if s == 1 else (v3 if s == 2 else v4))
                _lie_matrix(kind, X, s, i, iv, MA, MC)
                for a_ in range(3):
                    for c in range(3):
                        PA[jl, 1, s, a_, c] = MA[s, a_, c]
                        PC[jl, 1, s, a_, c] = MC[s, a_, c]
            for r in range(1, n):
                for s in range(n - r):
                    for a_ in range(3):
                        for c in range(3):
                            xa = -PA[jl, r, s + 1, a_, c]
                            xc = -PC[jl, r, s + 1, a_, c]
                            for t in range(s + 1):
                                g = _BINOM[s, t]
                                for d in range(3):
                                    xa += g * PA[jl, r, t, a_, d] * MA[s - t, d, c]
                                    if free:
                                        xc += g * (PC[jl, r, t, a_, d] * MA[s - t, d, c]
                                                   + PA[jl, r, t, a_, d] * MC[s - t, d, c])
                            PA[jl, r + 1, s, a_, c] = xa
                            PC[jl, r + 1, s, a_, c] = xc
            for u in range(n):
                for t in range(u + 1):
                    for r in range(rows):
                        _row_times_PT(J, t, iv, free, PA, PC, jl, 1, u - t, _BINOM[u, t], K, u,
                                      r, iv)
        # outputs: J^(s), and G(k, m) = [m >= 1] C(k-1, m-1) J^(k-m) + C(k-1, m) K^(k-1-m)
        for s in range(nn):
            for r in range(rows):
                for c in range(nv):
                    Jd[s, i, r, c] = J[s, r, c]
        for k in range(1, n + 1):
            for m in range(k):
                idx = k * (k - 1) // 2 + m
                g1 = _BINOM[k - 1, m]
                if m >= 1:
                    g0 = _BINOM[k - 1, m - 1]
                    for r in range(rows):
                        for c in range(nv):
                            G[idx, i, r, c] = g0 * J[k - m, r, c] + g1 * K[k - 1 - m, r, c]
                else:
                    for r in range(rows):
                        for c in range(nv):
                            G[idx, i, r, c] = g1 * K[k - 1, r, c]
        # Lie-group terms r >= 1: G(k, m) += C(k-1, m+r) D^t(K P_r^T), t = k-1-m-r
        for jl in range(nl):
            kind, iv, mj = lie[jl, 0], lie[jl, 1], lie[jl, 2]
            free = kind == 1
            for r in range(1, n):
                for t in range(n - r):
                    for a_ in range(rows):
                        for c in range(mj):
                            H[r * (n + 1) + t, a_, c] = 0.0
                    for u in range(t + 1):
                        for a_ in range(rows):
                            _row_times_PT(K, u, iv, free, PA, PC, jl, r, t - u, _BINOM[t, u],
                                          H, r * (n + 1) + t, a_, 0)
            for k in range(1, n + 1):
                for m in range(k):
                    idx = k * (k - 1) // 2 + m
                    for r in range(1, k - m):
                        g = _BINOM[k - 1, m + r]
                        t = k - 1 - m - r
                        for a_ in range(rows):
                            for c in range(mj):
                                G[idx, i, a_, iv + c] += g * H[r * (n + 1) + t, a_, c]
    return hi - lo


def work(N, n, rows, nv, ncols, nlie):
    """Work of :func:`partials_kernel` on N samples in :data:`.pool.MIN_WORK`'s units (~3 ns).

    Per sample and level: the columns that move the point (their direction's levels and
    J), the outputs (rows x nv per level and input), and the Lie-group recursion.
    """
    return N * (n + 1) * (4 * ncols + rows * nv * (n + 2) // 4 + 16 * n * nlie)


def partials(pos, rot, lin, ang, V, n, slot, s_body, rows, on, carrier, origin, e, alpha, beta,
             lie, Jd, G):
    """Fill Jd and G (see :func:`partials_kernel`) for every sample, split across threads.

    V: the n arrays (N, nv) v, a, ..; not copied when C-contiguous float64.

    Below :data:`.pool.MIN_WORK` (see :func:`work`) the batch runs on the calling thread;
    above, :func:`.pool.run_ranges` gives each thread a contiguous range of samples.
    """
    N = s_body.shape[0]
    vs = [_input(x) for x in V[:n]]
    vs += [_dummy(e.shape[0])] * (4 - len(vs))
    args = (pos, rot, lin, ang, *vs, n, slot, s_body, rows, on, carrier, origin, e, alpha, beta,
            lie, Jd, G)
    w = work(N, n, rows, e.shape[0], on.shape[0], lie.shape[0])
    if w < _pool.MIN_WORK:
        partials_kernel(*args, 0, N)
    else:
        _pool.run_ranges(lambda lo, hi: partials_kernel(*args, lo, hi), N, w)


_F64 = np.dtype(np.float64)
_DUMMIES: dict = {}


def _input(x):
    # one compiled signature: read-only C-contiguous float64 views (the kernel only reads them;
    # a view of the caller's array, copied only when it is not C-contiguous float64)
    if not (type(x) is np.ndarray and x.dtype is _F64 and x.ndim == 2 and x.flags.c_contiguous):
        x = np.array(x, dtype=np.float64, order="C")
    x = x.view()
    x.flags.writeable = False
    return x


def _dummy(nv):
    # a (1, nv) read-only array for the input levels past n (never read)
    d = _DUMMIES.get(nv)
    if d is None:
        d = _DUMMIES[nv] = _input(np.zeros((1, nv)))
    return d
