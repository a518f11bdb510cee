r"""Mimic joints (``load_robot(..., mimic=True)``): the coordinate map to the tree mbkin evaluates.

Pinocchio's mimic model (``buildModelFromUrdf(path, mimic=True)``, or
``transformJointIntoMimic``) makes each URDF ``<mimic>`` joint a
``JointModelMimic``: it has no coordinate of its own and moves by

.. math:: \theta_j = s\,\theta_i + o

(``s`` the multiplier, ``o`` the offset, ``i`` the mimicked joint), so ``model.nq``
and ``model.nv`` shrink. Pinocchio 4.1 accepts revolute and prismatic joints mimicking
each other (one coordinate each) and continuous joints mimicking continuous joints
(the angle ``atan2(sin, cos)`` is mimicked: :math:`(\cos\theta_j, \sin\theta_j)` with
:math:`\theta_j = s\,\mathrm{atan2}(\sin\theta_i, \cos\theta_i) + o`, Pinocchio's
formula, with its branch cut at :math:`\theta_i = \pm\pi` when ``s`` is not an
integer); it refuses a mimic of a mimic, a mimicked joint that comes later in the
tree, and joints of other configuration sizes.

mbkin keeps its tree recursion on the *full* model, where every mimic joint is again a
one-dof joint (:attr:`MimicMap.full_model`), and maps the coordinates before it:

.. math:: q_{full} = \phi(q),\qquad v_{full} = E\,v,\ a_{full} = E\,a,\
          \dddot q_{full} = E\,\dddot q,\ \ddddot q_{full} = E\,\ddddot q

with the constant (nv_full, nv) matrix ``E`` (a mimic joint's row is ``s`` in its
mimicked joint's column). The offset only enters positions; it is put into the full
model's joint placement (placement times the joint's motion at ``o``), so that a
mimic joint's full coordinate is ``s q_i`` and ``pin.neutral`` of the full model is the
mimic model's neutral pose. The tangent of ``phi`` is ``E`` too, so every partial
derivative chains as :math:`\partial/\partial z = \partial/\partial z_{full}\,E` for z
in q (along ``pin.integrate``), v, a, jerk and snap (:mod:`.sensitivity`).
"""

from __future__ import annotations

import threading
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import InputError, MbkinError, UnsupportedJointError

__all__ = ["MimicMap", "check_tags", "mimic_model", "is_mimic_model", "impose",
           "urdf_mimic_model", "refuse_mjcf", "for_loader"]

REUSE_BYTES = 8 << 20   # MimicMap.expand(reuse=True) keeps blocks up to this size per thread


def is_mimic_model(model: Any) -> bool:
    """True when `model` has a ``JointModelMimic`` joint."""
    return any(model.joints[i].shortname() == "JointModelMimic" for i in range(1, model.njoints))


def _kind(jm):
    # "revolute" | "prismatic" | "continuous" | None (not a one-dof screw joint of a URDF)
    t = jm.shortname()
    if t.startswith("JointModelRUB") or t == "JointModelRevoluteUnboundedUnaligned":
        return "continuous"
    if t in ("JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned"):
        return "revolute"
    if t in ("JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned"):
        return "prismatic"
    return None


