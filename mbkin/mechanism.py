r"""Mechanisms in absolute coordinates: bodies, joints, drivers and sparse constraint assembly.

Body b has coordinates :math:`q_b = [r_b, p_b]` (7: position, world frame, and
unit Euler parameters, scalar first); ``q`` stacks them body by body (7 nb).
Its velocity-level vector is :math:`x_b = [\dot r_b, \omega'_b]` (6, world
linear velocity and body-frame angular velocity) and ``x[b, k]`` holds the
(k+1)-th derivative level :math:`[r_b^{(k+1)}, \omega_b'^{(k)}]`.

The constraints :math:`\Phi(q, t) = 0` (joints and drivers) are differentiated
in time to

.. math:: \Phi_\pi x^{(k)} = \text{rhs}_k(q, x^{(0)}, \dots, x^{(k-1)}, t),
          \qquad k = 1 \dots 4,

with :math:`\Phi_\pi` the Jacobian in the virtual rotations π' (m × 6 nb)
and :math:`\text{rhs}_1 = \nu = -\Phi_t`, :math:`\text{rhs}_2 = \gamma`, then the
jerk- and snap-level right-hand sides. The Euler-parameter form
:math:`\Phi_p = 2 \Phi_\pi G` (m × 7 nb) is available, with the optional
normalisation rows :math:`p_b^T p_b - 1` (Jacobian :math:`2 p_b^T`).

The residual reads the rotation of each body from its normalised Euler
parameters, :math:`A(p / |p|)`, so it is defined (and differentiable) off
the unit sphere too, and its p-gradient is exactly ``jacobian(q, "p")``.

This module is the builder (bodies, joints, drivers) and the facade that checks
the arguments of ``residual``/``jacobian``/``rhs``; the evaluation is
:mod:`mbkin.constraints.assembly` (vectorised per primitive kind over all joints
of that kind, the CSR pattern computed once, values written straight into the
CSR ``data``), the equations :mod:`mbkin.constraints.primitives` (numba kernels
in :mod:`mbkin._kernels.constraints` when numba imports; the numpy code is the
reference, ``MBKIN_NUMBA=0`` selects it), the mirror-branch diagnostics
:mod:`mbkin.constraints.branches`. A joint's way through ``rhs`` is
mechanism → assembly → primitives → kernel. On this project's 2-core machine:
``jacobian`` about 0.4 µs and ``rhs(order 4)`` about 0.3 µs per revolute joint
from 10^3 to 10^4 joints (0.6-0.8 µs at 100).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray

from ._validate import as_array, as_ep, as_rotation, as_scalar, scaled_norm
from .constraints.assembly import Assembly, Pattern
from .constraints.branches import BranchChecks
from .constraints.joints import DRIVABLE, JOINT_ROWS, driver_primitive, joint_primitives
from .constraints.primitives import PRIMITIVES
from .errors import InputError
from .rotation import ep_to_rotation

if TYPE_CHECKING:
    from .models import Model

__all__ = ["Mechanism", "Joint", "GROUND"]

#: A body given by name (``"ground"`` for the fixed frame) or by index.
BodyRef = str | int
#: A driver's motion: polynomial coefficients, or ``f(t, k)`` giving the k-th derivative.
Motion = ArrayLike | Callable[[float, int], float]

GROUND = "ground"
_PERP_TOL = 1e-6  # |cos| allowed between the axes of a universal joint at the initial poses


@dataclass
class Joint:
    """A joint of a :class:`Mechanism` (read-only description).

    Attributes
    ----------
    name : str
    kind : str
        ``"spherical"``, ``"revolute"``, ``"universal"``, ``"cylindrical"``,
        ``"prismatic"``, ``"weld"`` or ``"distance"``.
    body_i, body_j : str
        Body names (``"ground"`` for the fixed frame).
    rows : range
        Rows of the joint's equations in ``residual``/``jacobian``/``rhs``.
    driver_row : int or None
        Row of its driver, if driven.
    point_i, point_j : ndarray, shape (3,)
        The joint's point on body i / body j in that body's frame, [m] (read-only).
    axis_i, axis_j : ndarray, shape (3,), or None
        The joint's unit axis in body i's / body j's frame (read-only); None for
        the kinds without axes (spherical, weld, distance).
    """

    name: str
    kind: str
    body_i: str
    body_j: str
    rows: range
    driver_row: int | None = None
    _params: dict[str, Any] = field(default_factory=dict, repr=False)
    _bodies: tuple[int, int] = field(default=(-1, -1), repr=False)

    def _view(self, key: str) -> NDArray[np.float64]:
        v = self._params[key].view()
        v.flags.writeable = False
        return v

    @property
    def point_i(self) -> NDArray[np.float64]:
        """Point on body i, body-i frame, (3,) [m] (read-only)."""
        return self._view("si")

    @property
    def point_j(self) -> NDArray[np.float64]:
        """Point on body j, body-j frame, (3,) [m] (read-only)."""
        return self._view("sj")

    @property
    def axis_i(self) -> NDArray[np.float64] | None:
        """Unit axis in body i's frame, (3,), or None (spherical, weld, distance)."""
        return self._view("hi") if "hi" in self._params else None

    @property
    def axis_j(self) -> NDArray[np.float64] | None:
        """Unit axis in body j's frame, (3,), or None (spherical, weld, distance)."""
        return self._view("hj") if "hj" in self._params else None


