r"""Compiled closed-loop analysis on a dense Jacobian (private; needs numba).

The twin of the dense path of :func:`mbkin.analysis.analyze` (the Python loop over time
steps in :mod:`mbkin.analysis` with :class:`mbkin._solver.DenseFactor`, itself on the
numpy/compiled constraint code of :mod:`mbkin.constraints`): one call runs many time
steps, each

- the predictor of :meth:`mbkin._solver.Evaluator.predict` (Taylor from the previous
  step's levels plus one order from their backward difference; order 0: Lagrange
  extrapolation of the last four positions) and :meth:`mbkin.Mechanism.integrate`;
- Newton: chord steps on the previous step's factors while they converge fast, full
  steps otherwise, then up to ``polish`` steps past the tolerance;
- the mirror-branch test of :class:`mbkin.constraints.branches.BranchChecks`;
- the Jacobian at the solution (from the body state its last residual left, no second
  evaluation), equilibrated (rows to unit max-norm, one column scale per body and unit)
  and LU-factorised with partial pivoting (the normal matrix :math:`J_s^T J_s`, formed
  over each row's non-zeros, for a redundant system), its reciprocal 1-norm condition
  number estimated from the factors (Hager's method with Higham's extra vector, as
  LAPACK's ``dgecon``, started from the previous step's maximising column: usually one
  iteration), and the singularity tests of :mod:`mbkin.analysis`;
- the derivative levels 1 .. order solved with those factors, each level of the body
  state and vector table evaluated once and carried to the next (redundant systems:
  every row's residual checked).

The constraint functions (:mod:`.closed_eval`) mirror :mod:`mbkin.constraints.primitives`
instance by instance. Any step that does not pass (Newton fails, a zero pivot, a singular
or inconsistent system, a mirror branch) stops the run with its index: the caller repeats
that step on the reference path, which raises the error with its full message (or
carries on).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

from .closed_eval import complete as _complete
from .closed_eval import integrate as _integrate
from .closed_eval import jacobian as _jacobian
from .closed_eval import residual as _residual
from .closed_eval import rhs as _rhs

__all__ = ["run"]

_JIT: dict[str, Any] = dict(cache=True, nogil=True, error_model="numpy")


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
def _inv_norm1(M, piv, w1, w2, hint):  # pragma: no cover - compiled
    # Hager's estimate of ||M^-1||_1 from the factors (with Higham's alternating vector),
    # started from the column e_j of hint[0] (the maximising column of the previous
    # call: one iteration when it still maximises) or, without one, from e / n; the
    # maximising column found goes back to hint[0]
    n = M.shape[0]
    jlast = hint[0]
    warm = 0 <= jlast < n
    for i in range(n):
        w1[i] = 0.0 if warm else 1.0 / n
    if warm:
        w1[jlast] = 1.0
    else:
        jlast = -1
    est = 0.0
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
        if (it > 0 or warm) and j == jlast:
            break
        jlast = j
        for i in range(n):
            w1[i] = 0.0
        w1[j] = 1.0
    hint[0] = jlast
    for i in range(n):
        w1[i] = (1.0 if i % 2 == 0 else -1.0) * (1.0 + i / max(n - 1, 1))
    _lu_solve(M, piv, w1)
    e = 0.0
    for i in range(n):
        e += abs(w1[i])
    return max(est, 2.0 * e / (3.0 * n))


@njit(**_JIT)
def _factor(J, normal, F, s):  # pragma: no cover - compiled
    # equilibrate J into slot s of F = (JS, DR, DC, LU, PIV, ANORM, NZ, CNT); False when
    # singular. Each row's non-zero columns (NZ, CNT: a row of a joint touches at most two
    # bodies) are found once and drive the column scales and the normal matrix.
    JS, DR, DC, LU, PIV, ANORM, NZS, CNTS = F
    m, n = J.shape
    Js, dr, dc, M, NZ, CNT = JS[s], DR[s], DC[s], LU[s], NZS[s], CNTS[s]
    for j in range(n):
        dc[j] = 0.0
    for i in range(m):
        big = 0.0
        c = 0
        for j in range(n):
            v = abs(J[i, j])
            if v != 0.0:
                NZ[i, c] = j
                c += 1
                if not v <= big:
                    big = v     # NaN propagates (the LU then refuses it)
        CNT[i] = c
        f = 1.0 / big if big > 0.0 else 1.0
        dr[i] = f
        for a in range(c):
            j = NZ[i, a]
            dc[j] = max(dc[j], abs(J[i, j]) * f)
    for g in range(n // 3):
        big = max(dc[3 * g], dc[3 * g + 1], dc[3 * g + 2])
        f = 1.0 / big if big > 0.0 else 1.0
        dc[3 * g] = dc[3 * g + 1] = dc[3 * g + 2] = f
    for i in range(m):
        f = dr[i]
        for j in range(n):
            Js[i, j] = J[i, j] * f * dc[j]
    if normal:
        # M = Js^T Js over each row's non-zeros (upper half, mirrored)
        for a in range(n):
            for b in range(n):
                M[a, b] = 0.0
        for i in range(m):
            c = CNT[i]
            for a in range(c):
                ja = NZ[i, a]
                v = Js[i, ja]
                for b in range(a, c):
                    jb = NZ[i, b]
                    M[ja, jb] += v * Js[i, jb]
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
    JS, DR, DC, LU, PIV, NZ, CNT = F[0], F[1], F[2], F[3], F[4], F[6], F[7]
    Js, dr, dc = JS[s], DR[s], DC[s]
    m, n = Js.shape
    if normal:
        for j in range(n):
            out[j] = 0.0
        for i in range(m):          # out = Js^T (dr b), over each row's non-zeros
            wi = dr[i] * b[i]
            if wi != 0.0:
                for a in range(CNT[s, i]):
                    j = NZ[s, i, a]
                    out[j] += Js[i, j] * wi
    else:
        for i in range(n):
            out[i] = dr[i] * b[i]
    _lu_solve(LU[s], PIV[s], out)
    for j in range(n):
        out[j] *= dc[j]


@njit(**_JIT)
def _consistent(F, s, J, b, dx):  # pragma: no cover - compiled
    # every row of J dx = b within 1e-8 (1 + max |b| + max |dx|) (redundant systems)
    NZ, CNT = F[6][s], F[7][s]
    m, n = J.shape
    worst = 0.0
    bmax = 0.0
    xmax = 0.0
    for i in range(m):
        v = -b[i]
        for a in range(CNT[i]):
            j = NZ[i, a]
            v += J[i, j] * dx[j]
        worst = max(worst, abs(v))
        bmax = max(bmax, abs(b[i]))
    for j in range(n):
        xmax = max(xmax, abs(dx[j]))
    return worst <= 1e-8 * (1.0 + bmax + xmax)


@njit(**_JIT)
def _rcond(F, s, normal, w1, w2, hint):  # pragma: no cover - compiled
    LU, PIV, ANORM = F[3], F[4], F[5]
    n = LU.shape[1]
    if n == 0:
        return 1.0
    inv = _inv_norm1(LU[s], PIV[s], w1, w2, hint)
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


@njit(inline="always")
def _predict(times, step, order, nb, Q, X, q, dx, q1):  # pragma: no cover - compiled
    # the starting guess at times[step] from the solved steps before it, into q
    t = times[step]
    h = t - times[step - 1]
    if h == 0.0:
        return
    if order == 0:
        # no derivative levels: Lagrange extrapolation through the last (up to) 4
        # solutions, the Euler parameters normalised (integrate normalises the others);
        # the last solution alone when this step is more than twice the previous one
        npts = min(step, 4)
        if step >= 2 and not h <= 2.0 * (times[step - 1] - times[step - 2]):
            npts = 1        # a step much longer than the last ones: the last position
        for i in range(q.shape[0]):
            q[i] = 0.0
        for a in range(npts):
            ta = times[step - 1 - a]
            w = 1.0
            for c in range(npts):
                if c != a:
                    tc = times[step - 1 - c]
                    w *= (t - tc) / (ta - tc)
            for i in range(q.shape[0]):
                q[i] += w * Q[step - 1 - a, i]
        for bb in range(nb):
            e = 0.0
            for c in range(3, 7):
                e += q[7 * bb + c] * q[7 * bb + c]
            if not e > 0.0:
                for c in range(7):
                    q[7 * bb + c] = Q[step - 1, 7 * bb + c]
                continue
            f = 1.0 / math.sqrt(e)
            for c in range(3, 7):
                q[7 * bb + c] *= f
        return
    # Taylor from the previous step's levels, one order more from the backward difference
    # of the top level over the last two steps (unless this step is more than twice the
    # previous one); the rotation vector with the second Magnus
    # term h^3/12 (w' x w'_dot) of A' = A L
    top = order - 1
    hp = times[step - 1] - times[step - 2] if step >= 2 else 0.0
    if not h <= 2.0 * hp:
        hp = 0.0            # (no extra order across a step much longer than the last)
    for bb in range(nb):
        for c in range(6):
            dx[6 * bb + c] = 0.0
        c_k = 1.0
        for k in range(order):
            c_k *= h / (k + 1)
            for c in range(6):
                dx[6 * bb + c] += c_k * X[step - 1, bb, k, c]
        if hp > 0.0:
            c_k *= h / (order + 1) / hp
            for c in range(6):
                dx[6 * bb + c] += c_k * (X[step - 1, bb, top, c] - X[step - 2, bb, top, c])
        if order >= 2:
            o0, o1, o2 = X[step - 1, bb, 0, 3], X[step - 1, bb, 0, 4], X[step - 1, bb, 0, 5]
            a0, a1, a2 = X[step - 1, bb, 1, 3], X[step - 1, bb, 1, 4], X[step - 1, bb, 1, 5]
            f = h * h * h / 12.0
            dx[6 * bb + 3] += f * (o1 * a2 - o2 * a1)
            dx[6 * bb + 4] += f * (o2 * a0 - o0 * a2)
            dx[6 * bb + 5] += f * (o0 * a1 - o1 * a0)
    _integrate(q, dx, nb, q1)
    q[:] = q1


@njit(**_JIT)
def run(times, start, stop, order, tol, max_iter, polish, floor, lim, nb, P, T, TF, Bc, U, v0,
        st, F, chord, prev_rc, q, J, x, hint, Q, X, RES, ITS, RC):  # pragma: no cover - compiled
    """Time steps start .. stop-1 from q (the solution at start - 1, levels X[start - 1]).

    ``polish`` steps past ``tol``, the second ones only above ``floor``;
    ``lim`` = (singular rcond, linear rcond, drop rcond, drop ratio); ``chord``: the slot
    of F holding the previous step's factors (-1: none); ``x`` (nb, 4, 6) work levels;
    ``hint`` (1,): the condition estimate's starting column. Returns (status, step,
    chord): status 0 when every step passed (chord: the slot of the last factors), 1
    when `step` did not (Q, X, RES, ITS, RC filled before it).
    """
    m, n = J.shape
    normal = m != n
    phi = np.empty(m)
    b = np.empty(m)
    dx = np.empty(n)
    w = np.empty(m)
    w1 = np.empty(n)
    w2 = np.empty(n)
    q1 = np.empty(7 * nb)
    z = np.empty(5, dtype=np.complex128)
    H = np.zeros((3, n))
    for step in range(start, stop):
        t = times[step]
        if step > 0:
            _predict(times, step, order, nb, Q, X, q, dx, q1)
        # Newton; `fresh`: the state in st is that of q (the last residual was at q)
        _residual(q, t, nb, P, T, TF, st, phi)
        fresh = True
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
                _jacobian(nb, P, T, st, J)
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
                _jacobian(nb, P, T, st, J)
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
                        fresh = False
                        break
                    old = norm
                    q[:] = q1
                    phi[:] = b
                    norm = new
                    if not new <= 0.5 * old or new <= floor:
                        break
        if not fresh:
            _residual(q, t, nb, P, T, TF, st, b)
        if _flipped(nb, Bc, U, v0, st[0]):
            return 1, step, chord
        linear = _halving(H, nh)
        # the checked factorisation at the solution, in a slot other than the chord's
        s = 0
        while s == chord:
            s += 1
        _jacobian(nb, P, T, st, J)
        if not _factor(J, normal, F, s):
            return 1, step, chord
        rc = _rcond(F, s, normal, w1, w2, hint)
        if rc < lim[0] or (linear and rc < lim[1]):
            return 1, step, chord
        if step > 0 and prev_rc >= 0.0 and rc < lim[2] and rc < lim[3] * prev_rc:
            return 1, step, chord
        # derivative levels with the same factors, each level of the state evaluated once
        for k in range(1, order + 1):
            _rhs(k, x, t, nb, P, T, TF, st, z, b)
            _fsolve(F, s, normal, b, dx, w)
            if normal and not _consistent(F, s, J, b, dx):
                return 1, step, chord
            _complete(k, dx, nb, T, st, x, k == order)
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
