r"""URDF and MJCF robots through Pinocchio: forward kinematics of every body to snap.

Pinocchio loads the model and gives position, velocity and acceleration; the
jerk and snap levels are mbkin's own, built from the body-fixed-vector
recursion of :mod:`mbkin.kinematics` (a child joint's origin is a point fixed on
its parent; a joint axis is a vector fixed on both), see :mod:`mbkin.robot.tree`.

.. code-block:: python

    robot = mbkin.load_robot("panda")
    mo = robot.motion(q, v, a, jerk, snap)       # q (..., nq), v.. (..., nv)
    mo.point("panda_hand", [0, 0, 0.1]).snap     # (..., 3) [m/s^4], world frame

Pinocchio's conventions are kept for the inputs: ``q`` stores quaternions as
``[x, y, z, w]``, ``v`` of a free-flyer is its body-frame twist (linear first),
and ``a``, ``jerk``, ``snap`` are the plain time derivatives of ``v``.
"""

from __future__ import annotations

import difflib
import os
import xml.etree.ElementTree as ET
from collections.abc import Iterator, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import _kernels
from .._validate import EP_TOLERANCE, as_array, as_path, bounded, broadcast_batch
from ..errors import InputError, MbkinError
from ..kinematics import BodyMotion, PointMotion
from ..kinematics import angular_to_local_unchecked as _angular_to_local
from ..kinematics import matvec_unchecked as _matvec
from ..kinematics import vector_derivatives_unchecked as _vector_derivatives
from ..rotation import rotation_to_ep_unchecked as _rotation_to_ep
from . import _fastpath
from . import checks as _checks
from . import mimic as _mimic
from . import tree as _tree

if TYPE_CHECKING:
    from ..mechanism import Mechanism
    from .sensitivity import MotionDerivatives

__all__ = ["load_robot", "Robot", "RobotMotion"]

_ORDER_NAMES = ("v", "a", "jerk", "snap")


def robot_names() -> list[str]:
    """Names of the example-robot-data robots (``example_robot_data.robots_loader.ROBOTS``)."""
    from example_robot_data.robots_loader import ROBOTS

    return sorted(ROBOTS)


def load_robot(name_or_path: str | os.PathLike[str], mimic: bool = False) -> Robot:
    """Load a robot: an example-robot-data name, a ``.urdf`` path or an MJCF ``.xml`` path.

    Parameters
    ----------
    name_or_path : str or os.PathLike
        ``"panda"``, ``"talos"``, ... (the free-flyer root that the loaders add is
        kept), the name of an MJCF file of mbkin's model library (``"cassie_leg"``,
        ``"delta_joint"``: ``models/<name>.xml``), or a file path. MJCF equality constraints are kept on the robot
        (``constraint_models``, ``equalities``).
    mimic : bool
        False (default, Pinocchio's): the URDF's ``<mimic>`` joints are independent
        coordinates, listed in ``robot.mimic`` (impose ``q_j = multiplier q_i + offset``
        in your inputs). True: they are imposed, as Pinocchio's ``JointModelMimic``
        (``buildModelFromUrdf(path, mimic=True)``; ``transformJointIntoMimic`` on an
        example-robot-data loader's model): they have no coordinates of their own, so
        ``nq``/``nv`` shrink, and ``robot.mimic_map`` maps the coordinates to the full
        tree (see :mod:`mbkin.robot.mimic`). Mimic joints that Pinocchio refuses (a
        mimic of a mimic, a mimicked joint later in the tree, a continuous joint with a
        revolute or prismatic one, other joint types) raise UnsupportedJointError.

    Returns
    -------
    Robot

    Raises
    ------
    MbkinError
        Unknown name (the message lists the closest valid names), a file that
        Pinocchio cannot parse (Pinocchio's message and the path), a loader
        that fails.
    UnsupportedJointError
        The model has a joint type mbkin cannot treat.
    """
    _kernels.prefetch("tree")  # compile (fresh install) or load the kernel while Pinocchio loads
    text = as_path(name_or_path, "name_or_path")
    if not isinstance(mimic, (bool, np.bool_)):
        raise InputError(f"mimic: expected True or False, got {mimic!r}")
    _checks.check_not_directory(text)
    low = text.lower()
    if low.endswith(".urdf"):
        return _load_urdf(text, mimic)
    if low.endswith(".xml") or low.endswith(".mjcf"):
        return _mimic.refuse_mjcf(_load_mjcf(text)) if mimic else _load_mjcf(text)
    return _load_example(text, mimic)


def _load_example(name, mimic=False):
    from example_robot_data.robots_loader import ROBOTS

    if name not in ROBOTS:
        shipped = _shipped_mjcf(name)
        if shipped is not None:
            return _mimic.refuse_mjcf(_load_mjcf(shipped)) if mimic else _load_mjcf(shipped)
        close = difflib.get_close_matches(name, ROBOTS, n=6, cutoff=0.5) or sorted(ROBOTS)[:8]
        raise InputError(f"unknown robot {name!r}: not an example-robot-data name nor a .urdf/.xml "
                         f"path; closest names: {', '.join(close)}")
    try:
        loader = ROBOTS[name]()
        wrapper = loader.robot
    except Exception as exc:  # loaders raise ImportError, ValueError, RuntimeError, ...
        raise MbkinError(f"robot {name!r}: example-robot-data cannot load it with the installed "
                         f"Pinocchio ({type(exc).__name__}: {exc})") from None
    model, q0, configs, tags = _mimic.for_loader(loader, name, mimic)  # (mimic: imposed)
    robot = Robot(model, wrapper.visual_model, wrapper.collision_model, name=name,
                  q0=None if q0 is None else np.array(q0, dtype=float), configurations=configs)
    if robot.mimic_map is None:
        robot.mimic = tags
    return robot


