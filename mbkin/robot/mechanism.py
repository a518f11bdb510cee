"""A Pinocchio robot as a :class:`~mbkin.mechanism.Mechanism` in absolute coordinates.

One body per Pinocchio joint, in ``robot.bodies`` order (``model.names[1:]``),
whose frame is the joint frame (``data.oMi``); initial poses at
``pinocchio.neutral``. Each Pinocchio joint becomes its constraint between the
parent body (or the ground) and the child body at the joint placement:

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

An MJCF ``<connect>`` becomes a spherical joint and a ``<weld>`` a weld joint,
named after the equality's ``name`` attribute (``"connect<k>"``/``"weld<k>"``
when unnamed). The mechanism takes any further joint of the library, so a loop
of a URDF robot can be closed by hand (see ``examples/close_loop_on_urdf.py``).
"""

from __future__ import annotations

import numpy as np

from ..errors import MbkinError, UnsupportedJointError
from ..mechanism import Mechanism
from ..rotation import ep_to_rotation_unchecked as _ep_to_rotation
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


def build(robot):
    """The robot's joints (and MJCF loop closures) as a :class:`Mechanism`.

    Parameters
    ----------
    robot : mbkin.Robot
        Uses ``robot.model`` and, for MJCF files, ``robot.equalities``.

    Returns
    -------
    Mechanism
        Bodies named as ``robot.bodies``; joints named as the Pinocchio joints
        (and the MJCF equalities). Its q and x are those of
        ``robot.motion(...).cartesian()``.

    Raises
    ------
    UnsupportedJointError
        For a Pinocchio joint type or an MJCF equality kind without an mbkin counterpart.
    """
    import pinocchio as pin

    model = robot.model
    data = model.createData()
    q = pin.neutral(model)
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
        if mk is None:
            continue
        parent = int(model.parents[i])
        body_i = "ground" if parent == 0 else parent - 1
        P = model.jointPlacements[i]
        si, Ri = np.array(P.translation), np.array(P.rotation)   # joint frame in the parent frame
        zero = np.zeros(3)
        if mk == "spherical":
            m.add_spherical(body_i, si, i - 1, zero, name=name)
            continue
        if mk == "universal":
            _add_universal(m, jm, name, body_i, si, Ri, i - 1)
            continue
        S = _axis(pin, jm, q)
        a = S[3:] if mk == "revolute" else S[:3]                  # child (joint) frame
        getattr(m, f"add_{mk}")(body_i, si, Ri @ a, i - 1, zero, a, name=name)
    _add_equalities(pin, robot, model, data, m)
    return m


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


def _joint_of_body(pin, model, body, eq_name):
    # MJCF body name -> (mbkin body or "ground", placement of the body frame in the joint frame)
    fid = model.getFrameId(body, pin.FrameType.BODY) if body else model.nframes
    if fid >= model.nframes or model.frames[fid].type != pin.FrameType.BODY:
        names = [f.name for f in model.frames if f.type == pin.FrameType.BODY]
        raise MbkinError(f"equality {eq_name!r}: body {body!r} is not a body of the model; "
                         f"known bodies: {', '.join(names)}")
    f = model.frames[fid]
    j = int(f.parentJoint)
    return ("ground" if j == 0 else j - 1), j, f.placement


def _add_equalities(pin, robot, model, data, m):
    counts = {}
    for eq in getattr(robot, "equalities", ()) or ():
        kind = eq.get("kind")
        k = counts.get(kind, 0)
        counts[kind] = k + 1
        name = eq.get("name") or f"{kind}{k}"
        if kind not in ("connect", "weld"):
            raise UnsupportedJointError(
                f"equality {name!r}: MJCF <{kind}> has no mbkin counterpart (supported: "
                "connect -> spherical, weld -> weld)", joint=name, joint_type=kind)
        b1, j1, F1 = _joint_of_body(pin, model, eq.get("body1"), name)
        # body2 absent: the world
        b2, j2, F2 = (_joint_of_body(pin, model, eq["body2"], name) if eq.get("body2")
                      else ("ground", 0, pin.SE3.Identity()))
        M1, M2 = data.oMi[j1], data.oMi[j2]
        anchor = np.array(eq.get("anchor") or [0.0, 0.0, 0.0], dtype=float)
        if kind == "connect":
            # anchor in body1's frame; on body2 where it lies at the reference pose
            s1 = F1.act(anchor)
            s2 = M2.actInv(M1.act(s1))
            m.add_spherical(b1, s1, b2, s2, name=name)
            continue
        rel = eq.get("relpose")
        if rel is None or not np.any(np.asarray(rel[3:7], dtype=float)):
            # anchor in body2's frame; relative pose of the reference configuration
            s2 = F2.act(anchor)
            s1 = M1.actInv(M2.act(s2))
            m.add_weld(b1, s1, b2, s2, name=name)
        else:
            # relpose: body2's pose in body1's frame, [x y z qw qx qy qz]
            ep = np.asarray(rel[3:7], dtype=float)
            R_rel = _ep_to_rotation(ep / np.linalg.norm(ep))
            s1 = F1.act(np.asarray(rel[:3], dtype=float) + R_rel @ anchor)
            s2 = F2.act(anchor)
            m.add_weld(b1, s1, b2, s2, name=name, frame_i=np.array(F1.rotation) @ R_rel,
                       frame_j=np.array(F2.rotation))
