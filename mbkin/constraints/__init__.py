"""Constraint primitives (point, dot-1, dot-2, distance, angle) and the joint library built of them.

The :class:`mbkin.Mechanism` assembles them; see :mod:`.primitives` for the
equations, Jacobian blocks and right-hand sides, :mod:`.joints` for the joints.
"""

from .joints import DRIVABLE, JOINT_ROWS
from .primitives import PRIMITIVES, BodyState

__all__ = ["BodyState", "PRIMITIVES", "JOINT_ROWS", "DRIVABLE"]
