r"""Section 2 of ``mbkin bench``: constraint assembly of chains and trees, mbkin and Exudyn.

Chains and binary trees of n bodies joined by revolute or spherical joints (unit
links along x, the first joint to the ground): µs per joint of
``Mechanism.jacobian(q, "pi")`` (scipy.sparse), of ``rhs`` at orders 2 and 4, and
of one Newton step of :func:`mbkin.assemble` (revolute only: every joint then gets
a driver so that the mechanism is fully driven; a spherical joint cannot be
driven). One Newton step = time of ``assemble(max_iter=2)`` minus time of
``assemble(max_iter=1)`` from a perturbed guess that needs three.

Exudyn (optional, ``pip install mbkin[bench]``): the same bodies as
``NodeRigidBodyEP`` + ``ObjectRigidBody`` with ``ObjectJointRevoluteZ`` /
``ObjectJointSpherical``; its constraint Jacobian is timed as
``ComputeJacobianODE2RHS`` + ``ComputeJacobianAE`` of a ``MainSolverStatic`` after
``InitializeSolver`` (``EigenSparse``), and a Newton iteration as
``MainSolverStatic.Newton`` divided by its iteration count (at most 4, in the first
of two load steps, from initial coordinates perturbed by 1e-3;
``stabilizerODE2term`` = 1, since the chains are mechanisms with free degrees of
freedom and its static Jacobian is otherwise singular). Exudyn writes no file:
solution, sensor and restart output are off, and every file name it holds points
into a temporary directory that is removed afterwards.
"""

from __future__ import annotations

import os
import tempfile
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from .report import best_time

__all__ = ["build_mechanism", "mbkin_assembly", "build_exudyn", "exudyn_settings",
           "exudyn_assembly", "exudyn_available", "assembly_bench"]


def _parents(n: int, tree: bool) -> list[int]:
    """Parent index of each body (-1: the ground): a chain, or a binary tree (heap order)."""
    return [-1 if k == 0 else ((k - 1) // 2 if tree else k - 1) for k in range(n)]


def _centres(parents: Sequence[int], length: float = 1.0) -> np.ndarray:
    """Body centres: each unit link along x starts at its parent's tip."""
    c = np.zeros((len(parents), 3))
    for k, p in enumerate(parents):
        c[k, 0] = (length / 2 if p < 0 else c[p, 0] + length)
    return c


def build_mechanism(n: int, joint: str = "revolute", tree: bool = False,
                    length: float = 1.0) -> Any:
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


def _newton_step_time(m: Any, q_guess: np.ndarray, repeat: int) -> float:
    """One Newton step of assemble: t(max_iter=2) - t(max_iter=1) from q_guess, in [s].

    The two are timed in interleaved pairs (so that a change of load hits both) and
    the median difference of max(repeat, 5) pairs is taken; 0 when load noise exceeds
    the step.
    """
    from ..analysis import assemble
    from ..errors import AssemblyError

    def run(k: int) -> None:
        try:
            assemble(m, q_guess, max_iter=k)
        except AssemblyError:
            pass

    diffs = []
    for _ in range(max(int(repeat), 5)):
        t1 = best_time(lambda: run(1), repeat=1)
        t2 = best_time(lambda: run(2), repeat=1)
        diffs.append(t2 - t1)
    return max(float(np.median(diffs)), 0.0)


def mbkin_assembly(n: int, joint: str = "revolute", tree: bool = False, repeat: int = 3,
                   seed: int = 0, newton: bool = True) -> dict[str, float | None]:
    """µs per joint of jacobian, rhs(2), rhs(4) and (revolute) one Newton step of assemble."""
    m = build_mechanism(n, joint, tree)
    rng = np.random.default_rng(seed)
    q = m.integrate(m.q0(), 1e-2 * rng.standard_normal(6 * n))
    x = rng.standard_normal((n, 3, 6))
    us = 1e6 / n
    out: dict[str, float | None] = {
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


def build_exudyn(n: int, joint: str = "revolute", tree: bool = False, length: float = 1.0,
                 perturb: float = 0.0, seed: int = 0) -> tuple[Any, Any]:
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
    bodies: list[Any] = []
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


def exudyn_settings(max_iterations: int = 25, folder: str | None = None) -> Any:
    """Exudyn static-solver settings of the bench; no file output.

    Solution, sensor and restart files are off; the file names Exudyn holds
    (solution, restart, solver information) point into `folder` (default: a new
    temporary directory's name, which nothing creates), never the working directory.
    """
    import exudyn as exu

    folder = folder if folder is not None else os.path.join(tempfile.gettempdir(), "mbkin-exudyn")

    ss = exu.SimulationSettings()
    ss.linearSolver.solverType = exu.LinearSolverType.EigenSparse
    ss.staticSolver.verboseMode = 0
    ss.staticSolver.stabilizerODE2term = 1.0
    ss.staticSolver.adaptiveStep = False
    ss.staticSolver.numberOfLoadSteps = 2
    ss.staticSolver.newton.maxIterations = max_iterations
    ss.solution.file.write = False
    ss.solution.sensors.active = False
    ss.solution.restart.write = False
    ss.solution.file.name = os.path.join(folder, "coordinatesSolution")
    ss.solution.restart.name = os.path.join(folder, "restartFile.txt")
    ss.solution.solverInformationFileName = os.path.join(folder, "solverInformation.txt")
    ss.staticSolver.verboseModeFile = 0
    ss.show.globalTimers = False
    ss.show.statistics = False
    ss.show.computationTime = False
    return ss


def exudyn_assembly(n: int, joint: str = "revolute", tree: bool = False, repeat: int = 3,
                    seed: int = 0, newton_iterations: int = 4) -> dict[str, float | None]:
    """µs per joint of Exudyn's constraint Jacobian and of one static Newton iteration."""
    us = 1e6 / n
    SC, mbs = build_exudyn(n, joint, tree, perturb=1e-3, seed=seed)   # SC owns mbs: keep it
    with tempfile.TemporaryDirectory(prefix="mbkin-exudyn-") as folder:
        return _exudyn_timed(mbs, exudyn_settings(newton_iterations, folder), repeat, us)


def _exudyn_timed(mbs: Any, ss: Any, repeat: int, us: float) -> dict[str, float | None]:
    import exudyn as exu

    solver: Any = exu.MainSolverStatic()   # its stubs lack the self parameter
    solver.InitializeSolver(mbs, ss)

    def jac() -> None:
        solver.ComputeJacobianODE2RHS(mbs)
        solver.ComputeJacobianAE(mbs)

    out: dict[str, float | None] = {"jacobian": best_time(jac, repeat=repeat) * us}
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


def exudyn_available() -> bool:
    """Whether exudyn imports."""
    try:
        import exudyn  # noqa: F401
    except ImportError:
        return False
    return True


def assembly_bench(sizes: Sequence[int] = (10, 100, 1000, 10000), repeat: int = 3,
                   exudyn: bool = True, trees: bool = True,
                   progress: Callable[[str], None] | None = None) -> list[dict[str, Any]]:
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