def check_tags(model: Any, tags: list[dict[str, Any]], where: str) -> list[dict[str, Any]]:
    """The ``<mimic>`` tags that can be imposed on the (non-mimic) `model`, checked.

    A tag whose joint is not in the model (a fixed joint, or a joint a loader left out)
    is dropped; everything Pinocchio refuses, or would drop without a word (a planar
    joint), raises :class:`UnsupportedJointError` naming `where` and the joints.
    """
    names = list(model.names)
    mimicking = {t["joint"] for t in tags}
    out = []
    for t in tags:
        j, i, s, o = t["joint"], t["mimicked"], t["multiplier"], t["offset"]
        if j not in names[1:]:
            continue
        head = f"{where}: mimic joint {j!r} (mimicking {i!r})"
        if not (np.isfinite(s) and np.isfinite(o)):
            raise InputError(f"{head}: multiplier and offset: expected finite numbers, got "
                             f"{s!r} and {o!r}")
        if i not in names[1:]:
            raise UnsupportedJointError(f"{head}: {i!r} is not a moving joint of the model "
                                        "(missing, fixed, or left out by the loader)",
                                        joint=j, joint_type="JointModelMimic")
        if i in mimicking:
            raise UnsupportedJointError(f"{head}: {i!r} is itself a mimic joint; Pinocchio 4.1 "
                                        "has no mimic of a mimic (mimic the joint it follows)",
                                        joint=j, joint_type="JointModelMimic")
        ij, jj = names.index(i), names.index(j)
        if ij > jj:
            raise UnsupportedJointError(f"{head}: {i!r} comes after {j!r} in the kinematic tree; "
                                        "Pinocchio 4.1 needs the mimicked joint first",
                                        joint=j, joint_type="JointModelMimic")
        ki, kj = _kind(model.joints[ij]), _kind(model.joints[jj])
        if ki is None or kj is None or (ki == "continuous") != (kj == "continuous"):
            what = {None: "a joint that is not revolute, prismatic or continuous"}
            raise UnsupportedJointError(
                f"{head}: a {what.get(kj, kj)} cannot mimic a {what.get(ki, ki)} "
                f"({model.joints[jj].shortname()} after {model.joints[ij].shortname()}): "
                "Pinocchio 4.1 mimics revolute and prismatic joints by each other (one "
                "coordinate) and continuous joints by continuous ones ((cos, sin) pairs)",
                joint=j, joint_type=model.joints[jj].shortname())
        out.append(dict(t))
    return out


def mimic_model(model: Any, tags: list[dict[str, Any]]) -> Any:
    """Pinocchio's mimic model of the non-mimic `model`: ``transformJointIntoMimic`` per tag.

    The tags come from :func:`check_tags`. The same model as
    ``buildModelFromUrdf(path, mimic=True)`` for a URDF (tested), also for the loaders'
    models (a free-flyer root, a reduced model).
    """
    import pinocchio as pin

    for t in tags:
        model = pin.transformJointIntoMimic(model, model.getJointId(t["mimicked"]),
                                            model.getJointId(t["joint"]), float(t["multiplier"]),
                                            float(t["offset"]))
    return model


def urdf_mimic_model(model: Any, tags: list[dict[str, Any]], path: str) -> Any:
    """``buildModelFromUrdf(path, mimic=True)`` after :func:`check_tags` on the plain `model`.

    Returns `model` itself when the file has no mimic joint to impose.
    """
    import pinocchio as pin

    from . import checks as _checks

    if not check_tags(model, tags, f"URDF {path!r}"):
        return model
    with _checks.native_stderr() as err:
        try:
            return pin.buildModelFromUrdf(path, mimic=True)
        except Exception as exc:   # check_tags refuses what Pinocchio 4.1 is known to refuse
            detail = err.first_error()
            raise UnsupportedJointError(
                f"URDF {path!r}: Pinocchio cannot build its mimic joints (mimic=True): "
                f"{str(exc).strip().splitlines()[-1] if str(exc).strip() else exc!r}"
                + (f" (urdfdom: {detail})" if detail else ""),
                joint_type="JointModelMimic") from None


def impose(model: Any, tags: list[dict[str, Any]], where: str,
           q0: ArrayLike | None) -> tuple[Any, Any, dict[str, Any] | None]:
    """(mimic model, q0, configurations) of a loader's plain `model` and its file's tags.

    `q0` and the model's reference configurations are reduced to the mimic model's
    coordinates (a mimic joint's value is dropped: it follows its mimicked joint).
    Without tags to impose: (`model`, `q0`, None).
    """
    ok = check_tags(model, tags, where)
    if not ok:
        return model, q0, None
    mm = MimicMap(mimic_model(model, ok))
    configs = {e.key(): mm.reduce_q(np.array(e.data(), dtype=float))
               for e in model.referenceConfigurations}
    return mm.model, None if q0 is None else mm.reduce_q(q0), configs


