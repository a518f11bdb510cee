r"""Compiled twin of :func:`mbkin.robot.sensitivity.partials` (private; needs numba).

The numpy code of :mod:`mbkin.robot.sensitivity` is the reference (its docstring
has the maths); this module computes the same quantities with one compiled loop
over the samples. Per sample: the point's levels :math:`p^{(0..n)}`, then for each
column of the Jacobian that moves the point its direction's levels (the Leibniz
recursion) and :math:`J_c^{(0..n)}`, then :math:`K^{(0..n-1)}`, the Lie-group
terms of the free-flyer, spherical and planar joints, and the partials, written
once to the outputs. ``tests/test_sensitivity.py`` compares the two on every
joint type and order.
"""

from __future__ import annotations

import numpy as np
from numba import njit

_BINOM = np.array([[1.0, 0, 0, 0, 0], [1, 1, 0, 0, 0], [1, 2, 1, 0, 0], [1, 3, 3, 1, 0],
                   [1, 4, 6, 4, 1]])


@njit(inline="always")
def _leibniz(w, u, k, nj):  # pragma: no cover - compiled
    # sum_{j < nj} C(k, j) w[j] x u[k - j]
    x = 0.0
    y = 0.0
    z = 0.0
    for j in range(nj):
        f = _BINOM[k, j]
        w0, w1, w2 = w[j, 0], w[j, 1], w[j, 2]
        u0, u1, u2 = u[k - j, 0], u[k - j, 1], u[k - j, 2]
        x += f * (w1 * u2 - w2 * u1)
        y += f * (w2 * u0 - w0 * u2)
        z += f * (w0 * u1 - w1 * u0)
    return x, y, z


@njit(inline="always")
def _lie_matrix(kind, V, i, iv, M):  # pragma: no cover - compiled
    # M = (-ad_w)^T of the joint's algebra, w = V[i, iv:iv + m] (see lie_algebra_matrix)
    if kind == 2:  # spherical: skew(w)
        a, b, c = V[i, iv], V[i, iv + 1], V[i, iv + 2]
        M[0, 0], M[0, 1], M[0, 2] = 0.0, -c, b
        M[1, 0], M[1, 1], M[1, 2] = c, 0.0, -a
        M[2, 0], M[2, 1], M[2, 2] = -b, a, 0.0
    elif kind == 1:  # free flyer: [[W, 0], [N, W]]
        for r in range(6):
            for c in range(6):
                M[r, c] = 0.0
        n0, n1, n2 = V[i, iv], V[i, iv + 1], V[i, iv + 2]
        a, b, c = V[i, iv + 3], V[i, iv + 4], V[i, iv + 5]
        for o in (0, 3):
            M[o + 0, o + 1], M[o + 0, o + 2] = -c, b
            M[o + 1, o + 0], M[o + 1, o + 2] = c, -a
            M[o + 2, o + 0], M[o + 2, o + 1] = -b, a
        M[3, 1], M[3, 2] = -n2, n1
        M[4, 0], M[4, 2] = n2, -n0
        M[5, 0], M[5, 1] = -n1, n0
    else:  # planar
        w, nx, ny = V[i, iv + 2], V[i, iv], V[i, iv + 1]
        M[0, 0], M[0, 1], M[0, 2] = 0.0, -w, 0.0
        M[1, 0], M[1, 1], M[1, 2] = w, 0.0, 0.0
        M[2, 0], M[2, 1], M[2, 2] = -ny, nx, 0.0


