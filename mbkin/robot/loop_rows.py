r"""The loop rows of a robot evaluated over blocks of samples (used by :mod:`.closure`).

- :class:`JointColumns`: the bodies' joint Jacobians :math:`x = J_x(q) v`
  ([r_dot world, omega local]) from the tree's forward kinematics;
- :class:`LoopRows`: the primitives of all loops (built by
  :func:`mbkin.constraints.joints.joint_primitives`, evaluated by
  :mod:`mbkin.constraints.primitives`), replicated over S samples;
- :class:`RowBlock`: one block of configurations: the residual, the dense
  :math:`\Phi_\pi` of each sample, the right-hand sides of order k.
"""

from __future__ import annotations

import numpy as np

from ..constraints.primitives import (
    PRIMITIVES,
    BodyState,
    Distance,
    Dot2,
    Evaluation,
    Point,
    VectorTable,
    rotational,
)
from .integrate import Integrator

__all__ = ["JointColumns", "LoopRows", "RowBlock", "body_state", "forward_bodies"]

_KIND_ORDER = ("point", "dot1", "dot2", "distance", "angle")


class JointColumns:
    r"""The bodies' joint Jacobians x = J_x(q) v, (S, nb, 6, nv): [r_dot world, omega local].

    For joints whose motion subspace is constant in the joint frame (revolute,
    prismatic, continuous, spherical, free-flyer, translation), column c of joint j
    is the twist :math:`(\omega_c, v_c) = R_j S_c` at the joint origin :math:`r_j`,
    carried to each body b it moves: :math:`\dot r_b = v_c + \omega_c \times (r_b - r_j)`,
    :math:`\omega'_b = R_b^T \omega_c`; other joints: the velocity level of
    ``robot.motion`` at unit velocities (one evaluation per column).
    """

    _CONSTANT = Integrator._VECTOR | {"JointModelSpherical", "JointModelFreeFlyer",
                                       "JointModelRUBX", "JointModelRUBY", "JointModelRUBZ",
                                       "JointModelRevoluteUnboundedUnaligned"}

    def __init__(self, robot, bodies):
        import pinocchio as pin

        model = robot.model
        self.robot = robot
        self.bodies = bodies                                     # the bodies wanted (indices)
        self.fast = all(model.joints[i].shortname() in self._CONSTANT
                        for i in range(1, model.njoints))
        if not self.fast:
            return
        q0 = pin.neutral(model)
        nb, nv = model.njoints - 1, model.nv
        self.J = np.empty(nv, dtype=np.intp)                     # body (joint - 1) of each column
        self.S = np.empty((nv, 6))                               # its subspace, joint frame
        self.mask = np.zeros((nb, 1, nv))                        # column c moves body b
        for i in range(1, model.njoints):
            jm = model.joints[i]
            jd = jm.createData()
            jm.calc(jd, q0)
            sl = slice(jm.idx_v, jm.idx_v + jm.nv)
            self.J[sl] = i - 1
            self.S[sl] = np.array(jd.S).reshape(6, jm.nv).T
        for i in range(1, model.njoints):
            for j in model.supports[i][1:]:
                jm = model.joints[j]
                self.mask[i - 1, 0, jm.idx_v:jm.idx_v + jm.nv] = 1.0
        self.mask = self.mask[bodies]

    def __call__(self, qf):
        """Positions r (S, nb, 3), rotations R (S, nb, 3, 3) of the wanted bodies and Xg
        (S nb + 1, 6, nv): their joint Jacobians, sample after sample, with a zero block (the
        ground) last."""
        S, nv = len(qf), self.robot.nv
        nb, nball = len(self.bodies), self.robot.model.njoints - 1
        Xg = np.empty((S * nb + 1, 6, nv))
        Xg[-1] = 0.0
        X = Xg[:-1].reshape(S, nb, 6, nv)
        if not self.fast:
            _, x = self.robot.motion(np.repeat(qf, nv, axis=0),
                                     np.tile(np.eye(nv), (S, 1))).cartesian()
            X[:] = x.reshape(S, nv, nball, 6)[:, :, self.bodies].transpose(0, 2, 3, 1)
            bm = self.robot.motion(qf).bodies
            return bm.position[:, self.bodies], bm.rotation[:, self.bodies], Xg
        rall, Rall = forward_bodies(self.robot, qf)[:2]                         # every body
        r, R = rall[:, self.bodies], Rall[:, self.bodies]                 # (S, nb, 3), (S, nb, 3, 3)
        RJ = Rall[:, self.J]                                              # (S, nv, 3, 3)
        w = (RJ @ self.S[:, 3:, None])[..., 0]                            # world omega_c (S, nv, 3)
        vo = (RJ @ self.S[:, :3, None])[..., 0]                           # at the joint origin
        rj = rall[:, self.J]
        # velocity of the point at the world origin: v_O = v_o - w x r_j
        vO = vo - np.cross(w, rj)
        m = self.mask[:, 0]                                               # (nb, nv)
        wx, wy, wz = (w[None, :, :, k].transpose(1, 0, 2) for k in range(3))   # (S, 1, nv)
        rx, ry, rz = (r[:, :, k, None] for k in range(3))                  # (S, nb, 1)
        X[:, :, 0] = (vO[:, None, :, 0] + wy * rz - wz * ry) * m
        X[:, :, 1] = (vO[:, None, :, 1] + wz * rx - wx * rz) * m
        X[:, :, 2] = (vO[:, None, :, 2] + wx * ry - wy * rx) * m
        Rt = R.transpose(0, 1, 3, 2).reshape(S, nb * 3, 3)
        X[:, :, 3:] = (Rt @ w.transpose(0, 2, 1)).reshape(S, nb, 3, nv) * m[:, None]   # R_b^T w
        return r, R, Xg