def for_loader(loader: Any, name: str, mimic: bool) -> tuple[Any, Any, Any, list[dict[str, Any]]]:
    """(model, q0, configurations or None, the file's tags) of an example-robot-data loader.

    With `mimic`, the tags that apply are imposed on the loader's model (:func:`impose`).
    """
    import os

    from . import checks as _checks

    wrapper = loader.robot
    urdf = getattr(loader, "df_path", None)
    tags = (_checks.check_urdf(urdf) if isinstance(urdf, str) and urdf.lower().endswith(".urdf")
            and os.path.isfile(urdf) else [])
    q0 = getattr(wrapper, "q0", None)
    if not mimic:
        return wrapper.model, q0, None, tags
    return (*impose(wrapper.model, tags, f"robot {name!r}", q0), tags)


def refuse_mjcf(robot: Any) -> Any:
    """`robot` (an MJCF robot loaded with ``mimic=True``), or an error if it couples joints.

    MJCF has no ``<mimic>``; its ``<equality><joint>`` couplings are not mimic joints and
    are refused rather than silently left out. A file without them loads as with False.
    """
    coupled = [e.get("name") or f"{e['attrib'].get('joint1')}~{e['attrib'].get('joint2')}"
               for e in robot.equalities if e.get("kind") == "joint"]
    if coupled:
        raise UnsupportedJointError(
            f"mimic=True: MJCF file {robot.source!r} couples joints by <equality><joint> "
            f"({', '.join(map(str, coupled))}), which mbkin does not turn into mimic joints; "
            "load it with mimic=False (the equalities are then listed in robot.equalities)",
            joint_type="equality joint")
    return robot


