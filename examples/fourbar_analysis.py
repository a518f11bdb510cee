"""Kinematic analysis of the crank-rocker four-bar (models/fourbar.toml), to snap.

Built by hand with the Mechanism API (four revolutes, as users model planar linkages: 3
of the 20 joint equations are redundant, mbkin says which and analyses it anyway), then
the same model from the library file.

Run:  python examples/fourbar_analysis.py
"""

import warnings

import numpy as np

import mbkin
from mbkin.analysis import RedundantConstraintWarning

# ground pivots at x = 0 and x = 0.30 m; crank 0.10, coupler 0.35, rocker 0.25 [m]
m = mbkin.Mechanism()
m.add_body("crank", position=(0, 0, 0), ep=(np.cos(0.25), 0, 0, np.sin(0.25)))   # at 0.5 rad
m.add_body("coupler", position=(0.0878, 0.0479, 0))        # rough poses: assemble() closes them
m.add_body("rocker", position=(0.30, 0, 0), ep=(np.cos(0.6), 0, 0, np.sin(0.6)))
z = (0, 0, 1)
m.add_revolute("ground", (0, 0, 0), z, "crank", (0, 0, 0), z, name="A")
m.add_revolute("crank", (0.10, 0, 0), z, "coupler", (0, 0, 0), z, name="B")
m.add_revolute("coupler", (0.35, 0, 0), z, "rocker", (0.25, 0, 0), z, name="C")
m.add_revolute("ground", (0.30, 0, 0), z, "rocker", (0, 0, 0), z, name="D")
m.add_driver("A", [0.0, 2 * np.pi])                         # crank angle 0.5 rad + 2 pi t [rad]

with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    sol = mbkin.analyze(m, np.linspace(0.0, 1.0, 101))      # one crank turn, 10 ms steps
print("note:", caught[0].message if caught else "no redundant rows")
print(sol, "max |Phi| =", f"{sol.residual.max():.1e}")

tip = sol.point("coupler", [0.175, 0.10, 0.0])              # a coupler point [m]
for name, unit, v in (("velocity", "m/s", tip.velocity), ("acceleration", "m/s^2", tip.acceleration),
                      ("jerk", "m/s^3", tip.jerk), ("snap", "m/s^4", tip.snap)):
    print(f"coupler point max |{name}| = {np.linalg.norm(v, axis=1).max():10.4f} [{unit}]")
rocker = sol.body("rocker")                                 # BodyMotion over time, world frame
print("rocker swing:", f"{np.ptp(np.arctan2(rocker.rotation[:, 1, 0], rocker.rotation[:, 0, 0])):.4f} rad")

# the library's version of it, with its named points
with warnings.catch_warnings():
    warnings.simplefilter("ignore", RedundantConstraintWarning)
    lib = mbkin.analyze(mbkin.load_mechanism("fourbar"), np.linspace(0.0, 1.0, 101))
print("library model, coupler_point snap at t = 0:", lib.point("coupler_point").snap[0], "[m/s^4]")
