r"""The constraint functions of the compiled closed-loop analysis (private; needs numba).

Instance by instance, the twins of :mod:`mbkin.constraints.primitives` (residual, the
Jacobian in π' written into a dense array, the right-hand sides of order 1 .. 4) and of
:meth:`mbkin.Mechanism.integrate`, on one body state per configuration:

- :func:`residual` computes the state at q (rotations, positions, the table's level 0)
  and Φ(q, t); :func:`jacobian` reads that state (no second evaluation);
- the derivative levels reuse it: :func:`rhs` adds level k of the table without the
  unknowns of level k (the term of the world angular level k-1 that depends on
  :math:`\omega'^{(k-1)}`, and :math:`r^{(k)}`), and once :math:`x^{(k)}` is solved,
  :func:`complete` adds those terms, so that each level is evaluated once per step
  (the numpy reference recomputes the rotations and all lower levels at every order).

The mechanism arrives packed by :class:`mbkin._solver.CompiledRun`:

- ``P = (kind, row, bi, bj, slot, scal, tf)``: per primitive instance its kind (0 point,
  1 dot-1, 2 dot-2, 3 distance, 4 angle), first row, bodies (nb: the ground), table
  slots of its fields (in the order of the primitive's ``fields``), scalar (dot-2
  offset, squared distance) and time function (-1: none);
- ``T = (body, vec, p0)``: the vector table (slots >= p0 are points);
- ``TF = (coef, sine)``: the time functions, polynomial coefficients and sine terms;
- ``st = (A, p, n2, S, W, L, U)``: the body state (rotations (3, 3, nb + 1), Euler
  parameters, their squared norms, position levels S (5, 3, nb + 1), world angular levels
  W (4, 3, nb + 1); column nb the ground, zero but A = I) and the table levels
  (5, 3, M), L with and U without the points' r.

As for :mod:`.common`: numba's cache of :func:`mbkin._kernels.closed.run` is keyed on
``closed.py`` only; after editing this module, delete the ``__pycache__`` of
``mbkin/_kernels`` so that it recompiles.
"""

from __future__ import annotations

import math
from typing import Any

from numba import njit

from .common import BINOM, ep_rotation

__all__ = ["residual", "jacobian", "rhs", "complete", "integrate"]

POINT, DOT1, DOT2, DISTANCE, ANGLE = 0, 1, 2, 3, 4

_JIT: dict[str, Any] = dict(cache=True, nogil=True, error_model="numpy")


@njit(inline="always")
def _poly(TF, j, t, k):  # pragma: no cover - compiled
    # k-th derivative at t of time function j: the polynomial coef[j] (coefficients of
    # t^0, t^1, ...) plus offset + amplitude sin(omega t + phase), sine[j] = (a, omega, phase, offset)
    coef, sine = TF
    out = 0.0
    if j < 0:
        return out
    tp = 1.0                    # t^(d - k), by products (no pow call)
    for d in range(k, coef.shape[1]):
        fac = 1.0
        for i in range(k):
            fac *= d - i
        out += coef[j, d] * fac * tp
        tp *= t
    a = sine[j, 0]
    if a != 0.0 or sine[j, 3] != 0.0:
        w = sine[j, 1]
        wk = 1.0
        for _ in range(k):
            wk *= w
        out += a * wk * math.sin(w * t + sine[j, 2] + 0.5 * k * math.pi)
        if k == 0:
            out += sine[j, 3]
    return out