def _shipped_mjcf(name):
    # a robot of mbkin's model library by name: models/<name>.xml ("cassie_leg", "delta_joint")
    from ..models import MODELS_DIR

    if os.sep in name or "/" in name:
        return None
    p = MODELS_DIR / f"{name}.xml"
    return str(p) if os.path.isfile(p) else None   # False (no OSError) for a name too long


def _load_urdf(path, mimic_on=False):
    import pinocchio as pin

    _checks.check_file(path)
    mimic = _checks.check_urdf(path)
    with _checks.native_stderr() as err:   # urdfdom prints its errors on fd 2
        try:
            model = pin.buildModelFromUrdf(path)
        except Exception as exc:
            failure: Exception | None = exc
        else:
            failure = None
    if failure is not None:
        detail = err.first_error()
        raise MbkinError(f"Pinocchio cannot parse the URDF {path!r}: {failure}"
                         + (f" (urdfdom: {detail})" if detail else "")) from None
    _checks.check_model(model, path)
    model = _mimic.urdf_mimic_model(model, mimic, path) if mimic_on else model
    with _checks.native_stderr():
        visual, collision = _geometry(pin, model, path, pin.buildGeomFromUrdf)
    robot = Robot(model, visual, collision, name=os.path.splitext(os.path.basename(path))[0],
                  source=path)
    if robot.mimic_map is None:   # (imposed: the model's mimic joints)
        robot.mimic = mimic
    return robot


def _geometry(pin, model, path, build):
    # meshes are optional: a model whose meshes cannot be found still has kinematics, and
    # the user is told which file is missing (mbkin.robot.mjcf.MissingMeshWarning)
    import warnings

    from .mjcf import MissingMeshWarning

    pkg = [os.path.dirname(os.path.abspath(path))]
    out, failed = [], []
    for kind in (pin.GeometryType.VISUAL, pin.GeometryType.COLLISION):
        try:
            out.append(build(model, path, kind, package_dirs=pkg))
        except Exception:
            try:
                out.append(build(model, path, kind))
            except Exception as exc:
                failed.append(str(exc))
                out.append(pin.GeometryModel())
    if failed:
        warnings.warn(f"robot file {path!r}: the geometry cannot be loaded ("
                      f"{'; '.join(dict.fromkeys(failed))}); the robot loads without it (the "
                      "kinematics are unaffected)", MissingMeshWarning, stacklevel=4)
    return out[0], out[1]


def _load_mjcf(path):
    from . import mjcf

    _checks.check_file(path)
    got = mjcf.read(path)  # Pinocchio's reading, corrected to MuJoCo's (see mbkin.robot.mjcf)
    configurations = got["configurations"]
    _checks.check_model(got["model"], path)   # placements, axes, limits (issue 14)
    return Robot(got["model"], got["visual"], got["collision"],
                 name=os.path.splitext(os.path.basename(path))[0], source=path,
                 q0=configurations.get("qpos0"), constraint_models=got["constraint_models"],
                 equalities=parse_mjcf_equalities(path), configurations=configurations)


def _floats(text):
    return None if text is None else [float(x) for x in text.split()]


def parse_mjcf_equalities(path: str | os.PathLike[str]) -> list[dict[str, Any]]:
    """The ``<equality>`` elements of an MJCF file as plain dictionaries.

    Each has ``name`` (None when unnamed), ``kind`` (the tag: ``connect``, ``weld``,
    ``joint``, ...), ``body1``, ``body2``, ``anchor`` (list of 3 floats or None),
    ``relpose`` (list of 7 floats, MuJoCo's ``[x y z qw qx qy qz]``, or None) and
    ``attrib`` (every attribute as given).
    """
    root = ET.parse(path).getroot()
    out = []
    for eq in root.iter("equality"):
        for el in eq:
            if not isinstance(el.tag, str):
                continue
            a = dict(el.attrib)
            out.append({"name": a.get("name"), "kind": el.tag, "body1": a.get("body1"),
                        "body2": a.get("body2"), "anchor": _floats(a.get("anchor")),
                        "relpose": _floats(a.get("relpose")), "attrib": a})
    return out


