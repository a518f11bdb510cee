r"""The closed-loop table of ``mbkin bench``: the four-bar per time step, three ways.

The shipped four-bar (``fourbar.toml``: crank at 1 rev/s, 200 steps over 1 s):

- :func:`mbkin.analyze` at order 0 and 4;
- Exudyn's static solver with the crank angle prescribed over its load steps
  (:func:`exudyn_fourbar`): the planar model, ``NodeRigidBody2D`` + ``RevoluteJoint2D``,
  since Exudyn's spatial revolute joints make the all-revolute loop redundant, which
  its solver refuses;
- :func:`numpy_fourbar`, a dense Newton in plain numpy on mbkin's own spatial equations
  (18 + 3 Euler-parameter coordinates, 20 joint rows, 1 driver, 3 normalisation rows:
  Gauss-Newton on the normal equations, exact since the system is consistent): the floor
  of what a step costs without any library around it.

Exudyn and the floor give positions only; every row's rocker angle is checked against
Freudenstein's closed form (:func:`freudenstein`). Exudyn writes nothing: its solution
file, sensors and solver information are off (the tests check a scratch directory), and
its console output is silenced for the run.
"""

from __future__ import annotations

import contextlib
import functools
import math
import warnings
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["numpy_fourbar", "exudyn_fourbar", "freudenstein", "fourbar_rows"]


def _bench():
    from .. import bench  # best_time lives in the package

    return bench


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


@contextlib.contextmanager
def _quiet(exu):
    # Exudyn's console output off for the block (exu.config from 1.13, SetWriteToConsole before)
    cfg = getattr(exu, "config", None)
    if cfg is not None:
        was = cfg.printToConsole
        cfg.printToConsole = False
    else:  # pragma: no cover - Exudyn < 1.13
        exu.SetWriteToConsole(False)
    try:
        yield
    finally:
        if cfg is not None:
            cfg.printToConsole = was
        else:  # pragma: no cover
            exu.SetWriteToConsole(True)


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
    Freudenstein's closed form over the steps (``dtheta``, [rad]).

    The solvers are timed in turns, `repeat` rounds of each (mbkin order 0, order 4, the
    floor, Exudyn, then again), the best round of each kept: on a shared machine a burst
    of load then hits all of them alike rather than whichever ran during it.
    """
    from ..analysis import analyze
    from ..models import load_mechanism

    b = _bench()
    m = load_mechanism("fourbar")
    times = np.linspace(0.0, duration, int(steps) + 1)[1:]   # the load steps' times
    rows: list[dict[str, Any]] = []
    runs: list[Callable[[], Any]] = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")   # the four-bar's redundant rows (warned once)
        for order in (0, 4):
            sol = analyze(m, times, order=order)
            runs.append(functools.partial(analyze, m, times, order=order))
            rows.append({"solver": f"mbkin analyze, order {order}", "steps": len(times), "levels":
                         "position" if order == 0 else "position .. snap",
                         "dtheta": _angle_err(_rocker_angle_from_q(sol.q), times)})
    qf, its = numpy_fourbar(m.q0(), times)
    runs.append(lambda: numpy_fourbar(m.q0(), times))
    rows.append({"solver": "plain numpy dense Newton (floor)", "levels": "position",
                 "iterations": its / len(times),
                 "dtheta": _angle_err(_rocker_angle_from_q(qf), times)})
    exu: Any = None
    ex_row: dict[str, Any] | None = None
    if exudyn:
        try:
            import exudyn as exu
        except ImportError:
            ex_row = {"solver": "Exudyn SolveStatic (planar)", "levels": "position", "us": None,
                      "dtheta": None, "note": "not installed (pip install 'mbkin[bench]')"}
    quiet = _quiet(exu) if exu is not None else contextlib.nullcontext()
    with quiet, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if exu is not None:
            check, history = exudyn_fourbar(steps, duration, record=True)
            ok = check()
            err = None
            if ok:
                t_s, th_s = history()
                sel = t_s > 0   # the sensor's rows at the load steps (and the start)
                err = _angle_err(th_s[sel], t_s[sel])
            solve, _ = exudyn_fourbar(steps, duration)
            ex_row = {"solver": "Exudyn SolveStatic (planar)", "levels": "position",
                      "dtheta": err, "note": None if ok else "did not converge"}
            if ok:
                rows.append(ex_row)
                runs.append(solve)
        best = [math.inf] * len(runs)
        for _ in range(max(1, int(repeat))):
            for k, fn in enumerate(runs):
                best[k] = min(best[k], b.best_time(fn, repeat=1))
    for row, dt in zip(rows, best):
        row["us"] = dt / len(times) * 1e6
    if ex_row is not None and ex_row not in rows:
        ex_row.setdefault("us", None)
        rows.append(ex_row)
    return rows
