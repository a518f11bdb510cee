"""Velocity .. snap of a point on the Panda's hand along a sampled trajectory, in one call.

Run: python examples/robot_point_snap.py
"""

import numpy as np
import pinocchio as pin

import mbkin

robot = mbkin.load_robot("panda")  # example-robot-data name (or a .urdf / MJCF .xml path)
model = robot.model

# a smooth joint trajectory q(t) = q0 + c sin(w t), and its exact time derivatives
T = 200
t = np.linspace(0.0, 2.0, T)[:, None]  # [s]
rng = np.random.default_rng(0)
c, w = 0.3 * rng.normal(size=model.nv), 2.0  # [rad], [rad/s]
q = robot.q0 + c * np.sin(w * t)                 # (T, nq), all joints revolute/prismatic
v = c * w * np.cos(w * t)                        # (T, nv) [rad/s]
a = -c * w**2 * np.sin(w * t)                    # [rad/s^2]
jerk = -c * w**3 * np.cos(w * t)                 # [rad/s^3]
snap = c * w**4 * np.sin(w * t)                  # [rad/s^4]

mo = robot.motion(q, v, a, jerk, snap)           # all T samples, every body, to snap
tcp = mo.point("panda_hand", [0.0, 0.0, 0.1])    # 10 cm along the hand's z axis

k = T // 2
print(f"point 0.1 m ahead of panda_hand at t = {t[k, 0]:.3f} s (world frame)")
for name, unit, x in zip(["position", "velocity", "acceleration", "jerk", "snap"],
                         ["m", "m/s", "m/s^2", "m/s^3", "m/s^4"],
                         [tcp.position[k], tcp.velocity[k], tcp.acceleration[k], tcp.jerk[k],
                          tcp.snap[k]]):
    print(f"  {name:<13} {np.array2string(x, precision=5, suppress_small=True):<40} [{unit}]")

# Pinocchio agrees on the velocity (it stops at acceleration; `mbkin verify` checks all orders)
data = model.createData()
fid = model.getFrameId("panda_hand")
pin.forwardKinematics(model, data, q[k], v[k])
pin.updateFramePlacements(model, data)
off = pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.1]))
fr = model.frames[fid]
ref = pin.Frame("tcp", fr.parentJoint, fr.placement * off, pin.FrameType.OP_FRAME)
m2 = model.copy()
f2 = m2.addFrame(ref)
d2 = m2.createData()
pin.forwardKinematics(m2, d2, q[k], v[k])
v_ref = pin.getFrameVelocity(m2, d2, f2, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED).linear
print(f"  |velocity - Pinocchio| = {np.abs(tcp.velocity[k] - v_ref).max():.1e} m/s")