class MimicMap:
    """The map from a mimic model's coordinates to its full (non-mimic) model.

    Attributes
    ----------
    model : pinocchio.Model
        The mimic model (``robot.model``).
    full_model : pinocchio.Model
        The same tree with every mimic joint a one-dof joint again (revolute,
        prismatic about the mimic's axis, unaligned types; a continuous mimic is revolute),
        its offset in the joint placement; the frames (and inertias) of `model`. mbkin's tree
        recursion runs on it.
    E : ndarray, shape (nv_full, nv)
        ``v_full = E v`` (constant).
    joints : list of dict
        ``{"joint", "mimicked", "multiplier", "offset"}`` per mimic joint, tree order.
    """

    def __init__(self, model: Any) -> None:
        import pinocchio as pin

        self.model = model
        full = pin.Model()
        full.name = model.name
        q_src, v_src, v_scale, rub = [], [], [], []
        self.joints = []
        self._plain = []   # (joint id, full joint model, continuous) per mimic joint
        # the mimicked joint of a mimic joint: the one whose v index the mimic shares
        owner = {int(model.joints[k].idx_v): k for k in range(1, model.njoints)
                 if model.joints[k].shortname() != "JointModelMimic" and model.joints[k].nv}
        for i in range(1, model.njoints):
            jm = model.joints[i]
            name, place = model.names[i], model.jointPlacements[i]
            if jm.shortname() == "JointModelMimic":
                mm = jm.extract()
                s, o = float(mm.scaling), float(mm.offset)
                mi = owner[int(mm.idx_v)]   # (model.mimicked_joints is not in the order of
                # model.mimicking_joints after transformJointIntoMimic: not used)
                jm, M0 = _unmimic(pin, model, i, mm, s, int(model.joints[mi].nq))
                self._plain.append((i, jm, int(model.joints[mi].nq) == 2))
                self.joints.append({"joint": name, "mimicked": model.names[mi],
                                    "multiplier": s, "offset": o})
                fj = full.joints[full.addJoint(int(model.parents[i]), jm, place * M0, name)]
                if model.joints[mi].nq == 2:   # the angle s atan2(sin, cos) of the mimicked joint
                    rub.append((fj.idx_q, mm.idx_q, s))
                q_src.append(mm.idx_q)
                v_src.append(mm.idx_v)
                v_scale.append(s)
                continue
            k = full.addJoint(int(model.parents[i]), jm, place, name)
            q_src += range(jm.idx_q, jm.idx_q + jm.nq)
            v_src += range(jm.idx_v, jm.idx_v + jm.nv)
            v_scale += [1.0] * jm.nv
        for k in range(1, model.njoints):
            full.inertias[k] = model.inertias[k]
        for f in list(model.frames)[1:]:
            full.addFrame(pin.Frame(f))
        self.full_model = full
        self.nq, self.nv = int(model.nq), int(model.nv)
        self._q_src = np.array(q_src, dtype=np.int64)
        self._q_scale = np.ones(len(q_src))
        self._rub = rub
        self._v_src = np.array(v_src, dtype=np.int64)
        self._v_scale = np.array(v_scale)
        self.E = np.zeros((len(v_src), self.nv))
        self.E[np.arange(len(v_src)), self._v_src] = self._v_scale
        mimic_q: set[int] = set()
        for jt in self.joints:
            fj = full.joints[full.getJointId(jt["joint"])]
            mimic_q.update(range(fj.idx_q, fj.idx_q + fj.nq))
            if fj.nq == 1:
                self._q_scale[fj.idx_q] = jt["multiplier"]
        # the mimic model's index of each full q entry (-1: a mimic joint's)
        self.full_to_reduced_q = np.array([-1 if c in mimic_q else q_src[c]
                                           for c in range(len(q_src))], dtype=np.int64)
        # the plain (file) model's q index of every mimic-model coordinate (same joint order;
        # a mimic joint has its mimicked joint's nq there)
        keep, iq = np.zeros(self.nq, dtype=np.int64), 0
        for i in range(1, model.njoints):
            jm = model.joints[i]
            if jm.shortname() == "JointModelMimic":
                iq += int(model.joints[owner[int(jm.idx_v)]].nq)
                continue
            keep[jm.idx_q:jm.idx_q + jm.nq] = np.arange(iq, iq + jm.nq)
            iq += jm.nq
        self._keep = keep
        self._unit_v = bool(np.all(self._v_scale == 1.0))
        self._q_runs = _runs(self._q_src, self._q_scale)
        self._v_runs = _runs(self._v_src, self._v_scale)
        self._local = threading.local()   # expand(reuse=True)'s block, per thread
        self._q_scaled = bool(np.any(self._q_scale != 1.0))

    @property
    def nq_full(self) -> int:
        """``full_model.nq``."""
        return int(self.full_model.nq)

    @property
    def nv_full(self) -> int:
        """``full_model.nv``."""
        return int(self.full_model.nv)

    def expand(self, qf: NDArray[np.float64], V: list[NDArray[np.float64]], reuse: bool = False
               ) -> tuple[NDArray[np.float64], list[NDArray[np.float64]]]:
        """(q_full (N, nq_full), [v.._full (N, nv_full)]) of checked (N, nq), [(N, nv)].

        All in one block. ``reuse=True`` (for results that are not kept past the call, as
        in :meth:`Robot.motion`): the block is the calling thread's, kept between calls
        when it holds at most :data:`REUSE_BYTES` (fresh memory costs page faults: a fifth
        of a 10^4-sample panda call otherwise).
        """
        N, nqf, nvf = qf.shape[0], self._q_src.size, self._v_src.size
        if N <= 8:   # a few samples (the fast route's T = 1)
            return self._expand_one(qf, V)
        size = N * (nqf + len(V) * nvf)
        buf = getattr(self._local, "buf", None) if reuse and 8 * size <= REUSE_BYTES else None
        if buf is None or buf.size < size:
            buf = np.empty(size)
            if reuse and 8 * size <= REUSE_BYTES:
                self._local.buf = buf
        qo = buf[:N * nqf].reshape(N, nqf)
        _copy_runs(qf, qo, self._q_runs)
        for fq, rq, s in self._rub:
            qo[:, fq] = s * np.arctan2(qf[:, rq + 1], qf[:, rq])
        Vo, at = [], N * nqf
        for x in V:
            o = buf[at:at + N * nvf].reshape(N, nvf)
            at += N * nvf
            _copy_runs(x, o, self._v_runs)
            Vo.append(o)
        return qo, Vo

    def _expand_one(self, qf, V):
        # small batches: one gather per array (slice copies cost more per call here)
        qo = qf.take(self._q_src, axis=1)
        if self._q_scaled:
            qo *= self._q_scale
        for fq, rq, s in self._rub:
            qo[:, fq] = s * np.arctan2(qf[:, rq + 1], qf[:, rq])
        Vo = [x.take(self._v_src, axis=1) for x in V]
        if not self._unit_v:
            for o in Vo:
                o *= self._v_scale
        return qo, Vo

    def reduced_checks(self, checks: list[tuple]) -> list[tuple]:
        """The unit-norm checks of the full q (name, iq, width, kind) at mimic-model indexes.

        The mimic joints have none (a continuous mimic is revolute in the full model).
        """
        return [(nm, int(self.full_to_reduced_q[iq]), w, kind) for nm, iq, w, kind in checks
                if self.full_to_reduced_q[iq] >= 0]

    def reduce(self, robot: Any) -> tuple[Any, tuple[dict[str, Any]]]:
        """``Robot.__reduce__`` of a mimic robot: its plain model and its mimic joints."""
        state = {"plain": self.plain_model(), "mimic": [dict(j) for j in self.joints],
                 "name": robot.name, "source": robot.source, "q0": robot.q0,
                 "equalities": robot.equalities}
        return rebuild_robot, (state,)

    def plain_model(self) -> Any:
        """The non-mimic model of the file: every mimic joint an independent joint again.

        As ``buildModelFromUrdf(path)`` (the offsets in q, a continuous mimic a continuous
        joint; unaligned joint types); :func:`mimic_model` with :attr:`joints` gives the
        mimic model back. (A pickled mimic robot travels as this: Pinocchio 4.1
        unpickles mimic models that crash in ``forwardKinematics``.)
        """
        import pinocchio as pin

        m, plain = self.model, dict((i, (jm, c)) for i, jm, c in self._plain)
        out = pin.Model()
        out.name = m.name
        for i in range(1, m.njoints):
            jm = m.joints[i]
            if i in plain:
                jm, continuous = plain[i]
                if continuous:
                    jm = _continuous(pin, np.array(jm.axis, dtype=float))
            out.addJoint(int(m.parents[i]), jm, m.jointPlacements[i], m.names[i])
            out.inertias[i] = m.inertias[i]
        for f in list(m.frames)[1:]:
            out.addFrame(pin.Frame(f))
        return out

    def full_robot(self, robot: Any) -> Any:
        """A Robot on :attr:`full_model` with `robot`'s name, source, equalities and loops.

        Its q0 is `robot`'s expanded; for :meth:`Robot.mechanism` (the mimic joints are
        plain joints there: mbkin's joint library has no coupling of two joints).
        """
        from .model import Robot

        full = Robot(self.full_model, name=robot.name, source=robot.source,
                     q0=self.expand_q(robot.q0), equalities=robot.equalities)
        full._loops = robot._loop_list()
        return full

    def expand_q(self, q: ArrayLike) -> NDArray[np.float64]:
        """Full coordinates (..., nq_full) of mimic-model coordinates q (..., nq).

        A mimic joint's full coordinate is ``multiplier * q_mimicked`` (its offset is in
        the full model's placement); a continuous one's is the angle ``multiplier *
        atan2(sin, cos)`` of its mimicked joint (it is a revolute joint of the full model).
        """
        q = np.asarray(q, dtype=float)
        out = q[..., self._q_src] * self._q_scale
        for fq, rq, s in self._rub:
            out[..., fq] = s * np.arctan2(q[..., rq + 1], q[..., rq])
        return out

    def expand_v(self, x: ArrayLike) -> NDArray[np.float64]:
        """``E x``: full velocities (or a, jerk, snap) (..., nv_full) of (..., nv)."""
        x = np.asarray(x, dtype=float)
        out = x[..., self._v_src]
        if not self._unit_v:
            out *= self._v_scale
        return out

    def reduce_q(self, q_plain: ArrayLike) -> NDArray[np.float64]:
        """Mimic-model coordinates (..., nq) of the file's coordinates (..., plain nq).

        `q_plain` is a q of :meth:`plain_model` (``buildModelFromUrdf(path)``, a loader's
        ``q0``); the mimic joints' entries are dropped (they follow their mimicked joints).
        """
        return np.asarray(q_plain, dtype=float)[..., self._keep]


