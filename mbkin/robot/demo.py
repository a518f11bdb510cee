r"""Demonstration motions of a Pinocchio model, with their exact derivatives to snap.

What ``mbkin view ROBOT --animate`` plays. Every joint moves along a fixed
tangent direction :math:`u_j` of its own configuration space, at its own
harmonic of the period :math:`D`:

.. math::

    q_j(t) = q_{0,j} \oplus s_j(t)\, u_j, \qquad
    s_j(t) = \sin(n_j \omega t + \varphi_j) - \sin\varphi_j, \qquad \omega = 2\pi / D

so that :math:`q(0) = q_0` (the reference pose is the first frame), the motion
is :math:`D`-periodic (it loops without a jump), and along each joint's
one-parameter path the tangent-space derivatives are exact for any joint type
(revolute, prismatic, spherical, free-flyer, ...):
:math:`v_j = \dot s_j u_j`, :math:`a_j = \ddot s_j u_j`, ...,
:math:`s_j^{(k)} = (n_j\omega)^k \sin(n_j\omega t + \varphi_j + k\pi/2)`.
Joints move at different harmonics :math:`n_j \in \{1, 2, 3\}`, so the velocity,
acceleration, jerk and snap of a point point different ways. A floating base
(the root free-flyer the loaders add) stays still unless asked.

May import: numpy, Pinocchio (inside functions).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["demo_trajectory", "rest_configuration"]

_HARMONICS = (1, 2, 3)


def rest_configuration(model) -> NDArray[np.float64]:
    """A presentable configuration of a Pinocchio model with no reference pose.

    Pinocchio's neutral configuration, with every one-dof joint whose limits
    are finite put at the middle of its range.

    Parameters
    ----------
    model : pinocchio.Model

    Returns
    -------
    numpy.ndarray, shape (nq,)
    """
    import pinocchio as pin

    q = np.array(pin.neutral(model), dtype=float)
    lo = np.asarray(model.lowerPositionLimit, dtype=float)
    hi = np.asarray(model.upperPositionLimit, dtype=float)
    for joint in model.joints[1:]:
        if joint.nq == 1 and joint.nv == 1:
            i = joint.idx_q
            if np.isfinite(lo[i]) and np.isfinite(hi[i]) and hi[i] - lo[i] < 1e6:
                q[i] = 0.5 * (lo[i] + hi[i])
    return q


def _is_floating_base(model, j: int) -> bool:
    return j == 1 and model.joints[j].shortname() == "JointModelFreeFlyer"


def demo_trajectory(
    model,
    times: ArrayLike,
    duration: float,
    q0: ArrayLike | None = None,
    amplitude: float = 0.3,
    *,
    move_base: bool = False,
    seed: int = 7,
) -> tuple[NDArray[np.float64], list[NDArray[np.float64]]]:
    """Demonstration motion of a Pinocchio model and its derivatives, exact to snap.

    Parameters
    ----------
    model : pinocchio.Model
    times : array-like, shape (T,)
        Sample times [s].
    duration : float
        Period D [s]; joint j moves at harmonic n_j in {1, 2, 3} of 1/D.
    q0 : array-like, shape (nq,), optional
        Configuration at t = 0 (the centre of the motion); default
        :func:`rest_configuration`.
    amplitude : float
        Largest excursion of a joint coordinate, [rad] or [m]; reduced so that
        one-dof joints stay within their limits.
    move_base : bool
        Also move a root free-flyer (default: it stays at q0).
    seed : int
        Seed of the tangent directions u_j (the same motion every run).

    Returns
    -------
    q : numpy.ndarray, shape (T, nq)
    derivatives : list of four numpy.ndarray, shape (T, nv)
        v, a, jerk, snap in Pinocchio's tangent convention (a free-flyer's v
        is its body-frame twist; a, jerk, snap are plain time derivatives of v).
    """
    import pinocchio as pin

    q0 = rest_configuration(model) if q0 is None else np.asarray(q0, dtype=float)
    t = np.asarray(times, dtype=float)  # (T,)
    rng = np.random.default_rng(seed)
    u = amplitude * rng.uniform(0.5, 1.0, model.nv) * rng.choice([-1.0, 1.0], model.nv)  # (nv,)
    w = 2.0 * np.pi / float(duration)  # [rad/s]
    lo, hi = np.asarray(model.lowerPositionLimit), np.asarray(model.upperPositionLimit)
    # per velocity coordinate: the joint's harmonic n and phase phi
    n = np.ones(model.nv)
    phi = np.zeros(model.nv)
    for j in range(1, model.njoints):
        joint = model.joints[j]
        sl = slice(joint.idx_v, joint.idx_v + joint.nv)
        n[sl] = _HARMONICS[(j - 1) % len(_HARMONICS)]
        phi[sl] = 0.7 + 1.3 * j  # [rad] no derivative of s vanishes at t = 0
        if _is_floating_base(model, j) and not move_base:
            u[sl] = 0.0
        elif joint.nq == 1 and joint.nv == 1:
            i, k = joint.idx_q, joint.idx_v
            # q - q0 = s u with s in [-1 - sin(phi), 1 - sin(phi)]: the largest move
            # along the sign of u and against it
            s_hi, s_lo = 1.0 - np.sin(phi[k]), 1.0 + np.sin(phi[k])
            room_up, room_down = hi[i] - q0[i], q0[i] - lo[i]  # [rad] or [m]
            if u[k] < 0:
                room_up, room_down = room_down, room_up
            bound = abs(u[k])
            for room, reach in ((room_up, s_hi), (room_down, s_lo)):
                if np.isfinite(room) and reach > 1e-12:
                    bound = min(bound, 0.9 * max(room, 0.0) / reach)
            u[k] = np.sign(u[k]) * bound
    phase = w * n * t[:, None] + phi  # (T, nv)
    s = np.sin(phase) - np.sin(phi)  # (T, nv)
    # s^(k) = (n w)^k sin(phase + k pi/2)
    ds = [(n * w) ** k * np.sin(phase + 0.5 * k * np.pi) * u for k in range(1, 5)]
    q = np.stack([pin.integrate(model, q0, si * u) for si in s])  # (T, nq), one call per sample
    return q, ds
