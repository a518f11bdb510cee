r"""Constraint primitives in absolute coordinates, each vectorised over all its instances.

Every joint of :mod:`mbkin.constraints.joints` is a set of these primitives
between body i and body j (notation of Haug; primes mark body-frame vectors,
:math:`d_{ij} = r_j + A_j s'_j - r_i - A_i s'_i`):

============  ====  ===========================================================
primitive     rows  residual
============  ====  ===========================================================
point         3     :math:`r_i + A_i s'_i - r_j - A_j s'_j`
dot1          1     :math:`a_i^T a_j` (:math:`a = A a'`)
dot2          1     :math:`a_i^T d_{ij} - c`
distance      1     :math:`d_{ij}^T d_{ij} - l^2`
angle         1     :math:`\operatorname{wrap}(\varphi - \theta(t))`,
                    :math:`\varphi = \operatorname{atan2}(g_i^T f_j,\ f_i^T f_j)`
============  ====  ===========================================================

A ``dot2`` row may carry a time function (the slide driver,
:math:`a_i^T d_{ij} - c - \sigma(t)`); an ``angle`` row always does.

Each primitive knows

- its residual,
- its Jacobian blocks in the virtual rotations π': the coefficients of
  :math:`[\dot r_i; \omega'_i]` and :math:`[\dot r_j; \omega'_j]`,
  shape (N, rows, 2, 6) (the p form follows by :math:`[\cdot_p] = 2[\cdot_\pi] G`),
- its right-hand side of order k: minus the k-th time derivative of the
  residual with the highest body derivative level set to zero, so that
  :math:`\Phi_\pi x^{(k)} = \text{rhs}_k`. The time derivatives come from the
  Leibniz recursion of body-fixed vectors
  (:func:`mbkin.kinematics._vector_derivatives`) and the Leibniz rule on the
  dot products.

Body index ``nb`` (one past the last body) is the ground: r = 0, A = I, x = 0.
"""

from __future__ import annotations

from math import comb

import numpy as np

from ..kinematics import _angular_to_world, _cross, _vector_derivatives

__all__ = ["BodyState", "Point", "Dot1", "Dot2", "Distance", "Angle", "PRIMITIVES"]


def _mv(A, v):
    # A @ v for (N, 3, 3), (N, 3)
    return np.einsum("nij,nj->ni", A, v)


def _tmv(A, v):
    # A^T @ v
    return np.einsum("nji,nj->ni", A, v)


def _dot(a, b):
    return np.einsum("...i,...i->...", a, b)


def _dot_k(a, b, k):
    # k-th derivative of a.b by Leibniz, from the sequences a, b (N, >=k+1, 3)
    out = _dot(a[:, 0], b[:, k])
    for m in range(1, k + 1):
        out = out + comb(k, m) * _dot(a[:, m], b[:, k - m])
    return out


class BodyState:
    """Body coordinates (and derivative levels) gathered for the primitive kernels.

    Parameters
    ----------
    r : ndarray, shape (nb + 1, 3)
        Positions, world frame; the last row is the ground (zeros).
    A : ndarray, shape (nb + 1, 3, 3)
        Rotations, body to world; the last is the ground (identity).
    x : ndarray, shape (nb + 1, k, 6), optional
        Derivative levels ``[r^(l+1), omega_local^(l)]``, l = 0..k-1 (the last
        row, the ground, is zero). Needed only for right-hand sides.
    """

    __slots__ = ("r", "A", "lin", "w", "k")

    def __init__(self, r, A, x=None):
        self.r, self.A = r, A
        if x is not None:
            self.k = x.shape[1]
            self.lin = x[:, :, :3]                       # (nb+1, k, 3) [r', ..., r^(k)]
            self.w = _angular_to_world(A, x[:, :, 3:])   # (nb+1, k, 3) world [w, ..., w^(k-1)]

    def vec(self, b, v):
        """World components of body-fixed vectors v (N, 3) of bodies b (N,)."""
        return _mv(self.A[b], v)

    def vec_seq(self, b, v):
        """[u, u', ..., u^(k)] of u = A_b v, shape (N, k + 1, 3)."""
        u = _mv(self.A[b], v)
        return np.concatenate([u[:, None], _vector_derivatives(u, self.w[b])], axis=1)

    def point_seq(self, b, s):
        """[P, P', ..., P^(k)] of P = r_b + A_b s, shape (N, k + 1, 3)."""
        u = _mv(self.A[b], s)
        d = self.lin[b] + _vector_derivatives(u, self.w[b])
        return np.concatenate([(self.r[b] + u)[:, None], d], axis=1)


class _Primitive:
    """Instances of one primitive kind, stacked as arrays (built by :meth:`stack`)."""

    rows = 1
    fields = ()

    def __init__(self, specs):
        # specs: list of dicts with keys row, bi, bj and the kind's fields
        self.n = len(specs)
        self.row = np.array([s["row"] for s in specs], dtype=np.intp)
        self.bi = np.array([s["bi"] for s in specs], dtype=np.intp)
        self.bj = np.array([s["bj"] for s in specs], dtype=np.intp)
        for f in self.fields:
            setattr(self, f, np.array([s[f] for s in specs], dtype=float).reshape(self.n, -1)
                    if self.n else np.zeros((0, 3)))


