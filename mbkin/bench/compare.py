r"""mbkin side by side with C++ Pinocchio, Python Pinocchio, Exudyn and a plain numpy floor.

Four tables, each a list of row dicts from one function plus its text:

1. :func:`cpp_rows` -- trajectory kinematics per body-sample at T = 4000 (and 10^5):
   mbkin order 2 (position, rotation, velocity, acceleration of every body: the outputs
   of the v+a route) and order 4 (to snap) against the C++ anchor's v+a route and jerk
   route (:mod:`mbkin.bench.cpp`), on the same random samples. Ratios are mbkin over
   the faster C++ build of each route (below 1: mbkin is cheaper).
2. :func:`latency_rows` -- one call at T = 1, 10, 100 samples:
   ``robot.motion(q, v, a, jerk, snap).point(frame, offset).snap`` against T calls of
   ``pinocchio.forwardKinematics(model, data, q, v, a)`` from Python and against the C++
   v+a route over the same T samples (T = 1: one sample, 1-D inputs).
3. :func:`thread_rows` -- mbkin order 4 with ``mbkin.set_num_threads(1)`` and with every
   usable core: the speed-up this machine gives (it reports what it sees; kernels that
   do not split samples across threads give about 1).
4. :func:`fourbar_rows` -- closed-loop analysis per time step on the shipped four-bar
   (crank at 1 rev/s, 200 steps over 1 s): :func:`mbkin.analyze` at order 0 and 4;
   Exudyn's static solver with the crank angle prescribed over its load steps (the
   planar model, ``NodeRigidBody2D`` + ``RevoluteJoint2D``, since Exudyn's spatial
   revolute joints make the all-revolute loop redundant, which its solver refuses); and
   :func:`numpy_fourbar`, a dense Newton in plain numpy on mbkin's own spatial equations
   (18 + 3 Euler-parameter coordinates, 20 joint rows, 1 driver, 3 normalisation rows:
   Gauss-Newton on the normal equations, exact since the system is consistent), the
   floor of what a step costs without any library around it. Exudyn and the floor give
   positions only; every row is checked against mbkin's rocker angle.

Exudyn writes nothing: its solution file, sensors and solver information are switched
off (checked by the tests in a scratch directory), and its console output is silenced
for the run. Nothing here is a test: the figures depend on the machine.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["FRAMES", "cpp_builds", "cpp_rows", "latency_rows", "thread_rows", "numpy_fourbar",
           "exudyn_fourbar", "freudenstein", "fourbar_rows", "side_by_side", "side_by_side_text"]

# the frame whose point the latency rows evaluate (fallback: the last body)
FRAMES = {"panda": ("panda_hand", (0.0, 0.0, 0.1)), "talos": ("gripper_left_base_link",
                                                              (0.0, 0.0, -0.1))}


def _bench():
    from .. import bench  # best_time, random_trajectory, format_table live in the package

    return bench


def _ns(seconds, T, nb):
    return seconds / (T * nb) * 1e9


# --- the C++ builds -----------------------------------------------------------------------------

def cpp_builds(variants: Sequence[str] = ("linked", "native"), cache: Any = None,
               progress: Callable[[str], None] | None = None) -> tuple[dict[str, Any], dict[str, str]]:
    """Build (or find cached) the anchor programs: ({variant: path}, {variant: reason})."""
    from . import cpp

    exes, skipped = {}, {}
    reason = cpp.unavailable()
    for var in variants:
        if reason:
            skipped[var] = reason
            continue
        if progress:
            progress(f"C++ anchor: building ({var}, cached after the first run)")
        try:
            exes[var] = cpp.build(var, cache=cache)
        except (RuntimeError, OSError) as exc:
            skipped[var] = str(exc).splitlines()[0]
    return exes, skipped


# --- 1. trajectory against C++ ------------------------------------------------------------------

def cpp_rows(robot_name: str, samples: Sequence[int] = (4000,), exes: dict[str, Any] | None = None,
             repeat: int = 5, seed: int = 0) -> list[dict[str, Any]]:
    """Rows of table 1 for one robot, one per T in `samples`.

    Each row: ``robot``, ``nb``, ``T``, ``o2``, ``o4`` (mbkin ns per body-sample),
    ``va`` and ``jerk`` ({variant: ns per body-sample}), ``va_best``/``jerk_best``
    (the faster build) and ``va_build``/``jerk_build`` (which one).
    """
    from ..robot import load_robot

    robot = load_robot(robot_name)
    return [_cpp_row(robot, robot_name, int(T), exes or {}, repeat, seed) for T in samples]


def _cpp_row(robot, robot_name, T, exes, repeat, seed):
    from . import cpp

    b = _bench()
    nb = len(robot.bodies)
    q, v, a, j, s = b.random_trajectory(robot.model, T, np.random.default_rng(seed))
    rep = repeat if T <= 10_000 else max(2, repeat // 2)
    row = {"robot": robot_name, "nb": nb, "T": T,
           "o2": _ns(b.best_time(lambda: robot.motion(q, v, a).bodies, repeat=rep), T, nb),
           "o4": _ns(b.best_time(lambda: robot.motion(q, v, a, j, s).bodies, repeat=rep), T, nb),
           "va": {}, "jerk": {}}
    for var, exe in exes.items():
        res = cpp.run(exe, robot.model, q, v, a, j, repeat=rep)
        row["va"][var], row["jerk"][var] = res["va_ns"], res["jerk_ns"]
    for route in ("va", "jerk"):
        if row[route]:
            var = min(row[route], key=row[route].get)
            row[f"{route}_best"], row[f"{route}_build"] = row[route][var], var
        else:
            row[f"{route}_best"] = row[f"{route}_build"] = None
    return row


# --- 2. latency ---------------------------------------------------------------------------------

def latency_rows(robot_name: str, sizes: Sequence[int] = (1, 10, 100), exe: Any = None,
                 repeat: int = 5, seed: int = 0) -> list[dict[str, Any]]:
    """Rows of table 2 for one robot: µs per call at each T in `sizes`.

    Each row: ``robot``, ``T``, ``frame``, ``mbkin`` (motion + point snap), ``pin_py``
    (T Python calls of ``forwardKinematics(q, v, a)``), ``cpp`` (the C++ v+a route over
    the T samples, `exe`'s build, or None).
    """
    import pinocchio as pin

    from ..robot import load_robot
    from . import cpp

    b = _bench()
    robot = load_robot(robot_name)
    model, data = robot.model, robot.model.createData()
    frame, offset = FRAMES.get(robot_name, (robot.bodies[-1], (0.0, 0.0, 0.0)))
    rng = np.random.default_rng(seed)
    q, v, a, j, s = b.random_trajectory(model, max(sizes), rng)
    rows = []
    for T in sizes:
        args = [x[0] for x in (q, v, a, j, s)] if T == 1 else [x[:T] for x in (q, v, a, j, s)]
        qs, vs, as_ = q[:T], v[:T], a[:T]

        def mbkin_call(args=args):
            return robot.motion(*args).point(frame, offset).snap

        def pin_calls(qs=qs, vs=vs, as_=as_):
            for i in range(qs.shape[0]):
                pin.forwardKinematics(model, data, qs[i], vs[i], as_[i])

        row = {"robot": robot_name, "T": int(T), "frame": frame,
               "mbkin": b.best_time(mbkin_call, repeat=repeat) * 1e6,
               "pin_py": b.best_time(pin_calls, repeat=repeat) * 1e6, "cpp": None}
        if exe is not None:
            res = cpp.run(exe, model, q[:T], v[:T], a[:T], j[:T], repeat=repeat)
            row["cpp"] = res["va_seconds"] * 1e6
        rows.append(row)
    return rows


# --- 3. threads ---------------------------------------------------------------------------------

def thread_rows(robot_name: str, samples: int = 100_000, repeat: int = 3,
                seed: int = 0) -> dict[str, Any]:
    """Row of table 3 for one robot: mbkin order 4 on 1 thread and on every usable core."""
    from .. import _kernels
    from .._kernels import threads
    from ..robot import load_robot

    b = _bench()
    robot = load_robot(robot_name)
    nb = len(robot.bodies)
    rng = np.random.default_rng(seed)
    q, v, a, j, s = b.random_trajectory(robot.model, int(samples), rng)
    saved = list(threads._requested)
    hi = threads.max_threads()
    out: dict[str, Any] = {"robot": robot_name, "nb": nb, "T": int(samples), "threads": hi,
                           "kernel": _kernels.active("tree")}
    try:
        for key, n in (("one", 1), ("all", hi)):
            threads.set_num_threads(n)
            out[key] = _ns(b.best_time(lambda: robot.motion(q, v, a, j, s).bodies,
                                       repeat=repeat), int(samples), nb)
    finally:
        threads._requested[:] = saved
    out["speedup"] = out["one"] / out["all"] if out["all"] > 0 else None
    return out


# --- 4. the four-bar ----------------------------------------------------------------------------

# fourbar.toml: ground pivots O2 = (0, 0, 0), O4 = (0.30, 0, 0); crank a, coupler b, rocker c;
# each link's x axis runs along it from its first joint; crank angle 30 deg + 2 pi t
_A, _B, _C, _D = 0.10, 0.35, 0.25, 0.30
_TH2 = math.radians(30.0)
_OMEGA = 2.0 * math.pi
# revolute joints (body_i, point_i, body_j, point_j), body -1 = ground, all axes z
_JOINTS = ((-1, (0.0, 0.0, 0.0), 0, (0.0, 0.0, 0.0)),
           (0, (_A, 0.0, 0.0), 1, (0.0, 0.0, 0.0)),
           (1, (_B, 0.0, 0.0), 2, (_C, 0.0, 0.0)),
           (-1, (_D, 0.0, 0.0), 2, (0.0, 0.0, 0.0)))
_EX, _EY, _EZ = np.eye(3)


def _pairs():
    # every (body, body-fixed vector) whose A v and d(A v)/dp a residual needs, and per joint
    # the pair ids: (point_i, point_j, x_i, y_i, z_j); -1 where body i is the ground
    pairs, ids = [], []

    def pid(b, v):
        if b < 0:
            return -1
        pairs.append((b, v))
        return len(pairs) - 1

    for bi, si, bj, sj in _JOINTS:
        ids.append((pid(bi, si), pid(bj, sj), pid(bi, tuple(_EX)), pid(bi, tuple(_EY)),
                    pid(bj, tuple(_EZ))))
    driver = pid(0, tuple(_EX))
    return (np.array([b for b, _ in pairs]), np.array([v for _, v in pairs], dtype=float),
            ids, driver)


_PB, _PV, _PIDS, _PDRV = _pairs()
_D3 = np.arange(3)
_I3 = np.eye(3)
_NR = (np.array([21, 22, 23]), np.array([3, 10, 17]))


def _rotations(p):
    # A(p) = (2 e0^2 - 1) I + 2 (e e^T + e0 e~) for unit Euler parameters p = [e0, e], (n, 3, 3)
    e0, e = p[:, 0], p[:, 1:]
    A = 2.0 * e[:, :, None] * e[:, None, :]
    A[:, _D3, _D3] += (2.0 * e0 * e0 - 1.0)[:, None]
    w = 2.0 * e0[:, None] * e
    A[:, 0, 1] -= w[:, 2]
    A[:, 0, 2] += w[:, 1]
    A[:, 1, 0] += w[:, 2]
    A[:, 1, 2] -= w[:, 0]
    A[:, 2, 0] -= w[:, 1]
    A[:, 2, 1] += w[:, 0]
    return A


def _dAs(p, s):
    # d(A(p) s)/dp, (m, 3, 4) = [4 e0 s + 2 e x s,  2 ((e.s) I + e s^T) - 2 e0 s~]
    e0, e = p[:, 0], p[:, 1:]
    out = np.empty((len(p), 3, 4))
    exs = np.stack([e[:, 1] * s[:, 2] - e[:, 2] * s[:, 1], e[:, 2] * s[:, 0] - e[:, 0] * s[:, 2],
                    e[:, 0] * s[:, 1] - e[:, 1] * s[:, 0]], axis=1)
    out[:, :, 0] = 4.0 * e0[:, None] * s + 2.0 * exs
    D = 2.0 * e[:, :, None] * s[:, None, :]
    D[:, _D3, _D3] += 2.0 * (e * s).sum(axis=1)[:, None]
    w = 2.0 * e0[:, None] * s
    D[:, 0, 1] += w[:, 2]
    D[:, 0, 2] -= w[:, 1]
    D[:, 1, 0] -= w[:, 2]
    D[:, 1, 2] += w[:, 0]
    D[:, 2, 0] += w[:, 1]
    D[:, 2, 1] -= w[:, 0]
    out[:, :, 1:] = D
    return out


def _fourbar_system(q, t):
    r"""Residual (24,) and Jacobian (24, 21) of the four-bar in [r_b, p_b] coordinates.

    Per revolute joint (Haug): :math:`r_i + A_i s_i - r_j - A_j s_j = 0` and
    :math:`(A_i x) \cdot (A_j z) = (A_i y) \cdot (A_j z) = 0`; the driver
    :math:`(A_0 x) \cdot (-\sin\theta, \cos\theta, 0) = 0`, :math:`\theta = 30° + 2\pi t`;
    :math:`p_b^T p_b = 1` per body.
    """
    Q = q.reshape(3, 7)
    r, p = Q[:, :3], Q[:, 3:]
    P = p[_PB]
    AV = (_rotations(p)[_PB] @ _PV[:, :, None])[:, :, 0]   # (m, 3) A_b v of every pair
    dAV = _dAs(P, _PV)                                       # (m, 3, 4)
    phi = np.empty(24)
    J = np.zeros((24, 21))
    row = 0
    for (bi, si, bj, _), (ii, ij, ix, iy, iz) in zip(_JOINTS, _PIDS):
        ci, cj = 7 * bi, 7 * bj
        phi[row:row + 3] = (np.asarray(si) if ii < 0 else r[bi] + AV[ii]) - r[bj] - AV[ij]
        if ii >= 0:
            J[row:row + 3, ci:ci + 3] = _I3
            J[row:row + 3, ci + 3:ci + 7] = dAV[ii]
        J[row:row + 3, cj:cj + 3] = -_I3
        J[row:row + 3, cj + 3:cj + 7] = -dAV[ij]
        hj = AV[iz]
        for k, (ia, f) in enumerate(((ix, _EX), (iy, _EY))):
            fi = f if ia < 0 else AV[ia]
            phi[row + 3 + k] = fi @ hj
            if ia >= 0:
                J[row + 3 + k, ci + 3:ci + 7] = hj @ dAV[ia]
            J[row + 3 + k, cj + 3:cj + 7] = fi @ dAV[iz]
        row += 5
    th = _TH2 + _OMEGA * t
    n = np.array([-math.sin(th), math.cos(th), 0.0])
    phi[row] = n @ AV[_PDRV]
    J[row, 3:7] = n @ dAV[_PDRV]
    phi[row + 1:] = (p * p).sum(axis=1) - 1.0
    J[_NR] = 2 * p[:, 0]
    for k in range(3):
        J[21 + k, 7 * k + 4:7 * k + 7] = 2 * p[k, 1:]
    return phi, J



def numpy_fourbar(q0: ArrayLike, times: ArrayLike, tol: float = 1e-11,
                  max_iter: int = 25) -> tuple[NDArray[np.float64], int]:
    """The plain-numpy floor: dense Newton on the four-bar's equations at each time.

    Gauss-Newton on the normal equations (``numpy.linalg.solve`` of J^T J), from the
    previous step's configuration, until ``max |Phi| <= tol`` (mbkin's default test).

    Parameters
    ----------
    q0 : array-like, shape (21,)
        Starting guess ``[r_b, p_b]`` (crank, coupler, rocker), e.g. mbkin's ``m.q0()``.
    times : array-like, shape (T,)
        [s].

    Returns
    -------
    q : ndarray, shape (T, 21)
    iterations : int
        Newton iterations over all steps.
    """
    q = np.array(q0, dtype=float)
    times = np.asarray(times, dtype=float)
    out = np.empty((len(times), 21))
    its = 0
    for k, t in enumerate(times):
        for _ in range(max_iter):
            phi, J = _fourbar_system(q, t)
            if np.abs(phi).max() <= tol:
                break
            q -= np.linalg.solve(J.T @ J, J.T @ phi)
            its += 1
        else:
            raise RuntimeError(f"numpy four-bar: no convergence at t = {t}")
        out[k] = q
    return out, its


def _exudyn_settings(steps, duration):
    import exudyn as exu

    ss = exu.SimulationSettings()
    ss.staticSolver.numberOfLoadSteps = int(steps)
    ss.staticSolver.loadStepDuration = float(duration)
    ss.staticSolver.adaptiveStep = False
    ss.staticSolver.verboseMode = 0
    ss.staticSolver.verboseModeFile = 0
    ss.staticSolver.newton.relativeTolerance = 1e-11
    ss.staticSolver.newton.absoluteTolerance = 1e-11
    ss.linearSolver.solverType = exu.LinearSolverType.EigenDense
    ss.solution.file.write = False          # no solution/ folder in the working directory
    ss.solution.sensors.active = False
    ss.solution.restart.write = False
    ss.show.globalTimers = ss.show.statistics = ss.show.computationTime = False
    return ss


def exudyn_fourbar(steps: int = 200, duration: float = 1.0,
                   record: bool = False) -> tuple[Callable[[], bool], Callable[[], Any]]:
    """Exudyn's planar four-bar, crank angle prescribed: ``solve() -> bool`` and its history.

    ``solve()`` runs ``exudyn.SolveStatic`` over `steps` load steps covering `duration`
    seconds from the initial poses (the driver's offset is a symbolic user function of
    the load-step time where this Exudyn has them, else a Python one) and returns True
    on success. With `record`, a sensor keeps the rocker's angle in memory (no file):
    ``history()`` gives (times, rocker angle [rad]) of the last solve.
    """
    import exudyn as exu
    from exudyn.itemInterface import (
        CoordinateConstraint,
        MarkerBodyPosition,
        MarkerNodeCoordinate,
        NodePointGround,
        NodeRigidBody2D,
        ObjectGround,
        ObjectRigidBody2D,
        RevoluteJoint2D,
        SensorNode,
    )

    th3 = math.radians(32.04960262005022)
    th4 = math.radians(70.54692194916343)
    SC = exu.SystemContainer()
    mbs = SC.AddSystem()
    ground = mbs.AddObject(ObjectGround())
    nodes, objs = [], []
    for x, y, phi in ((0.0, 0.0, _TH2), (_A * math.cos(_TH2), _A * math.sin(_TH2), th3),
                      (_D, 0.0, th4)):
        nodes.append(mbs.AddNode(NodeRigidBody2D(referenceCoordinates=[x, y, phi])))
        objs.append(mbs.AddObject(ObjectRigidBody2D(nodeNumber=nodes[-1], mass=1.0, inertia=1.0)))

    def marker(body, pt):
        o = ground if body < 0 else objs[body]
        return mbs.AddMarker(MarkerBodyPosition(bodyNumber=o, localPosition=[pt[0], pt[1], 0.0]))

    for bi, si, bj, sj in _JOINTS:
        mbs.AddObject(RevoluteJoint2D(markerNumbers=[marker(bi, si), marker(bj, sj)]))
    m_ground = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=mbs.AddNode(NodePointGround()),
                                                  coordinate=0))
    m_crank = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=nodes[0], coordinate=2))

    def offset(mbs, t, itemNumber, lOffset):   # crank rotation from its reference angle
        return _OMEGA * t

    uf = offset
    try:   # a compiled (symbolic) user function: no Python call inside the solver
        from exudyn.advancedUtilities import CreateSymbolicUserFunction

        uf = CreateSymbolicUserFunction(mbs, offset, "offsetUserFunction",
                                        itemTypeName="ObjectConnectorCoordinate")
    except Exception:  # pragma: no cover - an Exudyn without symbolic user functions
        uf = offset
    mbs.AddObject(CoordinateConstraint(markerNumbers=[m_ground, m_crank], offset=0.0,
                                       offsetUserFunction=uf))
    sensor = None
    if record:
        sensor = mbs.AddSensor(SensorNode(nodeNumber=nodes[2], writeToFile=False,
                                          storeInternal=True,
                                          outputVariableType=exu.OutputVariableType.Coordinates))
    mbs.Assemble()
    ss = _exudyn_settings(steps, duration)
    if record:
        ss.solution.sensors.active = True     # in memory only: writeToFile=False
        ss.solution.sensors.writePeriod = duration / steps / 2
    keep = [uf]   # the symbolic function must outlive the solver

    def solve():
        mbs.systemData.SetODE2Coordinates(np.zeros(9), configuration=exu.ConfigurationType.Initial)
        return bool(exu.SolveStatic(mbs, ss)) and bool(keep)

    def history():
        data = np.asarray(mbs.GetSensorStoredData(sensor))   # rows [t, x, y, phi] (displacement)
        return data[:, 0], th4 + data[:, 3]

    return solve, history


def _rocker_angle_from_q(q):
    # the rocker turns about z: ep = [cos(t/2), 0, 0, sin(t/2)]
    return 2.0 * np.arctan2(q[..., 20], q[..., 17])


def freudenstein(times: ArrayLike) -> NDArray[np.float64]:
    r"""The rocker's absolute angle [rad] from the crank's by the closed form, (T,).

    With crank pin :math:`B = a(\cos\theta_2, \sin\theta_2)` and rocker pin
    :math:`C = (d + c\cos\theta_4, c\sin\theta_4)`, :math:`|C - B| = b` reads
    :math:`P\cos\theta_4 + Q\sin\theta_4 = R`; the branch is the model's (open) one.
    """
    th2 = _TH2 + _OMEGA * np.asarray(times, dtype=float)
    P = 2 * _D * _C - 2 * _A * _C * np.cos(th2)
    Q = -2 * _A * _C * np.sin(th2)
    R = _B**2 - _A**2 - _C**2 - _D**2 + 2 * _D * _A * np.cos(th2)
    return np.arctan2(Q, P) + np.arccos(R / np.hypot(P, Q))


def _angle_err(theta, times):
    return float(np.abs(np.remainder(theta - freudenstein(times) + np.pi, 2 * np.pi) - np.pi).max())


def fourbar_rows(steps: int = 200, duration: float = 1.0, repeat: int = 3,
                 exudyn: bool = True) -> list[dict[str, Any]]:
    """Rows of table 4: µs per time step, and the largest error of the rocker angle against
    Freudenstein's closed form over the steps (``dtheta``, [rad])."""
    from ..analysis import analyze
    from ..models import load_mechanism

    b = _bench()
    m = load_mechanism("fourbar")
    times = np.linspace(0.0, duration, int(steps) + 1)[1:]   # the load steps' times
    rows = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")   # the four-bar's redundant rows (warned once)
        for order in (0, 4):
            sol = analyze(m, times, order=order, progress=False)
            dt = b.best_time(lambda order=order: analyze(m, times, order=order, progress=False),
                             repeat=repeat)
            rows.append({"solver": f"mbkin analyze, order {order}", "levels":
                         "position" if order == 0 else "position .. snap",
                         "us": dt / len(times) * 1e6,
                         "dtheta": _angle_err(_rocker_angle_from_q(sol.q), times)})
    qf, its = numpy_fourbar(m.q0(), times)
    dt = b.best_time(lambda: numpy_fourbar(m.q0(), times), repeat=repeat)
    rows.append({"solver": "plain numpy dense Newton (floor)", "levels": "position",
                 "us": dt / len(times) * 1e6, "iterations": its / len(times),
                 "dtheta": _angle_err(_rocker_angle_from_q(qf), times)})
    if not exudyn:
        return rows
    try:
        import exudyn as exu
    except ImportError:
        rows.append({"solver": "Exudyn SolveStatic (planar)", "levels": "position", "us": None,
                     "dtheta": None, "note": "not installed (pip install 'mbkin[bench]')"})
        return rows
    was = exu.config.printToConsole
    exu.config.printToConsole = False
    try:
        check, history = exudyn_fourbar(steps, duration, record=True)
        ok = check()
        err = None
        if ok:
            t_s, th_s = history()
            sel = t_s > 0   # the sensor's rows at the load steps (and the start)
            err = _angle_err(th_s[sel], t_s[sel])
        solve, _ = exudyn_fourbar(steps, duration)
        dt = b.best_time(solve, repeat=repeat)
    finally:
        exu.config.printToConsole = was
    rows.append({"solver": "Exudyn SolveStatic (planar)", "levels": "position",
                 "us": dt / len(times) * 1e6 if ok else None, "dtheta": err,
                 "note": None if ok else "did not converge"})
    return rows


