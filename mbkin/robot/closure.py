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
minimum norm, i.e. no motion along them, :class:`FreeMotionWarning` once); a
configuration where a further singular value collapses is singular
(:class:`~mbkin.SingularConfigurationError`). The rank and the words of these
messages are those of :func:`mbkin.mobility` on the closure (its sparse rank-revealing
LU): the redundant rows it names (an input row among them is an actuated joint the loops
determine), the free motions body by body ("achilles_rod: rotation about its own axis
..., the line through achilles_rod and achilles", from :meth:`Closure.joint_points`), and
at a singular configuration its rows involved and the motion the loops no longer fix.
A structure found where the report's test finds the configuration singular (robot.q0
with two links in line) serves that configuration only: the next one solved sets it. Samples are batched: along a
trajectory, blocks of samples are predicted from the last solved one (to first
order in the actuated displacement) and solved together, the block shrinking to
one sample when a correction is not small against the predicted step, so each
sample is solved from the previous one.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import as_array
from ..constraints.joints import joint_primitives as _build_joint
from ..constraints.primitives import PRIMITIVES
from ..errors import (
    AssemblyError,
    InputError,
    SingularConfigurationError,
)
from ..kinematics import angular_to_local_unchecked as _angular_to_local
from ..rotation import rotation_to_ep_unchecked as _rotation_to_ep
from .integrate import Integrator
from .loop_rows import JointColumns, LoopRows, RowBlock, forward_bodies
from .passive import RANK_RTOL, SINGULAR_RTOL, FreeMotionWarning, PassiveSolver, taylor_step

__all__ = ["Closure", "FreeMotionWarning", "TOLERANCE", "MAX_ITERATIONS", "RANK_RTOL",
           "SINGULAR_RTOL"]

TOLERANCE = 1e-12        # Newton stops at max |Phi_i| <= TOLERANCE (rows in [m] or unitless)
MAX_ITERATIONS = 30
_MAX_BLOCK = 256
_CONSISTENCY = 1e-8     # |J u - b| allowed at a derivative level, relative to 1 + |b| + |u|
_ORDER_NAMES = ("v_act", "a_act", "jerk_act", "snap_act")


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
        from .loops import check_equalities

        check_equalities(robot.equalities)
        loops = list(robot._loop_list())
        self.loops = tuple(lp.name for lp in loops)
        self._loop_objs = tuple(loops)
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
        self._rows = LoopRows(specs, nb, row)
        self._nb = nb
        self._integrate = Integrator(model)
        self._columns = JointColumns(robot, self._body)
        self._passive = PassiveSolver(robot, self._pass_v, self._vjoint, labels, self)
        self._reference_structure()

    # --- public ----------------------------------------------------------------------------

    def constraint_names(self) -> list[str]:
        """One label per row, ``"<loop>.<kind>[k]"`` (list of str, m)."""
        return list(self._labels)

    @property
    def free_motions(self) -> list[str]:
        """The motions the loops leave free, as :func:`mbkin.mobility` tells its undriven
        ones (body by body; found with the structure, at robot.q0 or the first solve)."""
        return list(self._passive.free)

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

    def _one_config(self, q: ArrayLike) -> NDArray[np.float64]:
        # q checked as one configuration (nq,): returned as (1, nq)
        qf, batch = self._configs(q, "q")
        if batch != ():
            raise InputError(f"q: expected one configuration (nq={self.robot.nq},), got "
                             f"shape {np.shape(q)}")
        return qf

    def motion_bodies(self, q: ArrayLike):
        """(names (nb,), rotations (nb, 3, 3), positions (nb, 3) [m], J (nb, 6, nv)) at one q:
        every body's joint frame and its LOCAL_WORLD_ALIGNED Jacobian [linear; angular]."""
        import pinocchio as pin

        qf = self._one_config(q)
        model = self.robot.model
        data = model.createData()
        pin.computeJointJacobians(model, data, qf[0])
        nb = model.njoints - 1
        J = np.stack([pin.getJointJacobian(model, data, i, pin.LOCAL_WORLD_ALIGNED)
                      for i in range(1, nb + 1)]) if nb else np.zeros((0, 6, model.nv))
        R = np.array([np.array(data.oMi[i].rotation) for i in range(1, nb + 1)]).reshape(nb, 3, 3)
        r = np.array([np.array(data.oMi[i].translation) for i in range(1, nb + 1)]).reshape(nb, 3)
        return list(self.robot.bodies), R, r, J

    def joint_points(self, q: ArrayLike) -> dict[str, list[tuple[str, NDArray[np.float64]]]]:
        """Every body's joint points at one q (nq,), world [m]: ``{body: [(joint, (3,))]}``.

        A tree joint's origin is a point of its body and of its parent body (named after
        the joint); a loop's points are points of the two bodies it joins (named after the
        loop). Bodies are named as in :attr:`Robot.bodies`; the world has none. Read by
        :func:`mbkin.mobility` to tell a rotation about the line through two joint points
        of a body as a rotation about its own axis.
        """
        import pinocchio as pin

        qf = self._one_config(q)
        model = self.robot.model
        data = model.createData()
        pin.forwardKinematics(model, data, qf[0])
        names = list(self.robot.bodies)
        out: dict[str, list[tuple[str, NDArray[np.float64]]]] = {b: [] for b in names}
        for i in range(1, model.njoints):
            p = np.array(data.oMi[i].translation)
            for b in (i, int(model.parents[i])):
                if b > 0:
                    out[names[b - 1]].append((model.names[i], p.copy()))
        for lp in self._loop_objs:
            for j, s in ((lp.joint_i, lp.point_i), (lp.joint_j, lp.point_j)):
                if j > 0:
                    out[names[j - 1]].append((lp.name, np.array(data.oMi[j].act(np.array(s)))))
        return out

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
        return RowBlock(self._rows, len(qf), r, R).residual.reshape(batch + (self.n_rows,))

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
        J = RowBlock(self._rows, len(qf), r, R).apply(Xg)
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
            self._passive.rank = 0
            return
        q0 = np.array(self.robot.q0, dtype=float)[None]
        r, R, Jx = self._jx(q0)
        ent = RowBlock(self._rows, 1, r, R)
        if np.abs(ent.residual).max() <= 1e-9:
            self._passive.pinv(ent.apply(Jx), q=q0)

    def _configs(self, q, name):
        qa = as_array(q, name, ())
        nq = self.robot.nq
        if qa.ndim == 0 or qa.shape[-1] != nq:
            raise InputError(f"{name}: expected shape (..., nq={nq}), got {qa.shape}")
        qf = np.ascontiguousarray(qa.reshape(-1, nq), dtype=float)
        self.robot._check_norms(qf)
        return qf, qa.shape[:-1]

    def _absolute(self, qf):
        r, R = forward_bodies(self.robot, qf)[:2]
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
                ent = RowBlock(self._rows, S, r, R)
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
            ent = RowBlock(self._rows, S, r, R)
            phi = ent.residual
            err = np.abs(phi).max(axis=1) if self.n_rows else np.zeros(S)
            J = ent.apply(Xg)
            full = True
            if np.all(err <= tol) or it == max_iter:
                break
            P = self._passive.pinv(J, at, provisional=True)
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
            ent = RowBlock(self._rows, S, r, R)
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
        P = self._passive.pinv(J, at, q=q)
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
                taylor_step(dv, da, *taylor[-1], self._pass_v)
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
                _, rot, lin, ang = forward_bodies(self.robot, q, *out, u)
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
