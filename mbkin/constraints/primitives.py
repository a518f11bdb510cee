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
- its Jacobian in the virtual rotations π': the coefficients of
  :math:`[\dot r_i; \omega'_i]` and :math:`[\dot r_j; \omega'_j]`. The
  rotational part of a row is :math:`(A_b^T c_b)^T` for a world vector
  :math:`c_b` (e.g. :math:`a_i \times a_j` for dot-1, as
  :math:`a'_i \times A_i^T a_j = A_i^T (a_i \times a_j)`), or for point rows
  :math:`-A_b \tilde s'_b` (:func:`rotational`); the p form follows by
  :math:`[\cdot_p] = 2 [\cdot_\pi] G(p) / |p|^2` (:func:`p_form`),
- its right-hand side of order k: minus the k-th time derivative of the
  residual with the highest body derivative level set to zero, so that
  :math:`\Phi_\pi x^{(k)} = \text{rhs}_k`. The time derivatives of the body-fixed
  vectors come from :func:`mbkin.kinematics._leibniz` (``leibniz_levels``, the one numpy Leibniz
  recursion), the dot products from the Leibniz rule, the rotations from
  :func:`mbkin.rotation._ep_to_rotation` (``ep_to_rotation_unchecked``).

Compiled or numpy: :class:`BodyState`, :meth:`VectorTable.evaluate` and
:meth:`_Primitive.fill_jacobian` (the Jacobian values of the assembly) take the
twins of :mod:`mbkin._kernels.constraints` when :func:`mbkin._kernels.compiled`
returns them, else the numpy code here (the reference).

