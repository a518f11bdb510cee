r"""Mobility at scale: :func:`mbkin.mobility` on planar chains of four-bars, with Exudyn's dense count.

The chain (:func:`fourbar_chain`): a row of n four-bar loops in the plane z = 0, all
revolute joints about z, each loop's rocker the crank of the next. Bodies: the first
crank and, per loop, a coupler and a rocker (2 n + 1 bodies, 6 (2 n + 1) coordinates);
joints: the first crank's pivot and, per loop, crank–coupler, coupler–rocker and
rocker–ground (3 n + 1 revolutes, 5 rows each), plus a driver on the first pivot.
Spatially every loop keeps its axes parallel three times over, so

- Grübler–Kutzbach: 6 (2 n + 1) - 5 (3 n + 1) = 1 - 3 n;
- degrees of freedom 1 (the chain moves as one), 0 undriven;
- 3 n redundant rows, exactly.

Each loop has links crank 0.2, coupler 0.35, rocker 0.2, ground 0.3 [m], every loop in
the same pose, at the crank angle where the loop's velocity ratio is -1 (so the
chain's motion has equal amplitude in every loop instead of growing geometrically).

Exudyn (optional): the same bodies as ``NodeRigidBodyEP`` + ``ObjectRigidBody`` with
``ObjectJointRevoluteZ`` joints, and ``mbs.ComputeSystemDegreeOfFreedom()`` (a dense
matrix rank of the constraint Jacobian; run only up to ``exudyn_limit`` coordinates).
"""

from __future__ import annotations

import time

import numpy as np

__all__ = ["fourbar_chain", "exudyn_fourbar_chain", "mobility_bench", "mobility_text",
           "CHAIN_LINKS"]

CHAIN_LINKS = (0.2, 0.35, 0.2, 0.3)   # crank, coupler, rocker, ground [m]


def _rocker_angle(phi, a, b, c, g):
    """Rocker angle psi (world, about z) of the loop with crank angle phi, and the pins P, Q."""
    P = np.array([a * np.cos(phi), a * np.sin(phi)])
    d = np.array([g, 0.0]) - P
    L = float(np.hypot(*d))
    base = np.arctan2(-d[1], -d[0])
    psi = base + np.arccos((c * c + L * L - b * b) / (2 * c * L))
    return psi, P, np.array([g, 0.0]) + c * np.array([np.cos(psi), np.sin(psi)])


def _pose(links=CHAIN_LINKS):
    """Crank angle (rad) where d psi / d phi = -1, by bisection on [0.8, 1.2]."""
    a, b, c, g = links

    def ratio(phi, h=1e-6):
        return (_rocker_angle(phi + h, *links)[0] - _rocker_angle(phi - h, *links)[0]) / (2 * h) + 1

    lo, hi = 0.8, 1.2
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if np.sign(ratio(mid)) == np.sign(ratio(lo)):
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def _layout(n_loops, links=CHAIN_LINKS):
    """Poses of the chain: (phi0, delta, [(coupler position, coupler angle)] ...)."""
    a, b, c, g = links
    phi0 = _pose(links)
    psi0, P, Q = _rocker_angle(phi0, *links)
    coupler = float(np.arctan2(Q[1] - P[1], Q[0] - P[0]))
    return phi0, phi0 - psi0, P, coupler


def fourbar_chain(n_loops, driver=True, links=CHAIN_LINKS):
    """The planar chain of `n_loops` four-bars as a :class:`mbkin.Mechanism` (module docstring).

    Bodies ``r0`` (first crank), ``c<k>`` (couplers), ``r<k+1>`` (rockers); joints ``G<k>``
    (to the ground), ``B<k>`` (crank pins), ``C<k>`` (rocker pins); driver on ``G0``.
    """
    from ..mechanism import Mechanism

    a, b, c, g = links
    phi0, delta, P, coupler = _layout(n_loops, links)
    ez = (0.0, 0.0, 1.0)

    def ep(th):
        return (np.cos(th / 2), 0.0, 0.0, np.sin(th / 2))

    pin = (c * np.cos(-delta), c * np.sin(-delta), 0.0)   # rocker pin in the rocker frame
    m = Mechanism()
    m.add_body("r0", ep=ep(phi0))
    m.add_revolute("ground", (0, 0, 0), ez, "r0", (0, 0, 0), ez, name="G0")
    for k in range(n_loops):
        x0 = k * g
        m.add_body(f"c{k}", position=(x0 + P[0], P[1], 0.0), ep=ep(coupler))
        m.add_body(f"r{k + 1}", position=(x0 + g, 0.0, 0.0), ep=ep(phi0))
        m.add_revolute(f"r{k}", (a, 0, 0), ez, f"c{k}", (0, 0, 0), ez, name=f"B{k}")
        m.add_revolute(f"c{k}", (b, 0, 0), ez, f"r{k + 1}", pin, ez, name=f"C{k}")
        m.add_revolute("ground", (x0 + g, 0, 0), ez, f"r{k + 1}", (0, 0, 0), ez, name=f"G{k + 1}")
    if driver:
        m.add_driver("G0", [0.0, 1.0])
    return m


