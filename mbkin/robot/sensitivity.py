r"""Exact partial derivatives of the motion of robot points and frames (sensitivities).

``robot.motion_derivatives(q, v, a, jerk, snap)`` gives, for any point or frame,
:math:`\partial x^{(k)} / \partial z` for k = 0 .. order and z in q, v, a, jerk,
snap, batched over samples. The derivatives are analytic (forward mode); this
module is the numpy reference, :mod:`mbkin._kernels.sensitivity` its compiled twin.

The maths
---------
Write the state as the jet :math:`(q, v, a, \dddot q, \ddddot q)` and the time
derivative along motions as the operator

.. math:: D = \sum_c v_c X_c + \sum_c a_c \partial_{v_c} + \sum_c \dddot q_c \partial_{a_c} + \dots

where :math:`X_c f(q) = \tfrac{d}{d\epsilon} f(q \oplus \epsilon e_c)` is Pinocchio's
derivative along ``pin.integrate``. The k-th time derivative of a position is
:math:`D^k` of it. Its partials follow from the commutators
:math:`[\partial_{v^{(m)}}, D] = \partial_{v^{(m-1)}}`, :math:`[\partial_{v}, D] = X`
and :math:`[X_c, D] = \sum_e M_{ce}(v) X_e`, where :math:`M` is zero except inside
a Lie-group joint (free flyer, spherical, planar: there
:math:`M = (-\mathrm{ad}_{v_j})^T` of its algebra, because
:math:`[X_\xi, X_\eta] = X_{[\xi, \eta]}` for ``q (+) xi = q exp(xi)``). With
:math:`A D^k = \sum_i \binom{k}{i} D^{k-i} \mathrm{ad}^i(A)`,
:math:`\mathrm{ad}(A) = [A, D]`, and :math:`\mathrm{ad}^r(X) = P_r X`,
:math:`P_0 = I`, :math:`P_{r+1} = P_r M - \dot P_r` (block diagonal, per
Lie-group joint), a velocity-level quantity :math:`g = J v` (a point's velocity,
or a body's angular velocity, J its LOCAL_WORLD_ALIGNED Jacobian rows) has, for
the input of order m (0: q, 1: v, 2: a, 3: jerk, 4: snap) and k >= 1,

.. math:: \frac{\partial g^{(k-1)}}{\partial z_m} = [m \ge 1] \binom{k-1}{m-1} J^{(k-m)}
          + \sum_{r=0}^{k-1-m} \binom{k-1}{m+r} D^{k-1-m-r}\big(K P_r^T\big),\qquad
          K = X g = \dot J + J P_1^T - \begin{bmatrix} 0 \\ \omega \times J_\omega \end{bmatrix}

(the last term only in the angular rows: :math:`\omega` is not the derivative of
a function of q). For robots of one-dof joints this is
:math:`\binom{k}{m} J^{(k-m)}` for the linear rows of a point.

So everything comes from the Jacobian's time derivatives :math:`J^{(s)}`, s = 0..n.
Each column c of J is a direction :math:`d_c` fixed in a frame (a screw axis on
the step's parent, a column of :math:`A_c` on its child) with linear and angular
coefficients :math:`\alpha_c, \beta_c` at the step's child origin :math:`o_c`:

.. math:: J_c = \begin{bmatrix}\alpha_c d_c + \beta_c\, d_c \times (p - o_c) \\ \beta_c d_c\end{bmatrix},
          \qquad d_c^{(s+1)} = \sum_j \binom{s}{j}\, \omega_f^{(j)} \times d_c^{(s-j)}

(the Leibniz recursion of the tree pass, :mod:`mbkin.robot.tree`), with the
derivatives of p and :math:`o_c` from the forward pass (every frame slot,
intermediate ones of chained joints included).
"""

from __future__ import annotations

import time
from math import comb

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import _kernels
from .._validate import as_array
from ..errors import InputError, UnsupportedJointError
from ..kinematics import vector_derivatives
from ..rotation import skew
from . import tree as _tree

__all__ = ["MotionDerivatives", "PointSensitivity", "BodySensitivity"]

WRT = ("q", "v", "a", "jerk", "snap")
CHUNK = 4096  # samples per block of the numpy reference
LIE_FREE, LIE_SPHERICAL, LIE_PLANAR = 1, 2, 3


# --- the column table -----------------------------------------------------------------------