@njit(**_JIT)
def _residual(q, t, nb, P, T, TF, st, out):  # pragma: no cover - compiled
    # the body state at q (rotations A, normalised; positions S[0]) and table level 0 (U[0]
    # the vectors A v, L[0] the same with + r for points), then Phi(q, t) into `out`
    tbody, tvec, p0 = T
    A, p, n2, S, W, L, U = st
    for b in range(nb):
        e0, e1, e2, e3 = q[7 * b + 3], q[7 * b + 4], q[7 * b + 5], q[7 * b + 6]
        p[0, b], p[1, b], p[2, b], p[3, b] = e0, e1, e2, e3
        s = e0 * e0 + e1 * e1 + e2 * e2 + e3 * e3
        n2[b] = s
        f = 1.0 / math.sqrt(s)
        R = ep_rotation(e0 * f, e1 * f, e2 * f, e3 * f)
        for r in range(3):
            for c in range(3):
                A[r, c, b] = R[3 * r + c]
            S[0, r, b] = q[7 * b + r]
    for m in range(tbody.shape[0]):
        b = tbody[m]
        v0, v1, v2 = tvec[0, m], tvec[1, m], tvec[2, m]
        for c in range(3):
            u = A[c, 0, b] * v0 + A[c, 1, b] * v1 + A[c, 2, b] * v2
            U[0, c, m] = u
            L[0, c, m] = u + S[0, c, b] if m >= p0 else u
    _residual_levels(t, P, TF, L, out)


@njit(inline="always")
def _residual_levels(t, P, TF, L, out):  # pragma: no cover - compiled
    kind, row, bi, bj, slot, scal, tf = P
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
def _jacobian(nb, P, T, st, J):  # pragma: no cover - compiled
    # Phi_pi into J (m, 6 nb) at the state of the last _residual; entries outside the
    # pattern are never written
    kind, row, bi, bj, slot, scal, tf = P
    tbody, tvec, p0 = T
    A, p, n2, S, W, L, U = st
    V = U[0]            # A v: points without r, the offsets A s'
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
def _rhs(k, x, t, nb, P, T, TF, st, z, out):  # pragma: no cover - compiled
    # rhs_k into `out`, the levels below k complete (_residual, then _complete for 1 .. k-1):
    # first level k of the table without the unknowns x^(k) (r^(k), omega'^(k-1)), that is
    # the world angular level k-1 by its known part only (A (w' x w'_dot) at k = 3,
    # A (2 w' x w'_ddot + w' x (w' x w'_dot)) at k = 4, zero below) and no r^(k) on points
    kind, row, bi, bj, slot, scal, tf = P
    tbody, tvec, p0 = T
    A, p, n2, S, W, L, U = st
    j = k - 1
    if k == 1:
        # level 1 without the velocities is zero (W[0] has no known part): every row's
        # rhs is zero but the time functions' first derivatives (what the loop below gives)
        for c in range(3):
            for b in range(nb):
                W[0, c, b] = 0.0
            for m in range(tbody.shape[0]):
                U[1, c, m] = 0.0
                L[1, c, m] = 0.0
        for i in range(out.shape[0]):
            out[i] = 0.0
        for n in range(kind.shape[0]):
            if tf[n] >= 0:
                out[row[n]] = _poly(TF, tf[n], t, 1)
        return
    for b in range(nb):
        g0 = g1 = g2 = 0.0
        if j >= 2:
            w0, w1, w2 = x[b, 0, 3], x[b, 0, 4], x[b, 0, 5]
            a0, a1, a2 = x[b, 1, 3], x[b, 1, 4], x[b, 1, 5]
            c0, c1, c2 = w1 * a2 - w2 * a1, w2 * a0 - w0 * a2, w0 * a1 - w1 * a0   # w' x w'_dot
            if j == 2:
                g0, g1, g2 = c0, c1, c2
            else:
                d0, d1, d2 = x[b, 2, 3], x[b, 2, 4], x[b, 2, 5]
                g0 = 2.0 * (w1 * d2 - w2 * d1) + (w1 * c2 - w2 * c1)
                g1 = 2.0 * (w2 * d0 - w0 * d2) + (w2 * c0 - w0 * c2)
                g2 = 2.0 * (w0 * d1 - w1 * d0) + (w0 * c1 - w1 * c0)
        for c in range(3):
            W[j, c, b] = A[c, 0, b] * g0 + A[c, 1, b] * g1 + A[c, 2, b] * g2
    for m in range(tbody.shape[0]):
        b = tbody[m]
        u0 = u1 = u2 = 0.0
        for i in range(k):      # sum_i C(k-1, i) w^(i) x u^(k-1-i)
            f = BINOM[j, i]
            w0, w1, w2 = W[i, 0, b], W[i, 1, b], W[i, 2, b]
            v0, v1, v2 = U[j - i, 0, m], U[j - i, 1, m], U[j - i, 2, m]
            u0 += f * (w1 * v2 - w2 * v1)
            u1 += f * (w2 * v0 - w0 * v2)
            u2 += f * (w0 * v1 - w1 * v0)
        U[k, 0, m], U[k, 1, m], U[k, 2, m] = u0, u1, u2
        L[k, 0, m], L[k, 1, m], L[k, 2, m] = u0, u1, u2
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
                g = z[2] / z[0] - y1 * y1
            elif k == 3:
                y2 = z[2] / z[0]
                g = z[3] / z[0] - 3 * y1 * y2 + 2 * (y1 * y1) * y1
            else:
                y2, y3 = z[2] / z[0], z[3] / z[0]
                y11 = y1 * y1   # products, not complex powers (numba's go through exp and log)
                g = (z[4] / z[0] - 4 * y1 * y3 - 3 * (y2 * y2) + 12 * y11 * y2 - 6 * (y11 * y11))
            out[r] = -g.imag + _poly(TF, tf[n], t, k)


