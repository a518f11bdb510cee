r"""Section 1 of ``mbkin bench``: trajectory kinematics of robots, mbkin against Pinocchio.

T random samples of (q, v, a, jerk, snap) of a robot; mbkin's
``robot.motion(q, v, a, jerk, snap).bodies`` (order 4, every body, one batched call)
against Pinocchio called per sample from Python:

(a) ``forwardKinematics(q, v, a)`` + ``getVelocity`` and ``getClassicalAcceleration``
    of every joint (LOCAL_WORLD_ALIGNED);
(b) jerk of every joint origin: :func:`mbkin.robot.reference.jerk`, Pinocchio's
    kinematic derivatives (``computeForwardKinematicsDerivatives``, then
    :math:`a_q v + a_v a + a_a \dddot q` with ``getPointClassicAccelerationDerivatives``
    and the angular rows of ``getJointAccelerationDerivatives``);
(c) snap: :func:`mbkin.robot.reference.snap`, the Richardson central difference of
    (b) along the manifold path of :func:`mbkin.robot.reference.path`.

Routes (b) and (c) are the reference that ``mbkin verify`` and the tests use (one
Pinocchio reference in the package). Costs are in nanoseconds per body-sample (time
/ (T nb)); the ratios are mbkin's cost over each route's (below 1: mbkin is cheaper).
The last columns check that both sides computed the same motion: max abs
difference of velocity and acceleration against (a), of jerk against (b), and of
snap against (c) relative to the largest snap. Imports Pinocchio (through
:mod:`mbkin.robot`).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from .report import best_time, version

__all__ = ["ROBOTS", "random_trajectory", "pin_route_a", "pin_route_b", "pin_route_c",
           "agreement", "trajectory_bench"]

ROBOTS = ("panda", "talos")

Array = NDArray[np.float64]


def random_trajectory(model: Any, samples: int,
                      rng: np.random.Generator) -> tuple[Array, Array, Array, Array, Array]:
    """q (T, nq) on the manifold and v, a, jerk, snap (T, nv) standard normal."""
    from ..robot import reference

    return reference.random_state(model, rng, batch=(samples,))


def _joint_origins(model: Any) -> list[tuple[int, Any]]:
    import pinocchio as pin

    return [(j, pin.SE3.Identity()) for j in range(1, model.njoints)]


def pin_route_a(model: Any, data: Any, q: Array, v: Array, a: Array) -> tuple[Array, Array]:
    """Route (a), per sample: ``forwardKinematics`` + velocity and classical acceleration.

    Returns (velocity, acceleration), each (T, njoints-1, 6) [linear, angular], LWA.
    """
    import pinocchio as pin

    rf = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    T, nj = q.shape[0], model.njoints
    vel, acc = np.empty((T, nj - 1, 6)), np.empty((T, nj - 1, 6))
    for i in range(T):
        pin.forwardKinematics(model, data, q[i], v[i], a[i])
        for j in range(1, nj):
            vel[i, j - 1] = pin.getVelocity(model, data, j, rf).vector
            acc[i, j - 1] = pin.getClassicalAcceleration(model, data, j, rf).vector
    return vel, acc


def pin_route_b(model: Any, data: Any, q: Array, v: Array, a: Array, jerk: Array) -> Array:
    """Route (b), per sample: :func:`mbkin.robot.reference.jerk` of every joint origin.

    Returns (T, njoints-1, 6): [classical linear jerk, angular jerk], world frame.
    """
    from ..robot import reference

    pts = _joint_origins(model)
    out = np.empty((q.shape[0], model.njoints - 1, 6))
    for i in range(q.shape[0]):
        out[i] = reference.jerk(model, data, pts, q[i], v[i], a[i], jerk[i])
    return out


def pin_route_c(model: Any, data: Any, q: Array, v: Array, a: Array, jerk: Array,
                snap: Array) -> Array:
    """Route (c), per sample: :func:`mbkin.robot.reference.snap` of every joint origin.

    Returns (T, njoints-1, 6): [linear, angular] snap, world frame.
    """
    from ..robot import reference

    pts = _joint_origins(model)
    out = np.empty((q.shape[0], model.njoints - 1, 6))
    for i in range(q.shape[0]):
        out[i] = reference.snap(model, data, pts, q[i], v[i], a[i], jerk[i], snap[i])
    return out


def agreement(bodies: Any, vel: Array, acc: Array, jerk_b: Array,
              snap_c: Array | None) -> dict[str, float]:
    """Max abs differences between mbkin's levels and Pinocchio's routes (world frame).

    ``"v,a"``: velocity and acceleration against route (a) (Pinocchio's LWA
    velocity and classical acceleration of a joint are the world velocity and
    acceleration of its origin); ``"jerk"``: against route (b); ``"snap"``: against
    route (c), divided by 1 + the largest snap.
    """
    lin, ang = bodies.linear, bodies.angular            # (T, nb, 4, 3)
    err = {
        "v,a": max(np.abs(vel[..., :3] - lin[..., 0, :]).max(),
                   np.abs(vel[..., 3:] - ang[..., 0, :]).max(),
                   np.abs(acc[..., :3] - lin[..., 1, :]).max(),
                   np.abs(acc[..., 3:] - ang[..., 1, :]).max()),
        "jerk": max(np.abs(jerk_b[..., :3] - lin[..., 2, :]).max(),
                    np.abs(jerk_b[..., 3:] - ang[..., 2, :]).max()),
    }
    if snap_c is not None:
        scale = 1.0 + np.abs(lin[..., 3, :]).max() + np.abs(ang[..., 3, :]).max()
        err["snap"] = max(np.abs(snap_c[..., :3] - lin[..., 3, :]).max(),
                          np.abs(snap_c[..., 3:] - ang[..., 3, :]).max()) / scale
    return {k: float(x) for k, x in err.items()}


def _kernel_name() -> str:
    from ..robot import tree

    kern = tree.kernel()
    return "numpy: MBKIN_NUMBA=0 or numba not importable" if kern is None else f"numba {version('numba')}"


def trajectory_bench(robot_name: str, samples: int = 4000, repeat: int = 3, seed: int = 0,
                     pin_samples: int | None = None) -> dict[str, Any]:
    """Section 1 for one robot: a dict of ns per body-sample and agreement figures.

    Parameters
    ----------
    robot_name : str
        Example-robot-data name or URDF / MJCF path (:func:`mbkin.load_robot`).
    samples : int
        T, the number of random samples.
    repeat : int
        Best of `repeat` (after a warm-up call).
    seed : int
        Seed of the random samples.
    pin_samples : int, optional
        Time the per-sample Pinocchio routes on the first `pin_samples` samples only
        (their cost per sample does not depend on T); default: all T.
    """
    from ..robot import load_robot

    robot = load_robot(robot_name)
    model = robot.model
    data = model.createData()
    rng = np.random.default_rng(seed)
    q, v, a, j, s = random_trajectory(model, samples, rng)
    nb = len(robot.bodies)
    Tp = samples if pin_samples is None else min(samples, int(pin_samples))

    def ns(seconds: float, T: int) -> float:
        return seconds / (T * nb) * 1e9

    kernel = _kernel_name()  # waits for the compiled kernel (load_robot compiles it in the background)
    t_mbkin = best_time(lambda: robot.motion(q, v, a, j, s).bodies, repeat=max(repeat, 5))
    qp, vp, ap, jp, sp = q[:Tp], v[:Tp], a[:Tp], j[:Tp], s[:Tp]
    t_a = best_time(lambda: pin_route_a(model, data, qp, vp, ap), repeat=repeat)
    t_b = best_time(lambda: pin_route_b(model, data, qp, vp, ap, jp), repeat=repeat)
    t_c = best_time(lambda: pin_route_c(model, data, qp, vp, ap, jp, sp), repeat=repeat)

    # agreement on (at most) 200 samples
    k = min(Tp, 200)
    bodies = robot.motion(q[:k], v[:k], a[:k], j[:k], s[:k]).bodies
    vel, acc = pin_route_a(model, data, q[:k], v[:k], a[:k])
    err = agreement(bodies, vel, acc, pin_route_b(model, data, q[:k], v[:k], a[:k], j[:k]),
                    pin_route_c(model, data, q[:k], v[:k], a[:k], j[:k], s[:k]))
    return {
        "robot": robot.name if getattr(robot, "name", None) else str(robot_name), "nb": nb,
        "samples": samples, "pin_samples": Tp, "kernel": kernel,
        "mbkin": ns(t_mbkin, samples), "a": ns(t_a, Tp), "b": ns(t_b, Tp), "c": ns(t_c, Tp),
        "err": err,
    }