class Columns:
    """Every column of the Jacobian as a direction fixed in a frame (built once per robot).

    Attributes (one entry per column, ``nv`` of them, in v order)
    ----------
    carrier : (nv,) int      frame slot in which the direction d_c is fixed
    origin : (nv,) int       slot of the step's child (o_c, and the column's step)
    e : (nv, 3) float        d_c = A_carrier e_c
    alpha, beta : (nv,) float  linear / angular coefficients of d_c
    parent : (nslots,) int   parent slot of each slot (-1 for the world)
    lie : (nlie, 3) int      Lie-group joints: (kind, first v index, nv of the joint)
    """

    def __init__(self, steps, nslots, nv):
        self.nv, self.nslots = nv, nslots
        self.carrier = np.zeros(nv, dtype=np.int64)
        self.origin = np.zeros(nv, dtype=np.int64)
        self.e = np.zeros((nv, 3))
        self.alpha = np.zeros(nv)
        self.beta = np.zeros(nv)
        self.parent = np.full(nslots, -1, dtype=np.int64)
        seen = np.zeros(nv, dtype=bool)
        lie = []

        def put(c, carrier, origin, e, alpha, beta, name):
            if seen[c]:
                raise UnsupportedJointError(
                    f"joint {name!r}: v index {c} has two directions", joint=name, joint_type="?")
            seen[c] = True
            self.carrier[c], self.origin[c], self.e[c] = carrier, origin, e
            self.alpha[c], self.beta[c] = alpha, beta

        for st in steps:
            self.parent[st.out] = st.parent
            if st.kind == _tree.SCREW:
                put(st.iv, st.parent, st.out, st.KT[1], st.k_v, st.k_w, st.name)
                continue
            for terms, lin in ((st.terms_w, False), (st.terms_v, True)):
                for l, r, f in terms:
                    put(st.iv + r, st.out, st.out, np.eye(3)[l], f if lin else 0.0,
                        0.0 if lin else f, st.name)
            kind = {_tree.FREE: LIE_FREE, _tree.SPHERICAL: LIE_SPHERICAL,
                    _tree.PLANAR: LIE_PLANAR}.get(st.kind)
            if kind is not None:
                lie.append((kind, st.iv, st.nv))
        if not seen.all():
            raise UnsupportedJointError(
                f"the joint steps do not cover v indexes {np.flatnonzero(~seen).tolist()}",
                joint="?", joint_type="?")
        self.lie = np.array(lie, dtype=np.int64).reshape(-1, 3)

    def support(self, slot):
        """Boolean (nv,): the columns that move frame `slot` (its joint and its ancestors')."""
        on = np.zeros(self.nslots, dtype=bool)
        s = slot
        while s > 0:
            on[s] = True
            s = self.parent[s]
        return on[self.origin]


def lie_algebra_matrix(kind, w):
    r""":math:`M = (-\mathrm{ad}_w)^T` of a Lie-group joint, ``w`` (..., nvj) -> (..., nvj, nvj).

    :math:`[X_c, \sum_d w_d X_d] = \sum_e M_{ce} X_e`. Free flyer, w = [ν, ω] (body
    frame): :math:`M = [[\tilde\omega, 0], [\tilde\nu, \tilde\omega]]`; spherical:
    :math:`\tilde\omega`; planar, w = [νx, νy, ωz]:
    :math:`[[0, -ω, 0], [ω, 0, 0], [-ν_y, ν_x, 0]]`.
    """
    if kind == LIE_SPHERICAL:
        return skew(w)
    if kind == LIE_FREE:
        M = np.zeros(w.shape[:-1] + (6, 6))
        W = skew(w[..., 3:])
        M[..., :3, :3] = W
        M[..., 3:, 3:] = W
        M[..., 3:, :3] = skew(w[..., :3])
        return M
    M = np.zeros(w.shape[:-1] + (3, 3))
    M[..., 0, 1], M[..., 1, 0] = -w[..., 2], w[..., 2]
    M[..., 2, 0], M[..., 2, 1] = -w[..., 1], w[..., 0]
    return M