Layout (for speed at 10^4 joints): arrays are component first, instances last
(vectors (3, N), rotations (3, 3, N)); the two sides i, j of a joint are
stacked on an axis of length 2. The body-fixed vectors and points of all
primitives live in one :class:`VectorTable`, evaluated (with all derivative
levels) in one pass per call; each primitive field is a contiguous slice of it.
Body index ``nb`` (one past the last body) is the ground: r = 0, A = I, x = 0.
"""

from __future__ import annotations

import numpy as np

from .. import _kernels
from ..errors import InputError
from ..kinematics import BINOMIAL, leibniz_levels
from ..rotation import ep_to_rotation_unchecked

__all__ = ["BodyState", "VectorTable", "Evaluation", "Point", "Dot1", "Dot2", "Distance",
           "Angle", "PRIMITIVES", "p_form", "rotational"]


# --- component-first kernels: vectors (3, ...), matrices (3, 3, ...) -----------------------

def _cross(a, b):
    # a x b on axis 0, broadcasting
    a0, a1, a2 = a[0], a[1], a[2]
    b0, b1, b2 = b[0], b[1], b[2]
    out = np.empty(a.shape if a.shape == b.shape else np.broadcast_shapes(a.shape, b.shape))
    np.multiply(a1, b2, out=out[0])
    out[0] -= a2 * b1
    np.multiply(a2, b0, out=out[1])
    out[1] -= a0 * b2
    np.multiply(a0, b1, out=out[2])
    out[2] -= a1 * b0
    return out


def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _tmv(A, c):
    # A^T c for A (3, 3, ...) and c (3, ...): (A^T c)_l = sum_c A[c, l] c_c
    out = A[0] * c[0]
    out += A[1] * c[1]
    out += A[2] * c[2]
    return out


def _dot_k(a, b, k):
    # k-th derivative of a.b by Leibniz, from level arrays a, b (>= k+1, 3, ...)
    if k == 0:
        return _dot(a[0], b[0])
    s = (a[:k + 1] * b[k::-1]).sum(axis=1)                           # a^(m) . b^(k-m)
    return _BINOMIAL_K[k] @ s


_BINOMIAL_K = [np.array(c) for c in BINOMIAL]   # k = 0..4


def p_form(rot, E):
    r"""Rotational Jacobian entries in π' to Euler parameters: :math:`j^T \cdot 2 G(p) / |p|^2`.

    Parameters
    ----------
    rot : ndarray, shape (3, R, 2, N)
        π' entries (components, rows, sides, instances).
    E : ndarray, shape (4, 2, N)
        :math:`2 p / |p|^2` of each side's body.

    Returns
    -------
    ndarray, shape (4, R, 2, N)
        ``[-e.j, e0 j + e x j]`` with ``[e0, e] = E`` (G = [-e, e0 I - e~]).
    """
    e = E[1:, None]
    out = np.empty((4,) + rot.shape[1:])
    out[0] = -_dot(e, rot)
    out[1:] = _cross(e, rot)
    out[1:] += E[0, None] * rot
    return out


def rotational(kind, V, A, B):
    r"""π' entries of the rotational Jacobian blocks of a primitive, (3, R, 2, N).

    Parameters
    ----------
    kind : {"cross", "local"}
        ``"cross"`` (one-row primitives): V = (X, Y), world vectors (3, 2, N), and the
        entries are :math:`A_b^T (x_b \times y_b)`; ``"local"`` (point rows): V (3, 2, N)
        holds body-frame vectors :math:`l` and row e is :math:`l \times A_b[e, :]`
        (= :math:`-A_b \tilde l` row e).
    A : ndarray, shape (3, 3, nb + 1)
    B : ndarray, shape (2, N)
        Body of each side.
    """
    Ab = A[:, :, B]                                                  # (c, l, 2, N)
    if kind == "cross":
        return _tmv(Ab, _cross(V[0], V[1]))[:, None]
    rot = np.empty((3, 3) + V.shape[1:])                              # (k, e, 2, N)
    np.multiply(V[1], Ab[:, 2], out=rot[0])
    rot[0] -= V[2] * Ab[:, 1]
    np.multiply(V[2], Ab[:, 0], out=rot[1])
    rot[1] -= V[0] * Ab[:, 2]
    np.multiply(V[0], Ab[:, 1], out=rot[2])
    rot[2] -= V[1] * Ab[:, 0]
    return rot


class BodyState:
    """Body coordinates (and derivative levels) gathered for the primitive kernels.

    Parameters
    ----------
    Q : ndarray, shape (nb, 7)
        ``[r, p]`` of each body (p non-zero; it is normalised).
    x : ndarray, shape (nb, n, 6), optional
        Derivative levels ``[r^(l+1), omega_local^(l)]``; levels ``:order-1`` are read.
    order : int
        0 for residual/Jacobian, k = 1..4 for the right-hand side of order k.

    Attributes (component first, the ground as body nb)
    ----------------------------------------------------
    r : (3, nb+1) positions; A : (3, 3, nb+1) rotations (body to world);
    n2 : (nb+1,) :math:`|p|^2`; p : (4, nb+1) Euler parameters as given; S : (max(order, 1), 3, nb+1) ``[r, r', ..., r^(order-1)]``;
    W : (nw, 3, nb+1) world angular derivatives :math:`\\omega^{(0..nw-1)}` from the
    body-frame levels with :math:`\\omega'^{(order-1)} = 0` (the definition of rhs);
    nw = order - 1 for order <= 2 (the top world level is then zero too), else order.
    """

    __slots__ = ("nb", "A", "r", "n2", "p", "S", "W", "order")

    def __init__(self, Q, x=None, order=0):
        nb = self.nb = Q.shape[0]
        self.order = order
        nw = max(order - 1, 0) if order <= 2 else order
        p = self.p = np.empty((4, nb + 1))
        p[:, nb] = (1.0, 0.0, 0.0, 0.0)
        S = self.S = np.empty((max(order, 1), 3, nb + 1))
        S[:, :, nb] = 0.0
        self.r = S[0]
        W = self.W = np.empty((nw, 3, nb + 1))
        W[:, :, nb] = 0.0
        kernel = _kernels.compiled("constraints")
        if kernel is not None:
            A = self.A = np.empty((3, 3, nb + 1))
            n2 = self.n2 = np.empty(nb + 1)
            n2[nb] = 1.0
            A[:, :, nb] = np.eye(3)
            kernel.bodies(Q, x, order, nw, A, p, n2, S, W)
            return
        p[:, :nb] = Q[:, 3:].T
        n2 = self.n2 = np.einsum("cb,cb->b", p, p)
        with np.errstate(divide="ignore", invalid="ignore"):     # p = 0 is refused by the caller
            A = self.A = ep_to_rotation_unchecked(p * (1.0 / np.sqrt(n2)), first=True)
        A[:, :, nb] = np.eye(3)
        S[0, :, :nb] = Q[:, :3].T
        if order > 1:
            S[1:, :, :nb] = x[:, :order - 1, :3].transpose(1, 2, 0)
        if nw == 0:
            return
        # world angular levels w^(0..nw-1) from the body-frame ones (omega'^(order-1) = 0):
        # w_ddot = A (w'_ddot + w' x w'_dot), w_dddot = A (w'_dddot + 2 w' x w'_ddot
        # + w' x (w' x w'_dot)); for order <= 2 the top world level is zero too
        wl = np.zeros((nw, 3, nb + 1))                              # omega'^(l), body frame
        wl[:order - 1, :, :nb] = x[:, :order - 1, 3:].transpose(1, 2, 0)
        if nw >= 3:
            w01 = _cross(wl[0], wl[1])
            if nw >= 4:
                wl[3] += 2.0 * _cross(wl[0], wl[2]) + _cross(wl[0], w01)
            wl[2] += w01
        np.multiply(A[None, :, 0], wl[:, None, 0], out=W)
        W += A[None, :, 1] * wl[:, None, 1]
        W += A[None, :, 2] * wl[:, None, 2]


class VectorTable:
    """The body-fixed vectors and points of all primitives, evaluated together.

    Built once: :meth:`add` registers a block of N vectors (or points), one per
    instance; :meth:`freeze` lays the blocks out (directions first, then points,
    each in the order added, so blocks added one after the other are adjacent)
    and :meth:`slot` gives the slice of a block.
    """

    def __init__(self):
        self._blocks = []

    def add(self, bodies, vecs, point):
        self._blocks.append((np.asarray(bodies, dtype=np.intp), np.asarray(vecs, float), point))
        return len(self._blocks) - 1

    def freeze(self):
        order = ([h for h, b in enumerate(self._blocks) if not b[2]]
                 + [h for h, b in enumerate(self._blocks) if b[2]])
        self._start = {}
        off = 0
        for h in order:
            self._start[h] = off
            off += len(self._blocks[h][0])
        self.p0 = sum(len(b[0]) for b in self._blocks if not b[2])   # first point slot
        blocks = [self._blocks[h] for h in order]
        self.body = np.concatenate([b[0] for b in blocks]) if blocks else np.zeros(0, np.intp)
        self.vec = (np.concatenate([b[1] for b in blocks]).reshape(-1, 3).T.copy() if blocks
                    else np.zeros((3, 0)))
        self.point_body = self.body[self.p0:]

    def slot(self, h):
        s = self._start[h]
        return slice(s, s + len(self._blocks[h][0]))

    def evaluate(self, st, order=0, offsets=False, point_levels=None):
        """Levels 0..order of all slots, (order + 1, 3, M).

        Points get + r^(l) for the levels l < ``point_levels`` (default max(order, 1);
        level `order` of r is zero by the definition of rhs). With ``offsets``, also
        the point offsets A s' (3, M - p0) without r.
        """
        npl = max(order, 1) if point_levels is None else point_levels
        kernel = _kernels.compiled("constraints")
        if kernel is not None:
            L = kernel.evaluate(st.A, st.W, st.S, self.body, self.vec, self.p0, order,
                                0 if offsets else npl)
            if not offsets:
                return L, None
        else:
            A = st.A[:, :, self.body]
            u = A[:, 0] * self.vec[0]
            u += A[:, 1] * self.vec[1]
            u += A[:, 2] * self.vec[2]
            L = leibniz_levels(u, st.W[:, :, self.body], order) if order else u[None]
            if not offsets:
                L[:npl, :, self.p0:] += st.S[:npl, :, self.point_body]
                return L, None
        off = L[0, :, self.p0:].copy()
        L[:npl, :, self.p0:] += st.S[:npl, :, self.point_body]
        return L, off


class _Primitive:
    """Instances of one primitive kind, stacked as arrays.

    ``fields`` lists the body-fixed directions / points of the spec, each with its
    side ("i" or "j") and whether it is a point; they get blocks of the shared
    table (in this order, so consecutive fields are adjacent) and their local
    components ``<field>`` (3, N).
    """

    rows = 1
    fields: dict[str, tuple[str, bool]] = {}
    scalars: tuple[str, ...] = ()

    def __init__(self, specs, table):
        n = self.n = len(specs)
        self.row = np.array([s["row"] for s in specs], dtype=np.intp)
        self.bi = np.array([s["bi"] for s in specs], dtype=np.intp)
        self.bj = np.array([s["bj"] for s in specs], dtype=np.intp)
        self.B = np.stack([self.bi, self.bj])                       # (2, N)
        self.rowidx = self.row if self.rows == 1 else self.row + np.arange(self.rows)[:, None]
        self._handles = {}
        for f, (side, point) in self.fields.items():
            loc = np.array([s[f] for s in specs], dtype=float).reshape(n, 3)
            setattr(self, f, loc.T.copy())
            self._handles[f] = table.add(self.bi if side == "i" else self.bj, loc, point)
        for f in self.scalars:
            setattr(self, f, np.array([s.get(f, 0.0) for s in specs], dtype=float))

    def bind(self, table):
        """Read the slots of the fields once the table is frozen."""
        self.sl = {f: table.slot(h) for f, h in self._handles.items()}

    def residual(self, ev, t):
        """Residual rows at the evaluation `ev` and time t: (N,), or (rows, N)."""
        raise NotImplementedError

    def jacobian(self, ev):
        """``(kind, V, trans)``: the rotational data of :func:`rotational` and the
        translational values (3, R, 2, N) or None (point rows: constant ±I)."""
        raise NotImplementedError

    def rhs(self, ev, k, t):
        """Right-hand side of order k at `ev` and t: (N,), or (rows, N)."""
        raise NotImplementedError

    def fill_jacobian(self, ev, data, pos_rot, pos_trans, pform):
        """Write this primitive's Jacobian values into the CSR ``data`` of an assembly.

        ``pos_rot`` (w - 3, R, 2, N) and ``pos_trans`` (3, R, 2, N) are the positions of
        the rotational and translational values (:class:`~.assembly.Pattern`);
        ``pform``: rotational values in the Euler-parameter form (:func:`p_form`)
        instead of π'. Through the compiled kernel when there is one.
        """
        kind, V, trans = self.jacobian(ev)
        st = ev.state
        kernel = _kernels.compiled("constraints")
        if kernel is not None:
            kernel.fill(data, pos_rot, kind, V, st.A, self.B, st.p, st.n2, pform)
        else:
            rot = rotational(kind, V, st.A, self.B)
            data[pos_rot] = p_form(rot, ev.ep_scale()[:, self.B]) if pform else rot
        if trans is not None:
            data[pos_trans] = trans

    def _get(self, X, f, count=1):
        # field f (and the count - 1 fields after it) of a table array X (..., M): (..., [count,] N)
        s = self.sl[f].start
        if count == 1:
            return X[..., s:s + self.n]
        return X[..., s:s + count * self.n].reshape(X.shape[:-1] + (count, self.n))


class _Timed:
    """Mixin: a time function per instance (polynomial coefficients or callable f(t, k))."""

    n: int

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
        self.callables = [(n, m, s.get("joint")) for n, (m, s) in enumerate(zip(motions, specs))
                          if callable(m)]
        self.joints = [s.get("joint") for s in specs]

    def time_derivative(self, t, k):
        """k-th derivative of each instance's time function at t, shape (N,)."""
        P = self.coef.shape[1]
        out = np.zeros(self.n)
        if P > k:
            j = np.arange(k, P)
            fac = np.ones(P - k)
            for i in range(k):
                fac = fac * (j - i)
            with np.errstate(over="ignore", invalid="ignore"):
                out = self.coef[:, k:] @ (fac * float(t) ** (j - k))
            if not np.all(np.isfinite(out)):   # huge coefficients or times: inf, not a motion
                n = int(np.flatnonzero(~np.isfinite(out))[0])
                raise InputError(f"joint {self.joints[n]!r}: driver motion: the polynomial's "
                                 f"derivative {k} at t = {float(t)!r} s overflows the float range"
                                 " (coefficients or times too large)")
        for n, f, joint in self.callables:
            v = f(t, k)
            try:
                out[n] = float(v)
                ok = np.isfinite(out[n]) and not isinstance(v, (str, bytes))
            except (TypeError, ValueError):
                ok = False
            if not ok:
                raise InputError(f"joint {joint!r}: driver motion: expected f(t, k) to return a "
                                 f"finite float (the k-th derivative at t), got {v!r} for "
                                 f"t = {float(t)!r}, k = {k}")
        return out


class Point(_Primitive):
    """Point coincidence, 3 rows: :math:`r_i + A_i s'_i - r_j - A_j s'_j = 0`."""

    rows = 3
    fields = {"si": ("i", True), "sj": ("j", True)}
    si: np.ndarray
    sj: np.ndarray

    def __init__(self, specs, table):
        super().__init__(specs, table)
        self.L = np.stack([self.si, -self.sj], axis=1)              # (3, 2, N)

    def residual(self, ev, t):
        P = self._get(ev.V, "si", 2)
        return P[:, 0] - P[:, 1]                                      # (3, N)

    def jacobian(self, ev):
        # rows c: body i [e_c, s'_i x A_i[c, :]], body j [-e_c, -s'_j x A_j[c, :]]
        return "local", self.L, None

    def rhs(self, ev, k, t):
        P = self._get(ev.L[k], "si", 2)
        return P[:, 1] - P[:, 0]


class Dot1(_Primitive):
    """Dot-1, 1 row: :math:`a_i^T a_j = 0` for body-fixed vectors :math:`a = A a'`."""

    fields = {"ai": ("i", False), "aj": ("j", False)}

    def residual(self, ev, t):
        a = self._get(ev.V, "ai", 2)
        return _dot(a[:, 0], a[:, 1])

    def jacobian(self, ev):
        # d(a_i.a_j)/d pi_i = (a'_i x A_i^T a_j)^T = (A_i^T (a_i x a_j))^T; body j: a_j x a_i
        a = self._get(ev.V, "ai", 2)                                 # [a_i, a_j]
        return "cross", (a, a[:, ::-1]), None

    def rhs(self, ev, k, t):
        a = self._get(ev.L, "ai", 2)
        return -_dot_k(a[:, :, 0], a[:, :, 1], k)


class Dot2(_Primitive, _Timed):
    r"""Dot-2, 1 row: :math:`a_i^T d_{ij} - c - \sigma(t) = 0` (σ only for slide drivers)."""

    fields = {"ai": ("i", False), "si": ("i", True), "sj": ("j", True)}
    scalars = ("offset",)
    offset: np.ndarray

    def __init__(self, specs, table):
        super().__init__(specs, table)
        self._init_time(specs)

    def residual(self, ev, t):
        P = self._get(ev.V, "si", 2)
        out = _dot(self._get(ev.V, "ai"), P[:, 1] - P[:, 0]) - self.offset
        if self.has_time:
            out -= self.time_derivative(t, 0)
        return out

    def jacobian(self, ev):
        # body i: [-a_i, A_i^T (a_i x (P_j - r_i))]; body j: [a_i, A_j^T ((P_j - r_j) x a_i)]
        a = self._get(ev.V, "ai")
        P = self._get(ev.V, "si", 2)
        off_j = ev.offset(self, "sj")                                 # A_j s'_j
        trans = np.empty((3, 1, 2, self.n))
        np.negative(a, out=trans[:, 0, 0])
        trans[:, 0, 1] = a
        X = np.stack([a, off_j], axis=1)
        Y = np.stack([P[:, 1] - ev.state.r[:, self.bi], a], axis=1)
        return "cross", (X, Y), trans

    def rhs(self, ev, k, t):
        P = self._get(ev.L, "si", 2)
        out = -_dot_k(self._get(ev.L, "ai"), P[:, :, 1] - P[:, :, 0], k)
        if self.has_time:
            out += self.time_derivative(t, k)
        return out


class Distance(_Primitive):
    """Distance, 1 row: :math:`d_{ij}^T d_{ij} - l^2 = 0`."""

    fields = {"si": ("i", True), "sj": ("j", True)}
    scalars = ("length",)
    length: np.ndarray

    def residual(self, ev, t):
        P = self._get(ev.V, "si", 2)
        d = P[:, 1] - P[:, 0]
        return _dot(d, d) - self.length ** 2

    def jacobian(self, ev):
        # body i: -2 [d, A_i^T (u_i x d)]; body j: 2 [d, A_j^T (u_j x d)], u = A s'
        P = self._get(ev.V, "si", 2)
        trans = np.empty((3, 1, 2, self.n))
        np.subtract(P[:, 1], P[:, 0], out=trans[:, 0, 1])
        trans[:, 0, 1] *= 2.0
        np.negative(trans[:, 0, 1], out=trans[:, 0, 0])
        u = np.stack([ev.offset(self, "si"), ev.offset(self, "sj")], axis=1)
        return "cross", (u, trans[:, 0]), trans

    def rhs(self, ev, k, t):
        P = self._get(ev.L, "si", 2)
        d = P[:, :, 1] - P[:, :, 0]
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

    fields = {"fi": ("i", False), "gi": ("i", False), "fj": ("j", False)}

    def __init__(self, specs, table):
        super().__init__(specs, table)
        self._init_time(specs)

    def residual(self, ev, t):
        f = self._get(ev.V, "fi", 3)
        z = _dot(f[:, 0], f[:, 2]) + 1j * _dot(f[:, 1], f[:, 2])
        return np.angle(z * np.exp(-1j * self.time_derivative(t, 0)))

    def jacobian(self, ev):
        # d phi = (c ds - s dc) / |z|^2 with c = f_i.f_j, s = g_i.f_j (two dot-1 rows):
        # body i: A_i^T (h x f_j), body j: minus, h = (c g_i - s f_i) / |z|^2
        f = self._get(ev.V, "fi", 3)
        fi, gi, fj = f[:, 0], f[:, 1], f[:, 2]
        c, s = _dot(fi, fj), _dot(gi, fj)
        h = (c * gi - s * fi) / (c * c + s * s)
        X = np.stack([h, fj], axis=1)
        return "cross", (X, X[:, ::-1]), None

    def rhs(self, ev, k, t):
        f = self._get(ev.L, "fi", 3)
        a = f[:, :, 0] + 1j * f[:, :, 1]                             # f_i + i g_i levels
        z = [_dot_k(a, f[:, :, 2], m) for m in range(k + 1)]
        y = [None] + [z[m] / z[0] for m in range(1, k + 1)]
        return -_log_derivative(y, k).imag + self.time_derivative(t, k)


PRIMITIVES = {"point": Point, "dot1": Dot1, "dot2": Dot2, "distance": Distance, "angle": Angle}


class Evaluation:
    """The shared table evaluated at one state.

    ``V`` (3, M): world vectors and points (level 0); with ``order`` k > 0, ``L``
    (k + 1, 3, M) their time-derivative levels (``V = L[0]``); with ``offsets``,
    the point offsets :math:`A s'` (without r) for :meth:`offset`.
    """

    __slots__ = ("state", "V", "L", "offsets", "p0", "_ep_scale")

    def __init__(self, state, table, order=0, offsets=False, point_levels=None):
        self.state = state
        self.L, self.offsets = table.evaluate(state, order, offsets, point_levels)
        self.V = self.L[0]
        self.p0 = table.p0
        self._ep_scale = None

    def ep_scale(self):
        """:math:`2 p / |p|^2` (4, nb + 1) of every body (for :func:`p_form`), computed once."""
        if self._ep_scale is None:
            self._ep_scale = self.state.p * (2.0 / self.state.n2)   # 2 G(p/|p|) / |p|
        return self._ep_scale

    def offset(self, prim, f):
        """A s' (3, N) of point field f of a primitive."""
        s = prim.sl[f].start - self.p0
        return self.offsets[:, s:s + prim.n]
