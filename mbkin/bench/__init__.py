r"""Measured speed and memory of mbkin, side by side with Pinocchio and Exudyn (``mbkin bench``).

Three sections, each printed as one table, all measured in one process (the memory
section in a child process, so that its peak is clean):

1. **Trajectory kinematics.** T random samples of (q, v, a, jerk, snap) of a robot;
   mbkin's ``robot.motion(q, v, a, jerk, snap).bodies`` (order 4, every body, one
   batched call) against Pinocchio called per sample from Python:

   (a) ``forwardKinematics(q, v, a)`` + ``getVelocity`` and
       ``getClassicalAcceleration`` of every joint (LOCAL_WORLD_ALIGNED);
   (b) jerk of every joint: ``computeForwardKinematicsDerivatives(q, v, a)`` then
       :math:`\dot a = a_q v + a_v a + a_a \dddot q` with the matrices of
       ``getJointAccelerationDerivatives`` (LOCAL_WORLD_ALIGNED);
   (c) snap: central difference of (b) along the path
       :math:`q(t) = q \oplus (t v + t^2 a/2 + t^3 j/6 + t^4 s/24)` (``pin.integrate``).

   Costs are in nanoseconds per body-sample (time / (T nb)); the ratios are mbkin's
   cost over each route's (below 1: mbkin is cheaper). The last columns check that
   the two sides computed the same motion (max abs difference of velocity and
   acceleration against (a), of jerk against (b), of snap against (c), after turning
   Pinocchio's spatial LOCAL_WORLD_ALIGNED derivatives into classical ones).

2. **Constraint assembly.** Chains and binary trees of n bodies joined by revolute or
   spherical joints (unit links along x, the first joint to the ground): µs per joint
   of ``Mechanism.jacobian(q, "pi")`` (scipy.sparse), of ``rhs`` at orders 2 and 4,
   and of one Newton step of :func:`mbkin.assemble` (revolute only: every joint then
   gets a driver so that the mechanism is fully driven; a spherical joint cannot be
   driven). One Newton step = time of ``assemble(max_iter=2)`` minus time of
   ``assemble(max_iter=1)`` from a perturbed guess that needs three. Exudyn (optional,
   ``pip install mbkin[bench]``): the same bodies as ``NodeRigidBodyEP`` +
   ``ObjectRigidBody`` with ``ObjectJointRevoluteZ`` / ``ObjectJointSpherical``;
   its constraint Jacobian is timed as ``ComputeJacobianODE2RHS`` +
   ``ComputeJacobianAE`` of a ``MainSolverStatic`` after ``InitializeSolver``
   (``EigenSparse``), and a Newton iteration as ``MainSolverStatic.Newton`` divided
   by its iteration count (at most 4, in the first of two load steps, from initial
   coordinates perturbed by 1e-3; ``stabilizerODE2term`` = 1, since the chains are
   mechanisms with free degrees of freedom and its static Jacobian is otherwise
   singular).

3. **Memory.** Peak resident memory of the whole process (VmHWM reset before the
   loop, or ``ru_maxrss``) while :meth:`mbkin.Robot.motion_chunks` evaluates talos
   at order 4 over 10⁶ samples whose inputs are held in memory (one
   ``robot.motion`` call would return 36 floats x 33 bodies x 10⁶ = 9.5 GB of
   results), and tracemalloc's peak of one chunk's ``robot.motion`` call.

Timing: :func:`best_time` (a warm-up call, then the best of N repeats with
``time.perf_counter``). Nothing here is a test: the figures depend on the machine.
"""

from __future__ import annotations

import json
import os
import platform
import resource
import subprocess
import sys
import time
import warnings
from importlib import metadata

import numpy as np

from ..errors import MbkinError

__all__ = [
    "FULL",
    "QUICK",
    "best_time",
    "machine_info",
    "write_bandwidth",
    "trajectory_bench",
    "assembly_bench",
    "memory_bench",
    "format_table",
    "run",
]

ROBOTS = ("panda", "talos")
# bytes written per body-sample at order 4: position 3 + rotation 9 + linear 4x3 + angular 4x3
BYTES_PER_BODY_SAMPLE = 8 * (3 + 9 + 12 + 12)

FULL = {"samples": 4000, "sizes": (10, 100, 1000, 10000), "repeat": 5,
        "memory_robot": "talos", "memory_samples": 1_000_000, "chunk": 50_000,
        "bandwidth_mib": 256, "mobility_loops": (83, 833, 8333), "mobility_exudyn_limit": 1100}
QUICK = {"samples": 50, "sizes": (10, 100), "repeat": 2,
         "memory_robot": "talos", "memory_samples": 2_000, "chunk": 1_000,
         "bandwidth_mib": 32, "mobility_loops": (10, 83), "mobility_exudyn_limit": 200}