def lie_P(Ms, n):
    r"""``P[r][s]`` = :math:`P_r^{(s)}` for 1 <= r, r + s <= n, from ``Ms[i]`` = :math:`M(v^{(i)})`.

    :math:`P_1 = M`, :math:`P_{r+1}^{(s)} = \sum_t \binom{s}{t} P_r^{(t)} M^{(s-t)} - P_r^{(s+1)}`
    (:math:`M^{(i)} = M(v^{(i)})`, M being linear in v; levels above n - 1 are not needed).
    """
    P = {1: [Ms[s] for s in range(n)]}
    for r in range(1, n):
        P[r + 1] = [sum(comb(s, t) * (P[r][t] @ Ms[s - t]) for t in range(s + 1)) - P[r][s + 1]
                    for s in range(n - r)]
    return P


# --- the numpy reference --------------------------------------------------------------------

def _slot_arrays(fwd, idx):
    # slots idx (any shape) of the all-slot forward arrays, world = slot 0 -> pos, rot, lin, ang
    pos, rot, lin, ang = fwd
    idx = np.asarray(idx)
    world = idx == 0
    j = np.where(world, 1, idx) - 1
    P, R, L, W = pos[:, j], rot[:, j], lin[:, j], ang[:, j]
    if world.any():
        P, R, L, W = P.copy(), R.copy(), L.copy(), W.copy()
        P[:, world], L[:, world], W[:, world] = 0.0, 0.0, 0.0
        R[:, world] = np.eye(3)
    return P, R, L, W


def _fixed_derivatives(R, W, v_local):
    # (..., n, 3): derivatives of the world vector R v_local fixed in a frame of angular levels W
    if W.shape[-2] == 0:
        return np.zeros(W.shape[:-2] + (0, 3))
    return vector_derivatives(R, W, np.broadcast_to(v_local, R.shape[:-1]))


def _levels(P, L):
    # position and its derivatives stacked: (..., n + 1, 3)
    return np.concatenate([P[..., None, :], L], axis=-2)


def point_jacobians(cols, fwd, slot, s_body, n):
    """Time derivatives of the Jacobian of a point fixed in `slot`, numpy, sample-major.

    Parameters
    ----------
    cols : Columns
    fwd : (pos, rot, lin, ang) of every slot 1..nslots-1, (N, ns-1, ...), order n
    slot : int
    s_body : (N, 3) point in the slot's frame
    n : int

    Returns
    -------
    J : (N, n + 1, 6, nv), levels 0..n: [linear at the point; angular], world
    p : (N, n + 1, 3) the point and its derivatives
    w : (N, n, 3) the angular velocity of `slot` and its derivatives
    """
    N = s_body.shape[0]
    nv = cols.nv
    Pb, Rb, Lb, Wb = _slot_arrays(fwd, np.array([slot]))
    Pb, Rb, Lb, Wb = Pb[:, 0], Rb[:, 0], Lb[:, 0], Wb[:, 0]
    u = np.einsum("nij,nj->ni", Rb, s_body)  # (N, 3) offset, world
    p = _levels(Pb + u, Lb + _fixed_derivatives(Rb, Wb, s_body))  # (N, n + 1, 3)
    on = np.flatnonzero(cols.support(slot))
    J = np.zeros((N, n + 1, 6, nv))
    if on.size:
        _, Rc, _, Wc = _slot_arrays(fwd, cols.carrier[on])
        Po, _, Lo, _ = _slot_arrays(fwd, cols.origin[on])
        d0 = np.einsum("nkij,kj->nki", Rc, cols.e[on])  # (N, C, 3)
        d = _levels(d0, _fixed_derivatives(Rc, Wc, cols.e[on]))  # (N, C, n + 1, 3)
        rel = p[:, None] - _levels(Po, Lo)  # (N, C, n + 1, 3): p - o_c
        al, be = cols.alpha[on][:, None], cols.beta[on][:, None]
        for s in range(n + 1):
            tw = sum(comb(s, t) * np.cross(d[:, :, t], rel[:, :, s - t]) for t in range(s + 1))
            J[:, s, :3, on] = np.moveaxis(al * d[:, :, s] + be * tw, 1, 0)
            J[:, s, 3:, on] = np.moveaxis(be * d[:, :, s], 1, 0)
    return J, p, Wb


