"""The README's Python snippets and examples/point_kinematics.py run and print the right numbers."""

import re
import runpy
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent


def test_readme_snippets_run():
    blocks = re.findall(r"```python\n(.*?)```", (ROOT / "README.md").read_text(), flags=re.S)
    assert len(blocks) >= 2
    ns = {}
    for code in blocks:
        exec(compile(code, "README.md", "exec"), ns)  # noqa: S102 - our own README
    tip = ns["tip"]
    assert tip.snap.shape == (ns["T"], 3)
    assert np.all(np.isfinite(tip.snap))


def test_point_kinematics_example(capsys):
    g = runpy.run_path(str(ROOT / "examples" / "point_kinematics.py"), run_name="__main__")
    out = capsys.readouterr().out
    body, pm = g["body"], g["pm"]
    # velocity of a body-fixed point: r_dot + w x (A s'), by numpy's cross product
    s = body.rotation @ np.array([0.2, 0.0, 0.0])
    assert np.abs(pm.velocity - (body.linear[0] + np.cross(body.angular[0], s))).max() < 1e-15
    # acceleration: r_ddot + w_dot x s + w x (w x s)
    w, wd = body.angular[0], body.angular[1]
    acc = body.linear[1] + np.cross(wd, s) + np.cross(w, np.cross(w, s))
    assert np.abs(pm.acceleration - acc).max() < 1e-15
    assert len([line for line in out.splitlines() if "[" in line]) == 5