_NOT_INSTALLED = "not installed"


# --- timing and machine -----------------------------------------------------------------------

def best_time(fn, repeat=3, min_seconds=0.02):
    """Best wall time of one call of ``fn()``, in [s].

    One warm-up call (which also sizes the inner loop: calls shorter than
    `min_seconds` are repeated in a loop and averaged), then the best of `repeat`.
    """
    t0 = time.perf_counter()
    fn()
    first = time.perf_counter() - t0
    number = max(1, int(min_seconds / first)) if first > 0 else 1
    best = float("inf")
    for _ in range(max(1, int(repeat))):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        best = min(best, (time.perf_counter() - t0) / number)
    return best


def _version(dist):
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return _NOT_INSTALLED


def _cpu():
    model, cores = platform.processor() or platform.machine(), set()
    try:
        with open("/proc/cpuinfo") as f:
            phys = core = None
            for line in f:
                key, _, val = line.partition(":")
                key, val = key.strip(), val.strip()
                if key == "model name":
                    model = val
                elif key == "physical id":
                    phys = val
                elif key == "core id":
                    core = val
                    cores.add((phys, core))
    except OSError:
        pass
    return model, len(cores) or None


def _mem_total_gib():
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemTotal:"):
                    return int(line.split()[1]) / 2**20
    except OSError:
        pass
    return None


def machine_info():
    """The machine and library versions: a dict of str/int/float values."""
    model, physical = _cpu()
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        usable = os.cpu_count()
    from .. import __version__

    return {
        "cpu": model, "logical_cores": os.cpu_count(), "physical_cores": physical,
        "usable_cores": usable, "memory_gib": _mem_total_gib(),
        "os": f"{platform.system()} {platform.release()}",
        "python": platform.python_version(), "mbkin": __version__,
        "numpy": np.__version__, "scipy": _version("scipy"), "pin": _version("pin"),
        "exudyn": _version("exudyn"),
    }