def partials(cols, fwd, V, slot, s_body, n, rows):
    """All partials of a point (rows 3) or of a frame origin + angular velocity (rows 6).

    Returns
    -------
    Jd : (max(n, 1), N, rows, nv)  J, J', .., J^(n-1)
    G : (n (n + 1) / 2, N, rows, nv)  d x^(k) / d z_m for 1 <= k <= n, m < k, at
        index k (k - 1) / 2 + m; (k, m = k) is J and m > k zero (not stored)
    """
    N = s_body.shape[0]
    Jd, G = empty_outputs(N, n, rows, cols.nv)
    for lo in range(0, N, CHUNK):
        hi = min(lo + CHUNK, N)
        sub = tuple(x[lo:hi] for x in fwd)
        Jc, Gc = _partials_block(cols, sub, [x[lo:hi] for x in V], slot, s_body[lo:hi], n, rows)
        Jd[:, lo:hi] = Jc
        G[:, lo:hi] = Gc
    return Jd, G


def empty_outputs(N, n, rows, nv):
    """Uninitialised Jd (max(n, 1), N, rows, nv) and G (n (n + 1) / 2, N, rows, nv).

    Views of one allocation, as :func:`mbkin.robot.tree.empty_outputs` (large blocks get
    huge pages: fewer page faults for fresh results).
    """
    a, b = max(n, 1), n * (n + 1) // 2
    block = np.empty((a + b) * N * rows * nv)
    size = a * N * rows * nv
    return block[:size].reshape(a, N, rows, nv), block[size:].reshape(b, N, rows, nv)


