"""Velocity, acceleration, jerk and snap of a point fixed on a spinning, translating body.

Run:  python examples/point_kinematics.py
"""

import numpy as np

import mbkin

ep = mbkin.ep_normalize([0.9, 0.1, -0.3, 0.2])           # Euler parameters, scalar first
body = mbkin.BodyMotion(
    position=[0.5, 0.0, 1.0],                             # r [m]
    rotation=mbkin.ep_to_rotation(ep),                    # A
    linear=[[0.1, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0]],  # r', r'', r''', r'''' [m/s^k]
    angular=[[0, 0, 2.0], [0, 0.5, 0], [0, 0, 0], [0, 0, 0]],  # w, w', w'', w''' [rad/s^k]
)
pm = mbkin.point_motion(body, s_local=[0.2, 0.0, 0.0])   # point 0.2 m along the body's x axis [m]

for name, unit, value in [("position", "m", pm.position), ("velocity", "m/s", pm.velocity),
                          ("acceleration", "m/s^2", pm.acceleration), ("jerk", "m/s^3", pm.jerk),
                          ("snap", "m/s^4", pm.snap)]:
    print(f"{name:>12} [{unit:>5}]: {np.array2string(value, precision=6, suppress_small=True)}")
