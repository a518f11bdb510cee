r"""Compiled twins of the constraint primitives' hot paths (private; needs numba).

Each function mirrors numpy code that is the source of truth:

- :func:`evaluate` mirrors :meth:`mbkin.constraints.primitives.VectorTable.evaluate`
  (u = A_b v', the Leibniz levels of :func:`mbkin.kinematics._leibniz` through
  :func:`.common.leibniz_step` and, for points, :math:`+ r_b^{(l)}`), slot by slot
  with the levels of one slot in registers;
- :func:`bodies` mirrors :class:`mbkin.constraints.primitives.BodyState` (the
  rotation by :func:`.common.ep_rotation`, the twin of
  :func:`mbkin.rotation._ep_to_rotation`, and the world angular levels);
- :func:`fill` mirrors :func:`mbkin.constraints.primitives.rotational` followed by
  :func:`mbkin.constraints.primitives.p_form`.

``tests/test_mechanism.py`` compares each with the numpy code at every order, and
the closed-form tests run on both (the ``kernel`` fixture of ``tests/conftest.py``).
Importing this module raises ImportError when numba is missing; the choice is
made by :func:`mbkin._kernels.compiled` only.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .common import ep_rotation, leibniz_step


@njit(cache=True, nogil=True, error_model="numpy")
def _evaluate(A, W, S, body, vec, p0, n, npl, L):  # pragma: no cover - compiled
    # A (3, 3, nb+1), W (nw, 3, nb+1), S (ns, 3, nb+1), body (M,), vec (3, M);
    # L (n + 1, 3, M) out; points (slots >= p0) get + S[l] for l < npl
    nw = min(W.shape[0], n)
    M = body.shape[0]
    lev = np.empty((n + 1, 1, 3))
    Wt = np.transpose(W, (2, 0, 1))  # Wt[b, j, c] = W[j, c, b], a view
    for m in range(M):
        b = body[m]
        v0, v1, v2 = vec[0, m], vec[1, m], vec[2, m]
        for c in range(3):
            lev[0, 0, c] = A[c, 0, b] * v0 + A[c, 1, b] * v1 + A[c, 2, b] * v2
        for k in range(n):
            lev[k + 1, 0, 0], lev[k + 1, 0, 1], lev[k + 1, 0, 2] = leibniz_step(
                Wt, b, lev, 0, k, min(k + 1, nw))
        if m >= p0:
            for k in range(npl):
                for c in range(3):
                    lev[k, 0, c] += S[k, c, b]
        for k in range(n + 1):
            for c in range(3):
                L[k, c, m] = lev[k, 0, c]


def evaluate(A, W, S, body, vec, p0, n, npl):
    """Levels 0..n of the table's slots, (n + 1, 3, M), points with + S[:npl] (see the numpy code)."""
    L = np.empty((n + 1, 3, body.shape[0]))
    _evaluate(A, W, S, body, vec, p0, n, npl, L)
    return L


@njit(cache=True, nogil=True, error_model="numpy")
def _bodies(Q, x, order, nw, A, p, n2, S, W):  # pragma: no cover - compiled
    # the numpy BodyState.__init__, body by body (ground column nb already set by the caller)
    nb = Q.shape[0]
    wl = np.zeros((4, 3))
    for b in range(nb):
        e0, e1, e2, e3 = Q[b, 3], Q[b, 4], Q[b, 5], Q[b, 6]
        p[0, b], p[1, b], p[2, b], p[3, b] = e0, e1, e2, e3
        s = e0 * e0 + e1 * e1 + e2 * e2 + e3 * e3
        n2[b] = s
        f = 1.0 / np.sqrt(s)
        R = ep_rotation(e0 * f, e1 * f, e2 * f, e3 * f)
        for r in range(3):
            for c in range(3):
                A[r, c, b] = R[3 * r + c]
        for c in range(3):
            S[0, c, b] = Q[b, c]
        for k in range(1, order):
            for c in range(3):
                S[k, c, b] = x[b, k - 1, c]
        if nw == 0:
            continue
        for k in range(4):
            for c in range(3):
                wl[k, c] = x[b, k, 3 + c] if k < order - 1 else 0.0
        if nw >= 3:
            c0 = wl[0, 1] * wl[1, 2] - wl[0, 2] * wl[1, 1]      # w' x w'_dot
            c1 = wl[0, 2] * wl[1, 0] - wl[0, 0] * wl[1, 2]
            c2 = wl[0, 0] * wl[1, 1] - wl[0, 1] * wl[1, 0]
            if nw >= 4:
                d0 = wl[0, 1] * wl[2, 2] - wl[0, 2] * wl[2, 1]  # w' x w'_ddot
                d1 = wl[0, 2] * wl[2, 0] - wl[0, 0] * wl[2, 2]
                d2 = wl[0, 0] * wl[2, 1] - wl[0, 1] * wl[2, 0]
                g0 = wl[0, 1] * c2 - wl[0, 2] * c1               # w' x (w' x w'_dot)
                g1 = wl[0, 2] * c0 - wl[0, 0] * c2
                g2 = wl[0, 0] * c1 - wl[0, 1] * c0
                wl[3, 0] += 2.0 * d0 + g0
                wl[3, 1] += 2.0 * d1 + g1
                wl[3, 2] += 2.0 * d2 + g2
            wl[2, 0] += c0
            wl[2, 1] += c1
            wl[2, 2] += c2
        for k in range(nw):
            for c in range(3):
                W[k, c, b] = A[c, 0, b] * wl[k, 0] + A[c, 1, b] * wl[k, 1] + A[c, 2, b] * wl[k, 2]


