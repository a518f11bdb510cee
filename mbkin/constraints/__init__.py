"""Constraint equations in absolute coordinates, and their sparse assembly.

What lives here, in the order the data flows through a joint:

- :mod:`.joints`: the joint library (spherical .. distance, drivers), each joint a list
  of primitive specifications;
- :mod:`.primitives`: the primitives (point, dot-1, dot-2, distance, angle), each
  vectorised over all its instances: residual, Jacobian blocks, right-hand sides;
- :mod:`.assembly`: :class:`~.assembly.Assembly`, which stacks them, evaluates them at
  a configuration and writes the Jacobian into a fixed CSR pattern;
- :mod:`.branches`: the mirror-branch checks of the dot-1 rows.

:class:`mbkin.Mechanism` (the builder and facade) is the only caller. May import:
numpy, :mod:`mbkin.errors`, :mod:`mbkin.rotation`, :mod:`mbkin.kinematics` and the
kernel loader :mod:`mbkin._kernels`; never the mechanism, the analysis, Pinocchio or
numba directly.
"""

from .assembly import Assembly
from .joints import DRIVABLE, JOINT_ROWS
from .primitives import PRIMITIVES, BodyState

__all__ = ["Assembly", "BodyState", "PRIMITIVES", "JOINT_ROWS", "DRIVABLE"]
