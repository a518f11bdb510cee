r"""Reading an MJCF file through Pinocchio 4.1, with its readings corrected to MuJoCo's.

Pinocchio's MJCF parser builds the kinematic tree, the geometry and the
equality constraints; this module checks and corrects what it reads against
MuJoCo's meaning of the file (tested against ``mujoco``'s ``mj_forward`` at
``qpos0``, ``tests/test_mjcf_parser.py``):

- only the first body under ``<worldbody>`` is read (the others are dropped
  without a word): a file with several top-level bodies is refused
  (:class:`~mbkin.MbkinError` naming them; put them under one root body);
- that first body, when it has no joint, is put at the world origin with its
  ``pos`` and orientation dropped: its placement (``pos`` and ``quat`` /
  ``axisangle`` / ``euler`` / ``xyaxes`` / ``zaxis``, with the ``<compiler>``'s
  ``angle`` and ``eulerseq``) is applied to every joint, frame and geometry
  attached to the world;
- a free joint on a body with both ``pos`` and ``quat`` gets a joint placement
  translated by :math:`p - R p`: a free joint's placement is the identity (MuJoCo:
  the free joint's ``qpos`` is the body's world pose);
- joints left unnamed in the file get generated names (``pelvis_free``,
  ``aJoint_0``): a body's only joint takes the body's name, so that the file's
  body names are the names of :attr:`Robot.bodies`;
- a mesh file that does not exist is a :class:`MissingMeshWarning` naming it
  (the geometry is then left empty, the kinematics are unaffected);
- the constraint models Pinocchio builds (``robot.constraint_models``) are the
  ``<connect>`` equalities only (a ``<weld>`` is left out) and unnamed: they are named
  after their equalities. ``robot.loops`` holds every ``connect`` and ``weld``.

The file's reference pose (``qpos0``, joint ``ref`` values included) and its
``<keyframe>`` keys come from Pinocchio's ``referenceConfigurations``.
"""

from __future__ import annotations

import os
import warnings
import xml.etree.ElementTree as ET

import numpy as np

from ..errors import MbkinError

__all__ = ["MissingMeshWarning", "read", "root_placement"]


class MissingMeshWarning(UserWarning):
    """A mesh file named by a robot file does not exist; the robot loads without geometry."""


def _floats(el, key, n):
    text = el.get(key)
    if text is None:
        return None
    try:
        v = np.array([float(x) for x in text.split()])
    except ValueError:
        raise MbkinError(f"body {el.get('name')!r}: {key}={text!r}: expected {n} numbers") from None
    if v.size != n or not np.all(np.isfinite(v)):
        raise MbkinError(f"body {el.get('name')!r}: {key}={text!r}: expected {n} finite numbers")
    return v