# --- all of it, and the text ----------------------------------------------------------------------

def side_by_side(robots: Sequence[str] = ("panda", "talos"), quick: bool = False,
                 repeat: int | None = None, exudyn: bool = True,
                 variants: Sequence[str] | None = None, cache: Any = None,
                 progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    """The four tables: a dict with ``cpp`` (table 1), ``latency``, ``threads``, ``fourbar``,
    ``builds`` ({variant: path}) and ``skipped`` ({variant: reason}).

    `quick`: T = 4000 only, the linked build only, fewer repeats, threads at T = 4000;
    else T = 4000 and 10^5, both builds (the native one compiles for about a minute the
    first time; both are cached).
    """
    rep = repeat or (2 if quick else 5)
    variants = variants or (("linked",) if quick else ("linked", "native"))
    exes, skipped = cpp_builds(variants, cache=cache, progress=progress)
    lat_exe = exes.get("linked") or next(iter(exes.values()), None)
    out: dict[str, Any] = {"builds": {k: str(v) for k, v in exes.items()}, "skipped": skipped,
                           "cpp": [], "latency": [], "threads": [], "fourbar": []}
    samples = (4000,) if quick else (4000, 100_000)
    for name in robots:
        if progress:
            progress(f"side by side: {name}")
        out["cpp"] += cpp_rows(name, samples, exes, repeat=rep)
        out["latency"] += latency_rows(name, exe=lat_exe, repeat=rep)
        out["threads"].append(thread_rows(name, 4000 if quick else 100_000, repeat=max(2, rep // 2)))
    if progress:
        progress("side by side: four-bar")
    out["fourbar"] = fourbar_rows(repeat=rep, exudyn=exudyn)
    return out


def _f(x, digits=1):
    return "—" if x is None else f"{x:.{digits}f}"


def _r(num, den):
    return "—" if num is None or den is None or den <= 0 else f"{num / den:.2f}"


def side_by_side_text(res: dict[str, Any]) -> str:
    """The four tables as text, in the bench's table style."""
    fmt = _bench().format_table
    parts = []
    skipped = res.get("skipped") or {}
    builds = sorted({v for r in res["cpp"] for v in r["va"]})
    head = ["robot", "nb", "T", "mbkin o2", "mbkin o4"]
    head += [f"C++ v+a {v}" for v in builds] + [f"C++ jerk {v}" for v in builds]
    head += ["o2/(v+a)", "o4/(v+a)", "o4/jerk"]
    rows = []
    for r in res["cpp"]:
        rows.append([r["robot"], r["nb"], r["T"], _f(r["o2"]), _f(r["o4"]),
                     *[_f(r["va"].get(v)) for v in builds], *[_f(r["jerk"].get(v)) for v in builds],
                     _r(r["o2"], r["va_best"]), _r(r["o4"], r["va_best"]),
                     _r(r["o4"], r["jerk_best"])])
    parts += ["== mbkin vs C++ Pinocchio: ns per body-sample (lower is better) ==", fmt(head, rows),
              "mbkin oK: robot.motion(q, v[, a, jerk, snap]).bodies, one call, every body to order K;",
              "C++ v+a: forwardKinematics(q, v, a) + getVelocity/getClassicalAcceleration of every",
              "joint (LOCAL_WORLD_ALIGNED), stored; C++ jerk: computeForwardKinematicsDerivatives +",
              "getJointAccelerationDerivatives, a_q v + a_v a + a_a jerk per joint; a C++ loop over",
              "the same samples (mbkin/bench/anchor.cpp). linked: the pin wheel's libpinocchio_default",
              "at -O3; native: header-only at -O3 -march=native. Ratios: mbkin over the faster build",
              "of the route. Targets: o4/(v+a) <= 0.75 (goal 0.5)."]
    for var, why in skipped.items():
        parts.append(f"C++ anchor ({var}) skipped: {why}")

    rows = [[r["robot"], r["T"], r["frame"], _f(r["mbkin"], 2), _f(r["pin_py"], 2),
             _f(r["cpp"], 3), _r(r["mbkin"], r["pin_py"]), _r(r["mbkin"], r["cpp"])]
            for r in res["latency"]]
    parts += ["", "== latency: µs per call (lower is better) ==",
              fmt(["robot", "T", "frame", "mbkin", "pin Python", "C++ v+a", "mbkin/pin Python",
                   "mbkin/C++"], rows),
              "mbkin: robot.motion(q, v, a, jerk, snap).point(frame, offset).snap on T samples (T = 1:",
              "1-D inputs); pin Python: T calls of pinocchio.forwardKinematics(model, data, q, v, a);",
              "C++ v+a: the anchor's v+a route over the same T samples. Target at T = 1:",
              "mbkin/pin Python <= 10 (goal 5)."]

    rows = [[r["robot"], r["nb"], r["T"], r["kernel"], r["threads"], _f(r["one"]), _f(r["all"]),
             _f(r["speedup"], 2)] for r in res["threads"]]
    parts += ["", "== threads: mbkin order 4, ns per body-sample ==",
              fmt(["robot", "nb", "T", "kernel", "threads", "1 thread", "all threads", "speed-up"],
                  rows),
              "mbkin.set_num_threads(1) vs every usable core (threads column); results are the same",
              "numbers for any count. Target: >= 1.7 on 2 idle cores at T = 10^5; a speed-up near 1",
              "means the kernels do not split samples across threads (yet), or the cores are busy."]

    rows = [[r["solver"], r["levels"], _f(r["us"]), _e(r.get("dtheta")), r.get("note") or ""]
            for r in res["fourbar"]]
    ref = next((r["us"] for r in res["fourbar"] if r["solver"].startswith("Exudyn")), None)
    o4 = next((r["us"] for r in res["fourbar"] if r["solver"].endswith("order 4")), None)
    parts += ["", "== closed loop: the four-bar (fourbar.toml), µs per time step, 200 steps ==",
              fmt(["solver", "levels", "µs/step", "max |θ4 - closed form| [rad]", "note"], rows),
              "mbkin: mbkin.analyze(load_mechanism('fourbar'), times, order); floor: dense Newton",
              "in plain numpy on the same spatial equations (21 coordinates, 24 rows, normal",
              "equations); Exudyn: SolveStatic over load steps with the crank angle prescribed",
              "(planar model, EigenDense); θ4: the rocker angle against Freudenstein's closed form.",
              "Target: mbkin order 4 <= Exudyn (goal 0.5x)"
              + (f"; now {o4 / ref:.1f}x." if ref and o4 else ".")]
    return "\n".join(parts)


def _e(x):
    return "—" if x is None else f"{x:.1e}"
