"""Pickling a :class:`mbkin.Robot` (private): what crosses to another process, and what not.

A Robot travels as its kinematics: the Pinocchio model (Pinocchio pickles it
through its own serialisation, about 0.1 MB for talos, a millisecond each way),
``name``, ``source``, ``q0`` and ``equalities``. Its visual and collision
models stay behind: they carry the meshes (talos: 0.3 GB pickled, seconds), and
none of mbkin's kinematics reads them; the copy has empty geometry models (load
the robot again with :func:`mbkin.load_robot` to view it). Pinocchio's MJCF
``constraint_models`` cannot be pickled; the copy parses them again from
``source`` when that file exists where it is unpickled, else has none (its
``equalities``, plain dictionaries, always travel, and they are what
:meth:`mbkin.Robot.mechanism` reads).
"""

from __future__ import annotations

import os


def reduce_robot(robot):
    """``Robot.__reduce__``: (rebuild, (state,))."""
    state = {"model": robot.model, "name": robot.name, "source": robot.source,
             "q0": robot.q0, "equalities": robot.equalities,
             "had_constraints": bool(robot.constraint_models)}
    return rebuild_robot, (state,)


def rebuild_robot(state):
    """The Robot of a pickled `state` (see the module docstring for what it holds)."""
    from .model import Robot

    constraints = []
    src = state.get("source")
    if state.get("had_constraints") and src and os.path.isfile(src):
        import pinocchio as pin

        try:
            constraints = list(pin.buildModelAndConstraintsFromMJCF(src)[1])
        except Exception:  # the file changed or cannot be parsed here: kinematics still work
            constraints = []
    return Robot(state["model"], name=state["name"], source=src, q0=state["q0"],
                 constraint_models=constraints, equalities=state["equalities"])
