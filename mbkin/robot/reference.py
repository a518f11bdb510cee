r"""The Pinocchio reference for the kinematics of points of a robot, to snap.

- position, rotation: ``data.oMf`` of frames added at the tested points;
- velocity: ``pin.getFrameVelocity`` (LOCAL_WORLD_ALIGNED);
- acceleration: ``pin.getFrameClassicalAcceleration`` (LOCAL_WORLD_ALIGNED);
- jerk: Pinocchio's analytic derivatives after
  ``computeForwardKinematicsDerivatives(model, data, q, v, a)``:
  linear ``a_dq v + a_dv a + a_da jerk`` of ``getPointClassicAccelerationDerivatives``,
  angular the same with the angular rows of ``getJointAccelerationDerivatives``;
- snap: central difference, with Richardson extrapolation, of that analytic jerk
  along the path whose tangent velocity is
  :math:`v(t) = v + a t + j t^2/2 + s t^3/6`, integrated on the configuration
  manifold: :math:`q(t) = q \oplus w(t)` with
  :math:`\dot w = (\partial (q\oplus w)/\partial w)^{-1} v(t)` by RK4.

The one Pinocchio reference of the package: ``mbkin verify``, ``mbkin point``,
``mbkin bench`` (its jerk and snap routes are :func:`jerk` and :func:`snap`) and the
tests use it. One sample at a time (it is a reference, not a kernel).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .joint_types import JOINT_TYPES

if TYPE_CHECKING:
    from .model import Robot, RobotMotion

__all__ = [
    "LEVELS",
    "TOLERANCES",
    "TOLERANCES_FD",
    "Points",
    "random_state",
    "jerk",
    "path",
    "snap",
    "needs_fd_jerk",
    "reference",
    "ours",
    "compare",
    "SENS_TOLERANCE",
    "SENS_TOLERANCE_FD",
    "compare_sensitivities",
]

Array = NDArray[np.float64]

LEVELS = ("position", "velocity", "acceleration", "jerk", "snap")
TOLERANCES = {"position": 1e-11, "velocity": 1e-11, "acceleration": 1e-11, "jerk": 1e-10,
              "snap": 1e-6}
# with the finite-difference jerk reference (see needs_fd_jerk)
TOLERANCES_FD = dict(TOLERANCES, jerk=1e-8, snap=1e-5)


def random_state(model: Any, rng: np.random.Generator, batch: Sequence[int] = (),
                 scale: float = 1.0) -> tuple[Array, Array, Array, Array, Array]:
    """Random q (on the manifold), v, a, jerk, snap of shapes batch + (nq,) / (nv,).

    q is ``pinocchio.integrate`` of the neutral configuration by a standard normal
    tangent vector; v, a, jerk, snap are standard normal times `scale`.
    """
    import pinocchio as pin

    n = int(np.prod(batch, dtype=int))
    q0 = pin.neutral(model)
    q = np.array([pin.integrate(model, q0, rng.normal(size=model.nv)) for _ in range(n)])
    q = q.reshape(tuple(batch) + (model.nq,))
    d = [scale * rng.normal(size=tuple(batch) + (model.nv,)) for _ in range(4)]
    return q, d[0], d[1], d[2], d[3]


class Points:
    """Points to test: (joint id, placement in the joint frame), as added frames."""

    def __init__(self, model: Any, points: Sequence[tuple[int, Any]]) -> None:
        import pinocchio as pin

        self.model = model.copy()
        self.points = [(int(j), M) for j, M in points]
        self.fids = []
        for k, (j, M) in enumerate(self.points):
            self.fids.append(self.model.addFrame(
                pin.Frame(f"_mbkin_ref_{k}", j, M, pin.FrameType.OP_FRAME)))
        self.data = self.model.createData()


def jerk(model: Any, data: Any, pts: Sequence[tuple[int, Any]], q: ArrayLike, v: ArrayLike,
         a: ArrayLike, j: ArrayLike) -> Array:
    """Jerk of points fixed in joint frames at one state, from Pinocchio's kinematic derivatives.

    Parameters
    ----------
    model, data : pinocchio.Model, pinocchio.Data
    pts : sequence of (joint id, pinocchio.SE3)
        The points: translation of the placement in the joint frame [m].
    q : array-like, shape (nq,)
    v, a, j : array-like, shape (nv,)
        Tangent velocity, acceleration and jerk (Pinocchio's sense).

    Returns
    -------
    ndarray, shape (P, 6)
        [linear, angular], world frame: the classical jerk of each point [m/s^3]
        (``getPointClassicAccelerationDerivatives``) and the angular jerk of its
        joint [rad/s^3] (angular rows of ``getJointAccelerationDerivatives``).
    """
    import pinocchio as pin

    v, a, j = (np.asarray(x, dtype=float) for x in (v, a, j))

    LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    pin.computeForwardKinematicsDerivatives(model, data, q, v, a)
    out = np.empty((len(pts), 6))
    for k, (jid, M) in enumerate(pts):
        # the binding returns a (rows, 1) matrix as a 1-D array when nv = 1: reshape
        _, a_dq, a_dv, a_da = (np.reshape(m, (3, model.nv)) for m in
                               pin.getPointClassicAccelerationDerivatives(model, data, jid, M, LWA))
        out[k, :3] = a_dq @ v + a_dv @ a + a_da @ j
        _, A_dq, A_dv, A_da = (np.reshape(m, (6, model.nv)) for m in
                               pin.getJointAccelerationDerivatives(model, data, jid, LWA))
        out[k, 3:] = A_dq[3:] @ v + A_dv[3:] @ a + A_da[3:] @ j
    return out


_jerk_of = jerk   # reference() below has a parameter named jerk


def _path_q(model, q, v, a, j, s, t, substeps=4):
    # q(t) = q (+) w(t), w' = dIntegrate_dv(q, w)^-1 v(t), RK4
    import pinocchio as pin

    def vel(tau):
        return v + a * tau + j * tau ** 2 / 2 + s * tau ** 3 / 6

    def rhs(tau, w):
        J = pin.dIntegrate(model, q, w, pin.ArgumentPosition.ARG1)
        return np.linalg.solve(J, vel(tau))

    w = np.zeros(model.nv)
    h = t / substeps
    tau = 0.0
    for _ in range(substeps):
        k1 = rhs(tau, w)
        k2 = rhs(tau + h / 2, w + h / 2 * k1)
        k3 = rhs(tau + h / 2, w + h / 2 * k2)
        k4 = rhs(tau + h, w + h * k3)
        w = w + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        tau += h
    return pin.integrate(model, q, w)


def _acc(model, data, fids, q, v, a):
    import pinocchio as pin

    LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    pin.forwardKinematics(model, data, q, v, a)
    return np.array([np.concatenate([pin.getFrameClassicalAcceleration(model, data, f, LWA).linear,
                                     pin.getFrameAcceleration(model, data, f, LWA).angular])
                     for f in fids])


def path(model: Any, q: ArrayLike, v: ArrayLike, a: ArrayLike, j: ArrayLike, s: ArrayLike,
         t: float) -> tuple[Array, Array, Array, Array]:
    """State (q, v, a, jerk) at time `t` [s] along the path of the module docstring.

    q(t) is integrated on the configuration manifold (RK4 in the tangent space);
    v, a, jerk are the cubic, quadratic and linear Taylor polynomials of the state.
    """
    v, a, j, s = (np.asarray(x, dtype=float) for x in (v, a, j, s))
    qt = _path_q(model, q, v, a, j, s, t)
    return (qt, v + a * t + j * t ** 2 / 2 + s * t ** 3 / 6, a + j * t + s * t ** 2 / 2, j + s * t)


_path = path   # the former private name (tests use it)


def snap(model: Any, data: Any, pts: Sequence[tuple[int, Any]], q: ArrayLike, v: ArrayLike,
         a: ArrayLike, j: ArrayLike, s: ArrayLike, h: float = 2e-3) -> Array:
    """Snap of points fixed in joint frames at one state: Richardson central difference of :func:`jerk`.

    The jerk is evaluated along :func:`path` at t = -2h, -h, h, 2h; the two central
    differences (steps h, 2h) are combined as (4 d_h - d_2h) / 3 (error O(h^4)).

    Returns
    -------
    ndarray, shape (P, 6)
        [linear, angular] snap, world frame [m/s^4], [rad/s^4].
    """
    J = {t: jerk(model, data, pts, *path(model, q, v, a, j, s, t))
         for t in (-2 * h, -h, h, 2 * h)}
    d1 = (J[h] - J[-h]) / (2 * h)
    d2 = (J[2 * h] - J[-2 * h]) / (4 * h)
    return (4 * d1 - d2) / 3


def needs_fd_jerk(model: Any) -> list[str]:
    """Joints whose motion subspace depends on q, where Pinocchio's kinematic derivatives
    disagree with a finite difference of its own acceleration (Pinocchio 4.1), and mimic
    joints, which its kinematic derivatives refuse."""
    def varies(jm):
        jt = JOINT_TYPES.get(jm.shortname())
        return jm.shortname() == "JointModelMimic" or (jt is not None and jt.varying_subspace)

    return [model.names[i] for i in range(1, model.njoints) if varies(model.joints[i])]


def reference(pts: Points, q: ArrayLike, v: ArrayLike | None, a: ArrayLike | None = None,
              j: ArrayLike | None = None, s: ArrayLike | None = None, h: float = 2e-3,
              jerk: str = "analytic") -> dict[str, Array]:
    """Reference motion of the points at one state.

    Returns a dict level -> ndarray: position (P, 12) = [r, A.ravel()],
    velocity .. snap (P, 6) = [linear, angular] world, up to the order given.
    ``jerk="fd"`` takes jerk and snap as Richardson-extrapolated central first and
    second differences of Pinocchio's classical acceleration along the path (for
    joints that :func:`needs_fd_jerk` lists).
    """
    import pinocchio as pin

    model, data = pts.model, pts.data
    LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    out: dict[str, Array] = {}
    args = [x for x in (v, a) if x is not None]
    pin.forwardKinematics(model, data, q, *args)
    pin.updateFramePlacements(model, data)
    out["position"] = np.array([np.concatenate([data.oMf[f].translation, data.oMf[f].rotation.ravel()])
                                for f in pts.fids])
    if v is not None:
        out["velocity"] = np.array([pin.getFrameVelocity(model, data, f, LWA).vector
                                    for f in pts.fids])
    if a is not None:
        out["acceleration"] = _acc(model, data, pts.fids, q, v, a)
    if j is None:
        return out
    if v is None or a is None:
        raise ValueError("reference: a jerk needs v and a")
    s0 = np.zeros_like(j) if s is None else s
    if jerk == "fd":
        f = {t: _acc(model, data, pts.fids, *path(model, q, v, a, j, s0, t)[:3])
             for t in (-2 * h, -h, h, 2 * h)}
        d1 = (f[h] - f[-h]) / (2 * h)
        d2 = (f[2 * h] - f[-2 * h]) / (4 * h)
        out["jerk"] = (4 * d1 - d2) / 3
        if s is not None:
            c1 = (f[h] - 2 * out["acceleration"] + f[-h]) / h ** 2
            c2 = (f[2 * h] - 2 * out["acceleration"] + f[-2 * h]) / (4 * h ** 2)
            out["snap"] = (4 * c1 - c2) / 3
        return out
    out["jerk"] = _jerk_of(model, data, pts.points, q, v, a, j)
    if s is not None:
        out["snap"] = snap(model, data, pts.points, q, v, a, j, s, h)
    return out


def ours(mo: RobotMotion, pts: Points) -> dict[str, Array]:
    """The same quantities from an mbkin RobotMotion with batch shape (S,): level -> (S, P, ·)."""
    from ..kinematics import vector_derivatives

    out: dict[str, list[Array]] = {lvl: [] for lvl in LEVELS[:mo.order + 1]}
    for jid, M in pts.points:
        body = mo._slot_motion(jid)  # joint 0: the world frame
        p, R = np.array(M.translation), np.array(M.rotation)
        r = body.position + np.einsum("...ij,j->...i", body.rotation, p)
        A = body.rotation @ R
        lin = body.linear + vector_derivatives(body.rotation, body.angular, p)
        out["position"].append(np.concatenate([r, A.reshape(A.shape[:-2] + (9,))], axis=-1))
        for k in range(mo.order):
            out[LEVELS[k + 1]].append(np.concatenate([lin[..., k, :], body.angular[..., k, :]],
                                                     axis=-1))
    return {k: np.stack(v, axis=-2) for k, v in out.items()}


def compare(robot: Robot, samples: int = 20, seed: int = 0,
            points: Sequence[tuple[int, Any]] | None = None,
            order: int = 4) -> list[tuple[str, float, float, float, bool]]:
    """Worst errors of mbkin against Pinocchio over random states.

    Returns a list of rows (level, worst abs, worst rel, tolerance, ok); rel is
    per sample the worst absolute error over the points divided by the largest
    reference magnitude at that level. Models with the joints of
    :func:`needs_fd_jerk` use the finite-difference jerk and snap references and
    ``TOLERANCES_FD``.
    """
    import pinocchio as pin

    model = robot.model
    if points is None:
        # every joint frame; a 0-dof robot (fixed joints only) has none: its universe frame
        points = [(j, pin.SE3.Identity()) for j in range(1, model.njoints)] or [
            (f.parentJoint, f.placement) for f in model.frames]
    pts = Points(model, points)
    rng = np.random.default_rng(seed)
    q, *d = random_state(model, rng, (samples,))
    d = d[:order]
    mo = robot.motion(q, *d)
    mine = ours(mo, pts)
    rows = []
    mode = "fd" if needs_fd_jerk(model) else "analytic"
    tol = TOLERANCES_FD if mode == "fd" else TOLERANCES
    refs = [reference(pts, q[i], **dict(zip("vajs", (x[i] for x in d))), jerk=mode)
            for i in range(samples)]
    for lvl in LEVELS[:order + 1]:
        ref = np.stack([r[lvl] for r in refs])  # (S, P, .)
        err = np.abs(mine[lvl] - ref)
        worst_abs = float(err.max())
        scale = np.maximum(np.abs(ref).max(axis=(1, 2)), np.finfo(float).tiny)
        worst_rel = float((err.max(axis=(1, 2)) / scale).max())
        rows.append((lvl, worst_abs, worst_rel, tol[lvl], worst_rel <= tol[lvl]))
    return rows


# --- sensitivities (issue 12): the partials of a random point against Pinocchio and differences

SENS_TOLERANCE = 1e-10  # Pinocchio's Jacobian, J_dot and velocity/acceleration derivatives
SENS_TOLERANCE_FD = 1e-6  # central differences (Richardson) of robot.motion


def _point_levels(mo, frame):
    # (..., n + 1, 3): a point (the origin of `frame`) and its derivatives, from a RobotMotion
    pm = mo.point(frame)
    return np.concatenate([pm.position[..., None, :], pm.derivatives], axis=-2)


def _fd_point_partials(robot, X, frame, h=1e-3):
    # (inputs, levels, 3, nv): Richardson central differences of the point's levels wrt every
    # input (q along pin.integrate), one state X = (q, v, ..)
    import pinocchio as pin

    model, n, nv = robot.model, len(X) - 1, robot.nv
    steps = (h, -h, 2 * h, -2 * h)
    Xs = [np.broadcast_to(x, (n + 1, nv, 4) + x.shape).copy() for x in X]
    for c in range(nv):
        for t, dt in enumerate(steps):
            e = np.zeros(nv)
            e[c] = dt
            Xs[0][0, c, t] = pin.integrate(model, X[0], e)
            for m in range(1, n + 1):
                Xs[m][m, c, t] = X[m] + e
    f = _point_levels(robot.motion(*Xs), frame)  # (inputs, nv, 4, levels, 3)
    fd = (4 * (f[:, :, 0] - f[:, :, 1]) / (2 * h) - (f[:, :, 2] - f[:, :, 3]) / (4 * h)) / 3
    return np.transpose(fd, (0, 2, 3, 1))


def compare_sensitivities(robot, samples: int = 20, seed: int = 0,
                          point=None) -> list[tuple[str, float, float, float, bool]]:
    """Worst errors of ``robot.motion_derivatives`` for one random point, over random states.

    The point is fixed in a random joint frame at a random offset (or ``point = (joint id,
    offset)``), as a frame added to a copy of the model. Pinocchio references
    (LOCAL_WORLD_ALIGNED): ``getFrameJacobian`` for ``partial(0, "q")`` and
    ``partial(k, k-th input)``, ``getPointVelocityDerivatives`` for ``partial(1, "q")``,
    ``getPointClassicAccelerationDerivatives`` for ``partial(2, q | v | a)``,
    ``getFrameJacobianTimeVariation`` for J_dot; central differences of ``robot.motion``
    (q along ``pin.integrate``) for the jerk and snap partials, and for the velocity and
    acceleration ones and J_dot (in time along the path) on the joints of :func:`needs_fd_jerk`.

    Returns rows (label, worst abs, worst rel, tolerance, ok) as :func:`compare`; rel is per
    sample the worst error over the row's partials divided by their largest reference entry.
    """
    import pinocchio as pin

    from .model import Robot
    from .sensitivity import WRT

    model = robot.model
    rng = np.random.default_rng([seed, 12])
    if point is None:
        point = (int(rng.integers(1, model.njoints)), rng.normal(scale=0.1, size=3))
    jid, off = int(point[0]), np.asarray(point[1], dtype=float)
    pts = Points(model, [(jid, pin.SE3(np.eye(3), off))])
    m2, d2, fid, M = pts.model, pts.data, pts.fids[0], pts.points[0][1]
    r2, frame = Robot.from_model(m2, name=robot.name), m2.frames[fid].name
    LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    q, *d = random_state(model, rng, (samples,))
    ps = r2.motion_derivatives(q, *d).point(frame)
    fd_acc = bool(needs_fd_jerk(model))
    labels = ["sens J", "sens vel fd" if fd_acc else "sens vel", "sens acc fd" if fd_acc else "sens acc",
              "sens J_dot fd" if fd_acc else "sens J_dot", "sens jerk fd", "sens snap fd"]
    errs: dict[str, list[tuple[float, float]]] = {lbl: [] for lbl in labels}  # (worst abs, scale)

    def add(lbl, got, ref):
        got, ref = np.asarray(got), np.asarray(ref)
        errs[lbl].append((float(np.abs(got - ref).max()), float(np.abs(ref).max())))

    nv = model.nv
    for i in range(samples):
        X = [q[i]] + [x[i] for x in d]
        pin.computeJointJacobians(m2, d2, X[0])
        pin.updateFramePlacements(m2, d2)
        J = np.reshape(pin.getFrameJacobian(m2, d2, fid, LWA), (6, nv))[:3]  # (6,) when nv = 1
        add(labels[0], np.stack([ps.partial(k, WRT[k])[i] for k in range(5)]),
            np.broadcast_to(J, (5, 3, nv)))
        fd = _fd_point_partials(r2, X, frame)
        if not fd_acc:   # (Pinocchio's kinematic derivatives refuse mimic joints)
            pin.computeForwardKinematicsDerivatives(m2, d2, X[0], X[1], X[2])
        vq = (fd[0, 1] if fd_acc else
              np.reshape(pin.getPointVelocityDerivatives(m2, d2, jid, M, LWA)[0], (3, nv)))
        add(labels[1], ps.partial(1, "q")[i], vq)
        if fd_acc:
            acc = fd[:3, 2]
        else:
            acc = np.stack([np.reshape(x, (3, nv)) for x in
                            pin.getPointClassicAccelerationDerivatives(m2, d2, jid, M, LWA)[1:]])
        add(labels[2], np.stack([ps.partial(2, w)[i] for w in WRT[:3]]), acc)
        if fd_acc:
            dJ = _fd_jdot(r2, X, frame)
        else:
            pin.computeJointJacobiansTimeVariation(m2, d2, X[0], X[1])
            pin.updateFramePlacements(m2, d2)
            dJ = np.reshape(pin.getFrameJacobianTimeVariation(m2, d2, fid, LWA), (6, nv))[:3]
        add(labels[3], ps.jacobian_derivatives[i, 1], dJ)
        add(labels[4], np.stack([ps.partial(3, w)[i] for w in WRT]), fd[:, 3])
        add(labels[5], np.stack([ps.partial(4, w)[i] for w in WRT]), fd[:, 4])
    rows = []
    for lbl in labels:
        e = np.array(errs[lbl])
        tol = SENS_TOLERANCE_FD if lbl.endswith("fd") else SENS_TOLERANCE
        rel = float((e[:, 0] / np.maximum(e[:, 1], np.finfo(float).tiny)).max())
        rows.append((lbl, float(e[:, 0].max()), rel, tol, rel <= tol))
    return rows


def _fd_jdot(robot, X, frame, h=1e-3):
    # J_dot of the point as a central difference (Richardson) of J along the manifold path
    def J(t):
        st = path(robot.model, *X[:4], X[4] if len(X) > 4 else np.zeros_like(X[1]), t)
        return robot.motion_derivatives(st[0], st[1]).point(frame).jacobian

    d1 = (J(h) - J(-h)) / (2 * h)
    d2 = (J(2 * h) - J(-2 * h)) / (4 * h)
    return (4 * d1 - d2) / 3