class Robot:
    """A Pinocchio model with mbkin's batched kinematics to snap.

    Attributes
    ----------
    model, data : pinocchio.Model, pinocchio.Data
    visual_model, collision_model : pinocchio.GeometryModel
        Empty when the meshes could not be loaded.
    name : str
    source : str or None
        The file the robot came from, when loaded from a path.
    bodies : list of str
        Names of the moving bodies (Pinocchio joints), ``model.names[1:]``; body b
        is Pinocchio joint ``b + 1``.
    q0 : ndarray, shape (nq,)
        Reference configuration: an MJCF file's ``qpos0`` (joint ``ref`` values
        included), the example-robot-data loader's ``q0``, else ``pinocchio.neutral``.
    configurations : dict of str to ndarray (nq,)
        Named configurations: Pinocchio's ``referenceConfigurations`` (an MJCF file's
        ``"qpos0"`` and its ``<keyframe>`` keys by name, e.g. ``"home"``; an SRDF's).
    constraint_models : list
        Pinocchio constraint models parsed from an MJCF's ``<equality>`` section by
        ``pinocchio.buildModelAndConstraintsFromMJCF`` (empty for URDF and names).
    equalities : list of dict
        The same ``<equality>`` elements as plain dictionaries, from the XML
        (see :func:`parse_mjcf_equalities`): name, kind, body1, body2, anchor,
        relpose, attrib.
    mimic : list of dict
        The URDF's ``<mimic>`` joints: ``{"joint", "mimicked", "multiplier", "offset"}``
        each (the joint's coordinate is ``multiplier * q[mimicked] + offset``). Loaded
        with ``mimic=False`` (Pinocchio's default) they are independent coordinates and
        this lists every tag of the file; otherwise the model's ``JointModelMimic``
        joints (imposed), also for a hand-built mimic model. Empty for MJCF.
    mimic_map : mbkin.robot.mimic.MimicMap or None
        For a model with mimic joints: the full (non-mimic) tree mbkin evaluates and
        the map of the coordinates to it (``expand_q``, ``expand_v``, ``E``); None
        otherwise.
    """

    def __init__(self, model: Any, visual_model: Any = None, collision_model: Any = None,
                 name: str | None = None, source: str | None = None, q0: ArrayLike | None = None,
                 constraint_models: Sequence[Any] = (),
                 equalities: Sequence[dict[str, Any]] = (),
                 configurations: dict[str, Any] | None = None) -> None:
        import pinocchio as pin

        _checks.check_pin_model(model)   # Robot(...) directly: as from_model checks
        self.model = model
        self.data = model.createData()
        self.visual_model = visual_model if visual_model is not None else pin.GeometryModel()
        self.collision_model = (collision_model if collision_model is not None
                                else pin.GeometryModel())
        self.name = name or model.name
        self.source = source
        self.bodies = list(model.names)[1:]
        self.q0 = np.array(pin.neutral(model) if q0 is None else q0, dtype=float)
        self.constraint_models = list(constraint_models)
        self.equalities = list(equalities)
        self.mimic_map = _mimic.MimicMap(model) if _mimic.is_mimic_model(model) else None
        self.mimic: list[dict[str, Any]] = [dict(j) for j in getattr(self.mimic_map, "joints", ())]
        if configurations is None:
            configurations = {e.key(): np.array(e.data(), dtype=float)
                              for e in model.referenceConfigurations}
        self.configurations = dict(configurations)
        self._loops = None  # the loops, made from the equalities on first use (see .loops)
        mm = self.mimic_map   # with mimic joints: the tree of the full model, q expanded first
        self._steps, self._nslots = _tree.compile_model(model if mm is None else mm.full_model)
        checks = _norm_checks(self._steps)
        self._norm_checks = checks if mm is None else mm.reduced_checks(checks)
        self._packed = None  # the steps for the compiled kernel, made on first use
        # (iq, width) of the unit-norm blocks of (full) q, checked inside the compiled kernel
        self._norm_blocks = np.array([(iq, w) for _, iq, w, _ in checks],
                                     dtype=np.int64).reshape(-1, 2)
        self._frame_cache: dict[str, tuple] = {}  # frame name -> (joint, p, R, [R | p]): _frame_entry
        self._dims = (int(model.nq), int(model.nv), len(self.bodies))  # plain ints, read per call
        _kernels.prefetch("tree")

    @classmethod
    def from_model(cls, model: Any, visual_model: Any = None, collision_model: Any = None,
                   name: str | None = None) -> Robot:
        """Wrap a :class:`pinocchio.Model` built by hand (e.g. with ``addJoint``).

        Parameters
        ----------
        model : pinocchio.Model
            The kinematic tree; its joint types are checked (``UnsupportedJointError``).
        visual_model, collision_model : pinocchio.GeometryModel, optional
            Geometry for the viewer (none: the robot cannot be drawn with meshes).
        name : str, optional
            Label used in messages and by ``mbkin verify``.

        Returns
        -------
        Robot
        """
        import pinocchio as pin

        if not isinstance(model, pin.Model):
            raise InputError(f"model: expected a pinocchio.Model, got {type(model).__name__}")
        for arg, geom in (("visual_model", visual_model), ("collision_model", collision_model)):
            if geom is not None and not isinstance(geom, pin.GeometryModel):
                raise InputError(f"{arg}: expected a pinocchio.GeometryModel or None, got "
                                 f"{type(geom).__name__}")
        if name is not None and not isinstance(name, str):
            raise InputError(f"name: expected a str or None, got {type(name).__name__}")
        return cls(model, visual_model, collision_model, name=name)

    @property
    def nq(self) -> int:
        """Size of q (``model.nq``)."""
        return self.model.nq

    @property
    def nv(self) -> int:
        """Size of v, a, jerk, snap (``model.nv``)."""
        return self.model.nv

    # --- closed chains (mbkin.robot.loops, mbkin.robot.closure) ---------------------------

    def _loop_list(self):
        if self._loops is None:
            from .loops import from_equalities, is_loop

            self._loops = from_equalities(self, [e for e in self.equalities if is_loop(e)])
        return self._loops

    @property
    def loops(self) -> list[str]:
        """Names of the loop-closing joints: the MJCF ``connect``/``weld`` equalities, then
        those of :meth:`add_loop`, in that order (list of str; :meth:`loop` gives one)."""
        return [lp.name for lp in self._loop_list()]

    def loop(self, name):
        """The :class:`mbkin.robot.loops.Loop` named `name` (points and axes in joint frames)."""
        for lp in self._loop_list():
            if lp.name == name:
                return lp
        raise InputError(f"name: unknown loop {name!r}; loops: {', '.join(self.loops) or '(none)'}")

    def add_loop(self, kind: str, frame_i: str, point_i: ArrayLike, frame_j: str,
                 point_j: ArrayLike, axis_i: ArrayLike | None = None,
                 axis_j: ArrayLike | None = None, name: str | None = None, *,
                 length: float | None = None) -> str:
        """Close a loop: a joint of mbkin's library between two Pinocchio frames.

        Parameters
        ----------
        kind : {"spherical", "revolute", "universal", "weld", "distance"}
            Rows: 3, 5, 4, 6, 1 (:mod:`mbkin.constraints.joints`).
        frame_i, frame_j : str
            Pinocchio frame names (``robot.frame_names()``; ``"universe"``: the world),
            fixed on two different bodies.
        point_i, point_j : array-like, shape (3,)
            The joint point in each frame's own axes, [m]. They should coincide at
            :attr:`q0` (the loop is closed there; :meth:`closure` closes it elsewhere).
        axis_i, axis_j : array-like, shape (3,), optional
            Revolute: the hinge axis, universal: the cross's arms (perpendicular at
            :attr:`q0`), in each frame's axes; not given for the other kinds.
        name : str, optional
            Default ``"<kind><k>"``; unique among :attr:`loops`.
        length : float, optional
            Distance loop: the length [m] (default: the distance at :attr:`q0`).

        Returns
        -------
        str
            The loop's name. A weld keeps the relative orientation of the two frames
            at :attr:`q0`.

        Raises
        ------
        InputError
            Unknown kind or frame (the message lists the closest names), both frames on
            one body, a missing or zero axis, a duplicate name.
        """
        from .loops import make_loop

        loops = self._loop_list()
        lp = make_loop(self, kind, frame_i, point_i, frame_j, point_j, axis_i, axis_j, name,
                       length=length, taken={x.name for x in loops})
        loops.append(lp)
        return lp.name

    def closure(self, actuated: Sequence[str], *, held: Sequence[str] = ()):
        """The loop-closure equations in joint coordinates, with `actuated` joints as inputs.

        Parameters
        ----------
        actuated : sequence of str
            Names of 1-dof joints (revolute, prismatic, continuous) whose coordinates
            are inputs; the other coordinates are passive (found by the loops).
        held : sequence of str, optional
            Joints of any type (a free base, a ball joint) held at the guess's value:
            neither input nor passive, with zero derivatives.

        Returns
        -------
        mbkin.robot.closure.Closure
            ``residual``, ``jacobian``, ``solve``, ``complete``.
        """
        from .closure import Closure

        return Closure(self, actuated, held)

    def mechanism(self, *, held: Sequence[str] = ()) -> Mechanism:
        """The robot as a :class:`mbkin.Mechanism` in absolute coordinates (+ MJCF loop closures).

        One body per Pinocchio joint, in :attr:`bodies` order, whose frame is the joint
        frame (``data.oMi``), at the initial poses of :attr:`q0` for an MJCF file or a
        robot with loops (where the loops close), else of ``pin.neutral``. Each joint becomes
        its constraint between the parent body (or ``"ground"``) and the child at the
        joint placement: revolute and continuous → revolute, prismatic → prismatic,
        spherical → spherical, universal → universal, free-flyer → none. An MJCF
        ``<connect>`` becomes a spherical joint and a ``<weld>`` a weld, named after the
        equality; every loop of :meth:`add_loop` is included too (:attr:`loops`). Close
        further loops with any ``add_*`` method of the result
        (``examples/close_loop_on_urdf.py``).

        Parameters
        ----------
        held : sequence of str, optional
            Joints held fixed at the initial poses: each becomes a weld (a free base:
            welded to its parent, so a floating robot's mechanism can be analysed with
            drivers on its joints only).

        Returns
        -------
        Mechanism
            Its ``q`` for a state is the first output of ``motion(...).cartesian()``.

        Raises
        ------
        UnsupportedJointError
            A joint type without a library joint (helical, planar, translation, ...).
        """
        from . import mechanism as _robot_mechanism

        return _robot_mechanism.build(self if self.mimic_map is None else
                                      self.mimic_map.full_robot(self), held=held)

    def motion(self, q: ArrayLike, v: ArrayLike | None = None, a: ArrayLike | None = None,
               jerk: ArrayLike | None = None, snap: ArrayLike | None = None, *,
               out: RobotMotion | None = None) -> RobotMotion:
        r"""Forward kinematics of every body up to the order given.

        Parameters
        ----------
        q : array-like, shape (..., nq)
            Configurations (Pinocchio's: quaternions ``[x, y, z, w]``, unit norm
            within 1e-6; continuous joints ``[cos, sin]``).
        v, a, jerk, snap : array-like, shape (..., nv), optional
            Tangent velocity and its time derivatives, in Pinocchio's sense. The
            order is the number given (they must be given in sequence).
        out : RobotMotion, optional (keyword only)
            A result of an earlier call on this robot with the same number of
            samples and the same order: its arrays are overwritten with the new
            results and it is returned (no new memory; for loops that call this
            repeatedly). Every array taken from it before (``out.bodies.position``,
            ...) sees the new numbers. If the call raises, its contents are
            unspecified.

        Returns
        -------
        RobotMotion
            Batch shape: the broadcast leading dimensions of the inputs. Bodies,
            frames and points are computed when asked for.

        Raises
        ------
        InputError
            A shape, a non-finite value, a quaternion or (cos, sin) pair off unit
            norm, derivatives out of sequence, or an unfit `out`; the message names
            the argument.

        Notes
        -----
        All samples are evaluated by one compiled loop (numba, see
        :mod:`mbkin._kernels.tree`) when numba imports, else by the numpy
        implementation of :mod:`mbkin.robot.tree` (the reference; same numbers to
        ~1e-15 relative); ``MBKIN_NUMBA=0`` selects numpy. Large batches are split
        across threads (:func:`mbkin.set_num_threads`); the numbers do not depend
        on the thread count. Float64 arrays of shapes ``(nq,)``/``(nv,)`` or
        ``(T, nq)``/``(T, nv)`` take a fast route whose checks run inside the
        compiled loop (same errors). The results take ``8 (12 + 6 n)`` bytes per
        body and sample; for trajectories too long to hold at once, use
        :meth:`motion_chunks`.
        """
        if out is None and type(q) is np.ndarray and q.ndim == 1:  # one sample: _fastpath.one
            got = _fastpath.one(self, q, v, a, jerk, snap)
            if got is not None:
                return got
        kern = _kernels.compiled("tree", _fastpath.work(self, q, v, a, jerk, snap))
        fast = None if kern is None else _fastpath.fast_inputs(self, q, v, a, jerk, snap)
        if fast is None:
            batch, arrs = self._inputs(q, v, a, jerk, snap)
            N = int(np.prod(batch, dtype=int))
            qf = np.ascontiguousarray(arrs[0]).reshape(N, self.nq)
            V = [np.ascontiguousarray(x).reshape(N, self.nv) for x in arrs[1:]]
        else:
            batch, qf, V = fast
        qf, V = (qf, V) if self.mimic_map is None else self.mimic_map.expand(qf, V, True)
        bufs = None if out is None else _fastpath.out_arrays(self, out, qf.shape[0], len(V))
        res = _fastpath.batch(self, kern, qf, V, bufs, fast is not None, (q, v, a, jerk, snap))
        if out is not None:
            out.batch_shape = tuple(batch)
            return out
        return RobotMotion(self, batch, *res)

    def motion_derivatives(self, q: ArrayLike, v: ArrayLike | None, a: ArrayLike | None = None,
                           jerk: ArrayLike | None = None,
                           snap: ArrayLike | None = None) -> MotionDerivatives:
        r"""Exact partial derivatives of the motion (sensitivities, for optimisation).

        Parameters
        ----------
        q, v, a, jerk, snap : array-like
            As in :meth:`motion` (v may be None: order 0, the Jacobian only).

        Returns
        -------
        MotionDerivatives
            ``.motion`` (the RobotMotion of the same inputs), ``.point(frame, offset)``
            (PointSensitivity), ``.body(name_or_joint_id)`` / ``.frame(name)``
            (BodySensitivity), each with ``partial(k, wrt)`` (..., 3 or 6, nv) for
            k = 0..order, wrt in "q" (along ``pin.integrate``), "v", "a", "jerk",
            "snap", and ``jacobian_derivatives`` (..., order, 3 or 6, nv).
            See :mod:`mbkin.robot.sensitivity` for the maths.

        Notes
        -----
        The call runs the forward pass (as :meth:`motion`); each ``point``/``body``/``frame``
        then evaluates its partials for all samples at once (compiled, or numpy with
        ``MBKIN_NUMBA=0``), holding ``8 rows nv (n + n (n + 1) / 2)`` bytes per sample
        (rows 3 or 6, n the order: 3.0 KiB for a Panda point at order 4); evaluate long
        trajectories in chunks of samples.
        """
        from . import sensitivity as _sensitivity

        return _sensitivity.motion_derivatives(self, q, v, a, jerk, snap)

    def motion_chunks(self, q: ArrayLike, v: ArrayLike | None = None, a: ArrayLike | None = None,
                      jerk: ArrayLike | None = None, snap: ArrayLike | None = None,
                      chunk: int = 16384,
                      reuse: bool = False) -> Iterator[tuple[slice, RobotMotion]]:
        r"""Forward kinematics of a long trajectory, `chunk` samples at a time.

        The results of :meth:`motion` take 8 (3 + 9 + 6 n) bytes per body and
        sample (288 B at order 4: talos over 10^6 samples would be 8.9 GiB); this
        evaluates one chunk of samples per step of the iteration, so that only the
        inputs and about one chunk of results are held at once. The chunks give
        exactly the numbers of one :meth:`motion` call on all samples.

        Parameters
        ----------
        q : array-like, shape (T, nq) or (nq,)
            Configurations, as in :meth:`motion`.
        v, a, jerk, snap : array-like, shape (T, nv) or (nv,), optional
            As in :meth:`motion`. The inputs broadcast against each other to one
            sample axis of length T (a single configuration with T velocities is
            fine); more leading dimensions are refused (flatten them first).
        chunk : int, optional
            Samples per chunk (>= 1). Memory of one chunk's results:
            ``chunk * nb * 8 * (12 + 6 n)`` bytes (16384 talos samples at order 4:
            0.15 GiB). Chunks of a few 10^4 samples cost no more per sample than
            one call; much larger chunks get slower with ``reuse=False`` (fresh
            memory is page-faulted and zeroed by the system at every chunk).
        reuse : bool, optional
            False (default): every chunk's results are new arrays. True: the
            chunks are written into the same arrays (allocated once), so each
            RobotMotion is overwritten by the next chunk -- copy what you keep
            before the next iteration. Saves the page faults of fresh memory
            (faster) and halves the memory of the results.

        Returns
        -------
        iterator of (slice, RobotMotion)
            ``(slice(start, stop), mo)`` in order, ``mo`` with batch shape
            ``(stop - start,)``: the samples ``start:stop`` of the trajectory. The
            inputs are checked before the first chunk, when this method is
            called. With ``reuse=False`` a chunk's results are fresh arrays (keep
            them or drop them; a caller that holds each chunk until the next
            arrives holds two).

        Raises
        ------
        InputError
            As :meth:`motion`; also a batch that is not one sample axis, or a
            `chunk` below 1.

        Examples
        --------
        >>> for sl, mo in robot.motion_chunks(q, v, a, jerk, snap, chunk=50_000):
        ...     peak[sl] = np.linalg.norm(mo.point("tool", [0, 0, 0.1]).snap, axis=-1)
        """
        batch, arrs = self._inputs(q, v, a, jerk, snap)
        if len(batch) != 1:
            raise InputError(f"motion_chunks: expected inputs with one sample axis, q (T, nq={self.nq}) "
                             f"and v.. (T, nv={self.nv}); got the broadcast batch shape {batch}")
        if isinstance(chunk, bool) or not isinstance(chunk, (int, np.integer)) or chunk < 1:
            raise InputError(f"chunk: expected an integer >= 1, got {chunk!r}")
        return self._chunks(batch[0], arrs, int(chunk), bool(reuse))

    def _chunks(self, T, arrs, chunk, reuse):
        n, nb = len(arrs) - 1, len(self.bodies)
        bufs = None
        if reuse and T:
            m = min(chunk, T)
            bufs = _tree.empty_outputs(m, nb, n)
        for lo in range(0, T, chunk):
            hi = min(lo + chunk, T)
            out = None if bufs is None else tuple(b[:hi - lo] for b in bufs)
            out = self._forward(np.ascontiguousarray(arrs[0][lo:hi]),
                                [np.ascontiguousarray(x[lo:hi]) for x in arrs[1:]], out)
            yield slice(lo, hi), RobotMotion(self, (hi - lo,), *out)
            del out

    def _inputs(self, q, v, a, jerk, snap):
        # checked inputs broadcast to one batch: (batch, [q, v, ..] as views batch + (nq,) / (nv,))
        qa = as_array(q, "q")
        if qa.ndim == 0 or qa.shape[-1] != self.nq:
            raise InputError(f"q: expected shape (..., nq={self.nq}), got {qa.shape}")
        derivs = []
        for nm, x in zip(_ORDER_NAMES, (v, a, jerk, snap)):
            if x is None:
                break
            xa = as_array(x, nm)
            if xa.ndim == 0 or xa.shape[-1] != self.nv:
                raise InputError(f"{nm}: expected shape (..., nv={self.nv}), got {xa.shape}")
            derivs.append(xa)
        given = [nm for nm, x in zip(_ORDER_NAMES, (v, a, jerk, snap)) if x is not None]
        if given != list(_ORDER_NAMES[:len(derivs)]):
            raise InputError(f"derivatives: give them in sequence v, a, jerk, snap; got {given}")
        bounded([("q", qa)] + list(zip(_ORDER_NAMES, derivs)))   # products must not overflow
        arrs, batch = broadcast_batch([("q", qa, 1)] + [(nm, x, 1) for nm, x in
                                                         zip(_ORDER_NAMES, derivs)])
        if self._norm_checks:   # (a 0-dof robot has nq = 0: reshape(-1, 0) is ambiguous)
            self._check_norms(qa.reshape(-1, self.nq))
        return batch, arrs

    def _forward(self, qf, V, out=None):
        # (N, nq), [(N, nv)] * n -> pos, rot, lin, ang; the compiled kernel when numba works
        qf, V = (qf, V) if self.mimic_map is None else self.mimic_map.expand(qf, V, True)
        kern = _kernels.compiled("tree")
        if kern is None:
            return _tree.forward(self._steps, self._nslots, len(self.bodies), qf, V, out)
        if self._packed is None:
            self._packed = _tree.pack(self._steps)
        return _tree.forward_compiled(kern, self._packed, len(self.bodies), qf, V, out)

    def _check_norms(self, qf):
        for name, iq, width, kind in self._norm_checks:
            nrm = np.linalg.norm(qf[:, iq:iq + width], axis=1)
            err = np.abs(nrm - 1.0)
            if err.size and err.max() > EP_TOLERANCE:
                raise InputError(f"q: the {kind} of joint {name!r} (q[{iq}:{iq + width}]) must have "
                                 f"unit norm within {EP_TOLERANCE:g}, got norm "
                                 f"{nrm.flat[np.argmax(err)]:.9g}; normalise it first "
                                 "(pinocchio.normalize)")

    def frame_names(self) -> list[str]:
        """Names of all Pinocchio frames, in ``model.frames`` order."""
        return [f.name for f in self.model.frames]

    def __reduce__(self) -> tuple[Any, tuple[dict[str, Any]]]:
        # pickles the kinematics, not the meshes: see mbkin/robot/_pickle.py (mimic: .mimic)
        from ._pickle import reduce_robot

        return reduce_robot(self) if self.mimic_map is None else self.mimic_map.reduce(self)

    def __repr__(self) -> str:
        return (f"Robot({self.name!r}, nq={self.nq}, nv={self.nv}, bodies={len(self.bodies)}, "
                f"frames={len(self.model.frames)})")


