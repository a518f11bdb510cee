r"""Constraint primitives in absolute coordinates, each vectorised over all its instances.

Every joint of :mod:`mbkin.constraints.joints` is a set of these primitives
between body i and body j (notation of Haug; primes mark body-frame vectors,
:math:`d_{ij} = r_j + A_j s'_j - r_i - A_i s'_i`):

============  ====  ===========================================================
primitive     rows  residual
============  ====  ===========================================================
point         3     :math:`r_i + A_i s'_i - r_j - A_j s'_j`
dot1          1     :math:`a_i^T a_j` (:math:`a = A a'`)
dot2          1     :math:`a_i^T d_{ij} - c - \sigma(t)` (σ only for slide drivers)
distance      1     :math:`d_{ij}^T d_{ij} - l^2`
angle         1     :math:`\operatorname{wrap}(\varphi - \theta(t))`,
                    :math:`\varphi = \operatorname{atan2}(g_i^T f_j,\ f_i^T f_j)`
============  ====  ===========================================================

Each primitive knows

- its residual,
- its Jacobian blocks in the virtual rotations π': the coefficients of
  :math:`[\dot r_i; \omega'_i]` and :math:`[\dot r_j; \omega'_j]`,
  shape (rows, 2, 6, N) (the p form follows by :math:`[\cdot_p] = 2[\cdot_\pi] G`),
- its right-hand side of order k: minus the k-th time derivative of the
  residual with the highest body derivative level set to zero, so that
  :math:`\Phi_\pi x^{(k)} = \text{rhs}_k`. The time derivatives come from the
  Leibniz recursion of body-fixed vectors, :math:`u^{(k+1)} = \sum_j \binom{k}{j}
  \omega^{(j)} \times u^{(k-j)}` (as :func:`mbkin.kinematics._vector_derivatives`),
  and the Leibniz rule on the dot products.

Layout (for speed at 10^4 joints): arrays are component first, instances last
(vectors (3, N), rotations (3, 3, N)). The body-fixed vectors and points that
the primitives use are collected, without duplicates, in two tables
(:class:`VectorTable`), evaluated once per call and shared by all primitives.
Body index ``nb`` (one past the last body) is the ground: r = 0, A = I, x = 0.
"""

from __future__ import annotations

from math import comb

import numpy as np

from ..kinematics import _angular_to_world

__all__ = ["BodyState", "VectorTable", "Point", "Dot1", "Dot2", "Distance", "Angle", "PRIMITIVES"]


# --- component-first kernels: vectors (3, N), matrices (3, 3, N) ---------------------------

def _cross(a, b):
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    np.subtract(a[1] * b[2], a[2] * b[1], out=out[0])
    np.subtract(a[2] * b[0], a[0] * b[2], out=out[1])
    np.subtract(a[0] * b[1], a[1] * b[0], out=out[2])
    return out


def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _mv(A, v):
    # A v, A (3, 3, N)
    return A[:, 0] * v[0] + A[:, 1] * v[1] + A[:, 2] * v[2]


def _tmv(A, v):
    # A^T v
    return A[0] * v[0] + A[1] * v[1] + A[2] * v[2]


_BINOM = ((1,), (1, 1), (1, 2, 1), (1, 3, 3, 1))


def _derivatives(u, w):
    # [u, u', ..., u^(k)] of a body-fixed vector u (3, N) on bodies with world angular
    # derivatives w (k, 3, N): u^(k+1) = sum_j C(k, j) w^(j) x u^(k-j)
    d = [u]
    for k in range(w.shape[0]):
        acc = _cross(w[0], d[k])
        for j in range(1, k + 1):
            acc += _BINOM[k][j] * _cross(w[j], d[k - j])
        d.append(acc)
    return d


