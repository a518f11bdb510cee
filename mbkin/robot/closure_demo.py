"""Closed chains at work: the inputs a robot's loops leave, a demonstration motion, a bench.

- :func:`choose_actuated`: 1-dof joints that can drive the loops (the others close them);
- :func:`demo_motion`: a loop-consistent motion (``mbkin view MODEL.xml --animate``);
- :func:`closure_bench`: the time of :meth:`Closure.complete` on the shipped leg.
"""

from __future__ import annotations

import warnings

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import AssemblyError, RedundantConstraintWarning, SingularConfigurationError
from .closure import RANK_RTOL, Closure, FreeMotionWarning

__all__ = ["choose_actuated", "demo_motion", "closure_bench"]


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
