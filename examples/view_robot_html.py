"""Panda in meshcat, with the velocity..snap arrows of a point on its hand, as an offline HTML file.

Run:  python examples/view_robot_html.py [OUT.html]     (default panda_view.html)
Open the file in a browser: it needs no server and no network.
"""

import sys

import numpy as np

import mbkin
from mbkin.robot.demo import demo_trajectory
from mbkin.viz import Viewer

out = sys.argv[1] if len(sys.argv) > 1 else "panda_view.html"
robot = mbkin.load_robot("panda")
times = np.linspace(0.0, 2.0, 61)                               # [s]
q, (v, a, jerk, snap) = demo_trajectory(robot.model, times, duration=2.0)  # q (61, 9), each (61, 9)
tcp = robot.motion(q, v, a, jerk, snap).point("panda_hand", [0.0, 0.0, 0.1])  # 0.1 m past the hand [m]

with Viewer(serve=False) as viewer:                            # records the scene; opens no port
    viewer.show_robot(robot, q[0])
    viewer.animate(q, times, points={"tcp": tcp}, scales={"velocity": 0.2})  # 0.2 m per m/s
    size = viewer.save_html(out)
scales = {k: round(s, 4) for k, s in viewer.scales["tcp"].items()}
print(f"wrote {out} ({size / 1e6:.1f} MB); arrow scales [s^k]: {scales}")