def exudyn_fourbar_chain(n_loops, links=CHAIN_LINKS):
    """The same chain in Exudyn (no driver): (SystemContainer, MainSystem), assembled."""
    import exudyn as exu
    from exudyn.itemInterface import (
        MarkerBodyRigid,
        NodeRigidBodyEP,
        ObjectGround,
        ObjectJointRevoluteZ,
        ObjectRigidBody,
    )

    a, b, c, g = links
    phi0, delta, P, coupler = _layout(n_loops, links)
    SC = exu.SystemContainer()
    mbs = SC.AddSystem()
    ground = mbs.AddObject(ObjectGround())

    def body(pos, th):
        e = [np.cos(th / 2), 0.0, 0.0, np.sin(th / 2)]
        node = mbs.AddNode(NodeRigidBodyEP(referenceCoordinates=[*pos, *e]))
        return mbs.AddObject(ObjectRigidBody(mass=1.0, inertia=[1.0, 1.0, 1.0, 0.0, 0.0, 0.0],
                                             nodeNumber=node))

    def joint(bi, si, bj, sj):
        mi = mbs.AddMarker(MarkerBodyRigid(bodyNumber=bi, localPosition=list(si)))
        mj = mbs.AddMarker(MarkerBodyRigid(bodyNumber=bj, localPosition=list(sj)))
        # every body turns about z only, so the body frames' z axes are the hinge axis
        mbs.AddObject(ObjectJointRevoluteZ(markerNumbers=[mi, mj]))

    pin = (c * np.cos(-delta), c * np.sin(-delta), 0.0)
    prev = body((0.0, 0.0, 0.0), phi0)
    joint(ground, (0, 0, 0), prev, (0, 0, 0))
    for k in range(n_loops):
        x0 = k * g
        cb = body((x0 + P[0], P[1], 0.0), coupler)
        rb = body((x0 + g, 0.0, 0.0), phi0)
        joint(prev, (a, 0, 0), cb, (0, 0, 0))
        joint(cb, (b, 0, 0), rb, pin)
        joint(ground, (x0 + g, 0, 0), rb, (0, 0, 0))
        prev = rb
    mbs.Assemble()
    return SC, mbs


def _timed(f, *args, kernel=None):
    """(result, CPU seconds of this process) of f(*args), on `kernel` ("compiled"/"numpy") if given."""
    from .. import _kernels

    with _kernels.use(kernel or "auto"):
        t0 = time.process_time()
        out = f(*args)
        return out, time.process_time() - t0


def _good(rep, n):
    """The report of a chain of n loops is right: 1 dof, fully driven, 3 n redundant rows."""
    return rep.dof == 1 and rep.undriven == 0 and len(rep.redundant) == 3 * n