class LoopRows:
    """The primitives of all loops, replicated over S samples (body b of sample s: s nb + b)."""

    def __init__(self, specs, nb, m):
        self.specs, self.nb, self.m = specs, nb, m
        self._blocks = {}

    def block(self, S):
        if S not in self._blocks:
            if len(self._blocks) > 24:
                self._blocks.clear()
            self._blocks[S] = self._make(S)
        return self._blocks[S]

    def places(self, S):
        """Per primitive of block S: flat indices into the dense (S, m, 6 (nb + 1)) Jacobian
        of its rotational entries (3, R, 2, N) and translational ones (3, R, 2, N), and the
        constant translational values of point rows (or None)."""
        key = ("places", S)
        if key not in self._blocks:
            nb, m = self.nb, self.m
            out = []
            for P in self.block(S)[1]:
                R = P.rows
                sample = (P.row // m)                                # (N,)
                local = np.where(P.B == S * nb, nb, P.B - sample * nb)   # (2, N), ground: nb
                row = P.rowidx if R > 1 else P.rowidx[None]          # (R, N)
                base = row[:, None, :] * (6 * (nb + 1)) + 6 * local[None]     # (R, 2, N)
                c = np.arange(3)[:, None, None, None]
                irot = (base[None] + 3 + c).ravel()
                itrans = (base[None] + c).ravel()
                sign = None
                if isinstance(P, Point):
                    # row c of a point block: +e_c on side i, -e_c on side j
                    eye = np.eye(3)[:, :, None, None] * np.array([1.0, -1.0])[None, None, :, None]
                    sign = np.broadcast_to(eye, (3, 3, 2, P.n)).ravel()
                out.append((irot, itrans, sign))
            self._blocks[key] = out
        return self._blocks[key]

    def _make(self, S):
        nb, m = self.nb, self.m
        ground = S * nb
        by_kind = {k: [] for k in _KIND_ORDER}
        for s in range(S):
            for kind, spec in self.specs:
                d = dict(spec)
                d["row"] = spec["row"] + s * m
                d["bi"] = ground if spec["bi"] < 0 else spec["bi"] + s * nb
                d["bj"] = ground if spec["bj"] < 0 else spec["bj"] + s * nb
                by_kind[kind].append(d)
        table = VectorTable()
        prims = [PRIMITIVES[k](v, table) for k, v in by_kind.items() if v]
        table.freeze()
        for P in prims:
            P.bind(table)
        offsets = any(isinstance(P, (Dot2, Distance)) for P in prims)
        return table, prims, offsets


def body_state(r, R):
    """The primitives' body state at order 0 from positions (n, 3) and rotations (n, 3, 3).

    The same fields as ``BodyState(Q, None, 0)`` (component first, the ground last), taken
    from the rotations themselves instead of Euler parameters converted from them.
    """
    n = len(r)
    st = BodyState.__new__(BodyState)
    A = np.empty((3, 3, n + 1))
    A[:, :, :n] = R.transpose(1, 2, 0)
    A[:, :, n] = np.eye(3)
    S = np.empty((1, 3, n + 1))
    S[0, :, :n] = r.T
    S[0, :, n] = 0.0
    st.nb, st.order, st.A, st.S, st.r = n, 0, A, S, S[0]
    st.n2 = np.ones(n + 1)
    st.p = np.zeros((4, n + 1))
    st.p[0] = 1.0
    st.W = np.empty((0, 3, n + 1))
    return st


class RowBlock:
    """The loop rows at one block of configurations: residual, and Phi_pi on demand."""

    def __init__(self, rows, S, r, R):
        self.rows, self.S = rows, S
        self.table, self.prims, self.offsets = rows.block(S)
        self.st = body_state(r.reshape(-1, 3), R.reshape(-1, 3, 3))
        self._ev = Evaluation(self.st, self.table, 0, self.offsets)
        self.residual = self._scatter([P.residual(self._ev, 0.0) for P in self.prims])  # (S, m)
        self._dense = None

    def _scatter(self, values):
        out = np.empty(self.S * self.rows.m)
        for P, v in zip(self.prims, values):
            out[P.rowidx] = v
        return out.reshape(self.S, self.rows.m)

    def apply(self, X):
        """Phi_pi X for body columns X: (S, nb, 6, w), or (S nb + 1, 6, w) with the ground
        last (ignored); returns (S, m, w)."""
        S, nb = self.S, self.rows.nb
        w = X.shape[-1]
        Xs = X[:S * nb] if X.ndim == 3 else X
        return self.dense() @ Xs.reshape(S, 6 * nb, w)

    def dense(self):
        """Phi_pi of each sample as a dense (S, m, 6 nb) array (columns [dr_b, dpi'_b] per
        body), filled once from the primitives' entries."""
        if self._dense is None:
            S, nb, m = self.S, self.rows.nb, self.rows.m
            D = np.zeros(S * m * 6 * (nb + 1))                      # + a ground block, dropped
            for P, (irot, itrans, sign) in zip(self.prims, self.rows.places(S)):
                kind, V, trans = P.jacobian(self._ev)
                D[irot] = rotational(kind, V, self.st.A, P.B).ravel()   # (3, R, 2, N)
                if trans is not None:
                    D[itrans] = trans.ravel()
                elif sign is not None:                             # point rows: [I, -I]
                    D[itrans] = sign
            self._dense = D.reshape(S, m, 6 * (nb + 1))[:, :, :6 * nb]
        return self._dense

    def rhs(self, Q, x, k):
        """rhs_k (S, m) from absolute coordinates Q (S, nb, 7) and levels x (S, nb, >= k-1, 6)."""
        st = BodyState(Q.reshape(-1, 7), x.reshape(-1, x.shape[-2], 6), k)
        ev = Evaluation(st, self.table, k, point_levels=k if self.offsets else 0)
        return self._scatter([P.rhs(ev, k, 0.0) for P in self.prims])


def forward_bodies(robot, q, *levels):
    """The tree's forward kinematics of checked inputs q (N, nq), levels (N, nv) each:
    positions (N, nb, 3), rotations (N, nb, 3, 3), linear and angular (N, nb, n, 3), world
    (``robot.motion`` without its input checks: the closure's arrays are its own)."""
    return robot._forward(np.ascontiguousarray(q), [np.ascontiguousarray(x) for x in levels])