def _time(t: Any) -> float:
    """The time argument ``t`` as a finite float, or InputError naming it."""
    return as_scalar(t, "t", "a finite float time [s]")



def _check_time_function(f: Any, name: str) -> None:
    """A driver's callable must take (t, k): refused here, not at the first analysis step."""
    import inspect

    try:
        sig = inspect.signature(f)
    except (TypeError, ValueError):   # a builtin without a signature: trusted
        return
    try:
        sig.bind(0.0, 0)
    except TypeError:
        raise InputError(f"{name}: expected a callable f(t, k) -> the k-th time derivative at t, "
                         f"got {getattr(f, '__name__', type(f).__name__)}{sig}") from None

class Mechanism:
    """Rigid bodies connected by joints and drivers, in absolute coordinates.

    Examples
    --------
    A pendulum swinging about the world z axis, driven at 1 rad/s::

        m = Mechanism()
        m.add_body("link", position=(0.5, 0, 0))                          # [m]
        m.add_revolute("ground", (0, 0, 0), (0, 0, 1), "link", (-0.5, 0, 0), (0, 0, 1), name="A")
        m.add_driver("A", [0.0, 1.0])                                     # theta = t [rad]
        m.residual(m.q0(), t=0.0)                                         # (6,) zeros

    Attributes
    ----------
    model : Model or None
        The model file this mechanism was read from (:func:`mbkin.load_mechanism` sets
        it): its named points are what :meth:`mbkin.analysis.Solution.point` finds by
        name. None for a mechanism built in code.
    """

    def __init__(self) -> None:
        self._body_names: list[str] = []
        self._r0: list[NDArray[np.float64]] = []
        self._p0: list[NDArray[np.float64]] = []
        self._index: dict[str, int] = {}
        self._joints: dict[str, Joint] = {}
        self._specs: list[tuple[str, dict[str, Any]]] = []   # (primitive kind, spec with row/bi/bj)
        self._labels: list[str] = []                         # one per row
        self._kind_count: dict[str, int] = {}
        self._compiled: Assembly | None = None               # built on first evaluation
        self._branches = BranchChecks()
        self.model: Model | None = None

    # --- model building ----------------------------------------------------------------

    @property
    def n_bodies(self) -> int:
        """Number of moving bodies nb (the ground is not counted)."""
        return len(self._body_names)

    @property
    def body_names(self) -> tuple[str, ...]:
        """Names of the moving bodies, in coordinate order (tuple of str)."""
        return tuple(self._body_names)

    @property
    def joints(self) -> dict[str, Joint]:
        """The joints, ``{name: Joint}`` in the order they were added."""
        return dict(self._joints)

    @property
    def n_constraints(self) -> int:
        """Number of constraint rows m (joints and drivers, no normalisation rows)."""
        return len(self._labels)

    def body_index(self, body: BodyRef) -> int:
        """Index of a body given by name or index; ``"ground"`` gives -1.

        Parameters
        ----------
        body : str or int
            A body name, ``"ground"``, or an index in ``range(n_bodies)`` (returned as is).

        Returns
        -------
        int
            The body's coordinates are ``q[7 i: 7 i + 7]`` and its velocity level
            ``x[i]``; -1 for the ground.
        """
        return self._body(body, "body_index", "body")

    def add_body(self, name: str, position: ArrayLike = (0.0, 0.0, 0.0),
                 ep: ArrayLike = (1.0, 0.0, 0.0, 0.0)) -> int:
        """Add a moving body with its initial pose.

        Parameters
        ----------
        name : str
            Unique, not ``"ground"``.
        position : array-like, shape (3,)
            Initial r, world frame, [m].
        ep : array-like, shape (4,)
            Initial unit Euler parameters ``[e0, e1, e2, e3]`` (body to world).

        Returns
        -------
        int
            The body's index (its coordinates are ``q[7 i: 7 i + 7]``).
        """
        if not isinstance(name, str) or not name:
            raise InputError(f"name: expected a non-empty str for the body, got {name!r}")
        if name == GROUND or name in self._index:
            raise InputError(f"name: body {name!r} already exists"
                             + (" (the fixed frame)" if name == GROUND else ""))
        r = self._exact(position, f"body {name!r}: position", (3,))
        p = as_ep(self._exact(ep, f"body {name!r}: ep", (4,)), f"body {name!r}: ep")
        self._index[name] = len(self._body_names)
        self._body_names.append(name)
        self._r0.append(r.copy())
        self._p0.append(p.copy())
        self._compiled = None
        return self._index[name]

    def add_spherical(self, body_i: BodyRef, point_i: ArrayLike, body_j: BodyRef,
                      point_j: ArrayLike, name: str | None = None) -> str:
        """Spherical joint (3 equations): point_i of body_i coincides with point_j of body_j.

        Parameters
        ----------
        body_i, body_j : str or int
            Body names or indices, or ``"ground"``.
        point_i, point_j : array-like, shape (3,)
            The joint centre in each body's frame, [m].
        name : str, optional
            Joint name (default ``"spherical<k>"``).

        Returns
        -------
        str
            The joint's name.
        """
        return self._add("spherical", name, body_i, point_i, None, body_j, point_j, None)

    def add_revolute(self, body_i: BodyRef, point_i: ArrayLike, axis_i: ArrayLike,
                     body_j: BodyRef, point_j: ArrayLike, axis_j: ArrayLike,
                     name: str | None = None) -> str:
        """Revolute joint (5 equations): spherical + axis_i parallel to axis_j.

        Drivable: the driver sets the angle of body j relative to body i about axis_i.

        Parameters
        ----------
        body_i, body_j : str or int
            Body names or indices, or ``"ground"``.
        point_i, point_j : array-like, shape (3,)
            The joint centre (a point on the hinge axis) in each body's frame, [m].
        axis_i, axis_j : array-like, shape (3,)
            The hinge axis in each body's frame (any non-zero length, unitless).
        name : str, optional
            Joint name (default ``"revolute<k>"``).

        Returns
        -------
        str
            The joint's name.
        """
        return self._add("revolute", name, body_i, point_i, axis_i, body_j, point_j, axis_j)

    def add_universal(self, body_i: BodyRef, point_i: ArrayLike, axis_i: ArrayLike,
                     body_j: BodyRef, point_j: ArrayLike, axis_j: ArrayLike,
                     name: str | None = None) -> str:
        """Universal (Hooke) joint (4 equations): spherical + axis_i ⊥ axis_j.

        The axes must be perpendicular at the bodies' initial poses (to 1e-6 in cos).

        Parameters
        ----------
        body_i, body_j : str or int
            Body names or indices, or ``"ground"``.
        point_i, point_j : array-like, shape (3,)
            The cross's centre in each body's frame, [m].
        axis_i, axis_j : array-like, shape (3,)
            The cross's arms: axis_i in body i's frame, axis_j in body j's frame
            (any non-zero length, unitless).
        name : str, optional
            Joint name (default ``"universal<k>"``).

        Returns
        -------
        str
            The joint's name.
        """
        return self._add("universal", name, body_i, point_i, axis_i, body_j, point_j, axis_j)

    def add_cylindrical(self, body_i: BodyRef, point_i: ArrayLike, axis_i: ArrayLike,
                     body_j: BodyRef, point_j: ArrayLike, axis_j: ArrayLike,
                     name: str | None = None) -> str:
        """Cylindrical joint (4 equations): axes parallel, point_j on the line (point_i, axis_i).

        Parameters
        ----------
        body_i, body_j : str or int
            Body names or indices, or ``"ground"``.
        point_i, point_j : array-like, shape (3,)
            A point on the joint axis in each body's frame, [m].
        axis_i, axis_j : array-like, shape (3,)
            The joint axis in each body's frame (any non-zero length, either sense,
            unitless).
        name : str, optional
            Joint name (default ``"cylindrical<k>"``).

        Returns
        -------
        str
            The joint's name.
        """
        return self._add("cylindrical", name, body_i, point_i, axis_i, body_j, point_j, axis_j)

    def add_prismatic(self, body_i: BodyRef, point_i: ArrayLike, axis_i: ArrayLike,
                     body_j: BodyRef, point_j: ArrayLike, axis_j: ArrayLike,
                     name: str | None = None) -> str:
        """Prismatic (translational) joint (5 equations): cylindrical + no rotation about the axis.

        The relative rotation about the axis is locked at its value at the initial poses.
        Drivable: the driver sets the slide of point_j along axis_i from its initial value.

        Parameters
        ----------
        body_i, body_j : str or int
            Body names or indices, or ``"ground"``.
        point_i, point_j : array-like, shape (3,)
            A point on the sliding axis in each body's frame, [m].
        axis_i, axis_j : array-like, shape (3,)
            The sliding axis in each body's frame (any non-zero length, unitless).
        name : str, optional
            Joint name (default ``"prismatic<k>"``).

        Returns
        -------
        str
            The joint's name.
        """
        return self._add("prismatic", name, body_i, point_i, axis_i, body_j, point_j, axis_j)

    def add_weld(self, body_i: BodyRef, point_i: ArrayLike, body_j: BodyRef, point_j: ArrayLike,
                 name: str | None = None, frame_i: ArrayLike | None = None,
                 frame_j: ArrayLike | None = None) -> str:
        """Weld (fixed) joint (6 equations): points coincide and two body-fixed frames coincide.

        Parameters
        ----------
        body_i, body_j : str or int
            Body names or indices, or ``"ground"``.
        point_i, point_j : array-like, shape (3,)
            The coinciding points in each body's frame, [m].
        name : str, optional
            Joint name (default ``"weld<k>"``).
        frame_i, frame_j : array-like, shape (3, 3), optional
            Rotations fixed in body i and j (columns: the frame's axes in the body
            frame) that must coincide, :math:`A_i F_i = A_j F_j`. Default: identity
            for body i and the relative orientation of the initial poses for body j.

        Returns
        -------
        str
            The joint's name.
        """
        return self._add("weld", name, body_i, point_i, None, body_j, point_j, None,
                         frames=(frame_i, frame_j))

    def add_distance(self, body_i: BodyRef, point_i: ArrayLike, body_j: BodyRef,
                     point_j: ArrayLike, length: float, name: str | None = None) -> str:
        """Distance constraint (1 equation): :math:`|P_j - P_i|^2 - l^2 = 0`.

        Parameters
        ----------
        body_i, body_j : str or int
            Body names or indices, or ``"ground"``.
        point_i, point_j : array-like, shape (3,)
            The points :math:`P_i`, :math:`P_j` in each body's frame, [m].
        length : float
            The distance l > 0 between them, [m].
        name : str, optional
            Joint name (default ``"distance<k>"``).

        Returns
        -------
        str
            The joint's name.
        """
        return self._add("distance", name, body_i, point_i, None, body_j, point_j, None,
                         length=length)

    def add_driver(self, joint_name: str, motion: Motion) -> str:
        """Drive a revolute (angle) or prismatic (slide) joint: one more equation.

        Parameters
        ----------
        joint_name : str
            A revolute or prismatic joint of this mechanism, not yet driven.
        motion : array-like of float, or callable
            Polynomial coefficients ``[c0, c1, ...]`` (value ``sum c_k t^k``), or
            ``f(t, k)`` returning the k-th time derivative (k = 0..4) at t.
            Revolute: angle of body j relative to body i about axis_i, [rad];
            prismatic: slide of point_j along axis_i, [m]; both zero at the
            bodies' initial poses.

        Returns
        -------
        str
            The label of the driver row, ``"<joint>.driver[0]"``.
        """
        j = self._joints.get(joint_name) if isinstance(joint_name, str) else None
        if j is None:
            raise InputError(f"joint_name: unknown joint {joint_name!r}; known joints: "
                             f"{', '.join(self._joints) or '(none)'}")
        if j.kind not in DRIVABLE:
            raise InputError(f"joint_name: joint {j.name!r} is a {j.kind} joint, which cannot "
                             f"take a driver (only {' and '.join(DRIVABLE)} joints can)")
        if j.driver_row is not None:
            raise InputError(f"joint_name: joint {j.name!r} already has a driver "
                             f"(row {j.driver_row})")
        if callable(motion):
            _check_time_function(motion, f"joint {j.name!r}: motion")
        else:
            c = as_array(motion, f"joint {j.name!r}: motion", ())
            if c.ndim != 1 or c.size == 0:
                raise InputError(f"joint {j.name!r}: motion: expected polynomial coefficients "
                                 f"[c0, c1, ...] (1-D, non-empty) or a callable f(t, k), "
                                 f"got shape {c.shape}")
            motion = c.copy()
        bi, bj = j._bodies
        Ai0, ri0 = self._pose0(bi)
        Aj0, rj0 = self._pose0(bj)
        spec = driver_primitive(j.kind, j._params, Ai0, Aj0, ri0, rj0)
        if spec is None:
            raise InputError(f"joint {j.name!r}: axis_j: lies along the driver's reference "
                             "vector at the initial poses; start from poses with the axes parallel")
        kind, s = spec
        row = len(self._labels)
        self._specs.append((kind, {**s, "row": row, "bi": bi, "bj": bj, "motion": motion,
                                   "joint": j.name}))
        self._labels.append(f"{j.name}.driver[0]")
        j.driver_row = row
        self._compiled = None
        return self._labels[-1]

    # --- coordinates -------------------------------------------------------------------

    def _check_driver_range(self, tmax: float, order: int) -> None:
        """Refuse a polynomial driver whose derivatives 0 .. `order` may overflow the float
        range for |t| <= `tmax` (the bound sum_j |c_j| j!/(j-k)! tmax^(j-k) is not finite)."""
        import math

        for _, s in self._specs:
            c = s.get("motion")
            if c is None or callable(c):
                continue
            a = np.abs(np.asarray(c, dtype=float))
            j = np.arange(a.size)
            for k in range(min(order, a.size - 1) + 1):
                fall = np.array([float(math.perm(int(i), k)) for i in j[k:]])
                with np.errstate(over="ignore", invalid="ignore"):
                    bound = float(np.sum(a[k:] * fall * float(tmax) ** (j[k:] - k)))
                if not math.isfinite(bound):
                    raise InputError(f"joint {s['joint']!r}: driver motion: the polynomial's "
                                     f"derivative {k} overflows the float range for |t| up to "
                                     f"{tmax:g} s (coefficients or times too large)")

    def q0(self) -> NDArray[np.float64]:
        """Initial poses of the bodies, as given to :meth:`add_body`.

        Returns
        -------
        ndarray, shape (7 nb,)
            ``[r_0, p_0, r_1, p_1, ...]``: positions (world frame, [m]) and unit Euler
            parameters (body to world, scalar first); empty without bodies.
        """
        if not self._body_names:
            return np.zeros(0)
        return np.concatenate([np.concatenate([r, p]) for r, p in zip(self._r0, self._p0)])

    def integrate(self, q: ArrayLike, dx: ArrayLike) -> NDArray[np.float64]:
        r"""Apply a step ``dx = [dr_b, dpi'_b]`` (6 nb,) to ``q``, keeping the Euler parameters unit.

        .. math:: r \leftarrow r + \delta r, \qquad p \leftarrow p \otimes \exp(\delta\pi'/2)
                  \quad (A \leftarrow A \exp(\widetilde{\delta\pi'}))

        Parameters
        ----------
        q : array-like, shape (7 nb,)
            Coordinates; the Euler parameters are normalised first.
        dx : array-like, shape (6 nb,)
            Per body: the translation :math:`\delta r` (world frame, [m]) and the
            rotation vector :math:`\delta\pi'` (body frame, [rad]).

        Returns
        -------
        ndarray, shape (7 nb,)
            The new coordinates, unit Euler parameters.
        """
        nb = self.n_bodies
        Q = self._q(q).reshape(nb, 7)
        d = as_array(dx, "dx", ())
        if d.shape != (6 * nb,):
            raise InputError(f"dx: expected shape ({6 * nb},) = 6 x {nb} bodies, got {d.shape}")
        return integrate_poses(Q, d.reshape(nb, 6))

    # --- evaluation --------------------------------------------------------------------

    def residual(self, q: ArrayLike, t: float = 0.0, normalize: bool = False
                 ) -> NDArray[np.float64]:
        r"""Constraint residual :math:`\Phi(q, t)`.

        Parameters
        ----------
        q : array-like, shape (7 nb,)
        t : float
            Time, [s] (drivers).
        normalize : bool
            Append the nb Euler-parameter rows :math:`p_b^T p_b - 1` (for the
            7-coordinate form, with ``jacobian(q, "p", normalize=True)``).

        Returns
        -------
        ndarray, shape (m,) or (m + nb,)
        """
        t = _time(t)
        return self._assembly().residual(self._Q(q), t, bool(normalize))

    def jacobian(self, q: ArrayLike, wrt: str = "pi", normalize: bool = False
                 ) -> sp.csr_matrix:
        r"""Constraint Jacobian as a ``scipy.sparse.csr_matrix``.

        Parameters
        ----------
        q : array-like, shape (7 nb,)
        wrt : {"pi", "p"}
            ``"pi"``: coefficient of ``x = [r_dot_b, omega_local_b]`` (m, 6 nb);
            ``"p"``: coefficient of ``[r_dot_b, p_dot_b]`` (m, 7 nb),
            :math:`\Phi_p = 2 \Phi_\pi G(p) / |p|^2 = 2 \Phi_\pi G(p/|p|) / |p|`
            per body (the gradient of the residual, which reads :math:`A(p/|p|)`;
            :math:`2 \Phi_\pi G(p)` on the unit sphere).
        normalize : bool
            ``wrt="p"`` only: append the rows :math:`2 p_b^T` of the
            normalisation constraints (m + nb rows).

        Returns
        -------
        scipy.sparse.csr_matrix
            Its sparsity pattern is fixed for the model (entries that happen to
            vanish are stored as zeros).
        """
        if not isinstance(wrt, str) or wrt not in ("pi", "p"):
            raise InputError(f"wrt: expected 'pi' (virtual rotations) or 'p' (Euler parameters), "
                             f"got {wrt!r}")
        if normalize and wrt != "p":
            raise InputError("normalize: the Euler-parameter normalisation rows exist only in "
                             "the 7-coordinate form; use wrt='p'")
        data, pat = self._jacobian_data(q, wrt, normalize)
        return sp.csr_matrix((data, pat.indices.copy(), pat.indptr.copy()), shape=pat.shape)

    def _jacobian_data(self, q: ArrayLike, wrt: str = "pi", normalize: bool = False
                       ) -> tuple[NDArray[np.float64], Pattern]:
        """CSR ``data`` of :meth:`jacobian` and its fixed pattern (no checks of wrt/normalize).

        Returns ``(data, pattern)``: ``data`` (nnz,) is new at each call; ``pattern.indices``,
        ``pattern.indptr`` and ``pattern.shape`` are the same objects at every call until
        the model changes (read-only: do not modify them), so a caller that keeps a
        symbolic factorisation or a CSR->CSC permutation can reuse it.
        """
        return self._assembly().jacobian_data(self._Q(q), wrt, normalize)

    def rhs(self, q: ArrayLike, x: ArrayLike | None, order: int, t: float = 0.0
            ) -> NDArray[np.float64]:
        r"""Right-hand side of the k-th time derivative of the constraints, k = ``order``.

        .. math:: \Phi_\pi(q)\, x^{(k)} = \text{rhs}_k

        with :math:`x^{(k)}` = ``x[:, k-1].ravel()``; order 1: :math:`\nu = -\Phi_t`,
        2: γ, 3: jerk level, 4: snap level. It is minus the k-th time derivative of
        each primitive with the level k body derivatives set to zero.

        Parameters
        ----------
        q : array-like, shape (7 nb,)
        x : array-like, shape (nb, n, 6), or None for order 1
            ``x[b, l] = [r_b^(l+1), omega_local_b^(l)]``; levels ``:order-1`` are read
            (n >= order - 1).
        order : int
            1 .. 4.
        t : float
            Time, [s].

        Returns
        -------
        ndarray, shape (m,)
        """
        if isinstance(order, bool) or not isinstance(order, (int, np.integer)) \
                or not 1 <= order <= 4:
            raise InputError(f"order: expected 1, 2, 3 or 4, got {order!r}")
        order = int(order)
        t = _time(t)
        nb = self.n_bodies
        xa = None
        if order > 1 or x is not None:
            if x is None:
                raise InputError(f"x: expected shape ({nb}, n, 6) with n >= {order - 1} for "
                                 f"order {order}, got None")
            xa = as_array(x, "x", (None, 6))
            if xa.ndim != 3 or xa.shape[0] != nb or xa.shape[1] < order - 1:
                raise InputError(f"x: expected shape ({nb}, n, 6) with n >= {order - 1} for "
                                 f"order {order}, got {xa.shape}")
        return self._assembly().rhs(self._Q(q), xa, order, t)

    def flipped_joints(self, q: ArrayLike) -> list[tuple[str, str]]:
        r"""Joints whose pose at ``q`` lies on a mirror branch of their equations.

        The dot-1 rows of revolute, cylindrical, prismatic and weld joints
        (:math:`a_i^T a_j = 0`) fix body-fixed vectors up to a sign: their residual
        also vanishes with the axes anti-parallel (revolute, cylindrical,
        prismatic), the slider turned 180° about its axis (prismatic), or the two
        frames of a weld 180° apart about one of their axes (or 120° apart about a
        diagonal). Newton's method may converge to such a pose from a poor guess.
        This check compares, at ``q``, the quantities those rows keep at ±1 with
        their values at the bodies' initial poses (:meth:`q0`, recorded when the
        joint was added):

        - revolute, cylindrical, prismatic: :math:`h_i^T h_j` (world axes);
        - prismatic: :math:`g_i^T m_j`, the lock vectors (``g_i`` ⊥ ``axis_i`` on
          body i, ``m_j`` equal to it at the initial poses);
        - weld: the diagonal of the relative rotation :math:`(A_i F_i)^T A_j F_j`.

        A quantity v with value :math:`v_0` at the initial poses is flipped when
        :math:`\operatorname{sign}(v_0)\, v < \min(1, |v_0|) / 2`: at an assembled
        pose v is ±1 or 0, so this separates the branches, and it never flags
        ``q0`` itself. Quantities with :math:`v_0 = 0` are not checked. Spherical,
        universal (:math:`h_i \perp h_j` is one connected set: the half-turn that
        reverses :math:`h_j` is a real motion of the joint) and distance joints
        have no mirror branch; drivers neither (the angle is measured with atan2).

        Parameters
        ----------
        q : array-like, shape (7 nb,)
            Coordinates, normally an assembled configuration (residual ≈ 0).

        Returns
        -------
        list of (str, str)
            ``(joint name, reason)`` for each flipped joint, in the order the
            joints were added; empty when every joint is on the branch of the
            initial poses. E.g. ``[("W", "frames 180° apart about x")]``.
        """
        st = self._assembly().state(self._Q(q))
        return self._branches.flipped(st.A)

    def constraint_names(self, normalize: bool = False) -> list[str]:
        """One label per row, ``"<joint>.<kind>[k]"``, drivers ``"<joint>.driver[0]"``.

        Parameters
        ----------
        normalize : bool
            Also label the nb Euler-parameter normalisation rows of
            ``residual(..., normalize=True)`` and ``jacobian(..., "p", normalize=True)``:
            they follow as ``"<body>.ep_norm[0]"``.

        Returns
        -------
        list of str
            m labels (m + nb with ``normalize``), in row order.
        """
        names = list(self._labels)
        if normalize:
            names += [f"{b}.ep_norm[0]" for b in self._body_names]
        return names

    def __repr__(self) -> str:
        return (f"Mechanism({self.n_bodies} bodies, {len(self._joints)} joints, "
                f"{self.n_constraints} equations)")

    # --- internals ---------------------------------------------------------------------

    @staticmethod
    def _exact(v: Any, name: str, shape: tuple[int, ...]) -> NDArray[np.float64]:
        a = as_array(v, name, shape)
        if a.shape != shape:
            raise InputError(f"{name}: expected shape {shape}, got {a.shape}")
        return a

    def _body(self, body: BodyRef, joint: str, arg: str) -> int:
        if isinstance(body, str):
            if body == GROUND:
                return -1
            if body in self._index:
                return self._index[body]
        elif isinstance(body, (int, np.integer)) and not isinstance(body, bool):
            if 0 <= body < self.n_bodies:
                return int(body)
        known = ", ".join([GROUND] + self._body_names)
        raise InputError(f"joint {joint!r}: {arg}: unknown body {body!r}; known bodies: {known} "
                         f"(or an index 0..{self.n_bodies - 1})")

    def _pose0(self, b: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        # (A, r) of body b at its initial pose; the ground for b < 0
        if b < 0:
            return np.eye(3), np.zeros(3)
        return ep_to_rotation(self._p0[b]), self._r0[b]

    def _axis(self, v: Any, joint: str, arg: str) -> NDArray[np.float64]:
        if v is None:
            raise InputError(f"joint {joint!r}: {arg}: expected an axis (3 numbers, body frame), "
                             "got None")
        a = self._exact(v, f"joint {joint!r}: {arg}", (3,))
        n = float(scaled_norm(a))   # (1e308, 1e308, 0) is an axis too: no overflow to inf
        if n < 1e-12:
            raise InputError(f"joint {joint!r}: {arg}: expected a non-zero axis, got {a.tolist()}")
        return (a / np.max(np.abs(a))) / (n / np.max(np.abs(a)))

    def _add(self, kind: str, name: str | None, body_i: BodyRef, point_i: ArrayLike,
             axis_i: ArrayLike | None, body_j: BodyRef, point_j: ArrayLike,
             axis_j: ArrayLike | None, frames: tuple[ArrayLike | None, ArrayLike | None] = (None, None),
             length: float | None = None) -> str:
        if name is None:
            k = self._kind_count.get(kind, 0)
            while f"{kind}{k}" in self._joints:
                k += 1
            name = f"{kind}{k}"
        if not isinstance(name, str) or not name:
            raise InputError(f"name: expected a non-empty str for the {kind} joint, got {name!r}")
        if name in self._joints:
            raise InputError(f"name: joint {name!r} already exists")
        bi = self._body(body_i, name, "body_i")
        bj = self._body(body_j, name, "body_j")
        if bi == bj:
            raise InputError(f"joint {name!r}: body_j: expected a body other than body_i, got "
                             f"{body_j!r} on both sides")
        p: dict[str, Any] = {"si": self._exact(point_i, f"joint {name!r}: point_i", (3,)),
                             "sj": self._exact(point_j, f"joint {name!r}: point_j", (3,))}
        Ai0, _ = self._pose0(bi)
        Aj0, _ = self._pose0(bj)
        if kind in ("revolute", "universal", "cylindrical", "prismatic"):
            p["hi"] = self._axis(axis_i, name, "axis_i")
            p["hj"] = self._axis(axis_j, name, "axis_j")
            if kind == "universal":
                cos = float((Ai0 @ p["hi"]) @ (Aj0 @ p["hj"]))
                if abs(cos) > _PERP_TOL:
                    raise InputError(f"joint {name!r}: axis_j: expected perpendicular to axis_i "
                                     f"at the bodies' initial poses, got cos = {cos:.3g}")
        if kind == "weld":
            fi, fj = frames
            p["Ri"] = np.eye(3) if fi is None else as_rotation(
                self._exact(fi, f"joint {name!r}: frame_i", (3, 3)), f"joint {name!r}: frame_i")
            p["Rj"] = (Aj0.T @ Ai0 @ p["Ri"]) if fj is None else as_rotation(
                self._exact(fj, f"joint {name!r}: frame_j", (3, 3)), f"joint {name!r}: frame_j")
        if kind == "distance":
            ln = self._exact(length, f"joint {name!r}: length", ())
            if not ln > 0:
                raise InputError(f"joint {name!r}: length: expected a positive distance [m], "
                                 f"got {float(ln)}")
            p["length"] = float(ln)
        prims = joint_primitives(kind, p, Ai0, Aj0)
        row0 = len(self._labels)
        row = row0
        for pk, spec in prims:
            self._specs.append((pk, {**spec, "row": row, "bi": bi, "bj": bj}))
            row += PRIMITIVES[pk].rows
        assert row - row0 == JOINT_ROWS[kind]
        self._labels += [f"{name}.{kind}[{k}]" for k in range(row - row0)]
        self._joints[name] = Joint(name, kind, GROUND if bi < 0 else self._body_names[bi],
                                   GROUND if bj < 0 else self._body_names[bj],
                                   range(row0, row), None, p, (bi, bj))
        self._kind_count[kind] = self._kind_count.get(kind, 0) + 1
        self._branches.add_joint(name, kind, p, prims, bi, bj, Ai0, Aj0)
        self._compiled = None
        return name

    def _q(self, q: ArrayLike) -> NDArray[np.float64]:
        # q checked: finite, shape (7 nb,)
        nb = self.n_bodies
        a = as_array(q, "q", ())
        if a.shape != (7 * nb,):
            raise InputError(f"q: expected shape ({7 * nb},) = 7 x {nb} bodies "
                             f"[r_b, ep_b], got {a.shape}")
        return a

    def _Q(self, q: ArrayLike) -> NDArray[np.float64]:
        # q checked, as (nb, 7) rows [r_b, ep_b]
        return self._q(q).reshape(self.n_bodies, 7)

    def _assembly(self) -> Assembly:
        # the evaluation engine of the current model, rebuilt after it changed
        if self._compiled is None:
            self._compiled = Assembly(self._body_names, self.n_constraints, self._specs)
        return self._compiled


def integrate_poses(Q: NDArray[np.float64], d: NDArray[np.float64]) -> NDArray[np.float64]:
    r"""Unchecked :meth:`Mechanism.integrate`: poses Q (nb, 7) stepped by d (nb, 6) -> (7 nb,).

    Translations added; rotations by :math:`p \otimes \exp(\delta\pi'/2)`, unit Euler
    parameters (shared with the solver's hot path, :class:`mbkin._solver.Evaluator`).
    """
    th = d[:, 3:]
    a = np.linalg.norm(th, axis=1)
    half = 0.5 * a
    # sin(a/2)/a with its series near 0
    sinc = np.where(a > 1e-8, np.sin(half) / np.where(a > 1e-8, a, 1.0), 0.5 - a * a / 48.0)
    dq0, dqv = np.cos(half), sinc[:, None] * th
    p = Q[:, 3:] / np.linalg.norm(Q[:, 3:], axis=1, keepdims=True)
    p0, pv = p[:, 0], p[:, 1:]
    out = np.empty_like(Q)
    out[:, :3] = Q[:, :3] + d[:, :3]
    out[:, 3] = p0 * dq0 - np.einsum("ni,ni->n", pv, dqv)
    out[:, 4:] = p0[:, None] * dqv + dq0[:, None] * pv + np.cross(pv, dqv)
    return out.ravel()
