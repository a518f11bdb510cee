"""The README's Python snippets and examples/point_kinematics.py run and print the right numbers."""

import re
import runpy
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent


def test_readme_snippets_run(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # the viewer snippet writes panda.html
    blocks = re.findall(r"```python\n(.*?)```", (ROOT / "README.md").read_text(), flags=re.S)
    assert len(blocks) >= 2
    ns = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the all-revolute four-bar's redundancy note
        for code in blocks:
            exec(compile(code, "README.md", "exec"), ns)  # noqa: S102 - our own README
    assert ns["mo"].bodies.angular.shape == (ns["T"], ns["robot"].model.nv, 4, 3)
    assert ns["tip"].snap.shape == (201, 3)
    assert ns["sol"].residual.max() < 1e-10
    rep = ns["rep"]   # the Bennett linkage: Grübler -2, one dof, three redundant rows
    assert (rep.gruebler, rep.dof, len(rep.redundant), rep.singular) == (-2, 1, 3, False)
    html = (tmp_path / "panda.html").read_text()
    assert len(html) > 1_000_000 and "<script src" not in html
    assert np.abs(ns["snap_tip"] - ns["hand"].snap).max() < 1e-9 * np.abs(ns["snap_tip"]).max()
    # the hand-built crank: J x = nu with the crank spinning at 2 rad/s about its pivot
    x = np.zeros((1, 1, 6))
    x[0, 0, 3:] = [0.0, 0.0, 2.0]        # omega_local [rad/s]
    x[0, 0, :3] = np.cross([0.0, 0.0, 2.0], ns["qm"][:3])  # r_dot of the crank's centre [m/s]
    assert np.abs(ns["J"] @ x[:, 0].ravel() - ns["nu"]).max() < 1e-12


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
