"""Timing, the machine, and the text of the bench tables (``mbkin bench``).

:func:`best_time` times every section; :func:`machine_info` and
:func:`write_bandwidth` describe the machine in the header; ``*_text`` turn the
results of :mod:`.trajectory`, :mod:`.assembly` and :mod:`.memory` into the printed
tables. Imports numpy only.
"""

from __future__ import annotations

import os
import platform
import time
from collections.abc import Callable, Sequence
from importlib import metadata
from typing import Any

import numpy as np

__all__ = [
    "BYTES_PER_BODY_SAMPLE",
    "best_time",
    "version",
    "machine_info",
    "write_bandwidth",
    "format_table",
    "header_text",
    "trajectory_text",
    "assembly_text",
    "memory_text",
]

# bytes written per body-sample at order 4: position 3 + rotation 9 + linear 4x3 + angular 4x3
BYTES_PER_BODY_SAMPLE = 8 * (3 + 9 + 12 + 12)

NOT_INSTALLED = "not installed"


def best_time(fn: Callable[[], Any], repeat: int = 3, min_seconds: float = 0.02) -> float:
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


def version(dist: str) -> str:
    """Installed version of the distribution `dist`, or "not installed"."""
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return NOT_INSTALLED


def _cpu() -> tuple[str, int | None]:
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


def _mem_total_gib() -> float | None:
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemTotal:"):
                    return int(line.split()[1]) / 2**20
    except OSError:
        pass
    return None


def machine_info() -> dict[str, Any]:
    """The machine and library versions: a dict of str/int/float values."""
    model, physical = _cpu()
    usable: int | None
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
        "numpy": np.__version__, "scipy": version("scipy"), "pin": version("pin"),
        "exudyn": version("exudyn"),
    }


def write_bandwidth(mib: int = 256, repeat: int = 3) -> float:
    """Memory write bandwidth of ``ndarray.fill`` on `mib` MiB, in [bytes/s]."""
    buf = np.empty(mib * 2**20 // 8)
    dt = best_time(lambda: buf.fill(1.0), repeat=repeat)
    return buf.nbytes / dt


def format_table(headers: Sequence[Any], rows: Sequence[Sequence[Any]]) -> str:
    """Plain-text table: first column left-aligned, the others right-aligned."""
    cells = [[str(h) for h in headers]] + [[str(c) for c in r] for r in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(headers))]

    def line(r: list[str]) -> str:
        return "  ".join(c.ljust(w) if i == 0 else c.rjust(w)
                         for i, (c, w) in enumerate(zip(r, widths)))

    out = [line(cells[0]), "  ".join("-" * w for w in widths)]
    out += [line(r) for r in cells[1:]]
    return "\n".join(out)


def _f(x: float | None, digits: int = 1) -> str:
    return "—" if x is None else f"{x:.{digits}f}"


def _ratio(num: float | None, den: float | None) -> str:
    if num is None or den is None or den <= 0:
        return "—"
    r = num / den
    # three decimals down to 0.001, then significant digits: a ratio never prints as 0.000
    return f"{r:.3f}" if r >= 1e-3 else f"{r:.2g}"


def _e(x: float | None) -> str:
    return "—" if x is None else f"{x:.1e}"


def header_text(info: dict[str, Any], bandwidth: float | None = None) -> str:
    """The header lines: machine, library versions, write bandwidth."""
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


def trajectory_text(results: Sequence[dict[str, Any]]) -> str:
    """Section 1 as text: the table of :func:`mbkin.bench.trajectory.trajectory_bench` results."""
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
        "pin (b): reference.jerk: computeForwardKinematicsDerivatives + getPointClassicAcceleration-",
        "  Derivatives / getJointAccelerationDerivatives per joint (to jerk);",
        "pin (c): reference.snap: Richardson central difference of (b) along the manifold path",
        "  (to snap); (b), (c): mbkin.robot.reference, the one Pinocchio reference; called per sample.",
        "targets: mbkin/(a) <= 1.0, mbkin/(b) <= 0.1; |d|: max abs difference of mbkin and",
        "Pinocchio (v, a vs (a), jerk vs (b)); rel snap: vs (c), relative to the largest snap.",
    ])


def assembly_text(rows: Sequence[dict[str, Any]], exudyn_state: str) -> str:
    """Section 2 as text: the rows of :func:`mbkin.bench.assembly.assembly_bench`, flatness."""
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


def memory_text(r: dict[str, Any]) -> str:
    """Section 3 as text: the report of :func:`mbkin.bench.memory.memory_bench`."""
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


def sensitivity_text(results: Sequence[dict[str, Any]]) -> str:
    """Section 4 as text: :func:`mbkin.robot.sensitivity.sensitivity_bench` results."""
    head = ["robot", "nv", "T", "point on", "forward o4", "derivatives", "point", "frame",
            "all partials", "ratio"]
    rows = [[r["robot"], r["nv"], r["samples"], r["body"], _f(r["forward"], 0),
             _f(r["derivatives"], 0), _f(r["point"], 0), _f(r["frame"], 0),
             _f(r["all_partials"], 0), f"{r['ratio']:.2f}"] for r in results]
    kernel = f" (kernel: {results[0]['kernel']})" if results else ""
    return "\n".join([
        "== 5. sensitivities: ns per sample (lower is better) ==",
        format_table(head, rows),
        f"forward o4: robot.motion(q, v, a, jerk, snap), every body{kernel}; derivatives:",
        "robot.motion_derivatives (the forward pass of every frame); point / frame: .point(body,",
        "[0, 0, 0.1]) / .body(body), J^(0..4) and every partial (3 / 6 rows); all partials:",
        "derivatives + point + partial(k, wrt) for k = 0..4 and wrt in q, v, a, jerk, snap.",
        "ratio = all partials / forward o4; target <= 4 (limit 10).",
    ])
