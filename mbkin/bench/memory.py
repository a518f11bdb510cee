"""Section 3 of ``mbkin bench``: peak memory of ``Robot.motion_chunks``, in a child process.

The child (:func:`memory_child`, run by :func:`memory_bench` as
``python -c``) loads the robot, makes the inputs of the whole trajectory and
iterates ``robot.motion_chunks`` at order 4; its peak resident memory is clean of
the other sections. Imports numpy; the child imports :mod:`mbkin.robot`.
"""

from __future__ import annotations

import json
import resource
import subprocess
import sys
import time
from typing import Any

import numpy as np

from .report import BYTES_PER_BODY_SAMPLE
from .trajectory import _kernel_name, random_trajectory

__all__ = ["memory_child", "memory_bench"]


def _status_bytes(key: str) -> int | None:
    # VmRSS / VmHWM of this process from /proc/self/status, in [bytes]; None off Linux
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith(key + ":"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return None


def _reset_peak_rss() -> bool:
    # Linux: writing 5 to clear_refs resets VmHWM (the peak RSS) to the current RSS
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
    except OSError:
        return False
    return _status_bytes("VmHWM") is not None


def _maxrss_bytes() -> int:
    r = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return r if sys.platform == "darwin" else r * 1024


def memory_child(robot_name: str, samples: int, chunk: int, seed: int = 0) -> None:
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
    _kernel_name()  # wait for the compiled kernel (load_robot compiles it in the background)
    _ = robot.motion(q[:10], v[:10], a[:10], j[:10], s[:10]).bodies   # warm-up (kernel load)
    del _
    rows = []
    for reuse in (False, True):
        gc.collect()
        reset = _reset_peak_rss()
        base = (_status_bytes("VmRSS") if reset else None) or _maxrss_bytes()
        done, t0 = 0, time.perf_counter()
        for sl, mo in robot.motion_chunks(q, v, a, j, s, chunk=chunk, reuse=reuse):
            b = mo.bodies
            float(b.angular[-1, -1, -1, -1])   # touch the results
            done += sl.stop - sl.start
            del mo, b
        elapsed = time.perf_counter() - t0
        peak = (_status_bytes("VmHWM") if reset else None) or _maxrss_bytes()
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


def memory_bench(robot_name: str = "talos", samples: int = 1_000_000, chunk: int = 50_000,
                 timeout: float = 900) -> dict[str, Any]:
    """Section 3: the child's report (a dict); raises RuntimeError if the child fails."""
    code = ("import sys; from mbkin.bench.memory import memory_child; "
            "memory_child(sys.argv[1], int(sys.argv[2]), int(sys.argv[3]))")
    proc = subprocess.run([sys.executable, "-c", code, robot_name, str(samples), str(chunk)],
                          capture_output=True, text=True, timeout=timeout)
    if proc.returncode != 0:
        tail = (proc.stderr.strip().splitlines() or ["(no output)"])[-1]
        raise RuntimeError(f"memory child exited with {proc.returncode}: {tail}")
    return json.loads(proc.stdout.strip().splitlines()[-1])