def _runs(src, scale):
    # out[:, c] = x[:, src[c]] * scale[c] as slice operations: (lo, hi, src lo, scale) with
    # scale 1 over runs of consecutive sources, one column each otherwise
    out, c = [], 0
    while c < len(src):
        e = c + 1
        if scale[c] == 1.0:
            while e < len(src) and scale[e] == 1.0 and src[e] == src[e - 1] + 1:
                e += 1
        out.append((c, e, int(src[c]), float(scale[c])))
        c = e
    return out


def _copy_runs(x, out, runs):
    for lo, hi, s0, f in runs:
        if f == 1.0:
            out[:, lo:hi] = x[:, s0:s0 + hi - lo]
        else:
            np.multiply(x[:, s0], f, out=out[:, lo])


def _continuous(pin, axis):
    # a continuous (unbounded revolute) joint model about `axis`: Pinocchio's Python API builds
    # RevoluteUnboundedUnaligned without an axis, so its URDF parser makes it
    a = " ".join(repr(float(x)) for x in axis)
    xml = ('<robot name="c"><link name="p"/><link name="c"/><joint name="j" type="continuous">'
           f'<parent link="p"/><child link="c"/><axis xyz="{a}"/></joint></robot>')
    return pin.buildModelFromXML(xml).joints[1]


