r"""Compiled closed-loop analysis on a dense Jacobian (private; needs numba).

The twin of the dense path of :func:`mbkin.analysis.analyze` (the Python loop over time
steps in :mod:`mbkin.analysis` with :class:`mbkin._dense.DenseFactor`, itself on the
numpy/compiled constraint code of :mod:`mbkin.constraints`): one call runs many time
steps, each

- the Taylor predictor and :meth:`mbkin.Mechanism.integrate`;
- Newton: chord steps on the previous step's factors while they converge fast, full
  steps otherwise, then up to ``polish`` steps past the tolerance;
- the mirror-branch test of :class:`mbkin.constraints.branches.BranchChecks`;
- the Jacobian at the solution, equilibrated (rows to unit max-norm, one column scale
  per body and unit) and LU-factorised with partial pivoting (the normal matrix
  :math:`J_s^T J_s` for a redundant system), its reciprocal 1-norm condition number
  estimated from the factors (Hager's method with Higham's extra vector, as LAPACK's
  ``dgecon``), and the singularity tests of :mod:`mbkin.analysis`;
- the derivative levels 1 .. order solved with those factors (redundant systems: every
  row's residual checked).

The constraint functions mirror :mod:`mbkin.constraints.primitives` instance by
instance, on the body state and vector table kernels of :mod:`.constraints`. Any step
that does not pass (Newton fails, a zero pivot, a singular or inconsistent system, a
mirror branch) stops the run with its index: the caller repeats that step on the
reference path, which raises the error with its full message (or carries on).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .common import BINOM
from .constraints import _bodies, _evaluate

__all__ = ["run"]

POINT, DOT1, DOT2, DISTANCE, ANGLE = 0, 1, 2, 3, 4

_JIT = dict(cache=True, nogil=True, error_model="numpy")


@njit(inline="always")
def _poly(TF, j, t, k):  # pragma: no cover - compiled
    # k-th derivative at t of time function j: the polynomial coef[j] (coefficients of
    # t^0, t^1, ...) plus offset + amplitude sin(omega t + phase), sine[j] = (a, omega, phase, offset)
    coef, sine = TF
    out = 0.0
    if j < 0:
        return out
    for d in range(k, coef.shape[1]):
        fac = 1.0
        for i in range(k):
            fac *= d - i
        out += coef[j, d] * fac * t ** (d - k)
    a = sine[j, 0]
    if a != 0.0 or sine[j, 3] != 0.0:
        w = sine[j, 1]
        out += a * w ** k * math.sin(w * t + sine[j, 2] + 0.5 * k * math.pi)
        if k == 0:
            out += sine[j, 3]
    return out


@njit(**_JIT)
def _state(q, x, order, nb, A, p, n2, S, W):  # pragma: no cover - compiled
    # body state for order (0: residual/Jacobian); W levels >= nw zeroed (nw as BodyState)
    nw = max(order - 1, 0) if order <= 2 else order
    for k in range(nw, W.shape[0]):
        for c in range(3):
            for b in range(nb):
                W[k, c, b] = 0.0
    _bodies(q.reshape((nb, 7)), x, order, nw, A, p, n2, S, W)


@njit(**_JIT)
def _residual(q, t, nb, P, T, TF, st, out):  # pragma: no cover - compiled
    kind, row, bi, bj, slot, scal, tf = P
    tbody, tvec, p0 = T
    A, p, n2, S, W, L, x = st
    _state(q, x, 0, nb, A, p, n2, S, W)
    _evaluate(A, W[:1], S, tbody, tvec, p0, 0, 1, L)
    for n in range(kind.shape[0]):
        r, s0, s1, s2 = row[n], slot[n, 0], slot[n, 1], slot[n, 2]
        kd = kind[n]
        if kd == POINT:
            for c in range(3):
                out[r + c] = L[0, c, s0] - L[0, c, s1]
        elif kd == DOT1:
            out[r] = L[0, 0, s0] * L[0, 0, s1] + L[0, 1, s0] * L[0, 1, s1] + L[0, 2, s0] * L[0, 2, s1]
        elif kd == DOT2:
            v = 0.0
            for c in range(3):
                v += L[0, c, s0] * (L[0, c, s2] - L[0, c, s1])
            out[r] = v - scal[n] - _poly(TF, tf[n], t, 0)
        elif kd == DISTANCE:
            v = 0.0
            for c in range(3):
                d = L[0, c, s1] - L[0, c, s0]
                v += d * d
            out[r] = v - scal[n]
        else:
            cc = L[0, 0, s0] * L[0, 0, s2] + L[0, 1, s0] * L[0, 1, s2] + L[0, 2, s0] * L[0, 2, s2]
            ss = L[0, 0, s1] * L[0, 0, s2] + L[0, 1, s1] * L[0, 1, s2] + L[0, 2, s1] * L[0, 2, s2]
            th = _poly(TF, tf[n], t, 0)
            ct, st_ = math.cos(th), math.sin(th)
            out[r] = math.atan2(ss * ct - cc * st_, cc * ct + ss * st_)


@njit(inline="always")
def _put_cross(J, r, b, nb, A, x0, x1, x2, y0, y1, y2):  # pragma: no cover - compiled
    # J[r, 6 b + 3 ..] = A_b^T (x x y)
    if b == nb:
        return
    c0, c1, c2 = x1 * y2 - x2 * y1, x2 * y0 - x0 * y2, x0 * y1 - x1 * y0
    col = 6 * b + 3
    for e in range(3):
        J[r, col + e] = A[0, e, b] * c0 + A[1, e, b] * c1 + A[2, e, b] * c2


@njit(inline="always")
def _put_trans(J, r, b, nb, f, v0, v1, v2):  # pragma: no cover - compiled
    if b == nb:
        return
    J[r, 6 * b] = f * v0
    J[r, 6 * b + 1] = f * v1
    J[r, 6 * b + 2] = f * v2


@njit(**_JIT)
def _jacobian(q, nb, P, T, st, J):  # pragma: no cover - compiled
    # Phi_pi at q into J (m, 6 nb); the entries outside the pattern are never written
    kind, row, bi, bj, slot, scal, tf = P
    tbody, tvec, p0 = T
    A, p, n2, S, W, L, x = st
    _state(q, x, 0, nb, A, p, n2, S, W)
    _evaluate(A, W[:1], S, tbody, tvec, p0, 0, 0, L)   # points without r: the offsets A s'
    V = L[0]
    r0 = S[0]
    for n in range(kind.shape[0]):
        r, s0, s1, s2 = row[n], slot[n, 0], slot[n, 1], slot[n, 2]
        i, j = bi[n], bj[n]
        kd = kind[n]
        if kd == POINT:
            for e in range(3):
                for side in range(2):
                    b = i if side == 0 else j
                    if b == nb:
                        continue
                    sg = 1.0 if side == 0 else -1.0
                    sl = s0 if side == 0 else s1
                    l0, l1, l2 = sg * tvec[0, sl], sg * tvec[1, sl], sg * tvec[2, sl]
                    a0, a1, a2 = A[e, 0, b], A[e, 1, b], A[e, 2, b]
                    col = 6 * b
                    for c in range(3):
                        J[r + e, col + c] = sg if c == e else 0.0
                    J[r + e, col + 3] = l1 * a2 - l2 * a1
                    J[r + e, col + 4] = l2 * a0 - l0 * a2
                    J[r + e, col + 5] = l0 * a1 - l1 * a0
        elif kd == DOT1:
            _put_cross(J, r, i, nb, A, V[0, s0], V[1, s0], V[2, s0], V[0, s1], V[1, s1], V[2, s1])
            _put_cross(J, r, j, nb, A, V[0, s1], V[1, s1], V[2, s1], V[0, s0], V[1, s0], V[2, s0])
        elif kd == DOT2:
            a0, a1, a2 = V[0, s0], V[1, s0], V[2, s0]
            o0, o1, o2 = V[0, s2], V[1, s2], V[2, s2]               # A_j s'_j
            y0 = o0 + r0[0, j] - r0[0, i]
            y1 = o1 + r0[1, j] - r0[1, i]
            y2 = o2 + r0[2, j] - r0[2, i]
            _put_trans(J, r, i, nb, -1.0, a0, a1, a2)
            _put_trans(J, r, j, nb, 1.0, a0, a1, a2)
            _put_cross(J, r, i, nb, A, a0, a1, a2, y0, y1, y2)
            _put_cross(J, r, j, nb, A, o0, o1, o2, a0, a1, a2)
        elif kd == DISTANCE:
            d0 = 2.0 * ((V[0, s1] + r0[0, j]) - (V[0, s0] + r0[0, i]))
            d1 = 2.0 * ((V[1, s1] + r0[1, j]) - (V[1, s0] + r0[1, i]))
            d2 = 2.0 * ((V[2, s1] + r0[2, j]) - (V[2, s0] + r0[2, i]))
            _put_trans(J, r, i, nb, -1.0, d0, d1, d2)
            _put_trans(J, r, j, nb, 1.0, d0, d1, d2)
            _put_cross(J, r, i, nb, A, V[0, s0], V[1, s0], V[2, s0], -d0, -d1, -d2)
            _put_cross(J, r, j, nb, A, V[0, s1], V[1, s1], V[2, s1], d0, d1, d2)
        else:
            f0, f1, f2 = V[0, s0], V[1, s0], V[2, s0]
            g0, g1, g2 = V[0, s1], V[1, s1], V[2, s1]
            h0, h1, h2 = V[0, s2], V[1, s2], V[2, s2]               # f_j
            cc = f0 * h0 + f1 * h1 + f2 * h2
            ss = g0 * h0 + g1 * h1 + g2 * h2
            z2 = cc * cc + ss * ss
            k0, k1, k2 = (cc * g0 - ss * f0) / z2, (cc * g1 - ss * f1) / z2, (cc * g2 - ss * f2) / z2
            _put_cross(J, r, i, nb, A, k0, k1, k2, h0, h1, h2)
            _put_cross(J, r, j, nb, A, h0, h1, h2, k0, k1, k2)


@njit(inline="always")
def _dot_k(L, sa, sb, k):  # pragma: no cover - compiled
    # k-th derivative of a . b (Leibniz) from the levels L[:, :, slot]
    out = 0.0
    for m in range(k + 1):
        out += BINOM[k, m] * (L[m, 0, sa] * L[k - m, 0, sb] + L[m, 1, sa] * L[k - m, 1, sb]
                              + L[m, 2, sa] * L[k - m, 2, sb])
    return out


@njit(**_JIT)
def _rhs(q, x, k, t, nb, P, T, TF, st, out):  # pragma: no cover - compiled
    kind, row, bi, bj, slot, scal, tf = P
    tbody, tvec, p0 = T
    A, p, n2, S, W, L, _ = st
    _state(q, x, k, nb, A, p, n2, S, W)
    nw = max(k - 1, 0) if k <= 2 else k
    _evaluate(A, W[:nw], S, tbody, tvec, p0, k, k, L)
    z = np.empty(5, dtype=np.complex128)
    for n in range(kind.shape[0]):
        r, s0, s1, s2 = row[n], slot[n, 0], slot[n, 1], slot[n, 2]
        kd = kind[n]
        if kd == POINT:
            for c in range(3):
                out[r + c] = L[k, c, s1] - L[k, c, s0]
        elif kd == DOT1:
            out[r] = -_dot_k(L, s0, s1, k)
        elif kd == DOT2:
            v = 0.0
            for m in range(k + 1):
                for c in range(3):
                    v += BINOM[k, m] * L[m, c, s0] * (L[k - m, c, s2] - L[k - m, c, s1])
            out[r] = -v + _poly(TF, tf[n], t, k)
        elif kd == DISTANCE:
            v = 0.0
            for m in range(k + 1):
                for c in range(3):
                    v += BINOM[k, m] * (L[m, c, s1] - L[m, c, s0]) * (L[k - m, c, s1] - L[k - m, c, s0])
            out[r] = -v
        else:
            for mm in range(k + 1):
                zr = 0.0
                zi = 0.0
                for m in range(mm + 1):
                    f = BINOM[mm, m]
                    for c in range(3):
                        zr += f * L[m, c, s0] * L[mm - m, c, s2]
                        zi += f * L[m, c, s1] * L[mm - m, c, s2]
                z[mm] = complex(zr, zi)
            y1 = z[1] / z[0]
            if k == 1:
                g = y1
            elif k == 2:
                g = z[2] / z[0] - y1 ** 2
            elif k == 3:
                y2 = z[2] / z[0]
                g = z[3] / z[0] - 3 * y1 * y2 + 2 * y1 ** 3
            else:
                y2, y3 = z[2] / z[0], z[3] / z[0]
                g = (z[4] / z[0] - 4 * y1 * y3 - 3 * y2 ** 2 + 12 * y1 ** 2 * y2 - 6 * y1 ** 4)
            out[r] = -g.imag + _poly(TF, tf[n], t, k)


@njit(**_JIT)
def _integrate(q, dx, nb, out):  # pragma: no cover - compiled
    # Mechanism.integrate: r += dr, p <- p/|p| (x) exp(dpi'/2)
    for b in range(nb):
        t0, t1, t2 = dx[6 * b + 3], dx[6 * b + 4], dx[6 * b + 5]
        a = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
        half = 0.5 * a
        sinc = math.sin(half) / a if a > 1e-8 else 0.5 - a * a / 48.0
        d0 = math.cos(half)
        d1, d2, d3 = sinc * t0, sinc * t1, sinc * t2
        e0, e1, e2, e3 = q[7 * b + 3], q[7 * b + 4], q[7 * b + 5], q[7 * b + 6]
        f = 1.0 / math.sqrt(e0 * e0 + e1 * e1 + e2 * e2 + e3 * e3)
        e0, e1, e2, e3 = e0 * f, e1 * f, e2 * f, e3 * f
        for c in range(3):
            out[7 * b + c] = q[7 * b + c] + dx[6 * b + c]
        out[7 * b + 3] = e0 * d0 - (e1 * d1 + e2 * d2 + e3 * d3)
        out[7 * b + 4] = e0 * d1 + d0 * e1 + (e2 * d3 - e3 * d2)
        out[7 * b + 5] = e0 * d2 + d0 * e2 + (e3 * d1 - e1 * d3)
        out[7 * b + 6] = e0 * d3 + d0 * e3 + (e1 * d2 - e2 * d1)


# --- dense LU with partial pivoting, solves, condition estimate ----------------------------

@njit(**_JIT)
def _lu(M, piv):  # pragma: no cover - compiled
    # in place PA = LU; False on a zero (or non-finite) pivot
    n = M.shape[0]
    for k in range(n):
        p = k
        big = abs(M[k, k])
        for i in range(k + 1, n):
            v = abs(M[i, k])
            if v > big:
                big, p = v, i
        if not (big > 0.0) or not math.isfinite(big):
            return False
        piv[k] = p
        if p != k:
            for j in range(n):
                M[k, j], M[p, j] = M[p, j], M[k, j]
        inv = 1.0 / M[k, k]
        for i in range(k + 1, n):
            M[i, k] *= inv
            f = M[i, k]
            if f != 0.0:
                for j in range(k + 1, n):
                    M[i, j] -= f * M[k, j]
    return True


@njit(**_JIT)
def _lu_solve(M, piv, b):  # pragma: no cover - compiled
    # b <- M^-1 b in place
    n = M.shape[0]
    for k in range(n):
        p = piv[k]
        if p != k:
            b[k], b[p] = b[p], b[k]
    for i in range(n):
        s = b[i]
        for j in range(i):
            s -= M[i, j] * b[j]
        b[i] = s
    for i in range(n - 1, -1, -1):
        s = b[i]
        for j in range(i + 1, n):
            s -= M[i, j] * b[j]
        b[i] = s / M[i, i]


@njit(**_JIT)
def _lu_solve_t(M, piv, b):  # pragma: no cover - compiled
    # b <- M^-T b in place (M^T = U^T L^T P)
    n = M.shape[0]
    for i in range(n):
        s = b[i]
        for j in range(i):
            s -= M[j, i] * b[j]
        b[i] = s / M[i, i]
    for i in range(n - 1, -1, -1):
        s = b[i]
        for j in range(i + 1, n):
            s -= M[j, i] * b[j]
        b[i] = s
    for k in range(n - 1, -1, -1):
        p = piv[k]
        if p != k:
            b[k], b[p] = b[p], b[k]


@njit(**_JIT)
def _inv_norm1(M, piv, w1, w2):  # pragma: no cover - compiled
    # Hager's estimate of ||M^-1||_1 from the factors (with Higham's alternating vector)
    n = M.shape[0]
    for i in range(n):
        w1[i] = 1.0 / n
    est = 0.0
    jlast = -1
    for it in range(5):
        _lu_solve(M, piv, w1)
        e = 0.0
        for i in range(n):
            e += abs(w1[i])
        if it > 0 and e <= est:
            break
        est = e
        for i in range(n):
            w2[i] = 1.0 if w1[i] >= 0.0 else -1.0
        _lu_solve_t(M, piv, w2)
        j = 0
        for i in range(n):
            if abs(w2[i]) > abs(w2[j]):
                j = i
        if it > 0 and j == jlast:
            break
        jlast = j
        for i in range(n):
            w1[i] = 0.0
        w1[j] = 1.0
    for i in range(n):
        w1[i] = (1.0 if i % 2 == 0 else -1.0) * (1.0 + i / max(n - 1, 1))
    _lu_solve(M, piv, w1)
    e = 0.0
    for i in range(n):
        e += abs(w1[i])
    return max(est, 2.0 * e / (3.0 * n))


@njit(**_JIT)
def _factor(J, normal, F, s):  # pragma: no cover - compiled
    # equilibrate J into slot s of F = (JS, DR, DC, LU, PIV, ANORM); False when singular
    JS, DR, DC, LU, PIV, ANORM = F
    m, n = J.shape
    Js, dr, dc, M = JS[s], DR[s], DC[s], LU[s]
    for i in range(m):
        big = 0.0
        for j in range(n):
            big = max(big, abs(J[i, j]))
        dr[i] = 1.0 / big if big > 0.0 else 1.0
        for j in range(n):
            Js[i, j] = J[i, j] * dr[i]
    for j in range(n):
        dc[j] = 0.0
    for i in range(m):
        for j in range(n):
            dc[j] = max(dc[j], abs(Js[i, j]))
    for g in range(n // 3):
        big = max(dc[3 * g], dc[3 * g + 1], dc[3 * g + 2])
        f = 1.0 / big if big > 0.0 else 1.0
        dc[3 * g] = dc[3 * g + 1] = dc[3 * g + 2] = f
    for i in range(m):
        for j in range(n):
            Js[i, j] *= dc[j]
    if normal:
        # M = Js^T Js row by row, skipping the zeros of the sparse rows (upper half, mirrored)
        for a in range(n):
            for b in range(n):
                M[a, b] = 0.0
        for i in range(m):
            for a in range(n):
                v = Js[i, a]
                if v != 0.0:
                    for b in range(a, n):
                        M[a, b] += v * Js[i, b]
        for a in range(n):
            for b in range(a + 1, n):
                M[b, a] = M[a, b]
    else:
        for i in range(n):
            for j in range(n):
                M[i, j] = Js[i, j]
    norm = 0.0
    for j in range(n):
        v = 0.0
        for i in range(n):
            v += abs(M[i, j])
        norm = max(norm, v)
    ANORM[s] = norm
    return _lu(M, PIV[s])


@njit(**_JIT)
def _fsolve(F, s, normal, b, out, w):  # pragma: no cover - compiled
    # out (n,) = J^-1 b (least squares through the normal matrix when `normal`)
    JS, DR, DC, LU, PIV, _ = F
    Js, dr, dc = JS[s], DR[s], DC[s]
    m, n = Js.shape
    if normal:
        for i in range(m):
            w[i] = dr[i] * b[i]
        for j in range(n):
            v = 0.0
            for i in range(m):
                v += Js[i, j] * w[i]
            out[j] = v
    else:
        for i in range(n):
            out[i] = dr[i] * b[i]
    _lu_solve(LU[s], PIV[s], out)
    for j in range(n):
        out[j] *= dc[j]


@njit(**_JIT)
def _rcond(F, s, normal, w1, w2):  # pragma: no cover - compiled
    _, _, _, LU, PIV, ANORM = F
    n = LU.shape[1]
    if n == 0:
        return 1.0
    inv = _inv_norm1(LU[s], PIV[s], w1, w2)
    rc = 1.0 / (ANORM[s] * inv) if inv > 0.0 and ANORM[s] > 0.0 else 0.0
    return math.sqrt(rc) if normal else rc


@njit(inline="always")
def _maxabs(v):  # pragma: no cover - compiled
    out = 0.0
    for i in range(v.shape[0]):
        a = abs(v[i])
        if not (a <= out):
            out = a   # NaN propagates
    return out


@njit(**_JIT)
def _flipped(nb, Bc, U, v0, A):  # pragma: no cover - compiled
    # BranchChecks.flipped: any sign-ambiguous quantity on the other branch
    for n in range(v0.shape[0]):
        s0 = 1.0 if v0[n] > 0 else (-1.0 if v0[n] < 0 else 0.0)
        if s0 == 0.0:
            continue
        bi, bj = Bc[0, n], Bc[1, n]
        v = 0.0
        for c in range(3):
            wi = A[c, 0, bi] * U[0, 0, n] + A[c, 1, bi] * U[1, 0, n] + A[c, 2, bi] * U[2, 0, n]
            wj = A[c, 0, bj] * U[0, 1, n] + A[c, 1, bj] * U[1, 1, n] + A[c, 2, bj] * U[2, 1, n]
            v += wi * wj
        if s0 * v < 0.5 * min(1.0, abs(v0[n])):
            return True
    return False


@njit(**_JIT)
def _halving(H, nh):  # pragma: no cover - compiled
    # the last 3 full steps (rows of H, oldest first) each 0.3 .. 0.9 of the previous, aligned
    if nh < 3:
        return False
    for r in range(2):
        na = 0.0
        nb_ = 0.0
        ab = 0.0
        for c in range(H.shape[1]):
            na += H[r, c] * H[r, c]
            nb_ += H[r + 1, c] * H[r + 1, c]
            ab += H[r, c] * H[r + 1, c]
        na, nb_ = math.sqrt(na), math.sqrt(nb_)
        if not (na > 0.0 and nb_ > 0.0 and 0.3 * na <= nb_ <= 0.9 * na and ab >= 0.99 * na * nb_):
            return False
    return True


@njit(**_JIT)
def run(times, start, stop, order, tol, max_iter, polish, floor, lim, nb, P, T, TF, Bc, U, v0,
        st, F, chord, prev_rc, q, J, Q, X, RES, ITS, RC):  # pragma: no cover - compiled
    """Time steps start .. stop-1 from q (the solution at start - 1, levels X[start - 1]).

    ``polish`` steps past ``tol``, the second ones only above ``floor``;
    ``lim`` = (singular rcond, linear rcond, drop rcond, drop ratio); ``chord``: the slot
    of F holding the previous step's factors (-1: none). Returns (status, step, chord):
    status 0 when every step passed (chord: the slot of the last factors), 1 when `step`
    did not (Q, X, RES, ITS, RC filled before it).
    """
    m, n = J.shape
    normal = m != n
    x = st[6]
    phi = np.empty(m)
    b = np.empty(m)
    dx = np.empty(n)
    w = np.empty(m)
    w1 = np.empty(n)
    w2 = np.empty(n)
    q1 = np.empty(7 * nb)
    H = np.zeros((3, n))
    fact = np.array([1.0, 2.0, 6.0, 24.0, 120.0])   # (k + 1)!
    for step in range(start, stop):
        t = times[step]
        # predictor from the previous step's levels (x holds them)
        if step > 0 and order > 0:
            h = t - times[step - 1]
            for bb in range(nb):
                for c in range(6):
                    dx[6 * bb + c] = 0.0
                for k in range(order):
                    c_k = h ** (k + 1) / fact[k]
                    for c in range(6):
                        dx[6 * bb + c] += c_k * X[step - 1, bb, k, c]
                if order >= 2:
                    o0, o1, o2 = X[step - 1, bb, 0, 3], X[step - 1, bb, 0, 4], X[step - 1, bb, 0, 5]
                    a0, a1, a2 = X[step - 1, bb, 1, 3], X[step - 1, bb, 1, 4], X[step - 1, bb, 1, 5]
                    f = h ** 3 / 12.0
                    dx[6 * bb + 3] += f * (o1 * a2 - o2 * a1)
                    dx[6 * bb + 4] += f * (o2 * a0 - o0 * a2)
                    dx[6 * bb + 5] += f * (o0 * a1 - o1 * a0)
            if h != 0.0:
                _integrate(q, dx, nb, q1)
                q[:] = q1
        # Newton
        _residual(q, t, nb, P, T, TF, st, phi)
        norm = _maxabs(phi)
        it = 0
        nh = 0
        use_chord = chord >= 0
        last = chord
        work = 0 if chord != 0 else 1                 # a slot that is not the chord
        while norm > tol:
            if it >= max_iter or not math.isfinite(norm):
                return 1, step, chord
            if use_chord:
                for i in range(m):
                    b[i] = -phi[i]
                _fsolve(F, chord, normal, b, dx, w)
                nh = 0
            else:
                _jacobian(q, nb, P, T, st, J)
                if not _factor(J, normal, F, work):
                    return 1, step, chord
                for i in range(m):
                    b[i] = -phi[i]
                _fsolve(F, work, normal, b, dx, w)
                for i in range(n):
                    if not math.isfinite(dx[i]):
                        return 1, step, chord
                H[0] = H[1]
                H[1] = H[2]
                H[2] = dx
                nh = min(nh + 1, 3)
                last = work
            _integrate(q, dx, nb, q1)
            q[:] = q1
            _residual(q, t, nb, P, T, TF, st, phi)
            new = _maxabs(phi)
            if use_chord and not new <= 0.25 * norm:
                use_chord = False
            norm = new
            it += 1
        if m > 0 and math.isfinite(norm):
            g = last
            if g < 0:
                _jacobian(q, nb, P, T, st, J)
                g = work if _factor(J, normal, F, work) else -1
            if g >= 0:
                for _ in range(polish):
                    for i in range(m):
                        b[i] = -phi[i]
                    _fsolve(F, g, normal, b, dx, w)
                    _integrate(q, dx, nb, q1)
                    _residual(q1, t, nb, P, T, TF, st, b)
                    new = _maxabs(b)
                    if not new <= norm:
                        break
                    old = norm
                    q[:] = q1
                    phi[:] = b
                    norm = new
                    if not new <= 0.5 * old or new <= floor:
                        break
        _state(q, x, 0, nb, st[0], st[1], st[2], st[3], st[4])
        if _flipped(nb, Bc, U, v0, st[0]):
            return 1, step, chord
        linear = _halving(H, nh)
        # the checked factorisation at the solution, in a slot other than the chord's
        s = 0
        while s == chord:
            s += 1
        _jacobian(q, nb, P, T, st, J)
        if not _factor(J, normal, F, s):
            return 1, step, chord
        rc = _rcond(F, s, normal, w1, w2)
        if rc < lim[0] or (linear and rc < lim[1]):
            return 1, step, chord
        if step > 0 and prev_rc >= 0.0 and rc < lim[2] and rc < lim[3] * prev_rc:
            return 1, step, chord
        # derivative levels with the same factors
        for k in range(1, order + 1):
            _rhs(q, x, k, t, nb, P, T, TF, st, b)
            _fsolve(F, s, normal, b, dx, w)
            if normal:
                worst = 0.0
                bmax = 0.0
                xmax = 0.0
                for i in range(m):
                    v = -b[i]
                    for j in range(n):
                        v += J[i, j] * dx[j]
                    worst = max(worst, abs(v))
                    bmax = max(bmax, abs(b[i]))
                for j in range(n):
                    xmax = max(xmax, abs(dx[j]))
                if not worst <= 1e-8 * (1.0 + bmax + xmax):
                    return 1, step, chord
            for bb in range(nb):
                for c in range(6):
                    x[bb, k - 1, c] = dx[6 * bb + c]
        Q[step] = q
        for bb in range(nb):
            for k in range(order):
                for c in range(6):
                    X[step, bb, k, c] = x[bb, k, c]
        RES[step] = norm
        ITS[step] = it
        RC[step] = rc
        chord = s
        prev_rc = rc
    return 0, stop, chord
