"""Run a snippet in a fresh interpreter with the compiled kernels switched off (two ways)."""

import os
import subprocess
import sys

HOWS = ["numba import fails", "MBKIN_NUMBA=0"]


def run_without_numba(child, how):
    """Run `child` (a format string with a ``{block}`` slot) without numba; return its stdout fields."""
    block = "sys.modules['numba'] = None  # import numba -> ImportError" if how.startswith("numba") \
        else ""
    env = dict(os.environ)
    if how.startswith("MBKIN"):
        env["MBKIN_NUMBA"] = "0"
    out = subprocess.run([sys.executable, "-c", child.format(block=block)], env=env,
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    return out.stdout.split()

