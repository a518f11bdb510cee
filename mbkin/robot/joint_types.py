"""The one table of Pinocchio joint types mbkin knows (private).

:data:`JOINT_TYPES` maps a Pinocchio joint model's ``shortname()`` to how each
part of mbkin handles it: the tree recursion (:mod:`.tree`), the robot ->
Mechanism conversion (:mod:`.mechanism`) and the Pinocchio reference
(:mod:`.reference`). A type missing from the table is unsupported everywhere.
"""

from __future__ import annotations

from typing import NamedTuple

__all__ = ["JointType", "JOINT_TYPES", "TREE_KINDS"]

# how the tree recursion compiles a joint (see mbkin.robot.tree.compile_model)
SCREW, FREE, SPHERICAL, TRANSLATION, PLANAR = "screw", "free", "spherical", "translation", "planar"
UNIVERSAL, SPHERICAL_ZYX, COMPOSITE = "universal", "spherical_zyx", "composite"
TREE_KINDS = (SCREW, FREE, SPHERICAL, TRANSLATION, PLANAR, UNIVERSAL, SPHERICAL_ZYX, COMPOSITE)


class JointType(NamedTuple):
    """How mbkin handles one Pinocchio joint type."""

    tree: str
    """Tree step kind: one of :data:`TREE_KINDS` (universal, spherical ZYX and composite
    joints are chains of elementary steps)."""
    mechanism: str | None
    """Mechanism joint made by :func:`mbkin.robot.mechanism.build`: ``"revolute"``,
    ``"prismatic"``, ``"spherical"``, ``"universal"``, ``"free"`` (no joint: the body
    floats), or None when the type has no Mechanism counterpart."""
    varying_subspace: bool = False
    """The motion subspace depends on q: Pinocchio 4.1's kinematic derivatives then
    disagree with a finite difference of its own acceleration, so the reference uses
    finite differences for jerk and snap (:func:`mbkin.robot.reference.needs_fd_jerk`)."""


def _axes(prefix, tree, mechanism, unaligned):
    return {f"JointModel{prefix}{a}": JointType(tree, mechanism) for a in "XYZ"} | {
        f"JointModel{unaligned}": JointType(tree, mechanism)}


JOINT_TYPES = {
    **_axes("R", SCREW, "revolute", "RevoluteUnaligned"),
    **_axes("RUB", SCREW, "revolute", "RevoluteUnboundedUnaligned"),
    **_axes("P", SCREW, "prismatic", "PrismaticUnaligned"),
    **_axes("H", SCREW, None, "HelicalUnaligned"),
    "JointModelFreeFlyer": JointType(FREE, "free"),
    "JointModelSpherical": JointType(SPHERICAL, "spherical"),
    "JointModelTranslation": JointType(TRANSLATION, None),
    "JointModelPlanar": JointType(PLANAR, None),
    "JointModelUniversal": JointType(UNIVERSAL, "universal", True),
    "JointModelSphericalZYX": JointType(SPHERICAL_ZYX, "spherical", True),
    "JointModelComposite": JointType(COMPOSITE, None, True),
}
