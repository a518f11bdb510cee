"""A Pinocchio robot as a :class:`~mbkin.mechanism.Mechanism` in absolute coordinates.

One body per Pinocchio joint, in ``robot.bodies`` order (``model.names[1:]``),
whose frame is the joint frame (``data.oMi``); initial poses at the robot's
reference pose ``robot.q0`` for an MJCF file (``qpos0``, where MuJoCo closes the
equalities) or a robot with loops, else at ``pinocchio.neutral``. Each Pinocchio
joint becomes its constraint between the parent body (or the ground) and the child
body at the joint placement:

==============================================  ===========================
Pinocchio joint                                 mbkin joint
==============================================  ===========================
RX/RY/RZ, RevoluteUnaligned, RUBX/RUBY/RUBZ,    revolute (5 equations)
RevoluteUnboundedUnaligned (continuous)
PX/PY/PZ, PrismaticUnaligned                    prismatic (5)
Spherical, SphericalZYX                         spherical (3)
Universal (axis1 in the parent joint frame,     universal (4): axis_i = axis1
axis2 in the child; perpendicular)              (parent), axis_j = axis2 (child)
FreeFlyer                                       none
anything else                                   :class:`~mbkin.UnsupportedJointError`
==============================================  ===========================

Every loop of the robot (``robot.loops``: the MJCF ``<connect>`` -> spherical
and ``<weld>`` -> weld equalities, named after their ``name`` attribute,
``"connect<k>"``/``"weld<k>"`` when unnamed, with MuJoCo's meaning of the anchor,
see :mod:`.loops`; then those of ``robot.add_loop``) is a joint too. A joint
named in ``held`` becomes a weld at the initial poses. The mechanism takes any
further joint of the library, so a loop of a URDF robot can be closed by hand (see
``examples/close_loop_on_urdf.py``).
"""

from __future__ import annotations

import numpy as np

from ..errors import UnsupportedJointError
from ..mechanism import Mechanism
from ..rotation import rotation_to_ep_unchecked as _rotation_to_ep
from .joint_types import JOINT_TYPES

__all__ = ["build", "JOINT_MAP"]

# Pinocchio shortname -> Mechanism joint kind (None: no joint, the body floats), from the
# one table of joint types; a type missing here has no Mechanism counterpart
JOINT_MAP = {t: (None if jt.mechanism == "free" else jt.mechanism)
             for t, jt in JOINT_TYPES.items() if jt.mechanism is not None}


def _axis(pin, jm, q):
    # the joint's motion subspace at q: angular part (revolute) or linear part (prismatic)
    jd = jm.createData()
    jm.calc(jd, q)
    return np.array(jd.S).reshape(6)


def initial_configuration(robot):
    """The Pinocchio q of the mechanism's initial poses (see the module docstring)."""
    import pinocchio as pin

    src = (robot.source or "").lower()
    if src.endswith((".xml", ".mjcf")) or robot._loop_list():
        return np.array(robot.q0, dtype=float)
    return pin.neutral(robot.model)


def build(robot, held=()):
    """The robot's joints (and loop closures) as a :class:`Mechanism`.

    Parameters
    ----------
    robot : mbkin.Robot
        Uses ``robot.model`` and its loops (``robot.loops``).
    held : sequence of str
        Joint names welded at the initial poses.

    Returns
    -------
    Mechanism
        Bodies named as ``robot.bodies``; joints named as the Pinocchio joints
        (and the loops). Its q and x are those of ``robot.motion(...).cartesian()``.

    Raises
    ------
    UnsupportedJointError
        For a Pinocchio joint type or an MJCF equality kind without an mbkin counterpart.
    InputError
        A held name that is not a joint.
    """
    import pinocchio as pin

    from . import loops as _loops

    model = robot.model
    held = _held_ids(robot, held)
    _loops.check_equalities(robot.equalities)
    data = model.createData()
    q = initial_configuration(robot)
    pin.forwardKinematics(model, data, q)
    m = Mechanism()
    for i in range(1, model.njoints):
        M = data.oMi[i]
        m.add_body(model.names[i], np.array(M.translation), _rotation_to_ep(np.array(M.rotation)))
    for i in range(1, model.njoints):
        jm = model.joints[i]
        kind = jm.shortname()
        name = model.names[i]
        if kind not in JOINT_MAP:
            raise UnsupportedJointError(
                f"joint {name!r}: Pinocchio joint type {kind} has no mbkin counterpart "
                f"(supported: revolute, continuous, prismatic, spherical, universal, "
                f"free-flyer)",
                joint=name, joint_type=kind)
        mk = JOINT_MAP[kind]
        parent = int(model.parents[i])
        body_i = "ground" if parent == 0 else parent - 1
        P = model.jointPlacements[i]
        si, Ri = np.array(P.translation), np.array(P.rotation)   # joint frame in the parent frame
        zero = np.zeros(3)
        if i in held:
            m.add_weld(body_i, data.oMi[parent].actInv(data.oMi[i].translation), i - 1, zero,
                       name=name)
            continue
        if mk is None:
            continue
        if mk == "spherical":
            m.add_spherical(body_i, si, i - 1, zero, name=name)
            continue
        if mk == "universal":
            _add_universal(m, jm, name, body_i, si, Ri, i - 1)
            continue
        S = _axis(pin, jm, q)
        a = S[3:] if mk == "revolute" else S[:3]                  # child (joint) frame
        getattr(m, f"add_{mk}")(body_i, si, Ri @ a, i - 1, zero, a, name=name)
    for lp in robot._loop_list():
        _loops.add_to_mechanism(m, lp)
    return m


def _held_ids(robot, held):
    from ..errors import InputError

    if isinstance(held, str):
        held = (held,)
    names = list(robot.model.names)
    out = set()
    for h in held:
        if not isinstance(h, str) or h not in names[1:]:
            raise InputError(f"held: unknown joint {h!r}; joints: {', '.join(names[1:])}")
        out.add(names.index(h))
    return out


def _add_universal(m, jm, name, body_i, si, Ri, body_j):
    # Pinocchio: the child frame turns by R(axis1, q0) R(axis2, q1) in the joint placement
    # frame, so axis1 stays fixed in the parent (Ri axis1 in its frame), axis2 in the child,
    # and axis1 . (R axis2) = axis1 . axis2 for every q: with perpendicular axes, exactly
    # the universal joint's dot-1 condition (and the spherical one at the joint origin)
    u = jm.extract()
    a1, a2 = np.array(u.axis1, dtype=float), np.array(u.axis2, dtype=float)
    n1, n2 = np.linalg.norm(a1), np.linalg.norm(a2)
    if not (n1 > 0 and n2 > 0) or abs(float(a1 @ a2)) > 1e-6 * n1 * n2:
        raise UnsupportedJointError(
            f"joint {name!r}: JointModelUniversal with axes {a1.tolist()} and {a2.tolist()}, "
            "not perpendicular: mbkin's universal joint needs perpendicular axes",
            joint=name, joint_type="JointModelUniversal")
    m.add_universal(body_i, si, Ri @ (a1 / n1), body_j, np.zeros(3), a2 / n2, name=name)
