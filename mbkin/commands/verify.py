"""``mbkin verify [ROBOT] [--samples N] [--seed S] [--mimic]``: mbkin against Pinocchio, every body, to snap.

Random states (q on the configuration manifold, v, a, jerk, snap standard
normal); for every body (Pinocchio joint frame) the position and rotation, and
the linear and angular velocity .. snap (world) are compared with Pinocchio:
``getFrameVelocity``, ``getFrameClassicalAcceleration`` (LOCAL_WORLD_ALIGNED),
the analytic kinematic derivatives for the jerk, and a Richardson central
difference of that jerk along the manifold path for the snap. The "sens" rows
check ``robot.motion_derivatives`` at a random point (Pinocchio's Jacobian, J_dot
and velocity/acceleration derivatives; central differences for the jerk and snap
partials). Exit 0 when all orders are within tolerance, 1 otherwise, 2 for a usage error.

``--mimic`` loads the robot with ``mimic=True`` (the URDF's mimic joints imposed); the
reference is then Pinocchio's mimic model, with the finite-difference jerk and snap (its
kinematic derivatives refuse mimic joints). The check covers the open kinematic tree: the loop closures of an MJCF file
(``<equality>``, ``robot.equalities``) are not imposed on the random states, and
a note line says so.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

from . import bounded_int, seed_int

MAX_SAMPLES = 10_000   # --samples: the panda takes a few minutes at this bound

if TYPE_CHECKING:
    from ..robot import Robot

HELP = "check mbkin's kinematics of every body, position to snap, against Pinocchio"
EPILOG = ("exit status: 0 when every order is within its tolerance, 1 when some order "
          "exceeds it, 2 for a usage error (unknown robot, bad option)")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.epilog = EPILOG
    parser.add_argument("robot", nargs="?", default="panda",
                        help="example-robot-data name or .urdf / .xml path (default: panda)")
    parser.add_argument("--samples", type=bounded_int(MAX_SAMPLES), default=20, metavar="N",
                        help=f"number of random states, 1 .. {MAX_SAMPLES} (default: 20)")
    parser.add_argument("--seed", type=seed_int, default=0, metavar="S", help="random seed (default: 0)")
    parser.add_argument("--mimic", action="store_true",
                        help="impose the URDF's <mimic> joints (load_robot(..., mimic=True)); "
                             "default: independent, as Pinocchio's default")


def format_table(robot: Robot, rows: Sequence[tuple[str, float, float, float, bool]],
                 samples: int, seed: int, fd_joints: Sequence[str] = (),
                 equalities: Sequence[dict[str, Any]] = ()) -> tuple[list[str], bool]:
    """The verify report as text lines (one header, notes, one row per order, a verdict).

    `equalities`: the robot's loop closures (``robot.equalities``), named in a note
    line as not checked.
    """
    lines = [f"# mbkin verify {robot.name}: {len(robot.bodies)} bodies, nq={robot.nq}, "
             f"nv={robot.nv}, {samples} samples, seed {seed}"]
    imposed = getattr(robot, "mimic_map", None) is not None
    for mj in getattr(robot, "mimic", ()):
        o = mj["offset"]
        rule = (f"{mj['joint']} = {mj['multiplier']:g} {mj['mimicked']} {'-' if o < 0 else '+'} "
                f"{abs(o):g}")
        if imposed:
            lines.append(f"# note: mimic joint {mj['joint']!r} is imposed ({rule}): Pinocchio's "
                         "JointModelMimic, no coordinate of its own; the reference is Pinocchio's "
                         "mimic model")
        else:
            lines.append(f"# note: mimic joint {mj['joint']!r} is kept independent (Pinocchio's "
                         f"default): the file says {rule}; the random states do not impose it "
                         "(--mimic imposes it)")
    if robot.nv == 0:
        lines.append("# note: no moving body (fixed joints only, 0 dof): the fixed frames' "
                     "placements are checked; every derivative is zero")
    if equalities:
        names = ", ".join(str(e.get("name") or e.get("kind")) for e in equalities)
        lines.append(f"# note: only the open kinematic tree is checked: the random states do not "
                     f"satisfy the file's loop closures ({len(equalities)}: {names})")
    if fd_joints:
        lines.append("# jerk/snap reference: finite differences of Pinocchio's acceleration "
                     f"(its kinematic derivatives do not cover joints {', '.join(fd_joints)})")
    lines.append(f"{'order':<13} {'worst_abs':>10} {'worst_rel':>10} {'tolerance':>10}  result")
    for lvl, ab, rel, tol, ok in rows:
        lines.append(f"{lvl:<13} {ab:10.2e} {rel:10.2e} {tol:10.0e}  {'pass' if ok else 'FAIL'}")
    ok = all(r[4] for r in rows)
    lines.append("all orders within tolerance" if ok else "FAILED: some orders exceed their tolerance")
    return lines, ok


def run(args: argparse.Namespace) -> int:
    from ..errors import InputError
    from ..robot import load_robot, reference

    if args.samples < 1:
        raise InputError(f"--samples: expected a positive integer, got {args.samples}")
    robot = load_robot(args.robot, mimic=bool(getattr(args, "mimic", False)))
    rows = reference.compare(robot, samples=args.samples, seed=args.seed)
    # the sensitivities (robot.motion_derivatives) of one random point: extra "sens ..." rows
    if robot.nv:   # a 0-dof robot has no input to differentiate by
        rows += reference.compare_sensitivities(robot, samples=args.samples, seed=args.seed)
    lines, ok = format_table(robot, rows, args.samples, args.seed,
                             reference.needs_fd_jerk(robot.model),
                             getattr(robot, "equalities", ()))
    print("\n".join(lines))
    return 0 if ok else 1
