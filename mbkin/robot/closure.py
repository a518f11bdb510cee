r"""Closed chains in joint coordinates: the loops of a robot, passive joints from actuated ones, to snap.

A robot's loops (:mod:`.loops`: MJCF ``connect``/``weld`` equalities and
``robot.add_loop``) are joints of mbkin's library between two bodies of the
Pinocchio tree. Their rows :math:`\Phi(q) = 0` are the primitives of
:mod:`mbkin.constraints.primitives` built by :func:`mbkin.constraints.joints.joint_primitives`
(the rows of :class:`~mbkin.Mechanism`, one implementation of each joint's
equations), evaluated on the bodies' absolute coordinates from
``robot.motion(...).cartesian()``. With :math:`x_b = [\dot r_b, \omega'_b]`
the velocity level of body b and :math:`x = J_x(q)\, v` (the bodies' joint
Jacobians, columns from ``robot.motion`` at unit velocities):

.. math:: \Phi_q = \Phi_\pi J_x \quad (m \times n_v), \qquad
          \Phi_q\, u^{(k)} = \text{rhs}_k - \Phi_\pi\, x^{(k)}\big|_{u^{(k)} = 0},

where :math:`u^{(k)}` is the k-th level of the joint velocities (v, a, jerk, snap:
``v^(k-1)``), :math:`\text{rhs}_k` the primitives' right-hand side of order k
(from the lower levels) and :math:`x^{(k)}|_{u^{(k)}=0}` the bodies' level k with
the unknown (passive) top level set to zero: each level is linear in the passive
entries once the lower levels are known. Positions: Newton on the configuration
manifold, :math:`q \leftarrow q \oplus \delta` (``pin.integrate``, batched here
for the usual joint types and checked against it), passive entries only.

Linear algebra, per sample, on the passive columns :math:`\Phi_p`: a truncated SVD at the rank found once at the first solved
configuration (redundant rows: least squares on all rows, exact when they are
consistent, :class:`~mbkin.errors.RedundantConstraintWarning` once; coordinates
the loops leave free, as the spin of a rod between a ball joint and a ``connect``:
minimum norm, i.e. no motion along them, :class:`FreeMotionWarning` once, naming
them); a configuration where a further singular value collapses is singular
(:class:`~mbkin.SingularConfigurationError`). Samples are batched: along a
trajectory, blocks of samples are predicted from the last solved one (to first
order in the actuated displacement) and solved together, the block shrinking to
one sample when a correction is not small against the predicted step, so each
sample is solved from the previous one.
"""

from __future__ import annotations

import warnings

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import as_array
from ..constraints.joints import joint_primitives as _build_joint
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
from ..errors import (
    AssemblyError,
    InputError,
    RedundantConstraintWarning,
    SingularConfigurationError,
)
from ..kinematics import _angular_to_local

__all__ = ["Closure", "FreeMotionWarning", "TOLERANCE", "MAX_ITERATIONS", "RANK_RTOL",
           "SINGULAR_RTOL", "choose_actuated", "closure_bench", "demo_motion"]

TOLERANCE = 1e-12        # Newton stops at max |Phi_i| <= TOLERANCE (rows in [m] or unitless)
MAX_ITERATIONS = 30
RANK_RTOL = 1e-9         # singular values below RANK_RTOL * s_max at the first solve: rank lost
SINGULAR_RTOL = 1e-7     # afterwards: the r-th singular value below this relative size: singular
                         # (1e-7: the normal matrix squares it; as analysis' normal-equations path)
_KIND_ORDER = ("point", "dot1", "dot2", "distance", "angle")
_MAX_BLOCK = 256
_CONSISTENCY = 1e-8     # |J u - b| allowed at a derivative level, relative to 1 + |b| + |u|
_ORDER_NAMES = ("v_act", "a_act", "jerk_act", "snap_act")


class FreeMotionWarning(UserWarning):
    """The loops leave some passive coordinates free (e.g. a rod's spin); they get no motion."""


# --- batched pin.integrate for the usual joint types ------------------------------------------

def _quat_mul(a, b):
    # [x, y, z, w] products, (..., 4)
    av, aw, bv, bw = a[..., :3], a[..., 3:], b[..., :3], b[..., 3:]
    return np.concatenate([aw * bv + bw * av + np.cross(av, bv),
                           aw * bw - np.sum(av * bv, axis=-1, keepdims=True)], axis=-1)


def _exp_quat(w):
    # rotation vector (..., 3) -> unit quaternion [x, y, z, w]
    th = np.linalg.norm(w, axis=-1, keepdims=True)
    half = 0.5 * th
    small = th < 1e-8
    s = np.where(small, 0.5 - th * th / 48.0, np.sin(half) / np.where(small, 1.0, th))
    return np.concatenate([s * w, np.cos(half)], axis=-1)


