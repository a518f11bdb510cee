"""``mbkin bench [ROBOT] [--quick] [--samples T] [--sizes N ...]``: measured speed and memory.

Prints the machine and library versions, then one table per section: trajectory
kinematics (mbkin against Pinocchio, ns per body-sample, for panda, talos and
ROBOT), constraint assembly (µs per joint, with Exudyn when installed), memory
(talos at order 4 over 10^6 samples, in a child process), mbkin side by side with
C++ Pinocchio (built when a C++ compiler is present), latency, threads and the four-bar
against Exudyn, and the sensitivities (every partial of one point against the forward
pass). See :mod:`mbkin.bench`.
"""

from __future__ import annotations

import argparse
import sys

from . import bounded_int

HELP = "measure mbkin's speed and memory against Pinocchio and Exudyn, print the tables"

_SECTIONS = ("trajectory", "assembly", "memory", "compare", "sensitivity", "mobility",
             "closure")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("robot", nargs="?", default=None,
                        help="a robot to add to panda and talos (example-robot-data name or "
                             ".urdf / .xml path)")
    parser.add_argument("--quick", action="store_true",
                        help="tiny sizes (T=50, chains of 10 and 100, 2000 memory samples): seconds")
    parser.add_argument("--samples", type=bounded_int(10 ** 7), metavar="T",
                        help="trajectory samples (default 4000; --quick: 50)")
    parser.add_argument("--sizes", type=bounded_int(10 ** 6), nargs="+", metavar="N",
                        help="bodies per chain / tree (default 10 100 1000 10000)")
    parser.add_argument("--repeat", type=bounded_int(1000), metavar="R", help="best of R (default 3)")
    parser.add_argument("--memory-samples", type=bounded_int(10 ** 8), metavar="S",
                        help="samples of the memory section (default 1000000)")
    parser.add_argument("--chunk", type=bounded_int(10 ** 7), metavar="C",
                        help="samples per robot.motion call in the memory section (default 50000)")
    parser.add_argument("--pin-samples", type=bounded_int(10 ** 7), metavar="P",
                        help="time the per-sample Pinocchio routes on the first P samples only "
                             "(default: 1000; --quick: all T)")
    parser.add_argument("--only", choices=_SECTIONS, nargs="+", metavar="SECTION",
                        help=f"run only these sections ({', '.join(_SECTIONS)})")
    parser.add_argument("--no-exudyn", action="store_true", help="skip the Exudyn columns")
    parser.add_argument("--verbose", action="store_true", help="print progress to stderr")


def run(args: argparse.Namespace) -> int:
    from .. import bench

    robots = list(bench.ROBOTS)
    if args.robot and args.robot not in robots:
        from ..robot import load_robot

        extra = load_robot(args.robot)   # an unknown name fails here, before anything is measured
        if extra.bodies:
            robots.append(args.robot)
        else:   # ns per body-sample has no meaning without a moving body
            print(f"mbkin bench: note: {args.robot!r} has no moving body (fixed joints only, "
                  "0 dof): left out of the trajectory table", file=sys.stderr)

    def progress(msg):
        print(f"[bench] {msg}", file=sys.stderr, flush=True)

    results = bench.run(robots=robots, quick=args.quick, samples=args.samples,
              sizes=tuple(args.sizes) if args.sizes else None, repeat=args.repeat,
              exudyn=not args.no_exudyn, sections=tuple(args.only or _SECTIONS),
              memory_samples=args.memory_samples, chunk=args.chunk,
              pin_samples=args.pin_samples, progress=progress if args.verbose else None)
    return 1 if results["failed"] else 0