def bodies(Q, x, order, nw, A, p, n2, S, W):
    """Fill the body columns 0..nb-1 of A, p, n2, S, W as the numpy BodyState does.

    x (nb, n, 6) with n >= order - 1 (only levels < order - 1 are read), or None for order <= 1.
    """
    x = _NO_X if x is None else np.ascontiguousarray(x, dtype=float)
    _bodies(np.ascontiguousarray(Q, dtype=float), x, order, nw, A, p, n2, S, W)


_NO_X = np.zeros((1, 1, 6))


@njit(inline="always")
def _put(data, pos, r, s, n, j0, j1, j2, p, n2, b, pform):  # pragma: no cover - compiled
    # write the pi entries j, or their p form [-e.j, e0 j + e x j] with [e0, e] = 2 p / |p|^2
    if not pform:
        data[pos[0, r, s, n]] = j0
        data[pos[1, r, s, n]] = j1
        data[pos[2, r, s, n]] = j2
        return
    f = 2.0 / n2[b]
    e0, e1, e2, e3 = p[0, b] * f, p[1, b] * f, p[2, b] * f, p[3, b] * f
    data[pos[0, r, s, n]] = -(e1 * j0 + e2 * j1 + e3 * j2)
    data[pos[1, r, s, n]] = e0 * j0 + e2 * j2 - e3 * j1
    data[pos[2, r, s, n]] = e0 * j1 + e3 * j0 - e1 * j2
    data[pos[3, r, s, n]] = e0 * j2 + e1 * j1 - e2 * j0


@njit(cache=True, nogil=True, error_model="numpy")
def _fill_cross(data, pos, X, Y, A, B, p, n2, pform):  # pragma: no cover - compiled
    # one-row primitives: entries j = A_b^T (x_b x y_b) of world vectors X, Y (3, 2, N)
    for s in range(2):
        for n in range(X.shape[2]):
            b = B[s, n]
            x0, x1, x2 = X[0, s, n], X[1, s, n], X[2, s, n]
            y0, y1, y2 = Y[0, s, n], Y[1, s, n], Y[2, s, n]
            c0, c1, c2 = x1 * y2 - x2 * y1, x2 * y0 - x0 * y2, x0 * y1 - x1 * y0
            j0 = A[0, 0, b] * c0 + A[1, 0, b] * c1 + A[2, 0, b] * c2
            j1 = A[0, 1, b] * c0 + A[1, 1, b] * c1 + A[2, 1, b] * c2
            j2 = A[0, 2, b] * c0 + A[1, 2, b] * c1 + A[2, 2, b] * c2
            _put(data, pos, 0, s, n, j0, j1, j2, p, n2, b, pform)


@njit(cache=True, nogil=True, error_model="numpy")
def _fill_local(data, pos, Lc, A, B, p, n2, pform):  # pragma: no cover - compiled
    # point rows e = 0, 1, 2: j = l x A_b[e, :] for local vectors Lc (3, 2, N)
    for e in range(3):
        for s in range(2):
            for n in range(Lc.shape[2]):
                b = B[s, n]
                l0, l1, l2 = Lc[0, s, n], Lc[1, s, n], Lc[2, s, n]
                a0, a1, a2 = A[e, 0, b], A[e, 1, b], A[e, 2, b]
                _put(data, pos, e, s, n, l1 * a2 - l2 * a1, l2 * a0 - l0 * a2, l0 * a1 - l1 * a0,
                     p, n2, b, pform)


def fill(data, pos, kind, V, A, B, p, n2, pform):
    """Write one primitive's rotational Jacobian entries to ``data[pos]`` (as :func:`.primitives.rotational`).

    kind ``"cross"``: V = (X, Y), world vectors (3, 2, N) of a one-row primitive, entries
    A_b^T (x_b x y_b); ``"local"``: V (3, 2, N) local vectors l of the three point rows,
    entries l x A_b[e, :]. ``pform``: the p form :math:`j^T 2 G(p) / |p|^2`, pos
    (4, R, 2, N); else pos (3, R, 2, N).
    """
    if kind == "local":
        _fill_local(data, pos, V, A, B, p, n2, pform)
    else:
        _fill_cross(data, pos, V[0], V[1], A, B, p, n2, pform)
