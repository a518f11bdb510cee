"""``mbkin check MODEL_OR_ROBOT [--time T]``: the mobility report of a mechanism at its initial pose.

MODEL_OR_ROBOT is a model file (a ``.toml`` path, or the name of a shipped model such
as ``fourbar``) or a robot (an example-robot-data name, a ``.urdf`` or an MJCF ``.xml``
path: its ``robot.mechanism()``, with the loop closures of an MJCF and no drivers).
Prints :func:`mbkin.mobility`'s report: Grübler–Kutzbach count, degrees of freedom,
undriven ones, redundant rows by name, the free motions body by body, singularity.

Exit status: 0 when the mechanism is fully driven and not singular at its initial
pose, 1 otherwise, 2 for a usage mistake (unknown model, unreadable file).
"""

from __future__ import annotations

import argparse
import math
import os
from typing import Any

HELP = "mobility report of a model or robot: dof, redundant rows, free motions; exit 0 iff fully driven"

_MODEL_SUFFIXES = (".toml",)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("target", metavar="MODEL_OR_ROBOT",
                        help="a .toml model (or a shipped model's name, e.g. fourbar), or a robot "
                             "(example-robot-data name, .urdf / .xml path)")
    parser.add_argument("--time", type=float, default=0.0, metavar="T",
                        help="time of the drivers [s] (default 0)")


def _mechanism(target: str) -> tuple[Any, str]:
    from ..errors import InputError
    from ..models import available_models, load_mechanism

    stem = target[:-5] if target.lower().endswith(".toml") else target
    if target.lower().endswith(_MODEL_SUFFIXES) or (os.sep not in target
                                                    and stem in available_models()):
        return load_mechanism(target), f"model {target!r}"
    if os.sep in target or target.lower().endswith((".urdf", ".xml")):
        if not os.path.exists(target):
            raise InputError(f"MODEL_OR_ROBOT: file {target!r} does not exist")
    from ..robot import load_robot

    return load_robot(target).mechanism(), f"robot {target!r}"


def run(args: argparse.Namespace) -> int:
    from .._mobility import mobility
    from ..errors import InputError

    if not math.isfinite(args.time):
        raise InputError(f"--time: expected a finite time [s], got {args.time}")
    m, what = _mechanism(args.target)
    rep = mobility(m, None, args.time)
    rep.title = f"{what}: {rep.title}"
    print(rep)
    return 0 if rep.fully_driven else 1