def _axis_rotation(axis, angle):
    n = np.linalg.norm(axis)
    if not n > 0:
        raise MbkinError(f"zero rotation axis {axis.tolist()}")
    u = axis / n
    K = np.array([[0, -u[2], u[1]], [u[2], 0, -u[0]], [-u[1], u[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def _orientation(el, compiler):
    """Rotation (3, 3) of a body element's orientation attributes (MuJoCo's rules)."""
    degree = compiler.get("angle", "degree") == "degree"
    scale = np.pi / 180.0 if degree else 1.0
    q = _floats(el, "quat", 4)
    if q is not None:
        n = np.linalg.norm(q)
        if not n > 0:
            raise MbkinError(f"body {el.get('name')!r}: quat is zero")
        w, x, y, z = q / n
        return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                         [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                         [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
    aa = _floats(el, "axisangle", 4)
    if aa is not None:
        return _axis_rotation(aa[:3], aa[3] * scale)
    eu = _floats(el, "euler", 3)
    if eu is not None:
        seq = compiler.get("eulerseq", "xyz")
        R = np.eye(3)
        for ch, a in zip(seq, eu * scale):
            Ri = _axis_rotation(np.eye(3)["xyz".index(ch.lower())], a)
            # lower case: rotations about the moving axes (post-multiply); upper: fixed axes
            R = R @ Ri if ch.islower() else Ri @ R
        return R
    xy = _floats(el, "xyaxes", 6)
    if xy is not None:
        x = xy[:3] / np.linalg.norm(xy[:3])
        y = xy[3:] - (xy[3:] @ x) * x
        y /= np.linalg.norm(y)
        return np.column_stack([x, y, np.cross(x, y)])
    za = _floats(el, "zaxis", 3)
    if za is not None:
        z = za / np.linalg.norm(za)
        c = float(np.clip(z[2], -1.0, 1.0))
        axis = np.cross([0.0, 0.0, 1.0], z)
        if np.linalg.norm(axis) < 1e-12:
            return np.eye(3) if c > 0 else _axis_rotation(np.array([1.0, 0, 0]), np.pi)
        return _axis_rotation(axis, np.arccos(c))
    return np.eye(3)


def root_placement(body, compiler):
    """(R (3, 3), p (3,)) of a body element relative to its parent, from its attributes."""
    p = _floats(body, "pos", 3)
    return _orientation(body, compiler), (np.zeros(3) if p is None else p)


def _has_joint(body):
    return any(ch.tag in ("joint", "freejoint") for ch in body)


def _structure(path):
    """(root bodies under <worldbody>, <compiler> attributes, parsed tree) of the main file."""
    root = ET.parse(path).getroot()
    compiler = {}
    for c in root.iter("compiler"):
        compiler.update(c.attrib)
    bodies = []
    for wb in root.iter("worldbody"):
        bodies += [b for b in wb if b.tag == "body"]
    return bodies, compiler, root


# the attributes of numbers that place bodies, joints, sites and loops (MuJoCo accepts NaN
# with a warning; Pinocchio reads some, drops others: refused here, whichever it would do)
_NUMERIC = ("pos", "quat", "euler", "axisangle", "xyaxes", "zaxis", "axis", "range", "ref",
            "springref", "anchor", "relpose", "fromto", "size", "mass", "diaginertia")


def _check_file(path, tree):
    """Refuse what Pinocchio would read wrongly or drop: non-finite numbers, a zero
    quaternion, ``<include>`` (not read by Pinocchio 4.1), names given twice."""
    seen: dict[str, set] = {"body": set(), "joint": set()}
    for el in tree.iter():
        what = f"MJCF {path!r}: <{el.tag}" + (f" name={el.get('name')!r}>" if el.get("name") else ">")
        if el.tag == "include":
            raise MbkinError(f"{what}: Pinocchio's MJCF parser does not read included files "
                             f"({el.get('file')!r}); put their content in the main file")
        for key in _NUMERIC:
            text = el.get(key)
            if text is None:
                continue
            try:
                v = [float(x) for x in text.split()]
            except ValueError:
                raise MbkinError(f"{what}: {key}={text!r}: expected numbers") from None
            if not all(np.isfinite(v)):
                raise MbkinError(f"{what}: {key}={text!r}: expected finite numbers")
            if key == "quat" and v and not any(v):
                raise MbkinError(f"{what}: quat={text!r}: a zero quaternion is no rotation")
        if el.tag == "joint" and el.get("type", "hinge") not in ("hinge", "slide", "ball", "free"):
            raise MbkinError(f"{what}: type={el.get('type')!r}: expected hinge, slide, ball or free")
        name = el.get("name")
        if el.tag in seen and name is not None:
            if name in seen[el.tag]:
                raise MbkinError(f"{what}: the name {name!r} is given to two <{el.tag}> elements")
            seen[el.tag].add(name)


def _one_line(exc):
    """Pinocchio's C++ message on one line: the part after its "message:" (its file, function
    and line are of no use to the user), whitespace collapsed."""
    text = str(exc)
    text = text.split("message:", 1)[1] if "message:" in text else text
    return " ".join(text.split())


def _mesh_files(path, root, compiler):
    base = os.path.dirname(os.path.abspath(path))
    meshdir = compiler.get("meshdir", compiler.get("assetdir", ""))
    out = []
    for mesh in root.iter("mesh"):
        f = mesh.get("file")
        if f is None:
            continue
        full = f if os.path.isabs(f) else os.path.join(base, meshdir, f)
        out.append(os.path.normpath(full))
    return out


def read(path):
    """Pinocchio's reading of an MJCF file, corrected to MuJoCo's meaning.

    Parameters
    ----------
    path : str
        An existing MJCF file.

    Returns
    -------
    dict
        ``model``, ``constraint_models``, ``visual``, ``collision`` (Pinocchio objects),
        ``configurations`` (``{name: q}``: ``"qpos0"`` and the keyframes),
        ``fixes`` (list of str: what was corrected).

    Raises
    ------
    MbkinError
        Pinocchio cannot parse the file, or the file has several bodies under
        ``<worldbody>`` (Pinocchio 4.1 would read only the first).
    """
    import pinocchio as pin

    try:
        roots, compiler, tree = _structure(path)
    except ET.ParseError as exc:
        raise MbkinError(f"MJCF {path!r}: not well-formed XML: {exc}") from None
    _check_file(path, tree)
    if len(roots) > 1:
        names = ", ".join(repr(b.get("name")) for b in roots)
        raise MbkinError(f"MJCF {path!r}: {len(roots)} bodies under <worldbody> ({names}); "
                         "Pinocchio's MJCF parser reads only the first and drops the others: "
                         "put them under one root body")
    try:
        model, constraint_models = pin.buildModelAndConstraintsFromMJCF(path)[:2]
    except Exception as exc:
        raise MbkinError(f"Pinocchio cannot parse the MJCF {path!r}: {_one_line(exc)}") from None
    constraint_models = list(constraint_models)
    fixes = []
    M_root = None
    if roots and not _has_joint(roots[0]):
        R, p = root_placement(roots[0], compiler)
        if np.any(p != 0) or np.any(R != np.eye(3)):
            M_root = pin.SE3(R, p)
            fixes.append(f"root body {roots[0].get('name')!r} without a joint: its placement "
                         "applied (Pinocchio puts it at the origin)")
    _fix_free_joints(pin, model, fixes)
    if M_root is not None:
        _apply_root(pin, model, M_root)
        for cm in constraint_models:
            for side in ("joint1", "joint2"):
                if getattr(cm, f"{side}_id") == 0:
                    setattr(cm, f"{side}_placement", M_root * getattr(cm, f"{side}_placement"))
    _name_joints(pin, model, path)
    _name_constraints(pin, model, tree, constraint_models)
    # built on the corrected frames, the geometry carries the root placement already (and the
    # world's own geoms, an MJCF floor, must not take it)
    visual, collision = _geometry(pin, model, path, tree, compiler)
    configurations = {e.key(): np.array(e.data(), dtype=float)
                      for e in model.referenceConfigurations}
    return {"model": model, "constraint_models": constraint_models, "visual": visual,
            "collision": collision, "configurations": configurations, "fixes": fixes}


def _fix_free_joints(pin, model, fixes):
    # MuJoCo: a free joint's qpos is the body's world pose, so its placement is the identity
    for i in range(1, model.njoints):
        if model.joints[i].shortname() == "JointModelFreeFlyer" and model.parents[i] == 0:
            P = model.jointPlacements[i]
            if np.any(np.abs(np.array(P.homogeneous) - np.eye(4)) > 0):
                model.jointPlacements[i] = pin.SE3.Identity()
                fixes.append(f"free joint {model.names[i]!r}: placement set to the identity "
                             f"(Pinocchio read a translation {np.array(P.translation).tolist()})")


def _apply_root(pin, model, M_root):
    # the root body's placement, dropped by the parser, before everything fixed to the world
    for i in range(1, model.njoints):
        if model.parents[i] == 0:
            model.jointPlacements[i] = M_root * model.jointPlacements[i]
    for k in range(1, len(model.frames)):
        f = model.frames[k]
        if f.parentJoint == 0:
            f.placement = M_root * f.placement
            model.frames[k] = f


def _name_joints(pin, model, path):
    # joints unnamed in the file: a body's only joint takes the body's name
    try:
        tree = ET.parse(path).getroot()
    except ET.ParseError:
        return
    named = {j.get("name") for j in tree.iter() if j.tag in ("joint", "freejoint")
             and j.get("name")}
    bodies = {}
    for k, f in enumerate(model.frames):
        if f.type == pin.FrameType.BODY and f.parentJoint > 0:
            bodies.setdefault(int(f.parentJoint), []).append(k)
    taken = set(model.names)
    for j, frames in bodies.items():
        if model.names[j] in named:
            continue
        own = [k for k in frames if np.allclose(model.frames[k].placement.homogeneous, np.eye(4))
               or len(frames) == 1]
        if len(own) != 1:
            continue
        body = model.frames[own[0]].name
        if body in taken:
            continue
        old = model.names[j]
        model.names[j] = body
        taken.add(body)
        for k in range(len(model.frames)):
            f = model.frames[k]
            if f.type == pin.FrameType.JOINT and f.name == old:
                f.name = body
                model.frames[k] = f


def _name_constraints(pin, model, tree, constraint_models):
    # Pinocchio 4.1 keeps the <connect> equalities only (no <weld>), in file order, unnamed:
    # name each after its equality when the bodies match (robot.loops has every loop)
    connects = [el for eq in tree.iter("equality") for el in eq if el.tag == "connect"]
    if len(connects) != len(constraint_models):
        return
    for el, cm in zip(connects, constraint_models):
        j1 = _body_joint(pin, model, el.get("body1"))
        j2 = _body_joint(pin, model, el.get("body2")) if el.get("body2") else 0
        if {j1, j2} != {int(cm.joint1_id), int(cm.joint2_id)}:
            return
    for k, (el, cm) in enumerate(zip(connects, constraint_models)):
        try:
            cm.name = el.get("name") or f"connect{k}"
        except (AttributeError, TypeError):
            return


def _body_joint(pin, model, body):
    fid = model.getFrameId(body, pin.FrameType.BODY) if body else model.nframes
    return int(model.frames[fid].parentJoint) if fid < model.nframes else -1


def _geometry(pin, model, path, tree, compiler):
    missing = [f for f in _mesh_files(path, tree, compiler) if not os.path.isfile(f)]
    out = []
    for kind in (pin.GeometryType.VISUAL, pin.GeometryType.COLLISION):
        if missing:
            out.append(pin.GeometryModel())
            continue
        try:
            out.append(pin.buildGeomFromMJCF(model, path, kind))
        except Exception as exc:
            warnings.warn(f"MJCF {path!r}: Pinocchio cannot build the geometry ({_one_line(exc)}); the robot "
                          "has no meshes", MissingMeshWarning, stacklevel=4)
            out.append(pin.GeometryModel())
    if missing:
        shown = ", ".join(missing[:5]) + (f" and {len(missing) - 5} more" if len(missing) > 5 else "")
        warnings.warn(f"MJCF {path!r}: {len(missing)} mesh file(s) not found: {shown}; the robot "
                      "loads without geometry (the kinematics are unaffected)",
                      MissingMeshWarning, stacklevel=4)
    return out[0], out[1]