class _Timed:
    """Mixin: a time function per instance (polynomial coefficients or callable f(t, k))."""

    def _init_time(self, specs):
        motions = [s.get("motion") for s in specs]
        self.has_time = np.array([m is not None for m in motions])
        polys = [np.asarray(m, dtype=float) if (m is not None and not callable(m)) else None
                 for m in motions]
        deg = max([len(p) for p in polys if p is not None], default=1)
        self.coef = np.zeros((self.n, max(deg, 1)))
        for n, p in enumerate(polys):
            if p is not None:
                self.coef[n, :len(p)] = p
        self.callables = [(n, m) for n, m in enumerate(motions) if callable(m)]

    def time_derivative(self, t, k):
        """k-th derivative of each instance's time function at t, shape (N,)."""
        P = self.coef.shape[1]
        out = np.zeros(self.n)
        if P > k:
            j = np.arange(k, P)
            fac = np.ones(P - k)
            for i in range(k):
                fac = fac * (j - i)
            out = self.coef[:, k:] @ (fac * float(t) ** (j - k))
        for n, f in self.callables:
            out[n] = float(f(t, k))
        return out


class Point(_Primitive):
    """Point coincidence, 3 rows: :math:`r_i + A_i s'_i - r_j - A_j s'_j = 0`."""

    rows = 3
    fields = ("si", "sj")

    def residual(self, st, t):
        return (st.r[self.bi] + st.vec(self.bi, self.si)
                - st.r[self.bj] - st.vec(self.bj, self.sj))          # (N, 3)

    def jacobian(self, st):
        # body i: [I, -A_i s_i~]; body j: [-I, A_j s_j~]; row c of -A s~ is (s x A^T e_c)^T
        J = np.zeros((self.n, 3, 2, 6))
        eye = np.eye(3)
        J[:, :, 0, :3] = eye
        J[:, :, 1, :3] = -eye
        # row c of A^T is A[c, :], so row c of -A s~ is s x A[c, :]
        J[:, :, 0, 3:] = _cross(self.si[:, None, :], st.A[self.bi])
        J[:, :, 1, 3:] = -_cross(self.sj[:, None, :], st.A[self.bj])
        return J

    def rhs(self, st, k, t):
        return -(st.point_seq(self.bi, self.si)[:, k] - st.point_seq(self.bj, self.sj)[:, k])


class Dot1(_Primitive):
    """Dot-1, 1 row: :math:`a_i^T a_j = 0` for body-fixed vectors :math:`a = A a'`."""

    fields = ("ai", "aj")

    def residual(self, st, t):
        return _dot(st.vec(self.bi, self.ai), st.vec(self.bj, self.aj))

    def jacobian(self, st):
        # d(a_i.a_j)/d pi_i = (a'_i x A_i^T a_j)^T, likewise for j
        ai, aj = st.vec(self.bi, self.ai), st.vec(self.bj, self.aj)
        J = np.zeros((self.n, 1, 2, 6))
        J[:, 0, 0, 3:] = _cross(self.ai, _tmv(st.A[self.bi], aj))
        J[:, 0, 1, 3:] = _cross(self.aj, _tmv(st.A[self.bj], ai))
        return J

    def rhs(self, st, k, t):
        return -_dot_k(st.vec_seq(self.bi, self.ai), st.vec_seq(self.bj, self.aj), k)


class Dot2(_Primitive, _Timed):
    r"""Dot-2, 1 row: :math:`a_i^T d_{ij} - c - \sigma(t) = 0` (σ only for slide drivers)."""

    fields = ("ai", "si", "sj", "offset")

    def __init__(self, specs):
        specs = [{"offset": 0.0, **s} for s in specs]
        super().__init__(specs)
        self.offset = self.offset[:, 0]
        self._init_time(specs)

    def residual(self, st, t):
        d = st.r[self.bj] + st.vec(self.bj, self.sj) - st.r[self.bi] - st.vec(self.bi, self.si)
        out = _dot(st.vec(self.bi, self.ai), d) - self.offset
        if self.has_time.any():
            out = out - self.time_derivative(t, 0)
        return out

    def jacobian(self, st):
        # body i: [-a_i, a'_i x A_i^T d - s'_i x a'_i]; body j: [a_i, s'_j x A_j^T a_i]
        Ai, Aj = st.A[self.bi], st.A[self.bj]
        a = _mv(Ai, self.ai)
        d = st.r[self.bj] + _mv(Aj, self.sj) - st.r[self.bi] - _mv(Ai, self.si)
        J = np.zeros((self.n, 1, 2, 6))
        J[:, 0, 0, :3] = -a
        J[:, 0, 0, 3:] = _cross(self.ai, _tmv(Ai, d)) - _cross(self.si, self.ai)
        J[:, 0, 1, :3] = a
        J[:, 0, 1, 3:] = _cross(self.sj, _tmv(Aj, a))
        return J

    def rhs(self, st, k, t):
        d = st.point_seq(self.bj, self.sj) - st.point_seq(self.bi, self.si)
        out = -_dot_k(st.vec_seq(self.bi, self.ai), d, k)
        if self.has_time.any():
            out = out + self.time_derivative(t, k)
        return out


