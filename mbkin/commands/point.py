"""``mbkin point ROBOT FRAME [--offset X Y Z] [--seed S]``: a point's motion at a random state.

Prints the position and the velocity, acceleration, jerk and snap (world frame)
of the point fixed at OFFSET [m] in FRAME, at a random state (q on the
configuration manifold, v, a, jerk, snap standard normal).
"""

from __future__ import annotations

import argparse

from . import finite_float, seed_int

HELP = "position, velocity .. snap of a point fixed in a robot frame, at a random state"

_UNITS = ("m", "m/s", "m/s^2", "m/s^3", "m/s^4")
_NAMES = ("position", "velocity", "acceleration", "jerk", "snap")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("robot", help="example-robot-data name or .urdf / .xml path")
    parser.add_argument("frame", help="a Pinocchio frame, body or joint name")
    parser.add_argument("--offset", nargs=3, type=finite_float, default=(0.0, 0.0, 0.0),
                        metavar=("X", "Y", "Z"), help="point in the frame, [m] (default: 0 0 0)")
    parser.add_argument("--seed", type=seed_int, default=0, metavar="S", help="random seed (default: 0)")


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from ..robot import load_robot, reference

    robot = load_robot(args.robot)
    rng = np.random.default_rng(args.seed)
    q, v, a, jerk, snap = reference.random_state(robot.model, rng)
    pm = robot.motion(q, v, a, jerk, snap).point(args.frame, args.offset)
    off = " ".join(f"{x:g}" for x in args.offset)
    print(f"# point [{off}] m in frame {args.frame!r} of {robot.name}, random state (seed {args.seed}), "
          "world frame")
    values = [pm.position] + [pm.derivatives[k] for k in range(4)]
    for name, unit, x in zip(_NAMES, _UNITS, values):
        print(f"{name:<13} {x[0]: .9e} {x[1]: .9e} {x[2]: .9e}  [{unit}]")
    return 0