def mobility_bench(loops=(83, 833, 8333), exudyn=True, exudyn_limit=1100, repeat=3, numpy=True,
                   progress=None):
    """Time :func:`mbkin.mobility` on chains of four-bars (and Exudyn's dense count).

    CPU time of the process (``time.process_time``: the machine may be shared), per chain:
    the first report on the fresh mechanism (it builds the Jacobian's sparse pattern once),
    then `repeat` reports on the compiled kernels interleaved with as many on the numpy
    reference (the best of each is kept).

    Parameters
    ----------
    loops : sequence of int
        Loops per chain; 6 (2 n + 1) coordinates (the defaults: 10^3, 10^4, 10^5).
    exudyn : bool
        Also time ``ComputeSystemDegreeOfFreedom`` (when installed) ...
    exudyn_limit : int
        ... on the chains of at most this many coordinates (it is dense: 18 s of CPU at
        10^3 coordinates, 180 s at 3 x 10^3 on the machine of the README).
    repeat : int
        Warm reports per kernel (at least 1).
    numpy : bool
        Also time the numpy reference (``MBKIN_NUMBA=0``'s path).

    Returns
    -------
    list of dict
        Per chain: loops, coordinates, rows, joints; CPU seconds and µs per joint of the
        first report (``first_*``), of the best warm one on the compiled kernels (``seconds``,
        ``us_per_joint``) and on numpy (``numpy_*``, None when not run); the report's dof /
        undriven / redundant counts against the expected (1, 0, 3 n) on every run (``ok``);
        Exudyn's CPU seconds, dof and redundant count (None where it did not run).
    """
    from .._mobility import mobility

    warm = fourbar_chain(2)
    for kind in ("compiled", "numpy") if numpy else ("compiled",):
        _timed(mobility, warm, warm.q0(), kernel=kind)   # imports, kernel loads: not timed
    rows = []
    for n in loops:
        n = int(n)
        if progress:
            progress(f"mobility: chain of {n} four-bars")
        m = fourbar_chain(n)
        q = m.q0()
        joints = 3 * n + 1
        rep, first = _timed(mobility, m, q, kernel="compiled")
        ok, best, best_np = _good(rep, n), float("inf"), float("inf")
        for _ in range(max(1, int(repeat))):
            rep, dt = _timed(mobility, m, q, kernel="compiled")
            ok, best = ok and _good(rep, n), min(best, dt)
            if numpy:
                rep_np, dt = _timed(mobility, m, q, kernel="numpy")
                ok, best_np = ok and _good(rep_np, n), min(best_np, dt)
        row = {"loops": n, "coordinates": 6 * m.n_bodies, "rows": m.n_constraints,
               "joints": joints, "first_seconds": first, "first_us_per_joint": first / joints * 1e6,
               "seconds": best, "us_per_joint": best / joints * 1e6,
               "numpy_seconds": best_np if numpy else None,
               "numpy_us_per_joint": best_np / joints * 1e6 if numpy else None,
               "dof": rep.dof, "undriven": rep.undriven, "redundant": len(rep.redundant),
               "expected_redundant": 3 * n, "ok": ok,
               "exudyn_seconds": None, "exudyn_dof": None, "exudyn_redundant": None}
        if exudyn and 6 * m.n_bodies <= exudyn_limit:
            try:
                import exudyn as exu  # noqa: F401
            except ImportError:
                pass
            else:
                SC, mbs = exudyn_fourbar_chain(n)
                quiet = exu.config.printToConsole
                exu.config.printToConsole = False    # its advice on dense solvers, per call
                try:
                    out, row["exudyn_seconds"] = _timed(mbs.ComputeSystemDegreeOfFreedom)
                finally:
                    exu.config.printToConsole = quiet
                row["exudyn_dof"] = int(out["degreeOfFreedom"])
                row["exudyn_redundant"] = int(out["redundantConstraints"])
        rows.append(row)
    return rows


def mobility_text(rows):
    """The table of :func:`mobility_bench` (one line per chain)."""
    from .report import format_table

    def f(v, fmt):
        return "-" if v is None else format(v, fmt)

    body = [[str(r["loops"]), str(r["coordinates"]), str(r["joints"]),
             f(r["first_seconds"], ".3g"), f(r["first_us_per_joint"], ".1f"),
             f(r["seconds"], ".3g"), f(r["us_per_joint"], ".1f"),
             f(r["numpy_seconds"], ".3g"), f(r["numpy_us_per_joint"], ".1f"),
             f"{r['dof']}/{r['undriven']}/{r['redundant']}" + ("" if r["ok"] else " WRONG"),
             f(r["exudyn_seconds"], ".3g"),
             "-" if r["exudyn_dof"] is None else f"{r['exudyn_dof']}/-/{r['exudyn_redundant']}"]
            for r in rows]
    head = ["loops", "coords", "joints", "first [s]", "µs/joint", "warm [s]", "µs/joint",
            "numpy [s]", "µs/joint", "dof/undriven/redundant", "exudyn [s]",
            "exudyn dof/-/redundant"]
    return ("== 6. mobility of planar chains of four-bars (1 dof, 3 redundant rows per loop); "
            "mbkin.mobility (CPU s; first report on the fresh mechanism, best warm report on the "
            "compiled kernels and on the numpy reference) vs Exudyn ComputeSystemDegreeOfFreedom "
            "(dense) ==\n" + format_table(head, body))