class Distance(_Primitive):
    """Distance, 1 row: :math:`d_{ij}^T d_{ij} - l^2 = 0`."""

    fields = ("si", "sj", "length")

    def __init__(self, specs):
        super().__init__(specs)
        self.length = self.length[:, 0]

    def _d(self, st):
        return st.r[self.bj] + st.vec(self.bj, self.sj) - st.r[self.bi] - st.vec(self.bi, self.si)

    def residual(self, st, t):
        d = self._d(st)
        return _dot(d, d) - self.length ** 2

    def jacobian(self, st):
        # body i: -2 [d, s'_i x A_i^T d]; body j: 2 [d, s'_j x A_j^T d]
        d = self._d(st)
        J = np.zeros((self.n, 1, 2, 6))
        J[:, 0, 0, :3] = -2 * d
        J[:, 0, 0, 3:] = -2 * _cross(self.si, _tmv(st.A[self.bi], d))
        J[:, 0, 1, :3] = 2 * d
        J[:, 0, 1, 3:] = 2 * _cross(self.sj, _tmv(st.A[self.bj], d))
        return J

    def rhs(self, st, k, t):
        d = st.point_seq(self.bj, self.sj) - st.point_seq(self.bi, self.si)
        return -_dot_k(d, d, k)


def _log_derivative(y, k):
    # k-th derivative of log z from y_m = z^(m) / z (m = 1..k), the cumulant formulas
    if k == 1:
        return y[1]
    if k == 2:
        return y[2] - y[1] ** 2
    if k == 3:
        return y[3] - 3 * y[1] * y[2] + 2 * y[1] ** 3
    return (y[4] - 4 * y[1] * y[3] - 3 * y[2] ** 2 + 12 * y[1] ** 2 * y[2]
            - 6 * y[1] ** 4)


class Angle(_Primitive, _Timed):
    r"""Rotation driver, 1 row: :math:`\operatorname{wrap}(\varphi - \theta(t)) = 0`.

    :math:`\varphi = \arg z`, :math:`z = f_i^T f_j + \mathrm{i}\, g_i^T f_j`, with
    :math:`f_i, g_i = h_i \times f_i` fixed in body i and :math:`f_j` fixed in body j
    (equal to :math:`f_i` at the initial poses): the angle of body j relative to
    body i about :math:`h_i`. Jacobian :math:`\operatorname{Im}(\partial z / z)`
    (independent of t); time derivatives :math:`\varphi^{(k)} = \operatorname{Im}(\log z)^{(k)}`.
    """

    fields = ("fi", "gi", "fj")

    def __init__(self, specs):
        super().__init__(specs)
        self._init_time(specs)

    def _z(self, st):
        fj = st.vec(self.bj, self.fj)
        return _dot(st.vec(self.bi, self.fi), fj) + 1j * _dot(st.vec(self.bi, self.gi), fj)

    def residual(self, st, t):
        return np.angle(self._z(st) * np.exp(-1j * self.time_derivative(t, 0)))

    def jacobian(self, st):
        # d phi = (c ds - s dc) / |z|^2 with c = f_i.f_j, s = g_i.f_j (two dot-1 rows)
        Ai, Aj = st.A[self.bi], st.A[self.bj]
        fi, gi, fj = _mv(Ai, self.fi), _mv(Ai, self.gi), _mv(Aj, self.fj)
        c, s = _dot(fi, fj), _dot(gi, fj)
        n2 = (c * c + s * s)[:, None]
        J = np.zeros((self.n, 1, 2, 6))
        J[:, 0, 0, 3:] = _cross(c[:, None] * self.gi - s[:, None] * self.fi, _tmv(Ai, fj)) / n2
        J[:, 0, 1, 3:] = _cross(self.fj, _tmv(Aj, c[:, None] * gi - s[:, None] * fi)) / n2
        return J

    def rhs(self, st, k, t):
        fi, gi, fj = (st.vec_seq(self.bi, self.fi), st.vec_seq(self.bi, self.gi),
                      st.vec_seq(self.bj, self.fj))
        z = [_dot_k(fi, fj, m) + 1j * _dot_k(gi, fj, m) for m in range(k + 1)]
        y = [None] + [z[m] / z[0] for m in range(1, k + 1)]
        return -_log_derivative(y, k).imag + self.time_derivative(t, k)


PRIMITIVES = {"point": Point, "dot1": Dot1, "dot2": Dot2, "distance": Distance, "angle": Angle}
