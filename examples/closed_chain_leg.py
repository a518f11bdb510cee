"""A Cassie-like leg in joint coordinates: its passive joints to snap from a knee-motor trajectory.

The leg (models/cassie_leg.xml) has two loops in the file: the achilles rod (a ball joint
on the thigh, a <connect> at the heel) and a <weld> locking the knee spring. The plantar
rod's pin to the toe is a hinge: a 5-row revolute closure, which neither MJCF nor
Pinocchio's constraint models express; robot.add_loop("revolute", ...) adds it. The knee
motor follows a quintic from -45 deg to -75 deg in 1 s (rest to rest), the hip motors
hold; robot.closure(...).complete gives the tarsus, toe, plantar rod and the achilles
rod's ball joint, with their velocity, acceleration, jerk and snap; the toe motor turns
its crank by 20 deg meanwhile, so that the plantar rod and the toe move too.

Run:  python examples/closed_chain_leg.py [OUT_DIR]
Writes OUT_DIR/closed_chain_leg.png (the passive joints, q .. snap) and
OUT_DIR/closed_chain_leg.html (the leg animated in meshcat, offline); OUT_DIR defaults to
a new temporary folder.
"""

import os
import sys
import tempfile
import warnings

import numpy as np
from matplotlib.figure import Figure

import mbkin
from mbkin.models import MODELS_DIR
from mbkin.robot.closure import FreeMotionWarning
from mbkin.viz import Viewer

out_dir = sys.argv[1] if len(sys.argv) > 1 else tempfile.mkdtemp(prefix="mbkin_leg_")
os.makedirs(out_dir, exist_ok=True)
robot = mbkin.load_robot(str(MODELS_DIR / "cassie_leg.xml"))
robot.add_loop("revolute", "plantar_rod", [0.065, 0.0, -0.285],     # rod end, rod frame [m]
               "toe", [-0.05, 0.0, 0.015],                          # pin on the toe, toe frame [m]
               axis_i=[0.0, 1.0, 0.0], axis_j=[0.0, 1.0, 0.0], name="plantar_pin")
print("loops:", robot.loops)                     # achilles, knee_spring_lock, plantar_pin

motors = ["hip_roll", "hip_pitch", "knee", "toe_motor"]
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    cl = robot.closure(motors)
for w in caught:                                 # the rod's spin, the redundant planar rows
    print(f"note ({w.category.__name__}): {w.message}")

# the knee: a rest-to-rest quintic, -45 deg -> -75 deg in T = 1 s; the toe motor +20 deg
T, n = 1.0, 201
t = np.linspace(0.0, T, n)                                           # [s]
s = t / T
iq = [robot.model.joints[robot.model.getJointId(m)].idx_q for m in motors]
q0_act = robot.q0[iq]                                                # [rad]


def quintic(total):
    """[value change, d/dt, ..., d^4/dt^4] of a rest-to-rest quintic of `total` [rad]."""
    return [total * (10 * s**3 - 15 * s**4 + 6 * s**5),
            total * (30 * s**2 - 60 * s**3 + 30 * s**4) / T,
            total * (60 * s - 180 * s**2 + 120 * s**3) / T**2,
            total * (60 - 360 * s + 360 * s**2) / T**3,
            total * (-360 + 720 * s) / T**4]


levels = [np.tile(q0_act if k == 0 else np.zeros(4), (n, 1)) for k in range(5)]
for col, total in ((2, np.radians(-30.0)), (3, np.radians(20.0))):
    for k, lv in enumerate(quintic(total)):
        levels[k][:, col] += lv

q, v, a, jerk, snap = cl.complete(*levels)       # (n, nq), (n, nv) x 4
print(f"max loop residual over the motion: {np.abs(cl.residual(q)).max():.1e}")

passive = ["tarsus", "toe", "plantar"]
iq_p = [robot.model.joints[robot.model.getJointId(j)].idx_q for j in passive]
iv = [robot.model.joints[robot.model.getJointId(j)].idx_v for j in passive]
for j, kq, kv in zip(passive, iq_p, iv):
    print(f"{j:8s} from {np.degrees(q[0, kq]):7.2f} to {np.degrees(q[-1, kq]):7.2f} deg, "
          f"peak snap {np.abs(snap[:, kv]).max():9.1f} rad/s^4")

# the toe tip: a point of the foot, to snap, through the tree's forward kinematics
tip = robot.motion(q, v, a, jerk, snap).point("toe_tip")
print("toe tip at t = 1 s [m]:", np.round(tip.position[-1], 4))

# the plot: the passive joints' angle, velocity, ..., snap
fig = Figure(figsize=(7, 10))
axes = fig.subplots(5, 1, sharex=True)
labels = ["angle [deg]", "velocity [rad/s]", "acceleration [rad/s²]", "jerk [rad/s³]",
          "snap [rad/s⁴]"]
for ax, lab, k in zip(axes, labels, range(5)):
    for j, i, iqj in zip(passive, iv, iq_p):
        y = np.degrees(q[:, iqj]) if k == 0 else (v, a, jerk, snap)[k - 1][:, i]
        ax.plot(t, y, label=j)
    ax.set_ylabel(lab)
    ax.grid(True, alpha=0.3)
axes[0].legend(loc="best")
axes[-1].set_xlabel("time [s]")
fig.suptitle("Cassie-like leg: passive joints for knee and toe-motor quintics")
fig.tight_layout()
png = os.path.join(out_dir, "closed_chain_leg.png")
tmp = os.path.join(out_dir, ".closed_chain_leg.part.png")
fig.savefig(tmp, dpi=90)                                             # complete, then moved
os.replace(tmp, png)
print("wrote", png)

# the view: an offline meshcat page of the motion, with the toe tip's arrows
html = os.path.join(out_dir, "closed_chain_leg.html")
with Viewer(serve=False) as viewer, warnings.catch_warnings():
    warnings.simplefilter("ignore", FreeMotionWarning)
    viewer.show_robot(robot, q[0])
    viewer.animate(q[::4], t[::4], points={"toe_tip": robot.motion(
        q[::4], v[::4], a[::4], jerk[::4], snap[::4]).point("toe_tip")})
    size = viewer.save_html(html)
print(f"wrote {html} ({size / 1e6:.1f} MB)")
