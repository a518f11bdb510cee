"""URDF and MJCF robots through Pinocchio (the Pinocchio bridge of mbkin).

Lives here: loading and :class:`Robot` / :class:`RobotMotion` (:mod:`.model`),
the batched tree recursion to snap (:mod:`.tree`, numpy reference; its compiled
twin is :mod:`mbkin._kernels.tree`), robot -> :class:`mbkin.Mechanism`
(:mod:`.mechanism`), closed chains in joint coordinates (:mod:`.loops`: loop-closing
joints; :mod:`.closure`: ``robot.closure(actuated)``), the MJCF reading corrected to
MuJoCo's (:mod:`.mjcf`), the partial derivatives of the motion for optimisation
(:mod:`.sensitivity`, ``Robot.motion_derivatives``; compiled twin
:mod:`mbkin._kernels.sensitivity`) and the one Pinocchio reference that ``mbkin verify``,
``mbkin point``, the bench and the tests use (:mod:`.reference`).
May import: the core, :mod:`mbkin._kernels`, Pinocchio and example-robot-data.
"""

from __future__ import annotations

from .model import Robot, RobotMotion, load_robot, robot_names
from .sensitivity import BodySensitivity, MotionDerivatives, PointSensitivity

__all__ = ["load_robot", "Robot", "RobotMotion", "robot_names", "MotionDerivatives",
           "PointSensitivity", "BodySensitivity"]