@njit(**_JIT)
def _complete(k, dx, nb, T, st, x, last):  # pragma: no cover - compiled
    # level k solved, dx = x^(k) (6 nb,): into x[:, k-1]; unless `last` (no level above
    # it is solved), S[k] = r^(k), the world angular level k-1 completed by its unknown
    # part w_u = A omega'^(k-1), and table level k by the term w_u x u (points: + r^(k))
    tbody, tvec, p0 = T
    A, p, n2, S, W, L, U = st
    j = k - 1
    for b in range(nb):
        for c in range(6):
            x[b, j, c] = dx[6 * b + c]
    if last:
        return
    for b in range(nb):
        o0, o1, o2 = dx[6 * b + 3], dx[6 * b + 4], dx[6 * b + 5]
        for c in range(3):
            S[k, c, b] = dx[6 * b + c]
            W[j, c, b] += A[c, 0, b] * o0 + A[c, 1, b] * o1 + A[c, 2, b] * o2
    for m in range(tbody.shape[0]):
        b = tbody[m]
        if b == nb:
            continue
        o0, o1, o2 = dx[6 * b + 3], dx[6 * b + 4], dx[6 * b + 5]
        w0 = A[0, 0, b] * o0 + A[0, 1, b] * o1 + A[0, 2, b] * o2
        w1 = A[1, 0, b] * o0 + A[1, 1, b] * o1 + A[1, 2, b] * o2
        w2 = A[2, 0, b] * o0 + A[2, 1, b] * o1 + A[2, 2, b] * o2
        v0, v1, v2 = U[0, 0, m], U[0, 1, m], U[0, 2, m]
        u0 = U[k, 0, m] + (w1 * v2 - w2 * v1)
        u1 = U[k, 1, m] + (w2 * v0 - w0 * v2)
        u2 = U[k, 2, m] + (w0 * v1 - w1 * v0)
        U[k, 0, m], U[k, 1, m], U[k, 2, m] = u0, u1, u2
        if m >= p0:
            u0, u1, u2 = u0 + S[k, 0, b], u1 + S[k, 1, b], u2 + S[k, 2, b]
        L[k, 0, m], L[k, 1, m], L[k, 2, m] = u0, u1, u2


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


residual, jacobian, rhs, complete, integrate = _residual, _jacobian, _rhs, _complete, _integrate