def _dot_k(a, b, k):
    # k-th derivative of a.b by Leibniz, from level lists a, b
    out = _dot(a[0], b[k])
    for m in range(1, k + 1):
        out += comb(k, m) * _dot(a[m], b[k - m])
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

    Attributes (component first): ``r`` (3, nb+1), ``A`` (3, 3, nb+1) and, with
    x, ``lin`` (k, 3, nb+1) and ``w`` (k, 3, nb+1) world angular derivatives.
    """

    __slots__ = ("r", "A", "lin", "w", "k")

    def __init__(self, r, A, x=None):
        self.r = np.ascontiguousarray(r.T)
        self.A = np.ascontiguousarray(A.transpose(1, 2, 0))
        self.k = 0
        if x is not None:
            self.k = x.shape[1]
            self.lin = np.ascontiguousarray(x[:, :, :3].transpose(1, 2, 0))
            self.w = np.ascontiguousarray(_angular_to_world(A, x[:, :, 3:]).transpose(1, 2, 0))


class VectorTable:
    """Distinct body-fixed vectors (or points) used by the primitives, evaluated together.

    Built once: :meth:`add` returns the slot of ``(body, v_local)``, reusing an
    equal one. :meth:`world` gives A_b v (+ r_b for points), (3, M);
    :meth:`levels` the list of time-derivative levels 0..k, each (3, M).
    """

    def __init__(self, points):
        self.points = points
        self._slots = {}
        self._body, self._vec = [], []

    def add(self, body, v):
        key = (int(body), float(v[0]), float(v[1]), float(v[2]))
        slot = self._slots.get(key)
        if slot is None:
            slot = self._slots[key] = len(self._body)
            self._body.append(int(body))
            self._vec.append(key[1:])
        return slot

    def freeze(self):
        self.body = np.array(self._body, dtype=np.intp)
        self.vec = np.array(self._vec, dtype=float).reshape(-1, 3).T.copy()   # (3, M)

    def world(self, st):
        u = _mv(st.A[:, :, self.body], self.vec)
        return u + st.r[:, self.body] if self.points else u

    def levels(self, st):
        b = self.body
        d = _derivatives(_mv(st.A[:, :, b], self.vec), st.w[:, :, b])
        if self.points:
            d[0] = d[0] + st.r[:, b]
            for lev in range(1, len(d)):
                d[lev] = d[lev] + st.lin[lev - 1][:, b]
        return d


class _Primitive:
    """Instances of one primitive kind, stacked as arrays.

    ``dirs`` / ``points`` name the spec fields that are body-fixed directions /
    points, with the side ("i" or "j") they are fixed on; they get slots in the
    shared tables and their local components ``<field>`` (3, N).
    """

    rows = 1
    dirs = {}
    points = {}
    scalars = ()

    def __init__(self, specs, dir_table, point_table):
        n = self.n = len(specs)
        self.row = np.array([s["row"] for s in specs], dtype=np.intp)
        self.bi = np.array([s["bi"] for s in specs], dtype=np.intp)
        self.bj = np.array([s["bj"] for s in specs], dtype=np.intp)
        for table, fields in ((dir_table, self.dirs), (point_table, self.points)):
            for f, side in fields.items():
                bodies = self.bi if side == "i" else self.bj
                loc = np.array([s[f] for s in specs], dtype=float).reshape(n, 3)
                setattr(self, f, loc.T.copy())
                setattr(self, "_" + f, np.array([table.add(b, v) for b, v in zip(bodies, loc)],
                                                dtype=np.intp))
        for f in self.scalars:
            setattr(self, f, np.array([s.get(f, 0.0) for s in specs], dtype=float))

    def _zeros(self):
        return np.zeros((self.rows, 2, 6, self.n))


class _Timed:
    """Mixin: a time function per instance (polynomial coefficients or callable f(t, k))."""

    def _init_time(self, specs):
        motions = [s.get("motion") for s in specs]
        self.has_time = any(m is not None for m in motions)
        polys = [None if (m is None or callable(m)) else np.asarray(m, dtype=float)
                 for m in motions]
        deg = max([len(p) for p in polys if p is not None], default=1)
        self.coef = np.zeros((self.n, deg))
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
    points = {"si": "i", "sj": "j"}

    def residual(self, ev, t):
        P = ev.points
        return P[:, self._si] - P[:, self._sj]                        # (3, N)

    def jacobian(self, ev):
        # body i: [I, -A_i s_i~]; body j: [-I, A_j s_j~]; row c of -A s~ is (s x A[c, :])^T
        st = ev.state
        J = self._zeros()
        Ai, Aj = st.A[:, :, self.bi], st.A[:, :, self.bj]
        for c in range(3):
            J[c, 0, c] = 1.0
            J[c, 1, c] = -1.0
            J[c, 0, 3:] = _cross(self.si, Ai[c])
            J[c, 1, 3:] = -_cross(self.sj, Aj[c])
        return J

    def rhs(self, ev, k, t):
        P = ev.point_levels[k]
        return P[:, self._sj] - P[:, self._si]


class Dot1(_Primitive):
    """Dot-1, 1 row: :math:`a_i^T a_j = 0` for body-fixed vectors :math:`a = A a'`."""

    dirs = {"ai": "i", "aj": "j"}

    def residual(self, ev, t):
        D = ev.dirs
        return _dot(D[:, self._ai], D[:, self._aj])

    def jacobian(self, ev):
        # d(a_i.a_j)/d pi_i = (a'_i x A_i^T a_j)^T, likewise for j
        st, D = ev.state, ev.dirs
        J = self._zeros()
        J[0, 0, 3:] = _cross(self.ai, _tmv(st.A[:, :, self.bi], D[:, self._aj]))
        J[0, 1, 3:] = _cross(self.aj, _tmv(st.A[:, :, self.bj], D[:, self._ai]))
        return J

    def rhs(self, ev, k, t):
        L = ev.dir_levels
        return -_dot_k([lev[:, self._ai] for lev in L], [lev[:, self._aj] for lev in L], k)


class Dot2(_Primitive, _Timed):
    r"""Dot-2, 1 row: :math:`a_i^T d_{ij} - c - \sigma(t) = 0` (σ only for slide drivers)."""

    dirs = {"ai": "i"}
    points = {"si": "i", "sj": "j"}
    scalars = ("offset",)

    def __init__(self, specs, dir_table, point_table):
        super().__init__(specs, dir_table, point_table)
        self.sxa = _cross(self.si, self.ai)          # s'_i x a'_i, constant
        self._init_time(specs)

    def residual(self, ev, t):
        P = ev.points
        out = _dot(ev.dirs[:, self._ai], P[:, self._sj] - P[:, self._si]) - self.offset
        if self.has_time:
            out -= self.time_derivative(t, 0)
        return out

    def jacobian(self, ev):
        # body i: [-a_i, a'_i x A_i^T d - s'_i x a'_i]; body j: [a_i, s'_j x A_j^T a_i]
        st, P = ev.state, ev.points
        a = ev.dirs[:, self._ai]
        d = P[:, self._sj] - P[:, self._si]
        J = self._zeros()
        J[0, 0, :3] = -a
        J[0, 0, 3:] = _cross(self.ai, _tmv(st.A[:, :, self.bi], d)) - self.sxa
        J[0, 1, :3] = a
        J[0, 1, 3:] = _cross(self.sj, _tmv(st.A[:, :, self.bj], a))
        return J

    def rhs(self, ev, k, t):
        d = [lev[:, self._sj] - lev[:, self._si] for lev in ev.point_levels]
        out = -_dot_k([lev[:, self._ai] for lev in ev.dir_levels], d, k)
        if self.has_time:
            out += self.time_derivative(t, k)
        return out


class Distance(_Primitive):
    """Distance, 1 row: :math:`d_{ij}^T d_{ij} - l^2 = 0`."""

    points = {"si": "i", "sj": "j"}
    scalars = ("length",)

    def residual(self, ev, t):
        d = ev.points[:, self._sj] - ev.points[:, self._si]
        return _dot(d, d) - self.length ** 2

    def jacobian(self, ev):
        # body i: -2 [d, s'_i x A_i^T d]; body j: 2 [d, s'_j x A_j^T d]
        st = ev.state
        d = ev.points[:, self._sj] - ev.points[:, self._si]
        J = self._zeros()
        J[0, 0, :3] = -2 * d
        J[0, 0, 3:] = -2 * _cross(self.si, _tmv(st.A[:, :, self.bi], d))
        J[0, 1, :3] = 2 * d
        J[0, 1, 3:] = 2 * _cross(self.sj, _tmv(st.A[:, :, self.bj], d))
        return J

    def rhs(self, ev, k, t):
        d = [lev[:, self._sj] - lev[:, self._si] for lev in ev.point_levels]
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

    dirs = {"fi": "i", "gi": "i", "fj": "j"}

    def __init__(self, specs, dir_table, point_table):
        super().__init__(specs, dir_table, point_table)
        self._init_time(specs)

    def _z(self, D):
        fj = D[:, self._fj]
        return _dot(D[:, self._fi], fj) + 1j * _dot(D[:, self._gi], fj)

    def residual(self, ev, t):
        return np.angle(self._z(ev.dirs) * np.exp(-1j * self.time_derivative(t, 0)))

    def jacobian(self, ev):
        # d phi = (c ds - s dc) / |z|^2 with c = f_i.f_j, s = g_i.f_j (two dot-1 rows)
        st, D = ev.state, ev.dirs
        fi, gi, fj = D[:, self._fi], D[:, self._gi], D[:, self._fj]
        c, s = _dot(fi, fj), _dot(gi, fj)
        n2 = c * c + s * s
        J = self._zeros()
        J[0, 0, 3:] = _cross(c * self.gi - s * self.fi, _tmv(st.A[:, :, self.bi], fj)) / n2
        J[0, 1, 3:] = _cross(self.fj, _tmv(st.A[:, :, self.bj], c * gi - s * fi)) / n2
        return J

    def rhs(self, ev, k, t):
        L = ev.dir_levels
        fi, gi, fj = ([lev[:, ids] for lev in L] for ids in (self._fi, self._gi, self._fj))
        z = [_dot_k(fi, fj, m) + 1j * _dot_k(gi, fj, m) for m in range(k + 1)]
        y = [None] + [z[m] / z[0] for m in range(1, k + 1)]
        return -_log_derivative(y, k).imag + self.time_derivative(t, k)


PRIMITIVES = {"point": Point, "dot1": Dot1, "dot2": Dot2, "distance": Distance, "angle": Angle}


class Evaluation:
    """The shared tables evaluated at one state: world vectors (and their levels for rhs)."""

    __slots__ = ("state", "dirs", "points", "dir_levels", "point_levels")

    def __init__(self, state, dir_table, point_table, levels=False):
        self.state = state
        if levels:
            self.dir_levels = dir_table.levels(state)
            self.point_levels = point_table.levels(state)
            self.dirs, self.points = self.dir_levels[0], self.point_levels[0]
        else:
            self.dirs, self.points = dir_table.world(state), point_table.world(state)