def rebuild_robot(state: dict[str, Any]) -> Any:
    """The mimic Robot of a pickled `state` (:meth:`MimicMap.reduce`)."""
    from .model import Robot

    robot = Robot(mimic_model(state["plain"], state["mimic"]), name=state["name"],
                  source=state["source"], q0=state["q0"], equalities=state["equalities"])
    return robot


def _unmimic(pin, model, i, mm, s, nq_master):
    # (one-dof joint model, its motion at the offset M0) of mimic joint i, probed from
    # Pinocchio's own mimic joint: M(theta_i) = M_j(s theta_i + o) = M0 exp(s theta_i S)
    jm = model.joints[i]

    def motion(t):
        q = pin.neutral(model)
        if nq_master == 2:
            q[mm.idx_q:mm.idx_q + 2] = np.cos(t), np.sin(t)
        else:
            q[mm.idx_q] = t
        jd = jm.createData()
        jm.calc(jd, q)
        return pin.SE3(jd.M)

    M0 = motion(0.0)
    if s != 0.0:
        t = 0.25 / abs(s)
        xi = np.array(pin.log6(M0.inverse() * motion(t)).vector) / (s * t)  # [linear, angular]
    else:  # never moves: the axis only names the joint (z)
        xi = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 1.0])
    lin, ang = xi[:3], xi[3:]
    name = model.names[i]
    if np.linalg.norm(ang) > 1e-9:
        if np.linalg.norm(lin) > 1e-9 * max(1.0, np.linalg.norm(ang)):
            raise UnsupportedJointError(f"mimic joint {name!r}: a helical or off-axis screw; "
                                        "mbkin maps revolute, prismatic and continuous mimics",
                                        joint=name, joint_type="JointModelMimic")
        # a continuous mimic is a revolute joint of the full model, its coordinate the angle
        out = pin.JointModelRevoluteUnaligned(ang / np.linalg.norm(ang))
    elif np.linalg.norm(lin) > 1e-9 and nq_master == 1:
        out = pin.JointModelPrismaticUnaligned(lin / np.linalg.norm(lin))
    else:
        raise MbkinError(f"mimic joint {name!r}: its motion could not be identified")
    return out, M0