def write_bandwidth(mib=256, repeat=3):
    """Memory write bandwidth of ``ndarray.fill`` on `mib` MiB, in [bytes/s]."""
    buf = np.empty(mib * 2**20 // 8)
    dt = best_time(lambda: buf.fill(1.0), repeat=repeat)
    return buf.nbytes / dt


# --- 1. trajectory kinematics -----------------------------------------------------------------

def random_trajectory(model, samples, rng):
    """q (T, nq) on the manifold and v, a, jerk, snap (T, nv) standard normal."""
    from ..robot import reference as _pinref

    return _pinref.random_state(model, rng, batch=(samples,))


def _lwa():
    import pinocchio as pin

    return pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def pin_route_a(model, data, q, v, a):
    """Route (a), per sample: ``forwardKinematics`` + velocity and classical acceleration.

    Returns (velocity, acceleration), each (T, njoints-1, 6) [linear, angular], LWA.
    """
    import pinocchio as pin

    rf = _lwa()
    T, nj = q.shape[0], model.njoints
    vel, acc = np.empty((T, nj - 1, 6)), np.empty((T, nj - 1, 6))
    for i in range(T):
        pin.forwardKinematics(model, data, q[i], v[i], a[i])
        for j in range(1, nj):
            vel[i, j - 1] = pin.getVelocity(model, data, j, rf).vector
            acc[i, j - 1] = pin.getClassicalAcceleration(model, data, j, rf).vector
    return vel, acc


def _jerk_one(pin, model, data, rf, q, v, a, jerk, out):
    pin.computeForwardKinematicsDerivatives(model, data, q, v, a)
    for j in range(1, model.njoints):
        _, a_dq, a_dv, a_da = (np.reshape(m, (6, model.nv)) for m in  # 1-D when nv = 1
                               pin.getJointAccelerationDerivatives(model, data, j, rf))
        out[j - 1] = a_dq @ v + a_dv @ a + a_da @ jerk


def pin_route_b(model, data, q, v, a, jerk):
    """Route (b), per sample: a_dq v + a_dv a + a_da jerk of every joint (LWA), (T, nj-1, 6)."""
    import pinocchio as pin

    rf = _lwa()
    out = np.empty((q.shape[0], model.njoints - 1, 6))
    for i in range(q.shape[0]):
        _jerk_one(pin, model, data, rf, q[i], v[i], a[i], jerk[i], out[i])
    return out


def pin_route_c(model, data, q, v, a, jerk, snap, h=1e-3):
    """Route (c), per sample: central difference of route (b) along the path, (T, nj-1, 6).

    The path: :math:`q(t) = q \\oplus (t v + t^2 a/2 + t^3 j/6 + t^4 s/24)` and
    :math:`v(t) = v + t a + t^2 j/2 + t^3 s/6` etc. (exact to the order that a
    central difference needs: the error of the snap is O(h^2)).
    """
    import pinocchio as pin

    rf = _lwa()
    nb = model.njoints - 1
    out = np.empty((q.shape[0], nb, 6))
    jp, jm = np.empty((nb, 6)), np.empty((nb, 6))
    for i in range(q.shape[0]):
        qi, vi, ai, ji, si = q[i], v[i], a[i], jerk[i], snap[i]
        for sgn, buf in ((1.0, jp), (-1.0, jm)):
            t = sgn * h
            qt = pin.integrate(model, qi, t * vi + t**2 / 2 * ai + t**3 / 6 * ji + t**4 / 24 * si)
            vt = vi + t * ai + t**2 / 2 * ji + t**3 / 6 * si
            at = ai + t * ji + t**2 / 2 * si
            _jerk_one(pin, model, data, rf, qt, vt, at, ji + t * si, buf)
        out[i] = (jp - jm) / (2 * h)
    return out


def _cross(a, b):
    return np.cross(a, b)   # checks only (not timed)


def _agreement(bodies, vel, acc, jerk_b, snap_c):
    """Max abs differences between mbkin's levels and Pinocchio's routes (classical, world).

    Pinocchio's LWA spatial acceleration is a_s = [c - w x v, w_dot] (c: classical), and
    the linear rows of its LWA acceleration derivatives hold the frame origin fixed, so
    route (b) gives b = a_s' - w_dot x v (checked against finite differences of a_s
    along the path). Hence the classical jerk c' = b + 2 w_dot x v + w x c and, with
    route (c) = b', the classical snap c'' = b' + 2 w_ddot x v + 3 w_dot x c + w x c'.
    """
    lin, ang = bodies.linear, bodies.angular            # (T, nb, 4, 3)
    v, c, cd, cdd = (lin[..., k, :] for k in range(4))  # (T, nb, 3)
    w, wd, wdd, wddd = (ang[..., k, :] for k in range(4))
    err = {
        "v,a": max(np.abs(vel[..., :3] - v).max(), np.abs(vel[..., 3:] - w).max(),
                   np.abs(acc[..., :3] - c).max(), np.abs(acc[..., 3:] - wd).max()),
        "jerk": max(np.abs(jerk_b[..., :3] + 2 * _cross(wd, v) + _cross(w, c) - cd).max(),
                    np.abs(jerk_b[..., 3:] - wdd).max()),
    }
    if snap_c is not None:
        lin_c = snap_c[..., :3] + 2 * _cross(wdd, v) + 3 * _cross(wd, c) + _cross(w, cd)
        scale = 1.0 + np.abs(cdd).max() + np.abs(wddd).max()
        err["snap"] = max(np.abs(lin_c - cdd).max(), np.abs(snap_c[..., 3:] - wddd).max()) / scale
    return err


def _kernel_name():
    from ..robot import tree as _tree

    kern = _tree.kernel()
    return "numpy: MBKIN_NUMBA=0 or numba not importable" if kern is None else f"numba {_version('numba')}"


def trajectory_bench(robot_name, samples=4000, repeat=3, seed=0, pin_samples=None):
    """Section 1 for one robot: a dict of ns per body-sample and agreement figures.

    Parameters
    ----------
    robot_name : str
        Example-robot-data name or URDF / MJCF path (:func:`mbkin.load_robot`).
    samples : int
        T, the number of random samples.
    repeat : int
        Best of `repeat` (after a warm-up call).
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

    def ns(seconds, T):
        return seconds / (T * nb) * 1e9

    t_mbkin = best_time(lambda: robot.motion(q, v, a, j, s).bodies, repeat=max(repeat, 5))
    qp, vp, ap, jp, sp = q[:Tp], v[:Tp], a[:Tp], j[:Tp], s[:Tp]
    t_a = best_time(lambda: pin_route_a(model, data, qp, vp, ap), repeat=repeat)
    t_b = best_time(lambda: pin_route_b(model, data, qp, vp, ap, jp), repeat=repeat)
    t_c = best_time(lambda: pin_route_c(model, data, qp, vp, ap, jp, sp), repeat=repeat)

    # agreement on (at most) 200 samples
    k = min(Tp, 200)
    bodies = robot.motion(q[:k], v[:k], a[:k], j[:k], s[:k]).bodies
    vel, acc = pin_route_a(model, data, q[:k], v[:k], a[:k])
    err = _agreement(bodies, vel, acc, pin_route_b(model, data, q[:k], v[:k], a[:k], j[:k]),
                     pin_route_c(model, data, q[:k], v[:k], a[:k], j[:k], s[:k]))
    return {
        "robot": robot.name if getattr(robot, "name", None) else str(robot_name), "nb": nb,
        "samples": samples, "pin_samples": Tp, "kernel": _kernel_name(),
        "mbkin": ns(t_mbkin, samples), "a": ns(t_a, Tp), "b": ns(t_b, Tp), "c": ns(t_c, Tp),
        "err": err,
    }


# --- 2. constraint assembly -------------------------------------------------------------------

def _parents(n, tree):
    """Parent index of each body (-1: the ground): a chain, or a binary tree (heap order)."""
    return [-1 if k == 0 else ((k - 1) // 2 if tree else k - 1) for k in range(n)]


def _centres(parents, length=1.0):
    """Body centres: each unit link along x starts at its parent's tip."""
    c = np.zeros((len(parents), 3))
    for k, p in enumerate(parents):
        c[k, 0] = (length / 2 if p < 0 else c[p, 0] + length)
    return c


def build_mechanism(n, joint="revolute", tree=False, length=1.0):
    """mbkin Mechanism: n unit links along x, a revolute (about z) or spherical joint each."""
    from ..mechanism import Mechanism

    parents = _parents(n, tree)
    centres = _centres(parents, length)
    m = Mechanism()
    half = length / 2
    z = (0.0, 0.0, 1.0)
    for k, p in enumerate(parents):
        m.add_body(f"b{k}", position=centres[k])
        body_i, point_i = ("ground", (0.0, 0.0, 0.0)) if p < 0 else (f"b{p}", (half, 0.0, 0.0))
        if joint == "revolute":
            m.add_revolute(body_i, point_i, z, f"b{k}", (-half, 0.0, 0.0), z, name=f"J{k}")
        else:
            m.add_spherical(body_i, point_i, f"b{k}", (-half, 0.0, 0.0), name=f"J{k}")
    return m


def _newton_step_time(m, q_guess, repeat):
    """One Newton step of assemble: t(max_iter=2) - t(max_iter=1) from q_guess, in [s]."""
    from ..analysis import assemble
    from ..errors import AssemblyError

    def run(k):
        try:
            assemble(m, q_guess, max_iter=k)
        except AssemblyError:
            pass

    t1 = best_time(lambda: run(1), repeat=repeat)
    t2 = best_time(lambda: run(2), repeat=repeat)
    return max(t2 - t1, 0.0)


def mbkin_assembly(n, joint="revolute", tree=False, repeat=3, seed=0, newton=True):
    """µs per joint of jacobian, rhs(2), rhs(4) and (revolute) one Newton step of assemble."""
    m = build_mechanism(n, joint, tree)
    rng = np.random.default_rng(seed)
    q = m.integrate(m.q0(), 1e-2 * rng.standard_normal(6 * n))
    x = rng.standard_normal((n, 3, 6))
    us = 1e6 / n
    out = {
        "jacobian": best_time(lambda: m.jacobian(q, "pi"), repeat=repeat) * us,
        "rhs2": best_time(lambda: m.rhs(q, x, 2), repeat=repeat) * us,
        "rhs4": best_time(lambda: m.rhs(q, x, 4), repeat=repeat) * us,
        "newton": None,
    }
    if newton and joint == "revolute":
        for k in range(n):
            m.add_driver(f"J{k}", [0.0])   # angle held at the initial pose: fully driven
        out["newton"] = _newton_step_time(m, q, repeat) * us
    return out


def build_exudyn(n, joint="revolute", tree=False, length=1.0, perturb=0.0, seed=0):
    """Exudyn system of the same bodies: (SystemContainer, MainSystem), assembled."""
    import exudyn as exu
    from exudyn.itemInterface import (
        MarkerBodyRigid,
        NodeRigidBodyEP,
        ObjectGround,
        ObjectJointRevoluteZ,
        ObjectJointSpherical,
        ObjectRigidBody,
    )

    rng = np.random.default_rng(seed)
    parents = _parents(n, tree)
    centres = _centres(parents, length)
    half = length / 2
    SC = exu.SystemContainer()
    mbs = SC.AddSystem()
    ground = mbs.AddObject(ObjectGround())
    m_ground = mbs.AddMarker(MarkerBodyRigid(bodyNumber=ground, localPosition=[0.0, 0.0, 0.0]))
    bodies = []
    for k, p in enumerate(parents):
        init = perturb * rng.standard_normal(7) if perturb else np.zeros(7)
        node = mbs.AddNode(NodeRigidBodyEP(referenceCoordinates=[*centres[k], 1.0, 0.0, 0.0, 0.0],
                                           initialCoordinates=list(init)))
        body = mbs.AddObject(ObjectRigidBody(mass=1.0, inertia=[1.0, 1.0, 1.0, 0.0, 0.0, 0.0],
                                             nodeNumber=node))
        m_i = m_ground if p < 0 else mbs.AddMarker(
            MarkerBodyRigid(bodyNumber=bodies[p], localPosition=[half, 0.0, 0.0]))
        m_j = mbs.AddMarker(MarkerBodyRigid(bodyNumber=body, localPosition=[-half, 0.0, 0.0]))
        cls = ObjectJointRevoluteZ if joint == "revolute" else ObjectJointSpherical
        mbs.AddObject(cls(markerNumbers=[m_i, m_j]))
        bodies.append(body)
    mbs.Assemble()
    return SC, mbs


def _exudyn_settings(max_iterations=25):
    import exudyn as exu

    ss = exu.SimulationSettings()
    ss.linearSolver.solverType = exu.LinearSolverType.EigenSparse
    ss.staticSolver.verboseMode = 0
    ss.staticSolver.stabilizerODE2term = 1.0
    ss.staticSolver.adaptiveStep = False
    ss.staticSolver.numberOfLoadSteps = 2
    ss.staticSolver.newton.maxIterations = max_iterations
    ss.solution.file.write = False
    ss.solution.sensors.active = False
    ss.show.globalTimers = False
    ss.show.statistics = False
    ss.show.computationTime = False
    return ss


def exudyn_assembly(n, joint="revolute", tree=False, repeat=3, seed=0, newton_iterations=4):
    """µs per joint of Exudyn's constraint Jacobian and of one static Newton iteration."""
    import exudyn as exu

    us = 1e6 / n
    SC, mbs = build_exudyn(n, joint, tree, perturb=1e-3, seed=seed)
    ss = _exudyn_settings(newton_iterations)
    solver = exu.MainSolverStatic()
    solver.InitializeSolver(mbs, ss)

    def jac():
        solver.ComputeJacobianODE2RHS(mbs)
        solver.ComputeJacobianAE(mbs)

    out = {"jacobian": best_time(jac, repeat=repeat) * us}
    solver.FinalizeSolver(mbs, ss)
    best = float("inf")
    for _ in range(max(2, repeat)):
        solver = exu.MainSolverStatic()
        solver.InitializeSolver(mbs, ss)          # back to the perturbed initial state
        solver.InitializeStep(mbs, ss)
        t0 = time.perf_counter()
        solver.Newton(mbs, ss)
        dt = time.perf_counter() - t0
        its = int(solver.it.newtonSteps)
        solver.FinalizeSolver(mbs, ss)
        if its > 0:
            best = min(best, dt / its)
    out["newton"] = best * us if np.isfinite(best) else None
    return out


def exudyn_available():
    try:
        import exudyn  # noqa: F401
    except ImportError:
        return False
    return True


def assembly_bench(sizes=(10, 100, 1000, 10000), repeat=3, exudyn=True, trees=True,
                   progress=None):
    """Section 2: a list of row dicts (topology, joint, n, mbkin and Exudyn µs per joint)."""
    use_exu = exudyn and exudyn_available()
    if use_exu:
        import exudyn as exu

        exu.SetWriteToConsole(False)
    rows = []
    try:
        for topology in ("chain", "tree") if trees else ("chain",):
            for joint in ("revolute", "spherical"):
                for n in sizes:
                    if progress:
                        progress(f"assembly: {topology} {joint} n={n}")
                    row = {"topology": topology, "joint": joint, "n": int(n),
                           **mbkin_assembly(int(n), joint, topology == "tree", repeat)}
                    if use_exu:
                        e = exudyn_assembly(int(n), joint, topology == "tree", repeat)
                        row["exu_jacobian"], row["exu_newton"] = e["jacobian"], e["newton"]
                    rows.append(row)
    finally:
        if use_exu:
            exu.SetWriteToConsole(True)
    return rows


# --- 3. memory --------------------------------------------------------------------------------

def _status_bytes(key):
    # VmRSS / VmHWM of this process from /proc/self/status, in [bytes]; None off Linux
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith(key + ":"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return None


def _reset_peak_rss():
    # Linux: writing 5 to clear_refs resets VmHWM (the peak RSS) to the current RSS
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
    except OSError:
        return False
    return _status_bytes("VmHWM") is not None


def _maxrss_bytes():
    r = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return r if sys.platform == "darwin" else r * 1024


def _memory_child(robot_name, samples, chunk, seed=0):
    """Run in a child process: peak memory of ``robot.motion_chunks`` (order 4) over `samples`.

    The inputs of the whole trajectory are made first (random states of one chunk,
    repeated to `samples` rows: real arrays of the full size, as a caller holds
    them), then ``robot.motion_chunks(q, v, a, jerk, snap, chunk)`` is iterated,
    each chunk's results touched and dropped; twice, with ``reuse=False`` (new
    arrays per chunk) and ``reuse=True`` (one set of arrays). Prints one JSON line;
    per loop (``rows``): ``peak_bytes``, the process's peak RSS over the loop
    (VmHWM, reset just before it where Linux allows, else ``ru_maxrss`` and one
    loop only), everything included (interpreter, Pinocchio, numba, the inputs);
    ``delta_bytes``, that peak above the RSS before the loop; the time.
    ``traced_peak_bytes``: tracemalloc's peak over one chunk's ``robot.motion``
    call (numpy's arrays).
    """
    import gc
    import tracemalloc

    from ..robot import load_robot

    robot = load_robot(robot_name)
    rng = np.random.default_rng(seed)
    chunk = min(int(chunk), int(samples))
    base_states = random_trajectory(robot.model, chunk, rng)
    q, v, a, j, s = (np.resize(x, (int(samples), x.shape[1])) for x in base_states)
    del base_states
    nb = len(robot.bodies)
    _ = robot.motion(q[:10], v[:10], a[:10], j[:10], s[:10]).bodies   # warm-up (kernel load)
    del _
    rows = []
    for reuse in (False, True):
        gc.collect()
        reset = _reset_peak_rss()
        base = _status_bytes("VmRSS") if reset else _maxrss_bytes()
        done, t0 = 0, time.perf_counter()
        for sl, mo in robot.motion_chunks(q, v, a, j, s, chunk=chunk, reuse=reuse):
            b = mo.bodies
            float(b.angular[-1, -1, -1, -1])   # touch the results
            done += sl.stop - sl.start
            del mo, b
        elapsed = time.perf_counter() - t0
        peak = _status_bytes("VmHWM") if reset else _maxrss_bytes()
        rows.append({"reuse": reuse, "base_bytes": base, "peak_bytes": peak,
                     "delta_bytes": peak - base, "seconds": elapsed,
                     "ns_per_body_sample": elapsed / (done * nb) * 1e9})
        if not reset:  # ru_maxrss cannot be reset: the second loop's peak would be the first's
            break
    gc.collect()
    tracemalloc.start()
    b = robot.motion(q[:chunk], v[:chunk], a[:chunk], j[:chunk], s[:chunk]).bodies
    traced = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    del b
    print(json.dumps({
        "robot": robot_name, "nb": nb, "samples": done, "chunk": chunk, "rows": rows,
        **{k: rows[0][k] for k in ("base_bytes", "peak_bytes", "delta_bytes", "seconds",
                                   "ns_per_body_sample")},
        "peak_method": "VmHWM reset before each loop" if reset else "ru_maxrss",
        "traced_peak_bytes": traced,
        "inputs_bytes": int(sum(x.nbytes for x in (q, v, a, j, s))),
        "results_per_chunk_bytes": BYTES_PER_BODY_SAMPLE * nb * chunk,
        "results_total_bytes": BYTES_PER_BODY_SAMPLE * nb * done,
    }))


def memory_bench(robot_name="talos", samples=1_000_000, chunk=50_000, timeout=900):
    """Section 3: the child's report (a dict); raises RuntimeError if the child fails."""
    code = ("import sys; from mbkin.bench import _memory_child; "
            "_memory_child(sys.argv[1], int(sys.argv[2]), int(sys.argv[3]))")
    proc = subprocess.run([sys.executable, "-c", code, robot_name, str(samples), str(chunk)],
                          capture_output=True, text=True, timeout=timeout)
    if proc.returncode != 0:
        tail = (proc.stderr.strip().splitlines() or ["(no output)"])[-1]
        raise RuntimeError(f"memory child exited with {proc.returncode}: {tail}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


# --- tables and the command -------------------------------------------------------------------

def format_table(headers, rows):
    """Plain-text table: first column left-aligned, the others right-aligned."""
    cells = [[str(h) for h in headers]] + [[str(c) for c in r] for r in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(headers))]

    def line(r):
        return "  ".join(c.ljust(w) if i == 0 else c.rjust(w)
                         for i, (c, w) in enumerate(zip(r, widths)))

    out = [line(cells[0]), "  ".join("-" * w for w in widths)]
    out += [line(r) for r in cells[1:]]
    return "\n".join(out)


def _f(x, digits=1):
    return "—" if x is None else f"{x:.{digits}f}"


def _ratio(num, den):
    return "—" if num is None or den is None or den <= 0 else f"{num / den:.3f}"


def _e(x):
    return "—" if x is None else f"{x:.1e}"


def header_text(info, bandwidth=None):
    cores = f"{info['logical_cores']} logical cores"
    if info["physical_cores"]:
        cores += f" ({info['physical_cores']} physical, {info['usable_cores']} usable)"
    mem = f", {info['memory_gib']:.1f} GiB RAM" if info["memory_gib"] else ""
    lines = [
        f"machine: {info['cpu']}, {cores}{mem}, {info['os']}",
        "versions: " + ", ".join(f"{k} {info[k]}" for k in
                                 ("python", "mbkin", "numpy", "scipy", "pin", "exudyn")),
    ]
    if bandwidth:
        floor = BYTES_PER_BODY_SAMPLE / bandwidth * 1e9
        lines.append(f"write bandwidth (ndarray.fill): {bandwidth / 1e9:.1f} GB/s -> writing the "
                     f"{BYTES_PER_BODY_SAMPLE} B of one body-sample at order 4 takes {floor:.0f} ns")
    return "\n".join(lines)


def trajectory_text(results):
    head = ["robot", "nb", "T", "mbkin o4", "pin (a)", "pin (b)", "pin (c)",
            "mbkin/(a)", "mbkin/(b)", "mbkin/(c)", "|d| v,a", "|d| jerk", "rel snap"]
    rows = []
    for r in results:
        T = str(r["samples"]) if r["pin_samples"] == r["samples"] else \
            f"{r['samples']} ({r['pin_samples']} pin)"
        rows.append([r["robot"], r["nb"], T, _f(r["mbkin"]), _f(r["a"]), _f(r["b"]), _f(r["c"]),
                     _ratio(r["mbkin"], r["a"]), _ratio(r["mbkin"], r["b"]),
                     _ratio(r["mbkin"], r["c"]), _e(r["err"]["v,a"]), _e(r["err"]["jerk"]),
                     _e(r["err"].get("snap"))])
    return "\n".join([
        "== 1. trajectory kinematics: ns per body-sample (lower is better) ==",
        format_table(head, rows),
        "mbkin o4: robot.motion(q, v, a, jerk, snap).bodies, one batched call, every body to snap"
        + (f" (kernel: {results[0]['kernel']});" if results and "kernel" in results[0] else ";"),
        "pin (a): forwardKinematics + getVelocity/getClassicalAcceleration per joint (to acceleration);",
        "pin (b): computeForwardKinematicsDerivatives + getJointAccelerationDerivatives (to jerk);",
        "pin (c): central difference of (b) along the path (to snap); Pinocchio called per sample.",
        "targets: mbkin/(a) <= 1.0, mbkin/(b) <= 0.1; |d|: max abs difference of mbkin and",
        "Pinocchio (v, a vs (a), jerk vs (b)); rel snap: vs (c), relative to the largest snap.",
    ])


def assembly_text(rows, exudyn_state):
    head = ["topology", "joint", "n", "jacobian", "rhs o2", "rhs o4", "newton",
            "exu jac", "exu newton", "exu/mbkin jac", "exu/mbkin newton"]
    body = []
    for r in rows:
        body.append([r["topology"], r["joint"], r["n"], _f(r["jacobian"], 2), _f(r["rhs2"], 2),
                     _f(r["rhs4"], 2), _f(r["newton"], 2), _f(r.get("exu_jacobian"), 2),
                     _f(r.get("exu_newton"), 2), _ratio(r.get("exu_jacobian"), r["jacobian"]),
                     _ratio(r.get("exu_newton"), r["newton"])])
    lines = ["== 2. constraint assembly: µs per joint (lower is better) ==",
             format_table(head, body)]
    # flatness: cost per joint at the largest size over the cost at 100 (or at the smallest)
    flat = []
    for topo in dict.fromkeys(r["topology"] for r in rows):
        for joint in dict.fromkeys(r["joint"] for r in rows):
            sel = sorted((r for r in rows if r["topology"] == topo and r["joint"] == joint),
                         key=lambda r: r["n"])
            if len(sel) < 2:
                continue
            last = sel[-1]
            ref = next((r for r in sel[:-1] if r["n"] == 100), sel[0])
            parts = [f"{k} {_ratio(last[k], ref[k])}" for k in ("jacobian", "rhs2", "rhs4", "newton")
                     if last[k] is not None]
            flat.append(f"  {topo} {joint}: per-joint cost at n={last['n']} / at n={ref['n']}: "
                        + ", ".join(parts))
    if flat:
        lines.append("flatness (1.0 = flat):")
        lines += flat
    lines += [
        "jacobian: Mechanism.jacobian(q, 'pi') as scipy.sparse; rhs oK: Mechanism.rhs(q, x, K);",
        "newton: one Newton step of assemble (every revolute driven; spherical joints cannot be",
        "driven, so assemble does not apply: —). Targets: jacobian, rhs o4 <= 1 µs, newton <= 20 µs.",
    ]
    if exudyn_state == "ok":
        lines.append("exu jac: Exudyn MainSolverStatic ComputeJacobianODE2RHS + ComputeJacobianAE "
                     "(EigenSparse); exu newton: MainSolverStatic.Newton / iterations "
                     "(stabilizerODE2term 1).")
    else:
        lines.append(f"exudyn: {exudyn_state}")
    return "\n".join(lines)


def memory_text(r):
    gib = 2.0**30
    per_sample = r["traced_peak_bytes"] / r["chunk"]
    rows = [[r["samples"], r["chunk"], str(row["reuse"]), f"{row['peak_bytes'] / gib:.2f} GiB",
             f"{row['delta_bytes'] / gib:.2f} GiB", f"{r['inputs_bytes'] / gib:.2f} GiB",
             f"{r['traced_peak_bytes'] / gib:.2f} GiB",
             f"{r['results_per_chunk_bytes'] / gib:.2f} GiB",
             f"{r['results_total_bytes'] / gib:.2f} GiB",
             f"{row['seconds']:.1f} s", f"{row['ns_per_body_sample']:.1f}"]
            for row in r.get("rows", [dict(r, reuse=False)])]
    lines = [
        f"== 3. memory: robot.motion_chunks at order 4, {r['robot']} ({r['nb']} bodies), "
        f"{r['samples']} samples ==",
        format_table(
            ["samples", "chunk", "reuse", "peak RSS", "peak RSS above start", "inputs",
             "traced peak / call", "results / chunk", "results total", "time", "ns/body-sample"],
            rows),
        f"robot.motion_chunks(q, v, a, jerk, snap, chunk={r['chunk']}, reuse) over inputs of all "
        f"{r['samples']} samples (held in memory), each chunk's results touched and dropped;",
        f"reuse=True writes every chunk into one set of arrays. Peak RSS: {r['peak_method']}, the "
        f"whole process (start: {r['base_bytes'] / gib:.2f} GiB",
        f"with the inputs); traced: tracemalloc over one robot.motion call on a chunk "
        f"({per_sample / 1024:.1f} KiB per sample: one call over {r['samples']} samples would",
        f"need about {per_sample * r['samples'] / gib:.1f} GiB). Target: peak RSS within 4 GiB.",
    ]
    return "\n".join(lines)


def run(robots=ROBOTS, quick=False, samples=None, sizes=None, repeat=None, exudyn=True,
        sections=("trajectory", "assembly", "memory"), memory_samples=None, chunk=None,
        pin_samples=None, out=None, progress=None):
    """Run the sections and print their tables to `out` (default sys.stdout).

    Returns a dict of the results by section, with ``"failed"``: the sections that
    raised (each printed as one "not available" line; the others still run).
    """
    out = out or sys.stdout
    cfg = dict(QUICK if quick else FULL)
    for key, val in (("samples", samples), ("sizes", sizes), ("repeat", repeat),
                     ("memory_samples", memory_samples), ("chunk", chunk)):
        if val is not None:
            cfg[key] = val

    def emit(text=""):
        print(text, file=out, flush=True)

    info = machine_info()
    bw = write_bandwidth(cfg["bandwidth_mib"])
    emit(f"mbkin bench{' --quick' if quick else ''}")
    emit(header_text(info, bw))
    results = {"machine": info, "write_bandwidth": bw}

    def trajectory():
        traj = []
        for name in robots:
            if progress:
                progress(f"trajectory: {name}")
            traj.append(trajectory_bench(name, cfg["samples"], cfg["repeat"],
                                         pin_samples=pin_samples))
        return traj, trajectory_text(traj)

    def assembly():
        state = "ok" if exudyn and exudyn_available() else (
            "not installed (pip install 'mbkin[bench]')" if exudyn else "skipped (--no-exudyn)")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)
            rows = assembly_bench(cfg["sizes"], cfg["repeat"], exudyn=state == "ok",
                                  progress=progress)
        return rows, assembly_text(rows, state)

    def memory():
        if progress:
            progress("memory")
        mem = memory_bench(cfg["memory_robot"], cfg["memory_samples"], cfg["chunk"])
        return mem, memory_text(mem)

    def mobility():
        from .mobility import mobility_bench, mobility_text

        rows = mobility_bench(cfg["mobility_loops"], exudyn=exudyn and exudyn_available(),
                              exudyn_limit=cfg["mobility_exudyn_limit"], progress=progress)
        return rows, mobility_text(rows)

    results["failed"] = []
    for number, (name, section) in enumerate(
            (("trajectory", trajectory), ("assembly", assembly), ("memory", memory),
             ("mobility", mobility)), start=1):
        if name not in sections:
            continue
        emit()
        try:
            results[name], text = section()
        except MbkinError:
            raise   # a user mistake (an unknown robot): one line from the CLI, exit 2
        except Exception as exc:  # a module that has not landed or broke: say so, go on
            results["failed"].append(name)
            text = f"== {number}. {name}: not available: {type(exc).__name__}: {exc}"
        emit(text)
    return results
