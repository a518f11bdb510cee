"""Measured speed and memory of mbkin beside Pinocchio and Exudyn: ``mbkin bench``.

Lives here, one module per section, all printed by :func:`run`:

- :mod:`.report`: timing (:func:`best_time`: a warm-up call, then the best of N
  repeats with ``time.perf_counter``), the machine and library versions, the text
  of every table;
- :mod:`.trajectory`: section 1, robot trajectories to snap against Pinocchio's
  routes (its jerk and snap routes are :mod:`mbkin.robot.reference`, the one
  Pinocchio reference);
- :mod:`.assembly`: section 2, constraint Jacobian, rhs and Newton step of chains
  and trees, against Exudyn when installed;
- :mod:`.memory`: section 3, peak memory of ``Robot.motion_chunks`` in a child process;
- :mod:`.compare`: section 4, side by side with C++ Pinocchio (:mod:`.cpp` builds the
  anchor program against the pin wheel), latency, threads, and the four-bar against
  Exudyn and a plain-numpy floor (:mod:`.closed_loop`).
- section 5, the sensitivities: :func:`mbkin.robot.sensitivity.sensitivity_bench` (every
  partial of one point against the order-4 forward pass), printed by
  :func:`.report.sensitivity_text`;
- :mod:`.mobility`: section 6, :func:`mbkin.mobility` on chains of four-bars, against
  Exudyn's dense ``ComputeSystemDegreeOfFreedom`` when installed.

May import: the whole of mbkin (core, robot), Pinocchio, and Exudyn (optional,
inside functions); nothing in mbkin imports this package but the ``bench``
subcommand. Nothing here is a test: the figures depend on the machine.
"""

from __future__ import annotations

import sys
import warnings
from collections.abc import Callable, Sequence
from typing import IO, Any

from ..errors import MbkinError
from .assembly import (
    assembly_bench,
    build_exudyn,
    build_mechanism,
    exudyn_assembly,
    exudyn_available,
    exudyn_settings,
    mbkin_assembly,
)
from .memory import memory_bench, memory_child
from .report import (
    BYTES_PER_BODY_SAMPLE,
    assembly_text,
    best_time,
    format_table,
    header_text,
    machine_info,
    memory_text,
    sensitivity_text,
    trajectory_text,
    write_bandwidth,
)
from .trajectory import (
    ROBOTS,
    agreement,
    pin_route_a,
    pin_route_b,
    pin_route_c,
    random_trajectory,
    trajectory_bench,
)

__all__ = [
    "FULL",
    "QUICK",
    "ROBOTS",
    "BYTES_PER_BODY_SAMPLE",
    "best_time",
    "machine_info",
    "write_bandwidth",
    "random_trajectory",
    "pin_route_a",
    "pin_route_b",
    "pin_route_c",
    "agreement",
    "trajectory_bench",
    "build_mechanism",
    "mbkin_assembly",
    "build_exudyn",
    "exudyn_settings",
    "exudyn_assembly",
    "exudyn_available",
    "assembly_bench",
    "memory_child",
    "memory_bench",
    "format_table",
    "header_text",
    "trajectory_text",
    "assembly_text",
    "memory_text",
    "run",
]

FULL: dict[str, Any] = {
    "samples": 4000, "pin_samples": 1000, "sizes": (10, 100, 1000, 10000), "repeat": 5,
    "memory_robot": "talos", "memory_samples": 1_000_000, "chunk": 50_000, "bandwidth_mib": 256,
    "mobility_loops": (83, 833, 8333), "mobility_exudyn_limit": 1100}
QUICK: dict[str, Any] = {
    "samples": 50, "pin_samples": None, "sizes": (10, 100), "repeat": 2,
    "memory_robot": "talos", "memory_samples": 2_000, "chunk": 1_000, "bandwidth_mib": 32,
    "mobility_loops": (10, 83), "mobility_exudyn_limit": 200}


def run(robots: Sequence[str] = ROBOTS, quick: bool = False, samples: int | None = None,
        sizes: Sequence[int] | None = None, repeat: int | None = None, exudyn: bool = True,
        sections: Sequence[str] = ("trajectory", "assembly", "memory", "compare",
                                   "sensitivity"),
        memory_samples: int | None = None, chunk: int | None = None,
        pin_samples: int | None = None, out: IO[str] | None = None,
        progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Run the sections and print their tables to `out` (default sys.stdout).

    Returns a dict of the results by section, with ``"failed"``: the sections that
    raised (each printed as one "not available" line; the others still run).
    """
    out = out or sys.stdout
    cfg = dict(QUICK if quick else FULL)
    for key, val in (("samples", samples), ("sizes", sizes), ("repeat", repeat),
                     ("memory_samples", memory_samples), ("chunk", chunk),
                     ("pin_samples", pin_samples)):
        if val is not None:
            cfg[key] = val

    def emit(text: str = "") -> None:
        print(text, file=out, flush=True)

    info = machine_info()
    bw = write_bandwidth(cfg["bandwidth_mib"])
    emit(f"mbkin bench{' --quick' if quick else ''}")
    emit(header_text(info, bw))
    results: dict[str, Any] = {"machine": info, "write_bandwidth": bw}

    def trajectory() -> tuple[Any, str]:
        traj = []
        for name in robots:
            if progress:
                progress(f"trajectory: {name}")
            traj.append(trajectory_bench(name, cfg["samples"], cfg["repeat"],
                                         pin_samples=cfg["pin_samples"]))
        return traj, trajectory_text(traj)

    def assembly() -> tuple[Any, str]:
        state = "ok" if exudyn and exudyn_available() else (
            "not installed (pip install 'mbkin[bench]')" if exudyn else "skipped (--no-exudyn)")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)
            rows = assembly_bench(cfg["sizes"], cfg["repeat"], exudyn=state == "ok",
                                  progress=progress)
        return rows, assembly_text(rows, state)

    def memory() -> tuple[Any, str]:
        if progress:
            progress("memory")
        mem = memory_bench(cfg["memory_robot"], cfg["memory_samples"], cfg["chunk"])
        return mem, memory_text(mem)

    def compare() -> tuple[Any, str]:
        from .compare import side_by_side, side_by_side_text

        res = side_by_side(robots, quick=quick, samples=(cfg["samples"],) if quick or samples
                           else None, repeat=repeat, exudyn=exudyn, progress=progress)
        return res, side_by_side_text(res, number=4)

    def sensitivity() -> tuple[Any, str]:
        from ..robot import load_robot
        from ..robot.sensitivity import sensitivity_bench

        rows = []
        for name in robots:
            if progress:
                progress(f"sensitivity: {name}")
            rows.append(sensitivity_bench(load_robot(name), cfg["samples"], cfg["repeat"],
                                          timer=best_time))
        return rows, sensitivity_text(rows)

    def mobility() -> tuple[Any, str]:
        from .mobility import mobility_bench, mobility_text

        rows = mobility_bench(cfg["mobility_loops"], exudyn=exudyn and exudyn_available(),
                              exudyn_limit=cfg["mobility_exudyn_limit"], progress=progress)
        return rows, mobility_text(rows)

    results["failed"] = []
    for number, (name, section) in enumerate(
            (("trajectory", trajectory), ("assembly", assembly), ("memory", memory),
             ("compare", compare), ("sensitivity", sensitivity), ("mobility", mobility)),
             start=1):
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
