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
4. :func:`mbkin.bench.closed_loop.fourbar_rows` -- closed-loop analysis per time step on
   the shipped four-bar: mbkin, Exudyn's static solver and a plain-numpy Newton floor
   (see :mod:`mbkin.bench.closed_loop`).

:func:`side_by_side` runs the four, :func:`side_by_side_text` prints them. Nothing here
is a test: the figures depend on the machine.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

__all__ = ["FRAMES", "cpp_builds", "cpp_rows", "latency_rows", "thread_rows", "side_by_side",
           "side_by_side_text"]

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
        buf = robot.motion(q, v, a, j, s)   # the out= buffer of the second pair of rows
        for key, n in (("one", 1), ("all", hi)):
            threads.set_num_threads(n)
            out[key] = _ns(b.best_time(lambda: robot.motion(q, v, a, j, s).bodies,
                                       repeat=repeat), int(samples), nb)
            out[key + "_out"] = _ns(b.best_time(lambda: robot.motion(q, v, a, j, s, out=buf),
                                                repeat=repeat), int(samples), nb)
    finally:
        threads._requested[:] = saved
        if out["kernel"] == "compiled":
            threads.apply()   # numba's count of this thread back to the caller's setting
    out["speedup"] = out["one"] / out["all"] if out["all"] > 0 else None
    out["speedup_out"] = out["one_out"] / out["all_out"] if out["all_out"] > 0 else None
    return out


# --- all of it, and the text ----------------------------------------------------------------------

def side_by_side(robots: Sequence[str] = ("panda", "talos"), quick: bool = False,
                 samples: Sequence[int] | None = None, repeat: int | None = None,
                 exudyn: bool = True, variants: Sequence[str] | None = None,
                 fourbar_steps: int | None = None, cache: Any = None,
                 progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    """The four tables: a dict with ``cpp`` (table 1), ``latency``, ``threads``, ``fourbar``,
    ``builds`` ({variant: path}) and ``skipped`` ({variant: reason}).

    Defaults: T = 4000 and 10^5 (threads at the largest T), both builds (the native one
    compiles for about a minute the first time; both are cached), the four-bar over its
    200 steps, best of 5. `quick`: T = 4000, the linked build only, 20 four-bar steps,
    best of 2. `samples`, `repeat`, `variants`, `fourbar_steps` override either.
    """
    rep = repeat or (2 if quick else 5)
    variants = variants or (("linked",) if quick else ("linked", "native"))
    samples = tuple(int(t) for t in samples) if samples else \
        ((4000,) if quick else (4000, 100_000))
    steps = int(fourbar_steps or (20 if quick else 200))
    exes, skipped = cpp_builds(variants, cache=cache, progress=progress)
    lat_exe = exes.get("linked") or next(iter(exes.values()), None)
    out: dict[str, Any] = {"builds": {k: str(v) for k, v in exes.items()}, "skipped": skipped,
                           "cpp": [], "latency": [], "threads": [], "fourbar": []}
    for name in robots:
        if progress:
            progress(f"side by side: {name}")
        out["cpp"] += cpp_rows(name, samples, exes, repeat=rep)
        out["latency"] += latency_rows(name, exe=lat_exe, repeat=rep)
        out["threads"].append(thread_rows(name, max(samples), repeat=max(2, rep // 2)))
    if progress:
        progress("side by side: four-bar")
    from .closed_loop import fourbar_rows

    out["fourbar"] = fourbar_rows(steps=steps, repeat=rep, exudyn=exudyn)
    return out


def _f(x, digits=1):
    return "—" if x is None else f"{x:.{digits}f}"


def _r(num, den):
    return "—" if num is None or den is None or den <= 0 else f"{num / den:.2f}"


def side_by_side_text(res: dict[str, Any], number: int | None = None) -> str:
    """The four tables as text, in the bench's table style; `number`: the bench section's
    number, printed as ``== N.1`` .. ``== N.4`` before the titles."""
    tag = (lambda k: f"{number}.{k} ") if number else (lambda k: "")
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
    parts += [f"== {tag(1)}mbkin vs C++ Pinocchio: ns per body-sample (lower is better) ==",
              fmt(head, rows),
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
    parts += ["", f"== {tag(2)}latency: µs per call (lower is better) ==",
              fmt(["robot", "T", "frame", "mbkin", "pin Python", "C++ v+a", "mbkin/pin Python",
                   "mbkin/C++"], rows),
              "mbkin: robot.motion(q, v, a, jerk, snap).point(frame, offset).snap on T samples (T = 1:",
              "1-D inputs); pin Python: T calls of pinocchio.forwardKinematics(model, data, q, v, a);",
              "C++ v+a: the anchor's v+a route over the same T samples. Target at T = 1:",
              "mbkin/pin Python <= 10 (goal 5)."]

    rows = [[r["robot"], r["nb"], r["T"], r["kernel"], r["threads"], _f(r["one"]), _f(r["all"]),
             _f(r["speedup"], 2), _f(r.get("one_out")), _f(r.get("all_out")),
             _f(r.get("speedup_out"), 2)] for r in res["threads"]]
    parts += ["", f"== {tag(3)}threads: mbkin order 4, ns per body-sample ==",
              fmt(["robot", "nb", "T", "kernel", "threads", "1 thread", "all threads", "speed-up",
                   "1 thread out=", "all out=", "speed-up out="], rows),
              "mbkin.set_num_threads(1) vs every usable core (threads column); results are the same",
              "numbers for any count. First three: a new result per call (its fresh pages are",
              "zeroed by the system, which does not split across threads); out=: the call writes",
              "into an earlier result (robot.motion(..., out=mo)). Target: >= 1.7 on 2 idle cores",
              "at T = 10^5; near 1 means the cores are busy or the memory bandwidth is the limit."]

    rows = [[r["solver"], r["levels"], _f(r["us"]), _e(r.get("dtheta")), r.get("note") or ""]
            for r in res["fourbar"]]
    ref = next((r["us"] for r in res["fourbar"] if r["solver"].startswith("Exudyn")), None)
    o4 = next((r["us"] for r in res["fourbar"] if r["solver"].endswith("order 4")), None)
    steps = res["fourbar"][0].get("steps", "?") if res["fourbar"] else "?"
    parts += ["", f"== {tag(4)}closed loop: the four-bar (fourbar.toml), µs per time step, "
              f"{steps} steps ==",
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