@njit(cache=True, nogil=True, fastmath={"contract"})
def partials_kernel(pos, rot, lin, ang, V, n, slot, s_body, rows, on, carrier, origin, e,
                    alpha, beta, lie, Jd, G):  # pragma: no cover - compiled
    """Fill Jd (max(n, 1), N, rows, nv) and G (n (n + 1) / 2, N, rows, nv); see the numpy twin.

    pos, rot, lin, ang: every slot 1..ns-1 (index slot - 1), sample-major; V (n, N, nv)
    the inputs v, a, ..; on: the columns that move `slot`; lie (nl, 3): its Lie-group
    joints (kind, first v index, nv).
    """
    N = s_body.shape[0]
    nv = e.shape[0]
    nn = max(n, 1)
    J = np.zeros((n + 1, 6, nv))  # J^(s); columns off the support stay zero
    K = np.zeros((nn, 6, nv))
    p = np.zeros((n + 1, 3))
    uL = np.zeros((n + 1, 3))
    dL = np.zeros((n + 1, 3))
    rel = np.zeros((n + 1, 3))
    Wb = np.zeros((nn, 3))
    Wz = np.zeros((nn, 3))
    nl = lie.shape[0]
    Ms = np.zeros((nn, 6, 6))
    P = np.zeros((max(nl, 1), n + 1, n + 1, 6, 6))  # P[joint, r, s] = P_r^(s)
    H = np.zeros((n + 1, n + 1, 6, 6))
    T = np.zeros((6, 6))
    for i in range(N):
        b = slot - 1
        # the point: p = r_b + u, u = A_b s (body-fixed)
        for c in range(3):
            x = 0.0
            for d in range(3):
                x += rot[i, b, c, d] * s_body[i, d] if b >= 0 else (s_body[i, d] if c == d else 0.0)
            uL[0, c] = x
        for k in range(n):
            for c in range(3):
                Wb[k, c] = ang[i, b, k, c] if b >= 0 else 0.0
        for k in range(n):
            uL[k + 1, 0], uL[k + 1, 1], uL[k + 1, 2] = _leibniz(Wb, uL, k, k + 1)
        for s in range(n + 1):
            for c in range(3):
                base = 0.0
                if b >= 0:
                    base = pos[i, b, c] if s == 0 else lin[i, b, s - 1, c]
                p[s, c] = base + uL[s, c]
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
                dL[0, c] = x
            for k in range(n):
                if f >= 0:
                    dL[k + 1, 0], dL[k + 1, 1], dL[k + 1, 2] = _leibniz(ang[i, f], dL, k, k + 1)
                else:
                    dL[k + 1, 0], dL[k + 1, 1], dL[k + 1, 2] = _leibniz(Wz, dL, k, k + 1)
            for s in range(n + 1):
                for c in range(3):
                    oc = 0.0
                    if o >= 0:
                        oc = pos[i, o, c] if s == 0 else lin[i, o, s - 1, c]
                    rel[s, c] = p[s, c] - oc
            al, be = alpha[col], beta[col]
            for s in range(n + 1):
                t0, t1, t2 = _leibniz(dL, rel, s, s + 1)
                J[s, 0, col] = al * dL[s, 0] + be * t0
                J[s, 1, col] = al * dL[s, 1] + be * t1
                J[s, 2, col] = al * dL[s, 2] + be * t2
                if rows == 6:
                    J[s, 3, col] = be * dL[s, 0]
                    J[s, 4, col] = be * dL[s, 1]
                    J[s, 5, col] = be * dL[s, 2]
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
        # Lie-group joints: P_r^(s), and K += sum_t C(u, t) J^(t) P_1^(u-t)^T
        for jl in range(nl):
            kind, iv, m = lie[jl, 0], lie[jl, 1], lie[jl, 2]
            for s in range(n):
                _lie_matrix(kind, V[s], i, iv, Ms[s])
                for r in range(m):
                    for c in range(m):
                        P[jl, 1, s, r, c] = Ms[s, r, c]
            for r in range(1, n):
                for s in range(n - r):
                    for a_ in range(m):
                        for c in range(m):
                            x = -P[jl, r, s + 1, a_, c]
                            for t in range(s + 1):
                                g = _BINOM[s, t]
                                for d in range(m):
                                    x += g * P[jl, r, t, a_, d] * Ms[s - t, d, c]
                            P[jl, r + 1, s, a_, c] = x
            for u in range(n):
                for r in range(rows):
                    for c in range(m):
                        x = 0.0
                        for t in range(u + 1):
                            g = _BINOM[u, t]
                            for d in range(m):
                                x += g * J[t, r, iv + d] * P[jl, 1, u - t, c, d]
                        T[r, c] = x
                    for c in range(m):
                        K[u, r, iv + c] += T[r, c]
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
            iv, mj = lie[jl, 1], lie[jl, 2]
            for r in range(1, n):
                for t in range(n - r):
                    for a_ in range(rows):
                        for c in range(mj):
                            x = 0.0
                            for u in range(t + 1):
                                g = _BINOM[t, u]
                                for d in range(mj):
                                    x += g * K[u, a_, iv + d] * P[jl, r, t - u, c, d]
                            H[r, t, a_, c] = x
            for k in range(1, n + 1):
                for m in range(k):
                    idx = k * (k - 1) // 2 + m
                    for r in range(1, k - m):
                        g = _BINOM[k - 1, m + r]
                        t = k - 1 - m - r
                        for a_ in range(rows):
                            for c in range(mj):
                                G[idx, i, a_, iv + c] += g * H[r, t, a_, c]


def partials(cols, fwd, V, slot, s_body, n, rows):
    """Same outputs as :func:`mbkin.robot.sensitivity.partials`, compiled."""
    pos, rot, lin, ang = (np.ascontiguousarray(x) for x in fwd)
    N, nv = s_body.shape[0], cols.nv
    on_mask = cols.support(slot)
    on = np.flatnonzero(on_mask).astype(np.int64)
    lie = np.ascontiguousarray(cols.lie[on_mask[cols.lie[:, 1]]] if len(cols.lie)
                               else cols.lie, dtype=np.int64)
    Vs = np.ascontiguousarray(np.stack(V)) if n else np.zeros((1, N, nv))
    Jd = np.empty((max(n, 1), N, rows, nv))
    G = np.empty((n * (n + 1) // 2, N, rows, nv))
    partials_kernel(pos, rot, lin, ang, Vs, int(n), int(slot), np.ascontiguousarray(s_body, dtype=float),
                    int(rows), on, cols.carrier, cols.origin, cols.e, cols.alpha, cols.beta, lie,
                    Jd, G)
    return Jd, G
