r"""Loop-closing joints of a robot: between two Pinocchio frames, in the joints' frames.

A loop is one joint of mbkin's library (spherical, revolute, universal, weld,
distance; :mod:`mbkin.constraints.joints`) between two Pinocchio frames. Its
points and axes are given in each frame's own axes (as ``Mechanism.add_*``
takes them in each body's); they are stored here in the frames of the two
*Pinocchio joints* the frames are fixed on (joint 0: the world), which are the
bodies of :meth:`Robot.mechanism`. The same loop is then a ``Mechanism`` joint
(:func:`add_to_mechanism`) and a set of closure rows (:mod:`.closure`), both
built by :func:`mbkin.constraints.joints.joint_primitives`: one implementation of the
equations.

MJCF ``<connect>`` and ``<weld>`` equalities are loops (:func:`from_equalities`),
with MuJoCo's meaning: the ``connect`` anchor is a point of body1's *body* frame
(Pinocchio 4.1's parser reads it in the joint frame, which differs when the
body's joint has a ``pos`` offset), placed on body2 where it lies at the file's
reference pose ``qpos0`` (joint ``ref`` values included); a ``weld`` without
``relpose`` keeps the relative pose of ``qpos0``.
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass, field

import numpy as np

from .._validate import as_array, as_rotation, scaled_norm
from ..errors import InputError, UnsupportedJointError

__all__ = ["Loop", "KINDS", "make_loop", "from_equalities", "add_to_mechanism", "reference_poses",
           "is_loop", "check_equalities"]

KINDS = ("spherical", "revolute", "universal", "weld", "distance")
_AXES = ("revolute", "universal")


@dataclass(frozen=True)
class Loop:
    """A loop-closing joint of a robot (read-only).

    Attributes
    ----------
    name : str
    kind : str
        One of :data:`KINDS`.
    frame_i, frame_j : str
        The Pinocchio frames given (``"universe"`` for the world).
    joint_i, joint_j : int
        Pinocchio joints the frames are fixed on (0: the world).
    point_i, point_j : ndarray, shape (3,)
        The joint point in joint_i's / joint_j's frame, [m].
    axis_i, axis_j : ndarray, shape (3,) or None
        Unit axes in those joint frames (revolute, universal).
    rot_i, rot_j : ndarray, shape (3, 3) or None
        Weld: frames fixed in joint_i / joint_j that coincide.
    length : float or None
        Distance: the length, [m].
    source : str
        ``"mjcf"`` (an equality of the file) or ``"added"`` (:meth:`Robot.add_loop`).
    """

    name: str
    kind: str
    frame_i: str
    frame_j: str
    joint_i: int
    joint_j: int
    point_i: np.ndarray
    point_j: np.ndarray
    axis_i: np.ndarray | None = None
    axis_j: np.ndarray | None = None
    rot_i: np.ndarray | None = None
    rot_j: np.ndarray | None = None
    length: float | None = None
    source: str = field(default="added")

    @property
    def rows(self):
        """Number of constraint rows."""
        from ..constraints.joints import JOINT_ROWS

        return JOINT_ROWS[self.kind]

    def params(self):
        """The validated inputs of :func:`mbkin.constraints.joints.joint_primitives` (joint frames)."""
        p = {"si": self.point_i, "sj": self.point_j}
        if self.kind in _AXES:
            p["hi"], p["hj"] = self.axis_i, self.axis_j
        if self.kind == "weld":
            p["Ri"], p["Rj"] = self.rot_i, self.rot_j
        if self.kind == "distance":
            p["length"] = self.length
        return p


def reference_poses(robot, q=None):
    """World placements of every Pinocchio joint at q (default ``robot.q0``): [SE3] (njoints)."""
    import pinocchio as pin

    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, robot.q0 if q is None else q)
    return [pin.SE3(M) for M in data.oMi]


def _frame(robot, frame, arg, loop):
    model = robot.model
    if not isinstance(frame, str) or not model.existFrame(frame):
        names = list(dict.fromkeys(f.name for f in model.frames))
        close = difflib.get_close_matches(str(frame), names, n=6, cutoff=0.4)
        hint = f"closest: {', '.join(close)}" if close else f"known: {', '.join(names[:10])}..."
        raise InputError(f"loop {loop!r}: {arg}: unknown frame {frame!r}; {hint}")
    from .model import frame_id

    f = model.frames[frame_id(model, frame)]
    return int(f.parentJoint), f.placement


def _vec(v, name):
    a = as_array(v, name, ())
    if a.shape != (3,):
        raise InputError(f"{name}: expected shape (3,), got {a.shape}")
    return a


def _unit(v, name):
    a = _vec(v, name)
    n = float(scaled_norm(a))   # no overflow of the squares for entries near 1e308
    if not n > 1e-12:
        raise InputError(f"{name}: expected a non-zero axis, got {a.tolist()}")
    big = float(np.max(np.abs(a)))
    return (a / big) / (n / big)


def make_loop(robot, kind, frame_i, point_i, frame_j, point_j, axis_i=None, axis_j=None,
              name=None, length=None, frame_rot_i=None, frame_rot_j=None, taken=(),
              source="added", poses=None):
    """A checked :class:`Loop` (see :meth:`Robot.add_loop` for the parameters)."""
    if name is None:
        k = 0
        while f"{kind}{k}" in taken:
            k += 1
        name = f"{kind}{k}"
    if not isinstance(name, str) or not name:
        raise InputError(f"name: expected a non-empty str for the loop, got {name!r}")
    if name in taken:
        raise InputError(f"name: loop {name!r} already exists")
    if name in list(robot.model.names):
        raise InputError(f"name: {name!r} is a joint of the robot; a loop needs another name "
                         "(robot.mechanism() names its joints after both)")
    if not isinstance(kind, str) or kind not in KINDS:
        raise InputError(f"loop {name!r}: kind: expected one of {', '.join(KINDS)}, got {kind!r}")
    ji, Fi = _frame(robot, frame_i, "frame_i", name)
    jj, Fj = _frame(robot, frame_j, "frame_j", name)
    if ji == jj:
        raise InputError(f"loop {name!r}: frame_j: {frame_j!r} is fixed on the same body "
                         f"(Pinocchio joint {robot.model.names[ji]!r}) as frame_i {frame_i!r}; "
                         "a loop joins two different bodies")
    si = Fi.act(_vec(point_i, f"loop {name!r}: point_i"))
    sj = Fj.act(_vec(point_j, f"loop {name!r}: point_j"))
    Ri, Rj = np.array(Fi.rotation), np.array(Fj.rotation)
    kw = {}
    if poses is None:
        poses = reference_poses(robot)
    Mi, Mj = poses[ji], poses[jj]
    Ai0, Aj0 = np.array(Mi.rotation), np.array(Mj.rotation)
    if kind in _AXES:
        if axis_i is None or axis_j is None:
            miss = "axis_i" if axis_i is None else "axis_j"
            raise InputError(f"loop {name!r}: {miss}: a {kind} loop needs axis_i and axis_j "
                             "(3,), got None")
        hi = Ri @ _unit(axis_i, f"loop {name!r}: axis_i")
        hj = Rj @ _unit(axis_j, f"loop {name!r}: axis_j")
        if kind == "universal":
            cos = float((Ai0 @ hi) @ (Aj0 @ hj))
            if abs(cos) > 1e-6:
                raise InputError(f"loop {name!r}: axis_j: expected perpendicular to axis_i at the "
                                 f"reference pose robot.q0, got cos = {cos:.3g}")
        kw.update(axis_i=hi, axis_j=hj)
    elif axis_i is not None or axis_j is not None:
        raise InputError(f"loop {name!r}: axis_i/axis_j: a {kind} loop has no axes, got "
                         f"axis_i={axis_i!r}, axis_j={axis_j!r}")
    if kind == "weld":
        fi = np.eye(3) if frame_rot_i is None else as_rotation(
            as_array(frame_rot_i, f"loop {name!r}: frame_rot_i", (3, 3)))
        Ri_w = Ri @ fi
        if frame_rot_j is None:
            Rj_w = Aj0.T @ Ai0 @ Ri_w            # the relative orientation of robot.q0
        else:
            Rj_w = Rj @ as_rotation(as_array(frame_rot_j, f"loop {name!r}: frame_rot_j", (3, 3)))
        kw.update(rot_i=Ri_w, rot_j=Rj_w)
    if kind == "distance":
        if length is None:
            d = Mj.act(sj) - Mi.act(si)
            length = float(np.linalg.norm(d))
        ln = float(as_array(length, f"loop {name!r}: length", ()))
        if not ln > 0:
            raise InputError(f"loop {name!r}: length: expected a positive distance [m], got {ln}")
        kw["length"] = ln
    elif length is not None:
        raise InputError(f"loop {name!r}: length: only a distance loop has a length, got {length!r}")
    for a in (si, sj):
        a.flags.writeable = False
    return Loop(name, kind, frame_i, frame_j, ji, jj, si, sj, source=source, **kw)


def is_loop(eq):
    """Whether an MJCF equality (a dict of ``parse_mjcf_equalities``) is a loop: a
    ``connect`` or ``weld`` between bodies (MuJoCo's body semantic)."""
    return eq.get("kind") in ("connect", "weld") and bool(eq.get("body1"))


def check_equalities(equalities):
    """Raise UnsupportedJointError for the first equality that is not a loop (naming it)."""
    counts = {}
    for eq in equalities:
        kind = eq.get("kind")
        k = counts.get(kind, 0)
        counts[kind] = k + 1
        if is_loop(eq):
            continue
        name = eq.get("name") or f"{kind}{k}"
        why = ("between sites (site1/site2): only the body semantic (body1/body2) is read"
               if kind in ("connect", "weld") else "has no mbkin counterpart")
        raise UnsupportedJointError(
            f"equality {name!r}: MJCF <{kind}> {why} (supported: connect -> spherical, weld -> "
            "weld, between bodies)", joint=name, joint_type=kind)


def from_equalities(robot, equalities):
    """The MJCF ``connect``/``weld`` equalities as loops, MuJoCo's meaning, at ``robot.q0``.

    Raises
    ------
    UnsupportedJointError
        An equality kind without a loop counterpart (``joint``, ``tendon``, ...).
    """
    import pinocchio as pin

    model = robot.model
    poses = reference_poses(robot)
    loops, counts, taken = [], {}, set()
    for eq in equalities:
        kind = eq.get("kind")
        k = counts.get(kind, 0)
        counts[kind] = k + 1
        name = eq.get("name") or f"{kind}{k}"
        if kind not in ("connect", "weld"):
            raise UnsupportedJointError(
                f"equality {name!r}: MJCF <{kind}> has no mbkin counterpart (supported: "
                "connect -> spherical, weld -> weld)", joint=name, joint_type=kind)
        b1 = _body_frame(pin, model, eq.get("body1"), name)
        b2 = _body_frame(pin, model, eq.get("body2"), name) if eq.get("body2") else "universe"
        j1, F1 = _frame(robot, b1, "body1", name)
        j2, F2 = _frame(robot, b2, "body2", name)
        M1, M2 = poses[j1], poses[j2]
        anchor = np.array(eq.get("anchor") or [0.0, 0.0, 0.0], dtype=float)
        if kind == "connect":
            # anchor in body1's body frame; on body2 where it lies at qpos0
            s1 = F1.act(anchor)
            s2 = F2.actInv(M2.actInv(M1.act(s1)))
            lp = make_loop(robot, "spherical", b1, anchor, b2, s2, name=name, taken=taken,
                           source="mjcf", poses=poses)
        else:
            rel = eq.get("relpose")
            if rel is None or not np.any(np.asarray(rel[3:7], dtype=float)):
                # anchor in body2's body frame; the relative pose of qpos0
                s2 = F2.act(anchor)
                s1 = F1.actInv(M1.actInv(M2.act(s2)))
                lp = make_loop(robot, "weld", b1, s1, b2, anchor, name=name, taken=taken,
                               source="mjcf", poses=poses)
            else:
                # relpose [x y z qw qx qy qz] (MuJoCo's eq_data): the point x y z of body1's
                # frame holds body2's anchor, and body1's frame turned by the quaternion is
                # body2's (q1 * q_rel = q2)
                from ..rotation import ep_to_rotation_unchecked as _ep_to_rotation

                ep = np.asarray(rel[3:7], dtype=float)
                R_rel = _ep_to_rotation(ep / np.linalg.norm(ep))
                lp = make_loop(robot, "weld", b1, np.asarray(rel[:3], dtype=float),
                               b2, anchor, name=name, taken=taken, source="mjcf",
                               frame_rot_i=R_rel, frame_rot_j=np.eye(3), poses=poses)
        taken.add(lp.name)
        loops.append(lp)
    return loops


def _body_frame(pin, model, body, eq_name):
    fid = model.getFrameId(body, pin.FrameType.BODY) if body else model.nframes
    if fid >= model.nframes or model.frames[fid].type != pin.FrameType.BODY:
        from ..errors import MbkinError

        names = [f.name for f in model.frames if f.type == pin.FrameType.BODY]
        raise MbkinError(f"equality {eq_name!r}: body {body!r} is not a body of the model; "
                         f"known bodies: {', '.join(names)}")
    return body


def add_to_mechanism(m, loop):
    """Add a loop to a Mechanism whose body b is Pinocchio joint b + 1 (``robot.mechanism()``)."""
    bi = "ground" if loop.joint_i == 0 else loop.joint_i - 1
    bj = "ground" if loop.joint_j == 0 else loop.joint_j - 1
    si, sj = np.array(loop.point_i), np.array(loop.point_j)
    if loop.kind == "spherical":
        return m.add_spherical(bi, si, bj, sj, name=loop.name)
    if loop.kind in _AXES:
        return getattr(m, f"add_{loop.kind}")(bi, si, loop.axis_i, bj, sj, loop.axis_j,
                                              name=loop.name)
    if loop.kind == "weld":
        return m.add_weld(bi, si, bj, sj, name=loop.name, frame_i=loop.rot_i, frame_j=loop.rot_j)
    return m.add_distance(bi, si, bj, sj, loop.length, name=loop.name)
