"""Close a kinematic loop on a robot loaded from URDF with a joint of mbkin's library.

Pinocchio models trees (and MJCF point/frame anchors), not revolute loop closures;
mbkin's mechanisms take any joint of the library. Here the UR5's tool flange is held
by a hinge fixed in the world (like a crank handle): 6 joints - 5 hinge equations
leave one degree of freedom, which a driver on the shoulder-pan joint takes. The
closed chain is then analysed to snap.

Run:  python examples/close_loop_on_urdf.py
"""

import numpy as np

import mbkin

robot = mbkin.load_robot("ur5")                  # a URDF robot (example-robot-data)
model = robot.model
m = robot.mechanism()                            # a body per joint, 6 revolute joints
print(m)

# a reference configuration of the arm (Pinocchio's q) and the bodies' absolute poses there
q_ref = np.array([0.0, -1.2, 1.6, -1.9, -1.57, 0.0])        # [rad]
q_abs, _ = robot.motion(q_ref, np.zeros(model.nv)).cartesian()

# the tool flange: a point and an axis fixed in the last body (its joint frame)
frame = model.frames[model.getFrameId("tool0")]
wrist = robot.bodies[frame.parentJoint - 1]
s_local = frame.placement.translation                        # [m], wrist body frame
# the flange's y axis (its z axis is wrist_3's own axis: a hinge about it would leave the
# wrist spin free and the system singular)
y_local = frame.placement.rotation[:, 1]

# where they are in the world at q_ref: the hinge is fixed there
b = m.body_index(wrist)
A = mbkin.ep_to_rotation(q_abs[7 * b + 3: 7 * b + 7])
point_world = q_abs[7 * b: 7 * b + 3] + A @ s_local
axis_world = A @ y_local

# the loop closure: any joint of the library between a robot body and the ground
m.add_revolute(wrist, s_local, y_local, "ground", point_world, axis_world, name="handle")

# robot joints keep their Pinocchio angle as the driver's angle (zero at neutral)
# (the hinge lets the pan turn only about 0.12 rad from q_ref before the arm reaches its limit)
amp, w = 0.08, np.pi                                       # [rad], [rad/s]


def pan(t, k):
    """k-th time derivative of theta(t) = q_ref0 + amp sin(w t) [rad/s^k]."""
    return (q_ref[0] if k == 0 else 0.0) + amp * w**k * np.sin(w * t + k * np.pi / 2)


m.add_driver("shoulder_pan_joint", pan)
J = m.jacobian(q_abs, "pi").toarray()
print(f"{m.n_constraints} equations, {6 * m.n_bodies} coordinates, "
      f"condition number {np.linalg.cond(J):.0f} (square and regular: fully driven)")

times = np.linspace(0.0, 1.0, 21)                          # [s]
sol = mbkin.analyze(m, times, order=4, q0=q_abs)
elbow = sol.point("elbow_joint", [0.0, 0.0, 0.0])          # the elbow joint's origin
print(f"max residual over the run: {sol.residual.max():.2e}")
print("elbow origin at t = 1 s [m]:       ", np.round(elbow.position[-1], 6))
print("elbow origin snap at t = 1 s [m/s^4]:", np.round(elbow.snap[-1], 6))

# the tool point stays on the world hinge throughout
tool = sol.point(wrist, s_local)
print(f"tool point drift from the hinge [m]: {np.abs(tool.position - point_world).max():.2e}")