def _partials_block(cols, fwd, V, slot, s_body, n, rows):
    J, _, w = point_jacobians(cols, fwd, slot, s_body, n)  # (B, n+1, 6, nv)
    B, nv = s_body.shape[0], cols.nv
    K = np.empty((B, n, 6, nv))
    for u in range(n):  # K^(u) = J^(u+1) - [0; sum_t C(u, t) w^(t) x J_w^(u-t)]
        K[:, u] = J[:, u + 1]
        for t in range(u + 1):
            K[:, u, 3:] -= comb(u, t) * np.cross(w[:, t, :, None], J[:, u - t, 3:], axis=1)
    on = cols.support(slot)
    H = {}  # (r, t) -> {joint: (B, 6, nvj)} the Lie-group terms D^t(K P_r^T), r >= 1
    lies = [(kind, iv, m) for kind, iv, m in cols.lie if on[iv]]
    Ps = []
    for kind, iv, m in lies:
        c = slice(iv, iv + m)
        Ms = [lie_algebra_matrix(kind, V[i][:, c]) for i in range(n)]
        P = lie_P(Ms, n)
        Ps.append(P)
        J_c = J[:, :, :, c].copy()
        for u in range(n):  # K += sum_t C(u, t) J^(t) P_1^(u-t)^T
            K[:, u, :, c] += sum(comb(u, t) * (J_c[:, t] @ np.swapaxes(P[1][u - t], -1, -2))
                                 for t in range(u + 1))
    for (_, iv, m), P in zip(lies, Ps):
        c = slice(iv, iv + m)
        for r in range(1, n):
            for t in range(n - r):
                H.setdefault((r, t), {})[iv] = (
                    c, sum(comb(t, u) * (K[:, u, :, c] @ np.swapaxes(P[r][t - u], -1, -2))
                           for u in range(t + 1)))
    Jd = np.moveaxis(J[:, :max(n, 1), :rows], 1, 0)
    G = np.empty((n * (n + 1) // 2, B, rows, nv))
    for k in range(1, n + 1):
        for m in range(k):
            g = comb(k - 1, m) * K[:, k - 1 - m, :rows]
            if m >= 1:
                g = g + comb(k - 1, m - 1) * J[:, k - m, :rows]
            for r in range(1, k - m):
                for c, h in H.get((r, k - 1 - m - r), {}).values():
                    g[:, :, c] += comb(k - 1, m + r) * h[:, :rows]
            G[k * (k - 1) // 2 + m] = g
    return Jd, G


# --- kernel choice --------------------------------------------------------------------------

def kernel():
    """The compiled twin :mod:`mbkin._kernels.sensitivity`, or None: :func:`mbkin._kernels.compiled` decides."""
    return _kernels.compiled("sensitivity")


def partials_compiled(kern, cols, fwd, V, slot, s_body, n, rows):
    """The outputs of :func:`partials` from the compiled twin `kern`."""
    pos, rot, lin, ang = (np.ascontiguousarray(x) for x in fwd)
    N, nv = s_body.shape[0], cols.nv
    on_mask = cols.support(slot)
    on = np.flatnonzero(on_mask).astype(np.int64)
    lie = np.ascontiguousarray(cols.lie[on_mask[cols.lie[:, 1]]], dtype=np.int64)
    Vs = np.ascontiguousarray(np.stack(V)) if n else np.zeros((1, N, nv))
    Jd, G = empty_outputs(N, n, rows, nv)
    kern.partials_kernel(pos, rot, lin, ang, Vs, int(n), int(slot),
                         np.ascontiguousarray(s_body, dtype=float), int(rows), on, cols.carrier,
                         cols.origin, cols.e, cols.alpha, cols.beta, lie, Jd, G)
    return Jd, G


def _compute(robot, fwd, V, slot, s_body, n, rows):
    cols = _columns(robot)
    kern = kernel()
    if kern is None:
        Jd, G = partials(cols, fwd, V, slot, s_body, n, rows)
    else:
        Jd, G = partials_compiled(kern, cols, fwd, V, slot, s_body, n, rows)
    mm = robot.mimic_map
    if mm is not None:  # columns of the full tree -> of the mimic model: d/dz = d/dz_full E
        Jd, G = Jd @ mm.E, G @ mm.E
    return Jd, G


def _columns(robot):
    c = getattr(robot, "_sens_columns", None)
    if c is None:
        mm = robot.mimic_map
        c = Columns(robot._steps, robot._nslots, robot.nv if mm is None else mm.nv_full)
        robot._sens_columns = c
    return c


def _forward_all(robot, qf, V):
    # the forward pass over every frame slot 1..nslots-1 (bodies first, then the intermediate
    # frames of chained joints)
    ns = robot._nslots
    kern = _kernels.compiled("tree")
    if kern is None:
        return _tree.forward(robot._steps, ns, ns - 1, qf, V)
    if robot._packed is None:
        robot._packed = _tree.pack(robot._steps)
    return _tree.forward_compiled(kern, robot._packed, ns - 1, qf, V)


# --- the public objects ---------------------------------------------------------------------

def motion_derivatives(robot, q: ArrayLike, v: ArrayLike | None, a: ArrayLike | None = None,
                       jerk: ArrayLike | None = None,
                       snap: ArrayLike | None = None) -> MotionDerivatives:
    """See :meth:`mbkin.robot.Robot.motion_derivatives`."""
    from .model import RobotMotion

    batch, arrs = robot._inputs(q, v, a, jerk, snap)
    N = int(np.prod(batch, dtype=int))
    qf = np.ascontiguousarray(arrs[0]).reshape(N, robot.nq)
    V = [np.ascontiguousarray(x).reshape(N, robot.nv) for x in arrs[1:]]
    if robot.mimic_map is not None:  # the full tree's coordinates (see mbkin.robot.mimic)
        qf, V = robot.mimic_map.expand(qf, V)
    fwd = _forward_all(robot, qf, V)
    nb = len(robot.bodies)
    mo = RobotMotion(robot, batch, *(x[:, :nb] for x in fwd))
    return MotionDerivatives(robot, mo, fwd, V)


class MotionDerivatives:
    """Partial derivatives of a robot's motion; made by :meth:`Robot.motion_derivatives`.

    Attributes
    ----------
    motion : RobotMotion
        The motion of the same inputs.
    order : int
        Number of time derivatives given (1 velocity .. 4 snap).
    batch_shape : tuple
    """

    def __init__(self, robot, motion, fwd, V):
        self.robot = robot
        self.motion = motion
        self._fwd, self._V = fwd, V

    @property
    def order(self) -> int:
        """Number of time derivatives given (1 velocity .. 4 snap)."""
        return self.motion.order

    @property
    def batch_shape(self) -> tuple:
        """The broadcast leading dimensions of the inputs."""
        return self.motion.batch_shape

    def _offset(self, p, R, offset):
        # offset (..., 3) in the frame -> (N, 3) in the joint frame
        s = as_array(offset, "offset", (3,))
        b = self.batch_shape
        try:
            s = np.broadcast_to(s, b + (3,))
        except ValueError:
            raise InputError(f"offset: expected shape (3,) or one that broadcasts to the motion's "
                             f"batch {b + (3,)}, got {s.shape}") from None
        return np.ascontiguousarray((p + s @ R.T).reshape(-1, 3))

    def point(self, frame_name: str, offset: ArrayLike = (0.0, 0.0, 0.0)) -> PointSensitivity:
        """Sensitivities of a point fixed in a frame.

        Parameters
        ----------
        frame_name : str
            A Pinocchio frame (or body/joint) name.
        offset : array-like, shape (3,) or (..., 3) broadcasting to the batch
            The point in that frame's axes, [m].

        Returns
        -------
        PointSensitivity
            ``partial(k, wrt)`` (..., 3, nv) of the point's world r^(k) [m/s^k per unit of wrt].

        Raises
        ------
        InputError
            Unknown frame name, or an offset that does not broadcast to the batch.
        """
        j, p, R = self.motion._frame_parts(frame_name)
        return PointSensitivity(self, j, self._offset(p, R, offset))

    def frame(self, frame_name: str) -> BodySensitivity:
        """Sensitivities of a Pinocchio frame: its origin (linear rows) and its angular rows.

        Parameters
        ----------
        frame_name : str
            A name of ``robot.model.frames`` (as :meth:`RobotMotion.frame`).

        Returns
        -------
        BodySensitivity
            ``partial(k, wrt)`` (..., 6, nv): rows [origin's r^(k); omega^(k-1)], world.

        Raises
        ------
        InputError
            Unknown frame name (the message lists the closest names).
        """
        j, p, _ = self.motion._frame_parts(frame_name)
        return BodySensitivity(self, j, self._offset(p, np.eye(3), np.zeros(3)))

    def body(self, name_or_joint_id) -> BodySensitivity:
        """Sensitivities of a body: its joint frame (``data.oMi``) or a link's BODY frame.

        Parameters
        ----------
        name_or_joint_id : str or int
            A joint name or id (1 .. njoints - 1), or a link name (as :meth:`RobotMotion.body`).

        Returns
        -------
        BodySensitivity
            ``partial(k, wrt)`` (..., 6, nv): rows [origin's r^(k); omega^(k-1)], world.

        Raises
        ------
        InputError
            Unknown name or id out of range (the message names ``name_or_joint_id``).
        """
        import pinocchio as pin

        mo = self.motion
        j = mo._joint_id(name_or_joint_id)  # an id: checked; a name: None
        if j is None:
            name = str(name_or_joint_id)
            model = self.robot.model
            if name in self.robot.bodies:
                j = model.getJointId(name)
            elif any(f.name == name and f.type == pin.FrameType.BODY for f in model.frames):
                return self.frame(name)
            else:
                mo.body(name_or_joint_id)  # raises the InputError naming the closest names
                raise InputError(f"name_or_joint_id: unknown body {name!r}")
        return BodySensitivity(self, j, np.zeros((int(np.prod(self.batch_shape, dtype=int)), 3)))

    def __repr__(self):
        return (f"MotionDerivatives({self.robot.name!r}, batch_shape={self.batch_shape}, "
                f"order={self.order})")


class _Sensitivity:
    _ROWS = 3

    def __init__(self, owner, slot, s_body):
        self._owner = owner
        n = owner.order
        self._Jd, self._G = _compute(owner.robot, owner._fwd, owner._V, int(slot), s_body, n,
                                     self._ROWS)
        for x in (self._Jd, self._G):  # partial() hands out views (J is shared): read-only
            x.flags.writeable = False

    @property
    def order(self) -> int:
        """Number of time derivatives given (1 velocity .. 4 snap)."""
        return self._owner.order

    @property
    def batch_shape(self) -> tuple:
        """The broadcast leading dimensions of the inputs."""
        return self._owner.batch_shape

    def _shape(self, x):
        return x.reshape(self.batch_shape + x.shape[1:])

    def partial(self, k: int, wrt: str) -> NDArray[np.float64]:
        """Partial derivative of the k-th time derivative with respect to an input.

        Parameters
        ----------
        k : int
            0 .. order: 0 position (for a frame: its origin, and the orientation as
            the LOCAL_WORLD_ALIGNED Jacobian's angular rows), 1 velocity, .., 4 snap.
        wrt : str
            ``"q"`` (along ``pin.integrate(q, dq)``, dq in the tangent space), ``"v"``,
            ``"a"``, ``"jerk"`` or ``"snap"``; the other inputs held fixed.

        Returns
        -------
        ndarray, shape (..., rows, nv)
            rows 3 for a point (world components); 6 for a frame, [linear of the
            origin, angular], world components, the angular rows of order k >= 1
            being those of :math:`\\omega^{(k-1)}`. Zeros when the k-th derivative
            does not depend on `wrt`.
        """
        n = self.order
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or not 0 <= k <= n:
            raise InputError(f"k: expected an integer order in 0..{n} (the order of the inputs "
                             f"given), got {k!r}")
        if wrt not in WRT:
            raise InputError(f"wrt: expected one of {', '.join(WRT)}, got {wrt!r}")
        m, k = WRT.index(wrt), int(k)
        if m > k:
            return np.zeros(self.batch_shape + self._Jd.shape[2:])
        if m == k:
            return self._shape(self._Jd[0])
        return self._shape(self._G[k * (k - 1) // 2 + m])

    @property
    def jacobian(self) -> NDArray[np.float64]:
        """The LOCAL_WORLD_ALIGNED Jacobian (..., rows, nv) (= ``partial(0, "q")``)."""
        return self._shape(self._Jd[0])

    @property
    def jacobian_derivatives(self) -> NDArray[np.float64]:
        """(..., order, rows, nv): [J, J', J'', J'''][:order], time derivatives of the Jacobian."""
        n = self.order
        x = np.moveaxis(self._Jd[:n], 0, 1)
        return x.reshape(self.batch_shape + x.shape[1:])


class PointSensitivity(_Sensitivity):
    """Partials of a point's position .. snap (3 rows, world); see :meth:`partial`."""

    _ROWS = 3


class BodySensitivity(_Sensitivity):
    """Partials of a frame's origin and angular motion (6 rows: linear, angular; world)."""

    _ROWS = 6


# --- speed (for mbkin bench) ----------------------------------------------------------------

def _deepest_slot(robot):
    cols = _columns(robot)
    nb = len(robot.bodies)
    return max(range(1, nb + 1), key=lambda j: (int(cols.support(j).sum()), j))


def sensitivity_bench(robot, samples: int = 4000, repeat: int = 5, seed: int = 0,
                      timer=None) -> dict:
    """Time every partial of one point at all orders against the order-4 forward pass.

    Parameters
    ----------
    robot : Robot
    samples : int
        Random states (q, v, a, jerk, snap), evaluated in one call each.
    repeat : int
        Best of `repeat` (after a warm-up call).
    timer : callable, optional
        ``timer(fn, repeat) -> seconds`` (e.g. :func:`mbkin.bench.best_time`); default:
        the best of `repeat` ``time.perf_counter`` measurements after one warm-up.

    Returns
    -------
    dict
        ``robot``, ``samples``, ``nv``, ``body`` (the point's body: the one with most
        joints above it; the point is 0.1 m off its origin), ``kernel`` (``"compiled"`` or
        ``"numpy"``) and ns per sample: ``forward`` (``robot.motion`` at order 4, every
        body), ``derivatives`` (``motion_derivatives``, the forward pass of every frame
        slot), ``point`` (``.point``: its Jacobian's derivatives and all partials),
        ``frame`` (``.body``: 6 rows), ``all_partials`` (``motion_derivatives`` +
        ``point`` + ``partial(k, wrt)`` for every k and wrt) and ``ratio`` =
        all_partials / forward (the issue's goal: <= 4, limit 10).
    """
    from . import reference as _ref

    if timer is None:
        def timer(fn, rep):
            fn()
            best = float("inf")
            for _ in range(max(1, int(rep))):
                t0 = time.perf_counter()
                fn()
                best = min(best, time.perf_counter() - t0)
            return best

    X = _ref.random_state(robot.model, np.random.default_rng(seed), (int(samples),))
    j = _deepest_slot(robot)
    off = (0.0, 0.0, 0.1)

    def everything():
        ps = motion_derivatives(robot, *X).point(robot.bodies[j - 1], off)
        for k in range(5):
            for wrt in WRT:
                ps.partial(k, wrt)

    sens = motion_derivatives(robot, *X)
    out = {
        "forward": timer(lambda: robot.motion(*X), repeat),
        "derivatives": timer(lambda: motion_derivatives(robot, *X), repeat),
        "point": timer(lambda: sens.point(robot.bodies[j - 1], off), repeat),
        "frame": timer(lambda: sens.body(j), repeat),
        "all_partials": timer(everything, repeat),
    }
    ns = {k: v * 1e9 / max(int(samples), 1) for k, v in out.items()}
    return dict(robot=robot.name, samples=int(samples), nv=robot.nv, body=robot.bodies[j - 1],
                kernel="numpy" if kernel() is None else "compiled", **ns,
                ratio=out["all_partials"] / out["forward"])