def _norm_checks(steps):
    # (joint name, q index, width, kind) of every quaternion and (cos, sin) pair in q
    out = []
    for st in steps:
        if st.kind in (_tree.FREE, _tree.SPHERICAL):
            out.append((st.name, st.iq + (3 if st.kind == _tree.FREE else 0), 4, "quaternion"))
        elif st.kind == _tree.PLANAR:
            out.append((st.name, st.iq + 2, 2, "(cos, sin) pair"))
        elif st.kind == _tree.SCREW and st.unbounded:
            out.append((st.name, st.iq, 2, "(cos, sin) pair"))
    return out


def _unknown(kind, name, names):
    close = difflib.get_close_matches(str(name), names, n=6, cutoff=0.4)
    hint = f"closest: {', '.join(close)}" if close else f"known: {', '.join(names[:10])}..."
    return InputError(f"{kind}: unknown name {name!r}; {hint}")


class RobotMotion:
    """Motion of every body of a robot over a batch of samples, world frame.

    Produced by :meth:`Robot.motion`. Bodies are Pinocchio joint frames
    (``data.oMi``); frames and points fixed in them follow the seed's point
    formula.
    """

    def __init__(self, robot, batch, pos, rot, lin, ang):
        # sample-major arrays over the flattened batch: (N, nb, 3), (N, nb, 3, 3), (N, nb, n, 3)
        self.robot = robot
        self.batch_shape = tuple(batch)
        self._pos, self._rot, self._lin, self._ang = pos, rot, lin, ang

    @property
    def order(self) -> int:
        """Number of time derivatives carried: 1 velocity .. 4 snap."""
        return self._lin.shape[-2]

    def _slot_motion(self, i):
        # joint i's frame; i = 0 is the world (fixed)
        b, n = self.batch_shape, self.order
        if i == 0:
            return BodyMotion._trusted(np.zeros(b + (3,)), np.broadcast_to(np.eye(3), b + (3, 3)),
                                       np.zeros(b + (n, 3)), np.zeros(b + (n, 3)))
        k = i - 1
        return BodyMotion._trusted(self._pos[:, k].reshape(b + (3,)),
                                   self._rot[:, k].reshape(b + (3, 3)),
                                   self._lin[:, k].reshape(b + (n, 3)),
                                   self._ang[:, k].reshape(b + (n, 3)))

    def _joint_id(self, name_or_joint_id):
        model = self.robot.model
        if isinstance(name_or_joint_id, (bool, np.bool_)):
            raise InputError(f"name_or_joint_id: expected a joint id (int) or a name (str), "
                             f"got {name_or_joint_id!r}")
        if isinstance(name_or_joint_id, (int, np.integer)):
            j = int(name_or_joint_id)
            if not 1 <= j < model.njoints:
                raise InputError(f"name_or_joint_id: expected a joint id in 1..{model.njoints - 1}, "
                                 f"got {j}")
            return j
        return None

    def body(self, name_or_joint_id: str | int) -> BodyMotion:
        """Motion of a body.

        Parameters
        ----------
        name_or_joint_id : str or int
            A joint name or id (the joint frame, ``data.oMi``), or a link name
            (its BODY frame, which is the joint frame for a joint's child link).

        Returns
        -------
        BodyMotion, batch shape (...)
        """
        j = self._joint_id(name_or_joint_id)
        if j is not None:
            return self._slot_motion(j)
        model = self.robot.model
        name = str(name_or_joint_id)
        if name in self.robot.bodies:
            return self._slot_motion(model.getJointId(name))
        body_frames = [f.name for f in model.frames if f.type == _body_type()]
        if name in body_frames:
            return self.frame(name)
        raise _unknown("name_or_joint_id", name, self.robot.bodies + body_frames)

    def _frame_parts(self, frame_name):
        # (parent joint, placement translation (3,), rotation (3, 3)) of a frame
        return self._frame_entry(frame_name)[:3]

    def _frame_entry(self, frame_name):
        # (parent joint, p (3,), R (3, 3), [R | p] (3, 4)) of a frame, remembered per robot
        # (frames added to robot.model later are found; the arrays are read-only)
        cache = self.robot._frame_cache
        if type(frame_name) is str:
            entry = cache.get(frame_name)
            if entry is not None:
                return entry
        model = self.robot.model
        if not isinstance(frame_name, str) or not model.existFrame(frame_name):
            raise _unknown("frame", frame_name, list(dict.fromkeys(self.robot.frame_names())))
        f = model.frames[_frame_id(model, frame_name)]
        p, R = np.array(f.placement.translation), np.array(f.placement.rotation)
        Rp = np.concatenate([R, p[:, None]], axis=1)
        for x in (p, R, Rp):
            x.flags.writeable = False
        entry = (int(f.parentJoint), p, R, Rp)
        if type(frame_name) is str:
            cache[frame_name] = entry
        return entry

    def frame(self, frame_name: str) -> BodyMotion:
        """Motion of a Pinocchio frame (placement fixed on its parent joint).

        Parameters
        ----------
        frame_name : str
            A name of ``robot.model.frames``. Where several frames share the name (an
            MJCF hinge named like its body), the link's BODY frame is taken, then an
            operational, fixed-joint, joint or sensor frame, in that order.

        Returns
        -------
        BodyMotion, batch shape (...)
            Origin and orientation of the frame (``data.oMf``) and their time
            derivatives, world frame.

        Raises
        ------
        InputError
            Unknown frame name (the message lists the closest names).
        """
        j, p, R = self._frame_parts(frame_name)
        body = self._slot_motion(j)
        u = _matvec(body.rotation, p)  # frame origin offset, world
        return BodyMotion._trusted(body.position + u, body.rotation @ R,
                                   body.linear + _vector_derivatives(u, body.angular), body.angular)

    def point(self, frame_name: str, offset: ArrayLike = (0.0, 0.0, 0.0)) -> PointMotion:
        """Motion of a point fixed in a frame.

        Parameters
        ----------
        frame_name : str
            A Pinocchio frame (or body/joint) name.
        offset : array-like, shape (..., 3)
            The point in that frame, [m].

        Returns
        -------
        PointMotion
            position (..., 3) [m], derivatives (..., n, 3) [m/s^k], world frame.
        """
        j, p, R, Rp = self._frame_entry(frame_name)
        if j > 0:
            s = _fastpath.plain_offset(offset)
            if s is not None:
                kern = _kernels.compiled("tree", self._pos.shape[0] * 10)
                if kern is not None:
                    return _fastpath.point_compiled(self, kern, j - 1, Rp, s)
        s = as_array(offset, "offset", (3,))
        body = self._slot_motion(j)
        s_body = p + s @ R.T  # offset in the joint frame
        (A, ang, s_body), _ = broadcast_batch([("body", body.rotation, 2), ("body", body.angular, 2),
                                               ("offset", s_body, 1)])
        u = _matvec(A, s_body)
        return PointMotion(body.position + u, body.linear + _vector_derivatives(u, ang))

    @property
    def bodies(self) -> BodyMotion:
        """BodyMotion of all bodies with batch shape (..., nb), in ``robot.bodies`` order."""
        b, n = self.batch_shape, self.order
        nb = self._pos.shape[1]
        return BodyMotion._trusted(self._pos.reshape(b + (nb, 3)), self._rot.reshape(b + (nb, 3, 3)),
                                   self._lin.reshape(b + (nb, n, 3)),
                                   self._ang.reshape(b + (nb, n, 3)))

    def cartesian(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Absolute coordinates of all bodies for :meth:`Robot.mechanism`.

        Returns
        -------
        q_abs : ndarray, shape (..., 7 nb)
            ``[r_b, ep_b]`` body after body (Euler parameters scalar first, e0 >= 0).
        x : ndarray, shape (..., nb, n, 6)
            ``x[..., b, k, :] = [r_b^(k+1), omega_local_b^(k)]``: world linear
            derivatives and the plain time derivatives of the body-frame angular
            velocity.
        """
        bm = self.bodies
        q_abs = np.concatenate([bm.position, _rotation_to_ep(bm.rotation)], axis=-1)
        q_abs = q_abs.reshape(self.batch_shape + (7 * bm.position.shape[-2],))
        x = np.concatenate([bm.linear, _angular_to_local(bm.rotation, bm.angular)], axis=-1)
        return q_abs, x

    def __repr__(self) -> str:
        return (f"RobotMotion({self.robot.name!r}, batch_shape={self.batch_shape}, "
                f"order={self.order})")


def _frame_id(model, name):
    # a name may stand for several frames (an MJCF hinge named like its body gives a JOINT and a
    # BODY frame): prefer the link (BODY), then operational, fixed-joint, joint and sensor frames
    import pinocchio as pin

    T = pin.FrameType
    rank = {T.BODY: 0, T.OP_FRAME: 1, T.FIXED_JOINT: 2, T.JOINT: 3, T.SENSOR: 4}
    ids = [i for i, f in enumerate(model.frames) if f.name == name]
    return min(ids, key=lambda i: rank.get(model.frames[i].type, 5))


frame_id = _frame_id   # public within the package (mbkin.robot.loops)


def _body_type():
    import pinocchio as pin

    return pin.FrameType.BODY
