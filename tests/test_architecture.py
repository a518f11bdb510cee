"""The maths core works without Pinocchio, meshcat, matplotlib and numba (STYLE.md's direction of dependence)."""

import json
import subprocess
import sys

import numpy as np

CODE = r"""
import sys
for name in ("pinocchio", "meshcat", "matplotlib", "numba"):
    sys.modules[name] = None          # importing any of them now raises ImportError
import warnings
import numpy as np
import mbkin
warnings.simplefilter("ignore")       # the four-bar's redundancy note
sol = mbkin.analyze(mbkin.load_mechanism("fourbar"), np.linspace(0.0, 0.5, 6))
body = mbkin.BodyMotion(np.zeros(3), np.eye(3), np.zeros((4, 3)), [[0, 0, 2.0]] + [[0, 0, 0]] * 3)
pm = mbkin.point_motion(body, [1.0, 0.0, 0.0])
import json
print(json.dumps([list(sol.x.shape), float(sol.residual.max()), pm.acceleration.tolist()]))
"""


def test_core_without_edge_packages():
    r = subprocess.run([sys.executable, "-c", CODE], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    shape, residual, acc = json.loads(r.stdout)
    assert shape == [6, 3, 4, 6]
    assert residual <= 1e-11
    # a point 1 m from the axis of a body spinning at 2 rad/s: centripetal acceleration 4 m/s^2
    assert np.abs(np.array(acc) - [-4.0, 0.0, 0.0]).max() < 1e-15