def _quat_rotate(q, v):
    # rotate v (..., 3) by unit quaternion q [x, y, z, w]
    u, w = q[..., :3], q[..., 3:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def _se3_translation(w, v):
    # V(w) v of SE(3)'s exponential: v + (1 - cos t)/t^2 w x v + (t - sin t)/t^3 w x (w x v)
    th2 = np.sum(w * w, axis=-1, keepdims=True)
    th = np.sqrt(th2)
    small = th < 1e-4
    ts = np.where(small, 1.0, th)
    c1 = np.where(small, 0.5 - th2 / 24.0 + th2 * th2 / 720.0, (1.0 - np.cos(ts)) / (ts * ts))
    c2 = np.where(small, 1.0 / 6.0 - th2 / 120.0 + th2 * th2 / 5040.0,
                  (ts - np.sin(ts)) / (ts * ts * ts))
    wv = np.cross(w, v)
    return v + c1 * wv + c2 * np.cross(w, wv)


class _Integrator:
    """``pin.integrate`` over a batch (N, nq) x (N, nv), joint by joint (vectorised)."""

    _VECTOR = {"JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned",
               "JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned",
               "JointModelTranslation"}

    def __init__(self, model):
        self.model = model
        self.parts = []
        self.general = False
        for i in range(1, model.njoints):
            jm = model.joints[i]
            kind = jm.shortname()
            iq, iv = jm.idx_q, jm.idx_v
            if kind in self._VECTOR:
                self.parts.append(("vec", iq, iv, jm.nq))
            elif kind == "JointModelSpherical":
                self.parts.append(("so3", iq, iv, 4))
            elif kind == "JointModelFreeFlyer":
                self.parts.append(("se3", iq, iv, 7))
            elif kind in ("JointModelRUBX", "JointModelRUBY", "JointModelRUBZ",
                          "JointModelRevoluteUnboundedUnaligned"):
                self.parts.append(("so2", iq, iv, 2))
            else:
                self.general = True

    def __call__(self, q, dv):
        if self.general:
            import pinocchio as pin

            return np.array([pin.integrate(self.model, a, b) for a, b in zip(q, dv)])
        out = q.copy()
        for kind, iq, iv, n in self.parts:
            if kind == "vec":
                out[:, iq:iq + n] += dv[:, iv:iv + n]
            elif kind == "so3":
                out[:, iq:iq + 4] = _quat_mul(q[:, iq:iq + 4], _exp_quat(dv[:, iv:iv + 3]))
            elif kind == "so2":
                c, s = q[:, iq], q[:, iq + 1]
                cd, sd = np.cos(dv[:, iv]), np.sin(dv[:, iv])
                out[:, iq], out[:, iq + 1] = c * cd - s * sd, s * cd + c * sd
            else:
                quat = q[:, iq + 3:iq + 7]
                w = dv[:, iv + 3:iv + 6]
                out[:, iq:iq + 3] += _quat_rotate(quat, _se3_translation(w, dv[:, iv:iv + 3]))
                out[:, iq + 3:iq + 7] = _quat_mul(quat, _exp_quat(w))
        return out


class _Columns:
    r"""The bodies' joint Jacobians x = J_x(q) v, (S, nb, 6, nv): [r_dot world, omega local].

    For joints whose motion subspace is constant in the joint frame (revolute,
    prismatic, continuous, spherical, free-flyer, translation), column c of joint j
    is the twist :math:`(\omega_c, v_c) = R_j S_c` at the joint origin :math:`r_j`,
    carried to each body b it moves: :math:`\dot r_b = v_c + \omega_c \times (r_b - r_j)`,
    :math:`\omega'_b = R_b^T \omega_c`; other joints: the velocity level of
    ``robot.motion`` at unit velocities (one evaluation per column).
    """

    _CONSTANT = _Integrator._VECTOR | {"JointModelSpherical", "JointModelFreeFlyer",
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
        rall, Rall = _forward(self.robot, qf)[:2]                         # every body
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


# --- the loop rows, evaluated over blocks of samples ------------------------------------------

class _Rows:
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


def _state(r, R):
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


class _Entries:
    """The loop rows at one block of configurations: residual, and Phi_pi on demand."""

    def __init__(self, rows, S, r, R):
        self.rows, self.S = rows, S
        self.table, self.prims, self.offsets = rows.block(S)
        self.st = _state(r.reshape(-1, 3), R.reshape(-1, 3, 3))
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


# --- the closure ------------------------------------------------------------------------------

class Closure:
    """Loop-closure equations of a robot in joint coordinates (``robot.closure(actuated)``).

    Attributes
    ----------
    robot : Robot
    actuated : tuple of str
        The input joints (1-dof), in the order of ``q_act`` columns.
    held : tuple of str
        Joints kept at the guess's coordinates, with zero derivatives.
    passive : tuple of str
        The other joints: found by the loops.
    loops : tuple of str
        The loops' names (``robot.loops`` when the closure was made).
    n_rows : int
        m, the number of constraint rows.
    """

    def __init__(self, robot, actuated, held=()):
        from . import mechanism as _rm

        model = robot.model
        self.robot = robot
        names = list(model.names)
        act = _names(actuated, "actuated")
        hld = _names(held, "held")
        for nm, group in (("actuated", act), ("held", hld)):
            for a in group:
                if a not in names[1:]:
                    import difflib

                    close = difflib.get_close_matches(str(a), names[1:], n=6, cutoff=0.4)
                    raise InputError(f"{nm}: unknown joint {a!r}; "
                                     + (f"closest: {', '.join(close)}" if close
                                        else f"joints: {', '.join(names[1:])}"))
            if len(set(group)) != len(group):
                raise InputError(f"{nm}: joint names repeated in {list(group)}")
        both = set(act) & set(hld)
        if both:
            raise InputError(f"held: joints {sorted(both)} are also actuated")
        self._act_q, self._act_v, self._act_unbounded = [], [], []
        for a in act:
            jm = model.joints[names.index(a)]
            if jm.nv != 1:
                raise InputError(
                    f"actuated: joint {a!r} is a {jm.shortname()} with {jm.nv} degrees of freedom; "
                    "an actuated joint has one coordinate (revolute, prismatic, continuous); "
                    "hold multi-dof joints with held=[...] or leave them passive")
            self._act_q.append(jm.idx_q)
            self._act_v.append(jm.idx_v)
            self._act_unbounded.append(jm.nq == 2)
        self.actuated, self.held = tuple(act), tuple(hld)
        self.passive = tuple(n for n in names[1:] if n not in act and n not in hld)
        vj = np.empty(model.nv, dtype=int)            # joint of each velocity entry
        for i in range(1, model.njoints):
            jm = model.joints[i]
            vj[jm.idx_v:jm.idx_v + jm.nv] = i
        self._vjoint = vj
        pas = [v for v in range(model.nv) if names[vj[v]] in self.passive]
        self._pass_v = np.array(pas, dtype=int)
        self._act_v = np.array(self._act_v, dtype=int)
        self._act_q = np.array(self._act_q, dtype=int)
        self._held_v = np.array([v for v in range(model.nv) if names[vj[v]] in self.held], dtype=int)
        # the loops' rows: the library's joint builder, bodies = Pinocchio joints - 1
        for eq in robot.equalities:
            if eq.get("kind") not in ("connect", "weld"):
                from ..errors import UnsupportedJointError

                nm = eq.get("name") or eq.get("kind")
                raise UnsupportedJointError(
                    f"equality {nm!r}: MJCF <{eq.get('kind')}> has no loop counterpart "
                    "(supported: connect, weld)", joint=nm, joint_type=eq.get("kind"))
        loops = list(robot._loop_list())
        self.loops = tuple(lp.name for lp in loops)
        # only the bodies the loops join are evaluated: compact indices
        body = sorted({j - 1 for lp in loops for j in (lp.joint_i, lp.joint_j) if j > 0})
        compact = {b: k for k, b in enumerate(body)}
        compact[-1] = -1
        self._body = np.array(body, dtype=np.intp)
        nb = len(body)
        from .loops import reference_poses

        poses = reference_poses(robot, _rm.initial_configuration(robot))
        specs, labels, row = [], [], 0
        for lp in loops:
            Ai0, Aj0 = (np.array(poses[j].rotation) for j in (lp.joint_i, lp.joint_j))
            for pk, spec in _build_joint(lp.kind, lp.params(), Ai0, Aj0):
                specs.append((pk, {**spec, "row": row, "bi": compact[lp.joint_i - 1],
                                   "bj": compact[lp.joint_j - 1]}))
                row += PRIMITIVES[pk].rows
            labels += [f"{lp.name}.{lp.kind}[k]".replace("[k]", f"[{k}]") for k in range(lp.rows)]
        self.n_rows = row
        self._labels = labels
        self._rows = _Rows(specs, nb, row)
        self._nb = nb
        self._integrate = _Integrator(model)
        self._columns = _Columns(robot, self._body)
        self._rank = None             # structural rank of the passive columns (found once)
        self._free = []               # descriptions of the free motions
        self._reference_structure()

    # --- public ----------------------------------------------------------------------------

    def constraint_names(self) -> list[str]:
        """One label per row, ``"<loop>.<kind>[k]"`` (list of str, m)."""
        return list(self._labels)

    @property
    def free_motions(self) -> list[str]:
        """Descriptions of the coordinates the loops leave free (found at the first solve)."""
        return list(self._free)

    def __repr__(self):
        return (f"Closure({self.robot.name!r}, {self.n_rows} rows, actuated={list(self.actuated)}, "
                f"{len(self._pass_v)} passive coordinates)")

    # --- what mbkin.mobility reads of a closure (its protocol for non-Mechanism objects) ---

    def q0(self) -> NDArray[np.float64]:
        """The robot's reference configuration ``robot.q0`` (nq,)."""
        return np.array(self.robot.q0, dtype=float)

    def integrate(self, q: ArrayLike, dv: ArrayLike) -> NDArray[np.float64]:
        """``pin.integrate(model, q, dv)`` (batched: q (..., nq), dv (..., nv))."""
        qf, batch = self._configs(q, "q")
        d = as_array(dv, "dv", ())
        if d.shape != batch + (self.robot.nv,):
            raise InputError(f"dv: expected shape {batch + (self.robot.nv,)}, got {d.shape}")
        out = self._integrate(qf, d.reshape(-1, self.robot.nv))
        return out.reshape(batch + (self.robot.nq,))

    def driver_rows(self, q: ArrayLike | None = None) -> tuple[list[str], NDArray[np.float64]]:
        """The inputs as rows on v: unit rows of the actuated coordinates
        (``"<joint>.actuated[0]"``) and of the held ones (``"<joint>.held[k]"``), (k, nv)."""
        nv = self.robot.nv
        names = [f"{j}.actuated[0]" for j in self.actuated]
        cols = list(self._act_v)
        for j in self.held:
            jm = self.robot.model.joints[self.robot.model.getJointId(j)]
            names += [f"{j}.held[{k}]" for k in range(jm.nv)]
            cols += list(range(jm.idx_v, jm.idx_v + jm.nv))
        D = np.zeros((len(cols), nv))
        D[np.arange(len(cols)), cols] = 1.0
        return names, D

    def column_groups(self) -> NDArray[np.int_]:
        """(nv,) the Pinocchio joint of each velocity coordinate (columns of one joint)."""
        return np.array(self._vjoint, dtype=int)

    def motion_bodies(self, q: ArrayLike):
        """(names (nb,), rotations (nb, 3, 3), positions (nb, 3) [m], J (nb, 6, nv)) at one q:
        every body's joint frame and its LOCAL_WORLD_ALIGNED Jacobian [linear; angular]."""
        import pinocchio as pin

        qf, batch = self._configs(q, "q")
        if batch != ():
            raise InputError(f"q: expected one configuration (nq={self.robot.nq},), got "
                             f"shape {np.shape(q)}")
        model = self.robot.model
        data = model.createData()
        pin.computeJointJacobians(model, data, qf[0])
        nb = model.njoints - 1
        J = np.stack([pin.getJointJacobian(model, data, i, pin.LOCAL_WORLD_ALIGNED)
                      for i in range(1, nb + 1)]) if nb else np.zeros((0, 6, model.nv))
        R = np.array([np.array(data.oMi[i].rotation) for i in range(1, nb + 1)]).reshape(nb, 3, 3)
        r = np.array([np.array(data.oMi[i].translation) for i in range(1, nb + 1)]).reshape(nb, 3)
        return list(self.robot.bodies), R, r, J

    def actuated_values(self, q: ArrayLike) -> NDArray[np.float64]:
        """The actuated coordinates of configurations q (..., nq): (..., n_act), in
        :attr:`actuated` order (a continuous joint's angle from its (cos, sin) pair)."""
        qf, batch = self._configs(q, "q")
        out = np.empty((len(qf), len(self.actuated)))
        for c, (iq, unb) in enumerate(zip(self._act_q, self._act_unbounded)):
            out[:, c] = np.arctan2(qf[:, iq + 1], qf[:, iq]) if unb else qf[:, iq]
        return out.reshape(batch + (len(self.actuated),))

    def residual(self, q: ArrayLike) -> NDArray[np.float64]:
        """Every loop's constraint rows at q.

        Parameters
        ----------
        q : array-like, shape (..., nq)
            Pinocchio configurations.

        Returns
        -------
        ndarray, shape (..., m)
            Rows in [m] (point rows, distance rows in [m^2]) or unitless (dot rows).
        """
        qf, batch = self._configs(q, "q")
        r, R = self._absolute(qf)
        return _Entries(self._rows, len(qf), r, R).residual.reshape(batch + (self.n_rows,))

    def jacobian(self, q: ArrayLike) -> NDArray[np.float64]:
        """Rates of the residual: ``residual_dot = jacobian(q) @ v`` (v Pinocchio's tangent).

        Parameters
        ----------
        q : array-like, shape (..., nq)

        Returns
        -------
        ndarray, shape (..., m, nv)
            The derivative of :meth:`residual` along ``pin.integrate(q, dv)``.
        """
        qf, batch = self._configs(q, "q")
        r, R, Xg = self._jx(qf)
        J = _Entries(self._rows, len(qf), r, R).apply(Xg)
        return J.reshape(batch + (self.n_rows, self.robot.nv))

    def solve(self, q_guess: ArrayLike, *, tol: float = TOLERANCE,
              max_iter: int = MAX_ITERATIONS) -> NDArray[np.float64]:
        """Close the loops: passive coordinates by Newton, actuated and held ones kept.

        Parameters
        ----------
        q_guess : array-like, shape (..., nq)
            Starting configurations; their actuated (and held) coordinates are kept.
        tol : float
            Newton stops when every row is below it in absolute value (default 1e-12).
        max_iter : int

        Returns
        -------
        ndarray, shape (..., nq)
            Configurations with every loop closed. Free coordinates (see
            :class:`FreeMotionWarning`) stay at the guess's to first order (minimum-norm
            Newton steps).

        Raises
        ------
        AssemblyError
            A loop cannot close (names the worst rows, hence the loop).
        SingularConfigurationError
            The passive Jacobian lost rank at the solution.
        """
        tol, max_iter = _tolerances(tol, max_iter)
        qf, batch = self._configs(q_guess, "q_guess")
        q, _, _ = self._newton(qf, tol, max_iter)
        return q.reshape(batch + (self.robot.nq,))

    def complete(self, q_act: ArrayLike, v_act: ArrayLike, a_act: ArrayLike | None = None,
                 jerk_act: ArrayLike | None = None, snap_act: ArrayLike | None = None,
                 q_guess: ArrayLike | None = None, *, tol: float = TOLERANCE,
                 max_iter: int = MAX_ITERATIONS) -> tuple[NDArray[np.float64], ...]:
        r"""Full q, v, a, jerk, snap along a trajectory of the actuated joints.

        Parameters
        ----------
        q_act : array-like, shape (..., n_act)
            Actuated coordinates in :attr:`actuated` order ([rad] or [m]; a
            continuous joint's angle in [rad]). Leading dims: samples of a
            trajectory, solved in order, each from the previous one.
        v_act, a_act, jerk_act, snap_act : array-like, shape (..., n_act)
            Their time derivatives (as many as wanted, in sequence).
        q_guess : array-like, shape (nq,), optional
            Guess of the first sample (default ``robot.q0``); its held
            coordinates are kept for every sample.

        Returns
        -------
        tuple of ndarray
            ``(q (..., nq), v (..., nv), ...)``: as many derivative levels as given,
            every loop satisfied to that level; actuated entries equal the inputs,
            held ones zero, free ones the minimum-norm solution (no motion).

        Raises
        ------
        AssemblyError
            A loop cannot close at some sample (the message gives it), or inputs that
            contradict the loops (an actuated joint that a loop determines).
        SingularConfigurationError
            At a singular configuration of the passive joints.
        """
        tol, max_iter = _tolerances(tol, max_iter)
        qa = as_array(q_act, "q_act", ())
        n_act = len(self.actuated)
        if qa.ndim == 0 or qa.shape[-1] != n_act:
            raise InputError(f"q_act: expected shape (..., n_act={n_act}) in actuated order "
                             f"{list(self.actuated)}, got {qa.shape}")
        batch = qa.shape[:-1]
        derivs = []
        given = [v_act, a_act, jerk_act, snap_act]
        for k, (nm, x) in enumerate(zip(_ORDER_NAMES, given)):
            if x is None:
                later = [n for n, y in zip(_ORDER_NAMES[k:], given[k:]) if y is not None]
                if later:
                    raise InputError(f"{later[0]}: given without {nm}; give the derivatives "
                                     "in sequence v_act, a_act, jerk_act, snap_act")
                break
            xa = as_array(x, nm, ())
            if xa.shape != qa.shape:
                raise InputError(f"{nm}: expected the shape of q_act {qa.shape}, got {xa.shape}")
            derivs.append(xa.reshape(-1, n_act))
        if not derivs:
            raise InputError("v_act: expected shape (..., n_act), got None")
        T = int(np.prod(batch, dtype=int))
        Qa = qa.reshape(T, n_act)
        if q_guess is None:
            q0 = np.array(self.robot.q0, dtype=float)
        else:
            q0, _ = self._configs(q_guess, "q_guess")
            if q0.shape[0] != 1:
                raise InputError(f"q_guess: expected one configuration (nq={self.robot.nq},), got "
                                 f"shape {np.shape(q_guess)}")
            q0 = q0[0]
        nq, nv = self.robot.nq, self.robot.nv
        q_out = np.empty((T, nq))
        levels = [np.empty((T, nv)) for _ in derivs]
        if T == 0:
            return (q_out.reshape(batch + (nq,)),) + tuple(u.reshape(batch + (nv,)) for u in levels)
        taylor: list = []   # the last sample's levels, for the next block's predictor
        for lo, hi, q, Q, Jx, ent in self._positions(Qa, q0, tol, max_iter, taylor):
            q_out[lo:hi] = q
            us = self._levels(q, Q, Jx, ent, [d[lo:hi] for d in derivs], lo)
            for L, u in zip(levels, us):
                L[lo:hi] = u
            taylor[:] = [([d[hi - 1] for d in derivs], [u[-1] for u in us])]
        return (q_out.reshape(batch + (nq,)),) + tuple(u.reshape(batch + (nv,)) for u in levels)

    # --- internals -------------------------------------------------------------------------

    def _reference_structure(self):
        # the rank of the passive columns where the loops close: robot.q0 (MJCF: qpos0, where
        # MuJoCo closes the equalities; added loops are closed there too), if they do
        if not self.n_rows or not len(self._pass_v):
            self._rank = 0 if not self.n_rows or not len(self._pass_v) else None
            return
        q0 = np.array(self.robot.q0, dtype=float)[None]
        r, R, Jx = self._jx(q0)
        ent = _Entries(self._rows, 1, r, R)
        if np.abs(ent.residual).max() <= 1e-9:
            self._pinv(ent.apply(Jx))

    def _configs(self, q, name):
        qa = as_array(q, name, ())
        nq = self.robot.nq
        if qa.ndim == 0 or qa.shape[-1] != nq:
            raise InputError(f"{name}: expected shape (..., nq={nq}), got {qa.shape}")
        qf = np.ascontiguousarray(qa.reshape(-1, nq), dtype=float)
        self.robot._check_norms(qf)
        return qf, qa.shape[:-1]

    def _absolute(self, qf):
        r, R = _forward(self.robot, qf)[:2]
        return r[:, self._body], R[:, self._body]

    def _jx(self, qf):
        # bodies' absolute coordinates (S, nb, 7) and joint Jacobians (S, nb, 6, nv)
        return self._columns(qf)

    def _set_actuated(self, q, qa):
        for c, (iq, unb) in enumerate(zip(self._act_q, self._act_unbounded)):
            if unb:
                q[:, iq], q[:, iq + 1] = np.cos(qa[:, c]), np.sin(qa[:, c])
            else:
                q[:, iq] = qa[:, c]

    def _pinv(self, J, at=None, provisional=False):
        r"""Minimum-norm least-squares inverses of the passive columns, (S, n_pass, m).

        With the rank r found once (:meth:`_structure`): from the eigen-decomposition of
        the normal matrix :math:`\Phi_p^T \Phi_p` (its n_pass - r smallest eigenvalues are
        the free directions, dropped), :math:`P = V_r \Lambda_r^{-1} V_r^T \Phi_p^T`. No row
        scaling: a row nearly redundant (an out-of-plane row of a loop that is planar but
        for a small hip roll) would be blown up with its rounding errors, which then grow
        by orders of magnitude from one derivative level to the next.
        """
        Jp = J[:, :, self._pass_v]
        S, m, npas = Jp.shape
        if m == 0 or npas == 0:
            return np.zeros((S, npas, m))
        if self._rank is None:
            U, s, Vt = np.linalg.svd(Jp, full_matrices=False)
            if not provisional:
                self._structure(Jp[0], s[0], Vt[0])
            else:
                # Newton before the structure is known (loops open at robot.q0): a loose rank
                keep = s > 1e-6 * s[:, :1]
                inv = np.where(keep, 1.0 / np.where(keep, s, 1.0), 0.0)
                return (Vt.transpose(0, 2, 1) * inv[:, None, :]) @ U.transpose(0, 2, 1)
        r = self._rank
        if r == 0:
            return np.zeros((S, npas, m))
        JpT = Jp.transpose(0, 2, 1)
        w, V = np.linalg.eigh(JpT @ Jp)                                   # ascending
        f = npas - r
        wk, Vk = w[:, f:], V[:, :, f:]
        wmax = np.where(w[:, -1] > 0, w[:, -1], 1.0)
        bad = ~(wk[:, 0] >= SINGULAR_RTOL ** 2 * wmax)
        if np.any(bad) and not provisional:
            i = int(np.flatnonzero(bad)[0])
            u = np.abs(Jp[i] @ Vk[i, :, 0])                               # the collapsing row mix
            sel = np.flatnonzero(u >= 1e-3 * u.max()) if u.max() > 0 else np.arange(m)
            rows = [self._labels[k] for k in sel[np.argsort(-u[sel])]]
            where = "" if at is None else f" at sample {at + i}"
            raise SingularConfigurationError(
                f"singular configuration{where}: the loop rows lose rank on the passive "
                f"coordinates (singular value {np.sqrt(max(wk[i, 0], 0.0) / wmax[i]):.2g} "
                f"relative, rank {r} elsewhere); rows involved: {', '.join(rows[:12])}",
                constraints=rows)
        wk = np.where(wk > 0, wk, np.inf)
        return ((Vk / wk[:, None, :]) @ Vk.transpose(0, 2, 1)) @ JpT

    def _structure(self, Js, s, Vt):
        # rank, redundant rows and free motions of the passive columns, once
        import scipy.linalg as sla

        m, npas = Js.shape
        r = int(np.sum(s > RANK_RTOL * s[0])) if s.size and s[0] > 0 else 0
        self._rank = r
        if r < m:
            _, _, piv = sla.qr(Js.T, mode="economic", pivoting=True)
            drop = sorted(piv[r:])
            names = [self._labels[i] for i in drop]
            warnings.warn(
                f"{len(drop)} redundant loop row(s) ({m} rows of rank {r} on the {npas} passive "
                f"coordinates): {', '.join(names[:12])}{' ...' if len(names) > 12 else ''}; "
                "solved by least squares on all rows (exact for consistent loops)",
                RedundantConstraintWarning, stacklevel=6)
        if r < npas:
            self._free = self._describe_free(np.linalg.svd(Js)[2][r:].T)
            warnings.warn(
                f"{npas - r} passive coordinate(s) left free by the loops: "
                f"{'; '.join(self._free)}; they are given no motion (minimum norm; solve keeps "
                "them at the guess)", FreeMotionWarning, stacklevel=6)

    def _describe_free(self, N):
        """One text per free motion, from a basis N (n_pass, f) of the passive null space:
        the motions of one joint alone first (a rod's spin), then what couples several."""
        model = self.robot.model
        joint_of = np.array([int(self._vjoint[v]) for v in self._pass_v])
        out, found = [], []
        for j in dict.fromkeys(joint_of.tolist()):
            own = joint_of == j
            if not np.any(~own):
                K = np.eye(N.shape[1])
            else:
                _, sv, Wt = np.linalg.svd(N[~own])
                k = int(np.sum(sv > 1e-8))
                K = Wt[k:].T
            for c in range(K.shape[1]):
                vec = (N @ K[:, c])[own]
                jm = model.joints[j]
                text = model.names[j]
                if jm.shortname() in ("JointModelSpherical", "JointModelSphericalZYX") and vec.size == 3:
                    w = vec / np.linalg.norm(vec)
                    w = w * (np.sign(w[np.argmax(np.abs(w))]) or 1.0)
                    text += " turning about [" + ", ".join(f"{x:.3g}" for x in w) + "] (its frame)"
                out.append(text)
                found.append(N @ K[:, c])
        rest = N.shape[1] - len(found)
        if rest > 0:
            # the part of the null space the single-joint motions do not span
            R = N
            if found:
                F = np.linalg.qr(np.array(found).T)[0]
                R = N - F @ (F.T @ N)
            U = np.linalg.svd(R, full_matrices=False)[0][:, :rest]
            a = np.abs(U).max(axis=1)
            joints = dict.fromkeys(model.names[int(joint_of[i])]
                                   for i in np.flatnonzero(a > 1e-6 * a.max()))
            out.append(f"{rest} coupled motion(s) of {', '.join(joints)}")
        return out

    def _newton(self, q, tol, max_iter, at=None, P0=None):
        """Newton on all samples (N, nq) at once: (q, (Q, Xg, entries, J), pinv) at the solution.

        With `P0` (n_pass, m), the inverse at a nearby solved sample, the first iterations
        are chord steps (residual only, no Jacobian) while they contract fast.
        """
        q = q.copy()
        S = len(q)
        nv = self.robot.nv
        self._moved = np.zeros(S)          # length of the Newton path of each sample
        chord, prev, full = P0 is not None, None, False
        for it in range(max_iter + 1):
            if chord:
                r, R = self._absolute(q)
                ent = _Entries(self._rows, S, r, R)
                phi = ent.residual
                err = np.abs(phi).max(axis=1, initial=0.0)
                worst = float(err.max())
                if worst <= tol or it == max_iter:
                    break
                if prev is None or worst <= 0.1 * prev:
                    prev = worst
                    step = np.zeros((S, nv))
                    step[:, self._pass_v] = -(phi @ P0.T)
                    step[err <= tol] = 0.0
                    self._moved += np.linalg.norm(step, axis=1)
                    q = self._integrate(q, step)
                    continue
                chord = False                     # slow contraction: Newton from here
            r, R, Xg = self._jx(q)
            ent = _Entries(self._rows, S, r, R)
            phi = ent.residual
            err = np.abs(phi).max(axis=1) if self.n_rows else np.zeros(S)
            J = ent.apply(Xg)
            full = True
            if np.all(err <= tol) or it == max_iter:
                break
            P = self._pinv(J, at, provisional=True)
            step = np.zeros((S, nv))
            step[:, self._pass_v] = -(P @ phi[:, :, None])[:, :, 0]
            step[err <= tol] = 0.0
            if not np.all(np.isfinite(step)):
                break
            self._moved += np.linalg.norm(step, axis=1)
            q = self._integrate(q, step)
            full = False
        if not full:
            r, R, Xg = self._jx(q)
            ent = _Entries(self._rows, S, r, R)
            J = ent.apply(Xg)
        bad = ~(err <= tol)
        if np.any(bad):
            i = int(np.flatnonzero(bad)[0])
            a = np.abs(phi[i])
            a = np.where(np.isfinite(a), a, np.inf)
            worst = [self._labels[k] for k in np.argsort(-a)[:5]]
            loops = list(dict.fromkeys(w.split(".")[0] for w in worst[:3]))
            where = "" if at is None else f" at sample {at + i}"
            raise AssemblyError(
                f"loop closure did not converge{where}: max |residual| = {float(a.max()):.3g} "
                f"after {it} Newton iterations (tolerance {tol:g}); loop(s) {', '.join(loops)} "
                f"cannot close (worst rows: {', '.join(worst)}): a link too short, actuated "
                "coordinates out of reach, or a guess too far",
                residual_norm=float(a.max()), iterations=it, worst=worst)
        P = self._pinv(J, at)
        return q, ((r, R), Xg, ent, J), P

    def _positions(self, Qa, q0, tol, max_iter, taylor=()):
        """Solve the samples in order, in blocks predicted from the last solved sample.

        Yields (lo, hi, q, Q, Jx, entries) block by block. `taylor` (filled by the caller
        after each block): ``(actuated levels, joint levels)`` of the block's last sample,
        for a Taylor predictor in time; else the prediction is first order in the actuated
        displacement.
        """
        T = len(Qa)
        q = q0[None].copy()
        self._set_actuated(q, Qa[:1])
        q, (Q, Jx, ent, J), P = self._newton(q, tol, max_iter, at=0)
        yield 0, 1, q, Q, Jx, (ent, J, P)
        last_q, last_J, last_P, last_a = q[0], J[0], P[0], Qa[0]
        lo, C = 1, 4
        act_v = self._act_v
        while lo < T:
            hi = min(lo + C, T)
            n = hi - lo
            da = Qa[lo:hi] - last_a                                # (n, n_act)
            dv = np.zeros((n, self.robot.nv))
            dv[:, act_v] = da
            dv[:, self._pass_v] = -(last_P @ (last_J[:, act_v] @ da.T)).T
            if taylor:
                _taylor_step(dv, da, *taylor[-1], self._pass_v)
            guess = self._integrate(np.repeat(last_q[None], n, axis=0), dv)
            self._set_actuated(guess, Qa[lo:hi])
            try:
                qs, (Qs, Jxs, ents, Js), Ps = self._newton(guess, tol, max_iter, at=lo,
                                                           P0=last_P)
                ok = True
            except (AssemblyError, SingularConfigurationError):
                if n == 1:
                    raise
                ok = False
            if ok and n > 1:
                # accept the block when every Newton correction is small against its predicted
                # step (the prediction is first order: corrections are second order on a
                # smooth branch); else retry with a block of the samples that passed
                good = self._moved <= 0.25 * np.linalg.norm(dv[:, self._pass_v], axis=1) + 1e-9
                if not np.all(good):
                    ok = False
                    C = max(1, int(np.argmin(good)))
                    continue
            if not ok:
                C = max(1, C // 4)
                continue
            yield lo, hi, qs, Qs, Jxs, (ents, Js, Ps)
            last_q, last_J, last_P, last_a = qs[-1], Js[-1], Ps[-1], Qa[hi - 1]
            lo = hi
            C = min(_MAX_BLOCK, 2 * C)

    def _levels(self, q, Q, Jx, extra, derivs, lo):
        """Joint-velocity levels v, a, jerk, snap (as many as derivs) of a solved block."""
        from ..rotation import _rotation_to_ep

        ent, J, P = extra
        if len(derivs) > 1:
            Q = np.concatenate([Q[0], _rotation_to_ep(Q[1])], axis=-1)     # (S, nb, 7)
        S, nv = len(q), self.robot.nv
        out = []
        for k in range(1, len(derivs) + 1):
            u = np.zeros((S, nv))
            u[:, self._act_v] = derivs[k - 1]
            if k == 1:
                # the loops have no time: rhs_1 = 0, and x^(1) = J_x v
                b = -(J[:, :, self._act_v] @ derivs[0][:, :, None])[..., 0]
            else:
                # levels 1..k of the bodies with the passive top level zero: x (S, nb, k, 6)
                _, rot, lin, ang = _forward(self.robot, q, *out, u)
                lb = self._body
                x = np.concatenate([lin[:, lb], _angular_to_local(rot[:, lb], ang[:, lb])],
                                   axis=-1)
                b = ent.rhs(Q, x, k) - ent.apply(x[:, :, k - 1, :, None])[..., 0]
            up = (P @ b[:, :, None])[..., 0]
            u[:, self._pass_v] = up
            if self.n_rows:
                res = (J[:, :, self._pass_v] @ up[:, :, None])[..., 0] - b
                scale = 1.0 + np.abs(b).max(axis=1) + np.abs(up).max(axis=1, initial=0.0)
                bad = np.abs(res).max(axis=1) > _CONSISTENCY * scale
                if np.any(bad):
                    i = int(np.flatnonzero(bad)[0])
                    a = np.abs(res[i])
                    worst = [self._labels[j] for j in np.argsort(-a)[:5]]
                    level = ("velocity", "acceleration", "jerk", "snap")[k - 1]
                    raise AssemblyError(
                        f"inconsistent loop rows at sample {lo + i} ({level} level): "
                        f"{', '.join(worst)} cannot hold with the actuated inputs (violated by "
                        f"{float(a.max()):.3g}); is an actuated joint determined by a loop?",
                        residual_norm=float(a.max()), worst=worst)
            out.append(u)
        return out


def _forward(robot, q, *levels):
    """The tree's forward kinematics of checked inputs q (N, nq), levels (N, nv) each:
    positions (N, nb, 3), rotations (N, nb, 3, 3), linear and angular (N, nb, n, 3), world
    (``robot.motion`` without its input checks: the closure's arrays are its own)."""
    return robot._forward(np.ascontiguousarray(q), [np.ascontiguousarray(x) for x in levels])


def _taylor_step(dv, da, act_levels, levels, pas):
    r"""Passive entries of predicted steps dv (n, nv) from the last sample's time derivatives.

    Each sample's time offset :math:`\tau` is fitted to its actuated displacement da (n, n_act),
    :math:`\sum_k a^{(k)} \tau^k / k! = \delta` (Gauss-Newton from the first-order
    :math:`\tau`), and its passive step is :math:`\sum_k u^{(k)}_p \tau^k / k!`. Samples whose
    fit fails (actuated joints at rest, a displacement off the actuated curve) keep the
    first-order step already in dv.
    """
    D = np.array(act_levels)                                           # (K, n_act)
    U = np.array(levels)[:, pas]                                       # (K, n_pass)
    d1 = float(D[0] @ D[0])
    if not d1 > 0.0:
        return
    K = len(D)
    fac = np.array([float(np.prod(np.arange(1, k + 2))) for k in range(K)])   # (k+1)!
    tau = (da @ D[0]) / d1                                             # (n,)
    for _ in range(4):
        pw = tau[:, None] ** np.arange(1, K + 1)                       # tau^(k+1)
        f = (pw / fac) @ D - da
        dpw = np.concatenate([np.ones((len(tau), 1)), pw[:, :-1]], axis=1) / \
            np.concatenate([[1.0], fac[:-1]])
        g = dpw @ D
        gg = np.einsum("ij,ij->i", g, g)
        tau = tau - np.einsum("ij,ij->i", g, f) / np.where(gg > 0, gg, 1.0)
    pw = tau[:, None] ** np.arange(1, K + 1)
    fit = np.linalg.norm((pw / fac) @ D - da, axis=1)
    ok = fit <= 1e-6 * np.maximum(np.linalg.norm(da, axis=1), 1e-300)
    if np.any(ok):
        dv[np.ix_(ok, pas)] = (pw[ok] / fac) @ U


def _names(x, arg):
    if isinstance(x, str):
        return [x]
    try:
        out = list(x)
    except TypeError:
        raise InputError(f"{arg}: expected a sequence of joint names (str), got "
                         f"{type(x).__name__}") from None
    for a in out:
        if not isinstance(a, str):
            raise InputError(f"{arg}: expected joint names (str), got {a!r}")
    return out


def _tolerances(tol, max_iter):
    try:
        t = float(tol)
    except (TypeError, ValueError):
        t = float("nan")
    if not (np.isfinite(t) and t > 0):
        raise InputError(f"tol: expected a positive finite tolerance, got {tol!r}")
    if isinstance(max_iter, bool) or not isinstance(max_iter, (int, np.integer)) or max_iter < 1:
        raise InputError(f"max_iter: expected an integer >= 1, got {max_iter!r}")
    return t, int(max_iter)


def choose_actuated(robot, q: ArrayLike | None = None) -> list[str]:
    """1-dof joints that can drive the loops: the others (multi-dof joints first) close them.

    Columns of the loop Jacobian at q (default ``robot.q0``) are taken as passive while they
    raise its rank: every multi-dof joint, then 1-dof joints from the tree's leaves back;
    the 1-dof joints left are the inputs.

    Returns
    -------
    list of str
    """
    model = robot.model
    q = np.array(robot.q0 if q is None else q, dtype=float)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", (FreeMotionWarning, RedundantConstraintWarning))
        probe = Closure(robot, [], [])
    if not probe.n_rows:
        return [n for n in list(model.names)[1:] if model.joints[model.getJointId(n)].nv == 1]
    J = probe.jacobian(q)
    target = np.linalg.matrix_rank(J, tol=RANK_RTOL * max(np.abs(J).max(), 1e-300))
    cols: list[int] = []
    act: list[str] = []
    order = sorted(range(1, model.njoints), key=lambda i: (model.joints[i].nv == 1, -i))
    for i in order:
        jm = model.joints[i]
        new = list(range(jm.idx_v, jm.idx_v + jm.nv))
        rk = np.linalg.matrix_rank(J[:, np.array(cols)], tol=1e-9) if cols else 0
        if jm.nv != 1:
            cols += new
            continue
        if rk < target and np.linalg.matrix_rank(J[:, np.array(cols + new)], tol=1e-9) > rk:
            cols += new
        else:
            act.append(model.names[i])
    return [n for n in list(model.names)[1:] if n in act]


def demo_motion(robot, times: ArrayLike, duration: float, actuated=None,
                amplitude: float = 0.3) -> tuple[NDArray[np.float64], list[NDArray[np.float64]]]:
    r"""A loop-consistent demonstration motion: actuated joints on sines, passive ones closed.

    Each actuated joint follows :math:`\theta_i(t) = \theta_{0,i} + A_i \sin(2\pi t / D + \varphi_i)`
    about ``robot.q0`` (amplitudes reduced to stay in the joint limits, halved until the
    loops close along the whole motion); :meth:`Closure.complete` gives the rest, to snap.

    Parameters
    ----------
    robot : Robot
    times : array-like, shape (T,)
        Sample times [s].
    duration : float
        Period D [s].
    actuated : sequence of str, optional
        Default :func:`choose_actuated`.
    amplitude : float
        Largest excursion [rad] or [m].

    Returns
    -------
    q : ndarray, shape (T, nq)
    derivs : list of four ndarrays (T, nv)
        v, a, jerk, snap.
    """
    import warnings as _w

    t = np.asarray(times, dtype=float)
    act = choose_actuated(robot) if actuated is None else list(actuated)
    with _w.catch_warnings():
        _w.simplefilter("ignore", (FreeMotionWarning, RedundantConstraintWarning))
        cl = Closure(robot, act, [])
    model = robot.model
    q0 = np.array(robot.q0, dtype=float)
    rng = np.random.default_rng(7)
    n = len(act)
    amp = amplitude * rng.uniform(0.5, 1.0, n) * rng.choice([-1.0, 1.0], n)
    lo, hi = np.asarray(model.lowerPositionLimit), np.asarray(model.upperPositionLimit)
    centre = np.empty(n)
    for c, name in enumerate(act):
        jm = model.joints[model.getJointId(name)]
        i = jm.idx_q
        if jm.nq == 2:
            centre[c] = np.arctan2(q0[i + 1], q0[i])
            continue
        centre[c] = q0[i]
        room = min(q0[i] - lo[i], hi[i] - q0[i])
        if np.isfinite(room):
            amp[c] = np.sign(amp[c]) * min(abs(amp[c]), 0.9 * max(room, 0.0))
    w = 2.0 * np.pi / float(duration)
    phase = w * t[:, None] + rng.uniform(0.0, 2.0 * np.pi, n)            # (T, n)
    for _ in range(5):
        levels = [centre + amp * np.sin(phase)]
        levels += [amp * w ** k * np.sin(phase + 0.5 * k * np.pi) for k in range(1, 5)]
        try:
            with _w.catch_warnings():
                _w.simplefilter("ignore", (FreeMotionWarning, RedundantConstraintWarning))
                out = cl.complete(levels[0], levels[1], levels[2], levels[3], levels[4],
                                  q_guess=q0)
            return out[0], list(out[1:])
        except (AssemblyError, SingularConfigurationError):
            amp = 0.5 * amp
    raise AssemblyError(f"demo_motion: the loops of {robot.name!r} do not close along a motion of "
                        f"the actuated joints {act} even at amplitude {np.abs(amp).max():.3g}")


def closure_bench(samples: int = 2000, order: int = 4, repeat: int = 3) -> dict:
    """Time :meth:`Closure.complete` on the shipped Cassie-like leg (``models/cassie_leg.xml``).

    The leg's plantar rod is pinned to the toe by a revolute loop (as in
    ``examples/closed_chain_leg.py``); the motors hip_roll, hip_pitch, knee, toe_motor
    follow polynomial trajectories; the best of `repeat` runs is reported.

    Returns
    -------
    dict
        ``us_per_sample`` (float, [us]), ``samples``, ``order``, ``rows``, ``passive``.
    """
    import time
    import warnings as _w

    from ..models import MODELS_DIR
    from .model import load_robot

    robot = load_robot(str(MODELS_DIR / "cassie_leg.xml"))
    robot.add_loop("revolute", "plantar_rod", [0.065, 0.0, -0.285], "toe", [-0.05, 0.0, 0.015],
                   [0.0, 1.0, 0.0], [0.0, 1.0, 0.0], name="plantar_pin")
    act = ["hip_roll", "hip_pitch", "knee", "toe_motor"]
    with _w.catch_warnings():
        _w.simplefilter("ignore", (FreeMotionWarning, RedundantConstraintWarning))
        cl = robot.closure(act)
    idx = [robot.model.joints[robot.model.getJointId(n)].idx_q for n in act]
    t = np.linspace(0.0, 1.0, int(samples))[:, None]                      # [s]
    coef = np.array([[0.1, -0.2, 0.15, -0.05], [0.3, -0.1, 0.2, 0.1], [-0.4, 0.3, 0.2, -0.3],
                     [0.5, -0.2, -0.3, 0.4]])                              # c1..c4 per motor
    levels = []
    for k in range(order + 1):
        val = np.zeros((len(t), len(act))) + (robot.q0[idx] if k == 0 else 0.0)
        for j in range(max(k, 1), 5):
            f = float(np.prod(np.arange(j - k + 1, j + 1)))
            val = val + f * t ** (j - k) * coef[:, j - 1]
        levels.append(val)
    best = np.inf
    for _ in range(int(repeat)):
        t0 = time.perf_counter()
        cl.complete(*levels)
        best = min(best, time.perf_counter() - t0)
    return {"us_per_sample": best / len(t) * 1e6, "samples": len(t), "order": order,
            "rows": cl.n_rows, "passive": len(cl._pass_v)}
