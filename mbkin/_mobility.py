r"""Mobility of a mechanism: Grübler–Kutzbach count, numerical degrees of freedom, redundant rows,
free motions and singularity at a configuration (:func:`mobility`).

With :math:`J_j` the Jacobian of the joint rows and :math:`J_a = [J_j; J_d]` that of the
joint and driver rows (n columns: :math:`[\dot r_b, \omega'_b]` per body for a
:class:`~mbkin.Mechanism`, the tangent velocity for a closure in joint coordinates):

- Grübler–Kutzbach count :math:`n - m_j` (6 per body minus the rows of each joint);
- degrees of freedom :math:`n - \operatorname{rank} J_j(q)`, undriven ones
  :math:`n - \operatorname{rank} J_a(q)`;
- redundant rows: the rows left without a pivot by the rank-revealing LU of
  :math:`J_a` (:class:`mbkin._rank.RankFactor`; joint rows pivot before driver rows,
  so a driver is named only when it is dependent on the joints, i.e. cannot act):
  a minimal set whose removal leaves the rank unchanged;
- free motions: a local basis of :math:`\ker J_a` (the undriven motions), then, for each
  independent driver, the motion it drives (the basic solution of
  :math:`J_a x = e_d`), each told body by body as a rotation about an axis (world and
  body frame) through a point, a translation, or a screw;
- singular: :math:`J_a(q)` has a lower rank than at a nearby configuration
  :math:`q'` of the joints' constraint manifold (a random step of 10^-3 along
  :math:`\ker J_j(q)`, closed again by Newton's method). A change point (a
  parallelogram with its links aligned) or a dead centre of the driven joint loses
  rank there only; a mechanism that merely lacks drivers, or is redundant by design
  (a planar loop of revolutes), has the same rank at q and q'. The rows involved are
  the dependencies of q that do not hold at q'.

The rank decisions are those of :class:`~mbkin._rank.RankFactor` (equilibrated rows and
columns, pivots below :data:`~mbkin._rank.RANK_TOL` are zero), so the counts hold at a
configuration that satisfies the constraints to about that tolerance.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike

from ._motion_text import describe as _describe
from ._rank import RANK_TOL, RankFactor
from ._validate import as_scalar
from .errors import InputError

__all__ = ["mobility", "MobilityReport"]

PERTURBATION = 1e-3      # relative step along ker J_j for the singularity test
CLOSE_TOL = 1e-12        # Newton closes the perturbed configuration to this (x the size)
DENSE_STEP = 3000        # up to this many coordinates, Newton closes q' by minimum-norm steps
DESCRIBED = 24           # free motions described in full (the others are counted)
_SHOWN_ROWS = 12


@dataclass
class MobilityReport:
    """What :func:`mobility` found (see the module docstring).

    Attributes
    ----------
    gruebler : int
        Grübler–Kutzbach count: coordinates minus joint rows (drivers excluded).
    dof : int
        Numerical degrees of freedom at q (joints only).
    undriven : int
        Degrees of freedom left with the drivers.
    redundant : list of str
        Names of a minimal set of rows whose removal leaves the rank unchanged.
    free_motions : list of str
        The undriven motions first, then one per independent driver (the motion it drives);
        ``dof`` entries (at most :data:`DESCRIBED` described, the rest summed up in one line).
    singular : bool
        The driven system loses rank at q (a change point, a dead centre).
    singular_rows, singular_bodies : list of str
        Rows and bodies involved in the rank loss (empty when not singular).
    n_coordinates, n_joint_rows, n_driver_rows, rank_joints, rank_driven : int
    residual : float
        max |Phi| of all rows at q (0 when the object has no residual).
    q : ndarray
        The configuration analysed.
    """

    gruebler: int
    dof: int
    undriven: int
    redundant: list
    free_motions: list
    singular: bool
    singular_rows: list = field(default_factory=list)
    singular_bodies: list = field(default_factory=list)
    n_coordinates: int = 0
    n_joint_rows: int = 0
    n_driver_rows: int = 0
    rank_joints: int = 0
    rank_driven: int = 0
    residual: float | None = 0.0
    q: np.ndarray | None = field(default=None, repr=False)
    title: str = ""
    note: str = ""

    @property
    def fully_driven(self) -> bool:
        """True when no degree of freedom is left undriven and q is not singular."""
        return self.undriven == 0 and not self.singular

    def __str__(self) -> str:
        n, mj, md = self.n_coordinates, self.n_joint_rows, self.n_driver_rows
        lines = [f"mobility of {self.title}" if self.title else "mobility",
                 f"  coordinates          {n}",
                 f"  equations            {mj} joint + {md} driver"
                 + (f"  (max |Phi| at q = {self.residual:.2g})" if self.residual is not None else ""),
                 f"  Grübler–Kutzbach     {self.gruebler} = {n} - {mj}",
                 f"  degrees of freedom   {self.dof} (joint rows of rank {self.rank_joints})",
                 f"  undriven             {self.undriven} (all rows of rank {self.rank_driven})",
                 f"  redundant rows       {len(self.redundant)}"
                 + (f": {_names(self.redundant)}" if self.redundant else "")]
        if self.free_motions:
            lines.append(f"  free motions ({self.dof}):")
            lines += [f"    {k + 1}. {t}" for k, t in enumerate(self.free_motions)]
        if self.singular:
            lines.append("  singular             yes: the driven system loses rank at q")
            if self.singular_rows:
                lines.append(f"    rows involved: {_names(self.singular_rows)}")
            if self.singular_bodies:
                lines.append(f"    bodies involved: {', '.join(self.singular_bodies)}")
        else:
            lines.append("  singular             no")
        if self.note:
            lines.append(f"  note: {self.note}")
        verdict = ("fully driven, not singular" if self.fully_driven else
                   ", ".join(filter(None, [f"{self.undriven} undriven degree(s) of freedom"
                                           if self.undriven else "",
                                           "singular at q" if self.singular else ""])))
        lines.append(f"  verdict: {verdict}")
        return "\n".join(lines)


def _names(names, limit=_SHOWN_ROWS):
    names = list(names)
    more = len(names) - limit
    return ", ".join(names[:limit]) + (f", ... ({more} more)" if more > 0 else "")


# --- the constrained system, whatever it is --------------------------------------------

class _System:
    """Uniform view of a Mechanism or of an object following the closure protocol."""

    def __init__(self, obj):
        self.obj = obj
        self.is_mechanism = all(hasattr(obj, a) for a in ("add_body", "joints", "body_names",
                                                          "n_bodies", "integrate"))
        if not (hasattr(obj, "jacobian") and hasattr(obj, "constraint_names")):
            raise InputError(f"m: expected a mbkin.Mechanism or an object with jacobian(q) and "
                             f"constraint_names() (e.g. robot.closure(...)), got "
                             f"{type(obj).__name__}")
        names = list(obj.constraint_names())
        if self.is_mechanism:
            driver_rows = sorted(j.driver_row for j in obj.joints.values()
                                 if j.driver_row is not None)
            self.n = 6 * obj.n_bodies
            self.names = names
            is_driver = np.zeros(len(names), dtype=bool)
            is_driver[driver_rows] = True
            self.joint_rows = np.flatnonzero(~is_driver)
            self.driver_rows = np.flatnonzero(is_driver)
            nb = obj.n_bodies
            self.groups = np.repeat(np.arange(nb), 6)
            self.units = np.repeat(np.arange(2 * nb), 3)
            self.title = repr(obj)
            self._row_bodies = None                 # row -> bodies, on first use
        else:
            self.names = list(names)
            self.joint_rows = np.arange(len(names))
            self._dnames = []
            if hasattr(obj, "driver_rows"):
                self.driver_rows = None  # filled per q (the protocol gives them with q)
            else:
                self.driver_rows = np.zeros(0, np.intp)
            self.n = None
            self.groups = (np.asarray(obj.column_groups()) if hasattr(obj, "column_groups")
                           else None)
            self.units = None
            self.title = type(obj).__name__
            self._row_bodies = {}
        self._points = None                         # (q, R, r, joint points) of the last call

    @property
    def row_bodies(self):
        """{row: [body names]} of a Mechanism's joints and drivers (built on first use)."""
        if self._row_bodies is None:
            self._row_bodies = {}
            for j in self.obj.joints.values():
                bodies = [b for b in (j.body_i, j.body_j) if b != "ground"]
                for r in [*j.rows] + ([] if j.driver_row is None else [j.driver_row]):
                    self._row_bodies[r] = bodies
        return self._row_bodies

    # rows: all rows (joints then drivers for a closure)
    def default_q(self):
        if hasattr(self.obj, "q0"):
            return np.asarray(self.obj.q0(), dtype=float)
        raise InputError(f"q: expected a configuration; {type(self.obj).__name__} has no q0()")

    def jacobian(self, q):
        """(all rows J (m, n) csr, names)"""
        if self.is_mechanism:
            return sp.csr_matrix(self.obj.jacobian(q, "pi")), self.names
        J = self.obj.jacobian(q)
        J = sp.csr_matrix(J, dtype=float)
        names = list(self.names)
        if hasattr(self.obj, "driver_rows"):
            dnames, D = self.obj.driver_rows(q)
            D = sp.csr_matrix(D, dtype=float)
            J = sp.vstack([J, D], format="csr")
            names += list(dnames)
            self.driver_rows = np.arange(len(self.names), len(self.names) + D.shape[0])
        self.n = J.shape[1]
        self.all_names = names
        return J, names

    def residual(self, q, t, rows=None):
        if self.is_mechanism:
            r = self.obj.residual(q, t)
        elif hasattr(self.obj, "residual"):
            r = np.asarray(self.obj.residual(q), dtype=float)
        else:
            return None
        return r if rows is None else r[rows]

    def integrate(self, q, dx):
        if self.is_mechanism or hasattr(self.obj, "integrate"):
            return self.obj.integrate(q, dx)
        return q + dx

    def check_q(self, q):
        a = np.asarray(q, dtype=float)
        if self.is_mechanism:
            nb = self.obj.n_bodies
            if a.shape != (7 * nb,) or not np.all(np.isfinite(a)):
                raise InputError(f"q: expected shape ({7 * nb},) = 7 x {nb} bodies [r_b, ep_b], "
                                 f"finite, got shape {a.shape}")
            return a.copy()
        if a.ndim != 1 or not np.all(np.isfinite(a)):
            raise InputError(f"q: expected a finite 1-D configuration, got shape {a.shape}")
        return a.copy()

    # bodies: names, rotations (nb,3,3), positions (nb,3), twists of a direction x
    def bodies(self, q):
        if self.is_mechanism:
            from .rotation import ep_to_rotation_unchecked

            Q = q.reshape(-1, 7)
            return (list(self.obj.body_names), ep_to_rotation_unchecked(Q[:, 3:]),
                    Q[:, :3].copy())
        if hasattr(self.obj, "motion_bodies"):
            names, R, r, Jb = self.obj.motion_bodies(q)
            self._Jb = np.asarray(Jb, dtype=float)
            return list(names), np.asarray(R, float), np.asarray(r, float)
        return None

    def twists(self, x, R):
        """(nb, 3) linear velocity of each body origin (world), (nb, 3) angular (world)."""
        if self.is_mechanism:
            X = x.reshape(-1, 6)
            return X[:, :3], np.einsum("bij,bj->bi", R, X[:, 3:])
        T = np.einsum("bkv,v->bk", self._Jb, x)
        return T[:, :3], T[:, 3:]

    def joint_points(self, q, R, r):
        """{body name: [(joint name, world point)]}, kept for the last (q, R, r)."""
        c = self._points
        if c is not None and all(x is y for x, y in zip(c, (q, R, r))):
            return c[3]
        out: dict = {}
        if self.is_mechanism:
            joints, names = list(self.obj.joints.values()), self.obj.body_names
            # both ends of every joint at once (Joint._params: the points without a view each)
            b = np.array([j._bodies for j in joints], dtype=np.intp).reshape(-1)
            S = np.array([(j._params["si"], j._params["sj"]) for j in joints]).reshape(-1, 3)
            on = np.flatnonzero(b >= 0)                      # ground ends are not listed
            P = r[b[on]] + np.einsum("kij,kj->ki", R[b[on]], S[on])
            jn, bl = [j.name for j in joints], b.tolist()
            for k, p in zip(on.tolist(), list(P)):
                out.setdefault(names[bl[k]], []).append((jn[k >> 1], p))
        elif hasattr(self.obj, "joint_points"):
            out = {b: [(n, np.asarray(p, float)) for n, p in v]
                   for b, v in self.obj.joint_points(q).items()}
        self._points = (q, R, r, out)
        return out

    def size(self, q, R=None, r=None):
        """A characteristic length of the mechanism [m]: its extent (bodies and joint points)."""
        if R is None:
            return 1.0
        pts = [p for v in self.joint_points(q, R, r).values() for _, p in v]
        P = np.concatenate([np.reshape(r, (-1, 3)), np.reshape(pts, (-1, 3))])
        ext = float(np.max(np.ptp(P, axis=0))) if P.shape[0] > 1 else 0.0
        return ext if ext > 1e-9 else 1.0


def _factor(system, J, rows, tol=RANK_TOL):
    # joint rows pivot first: a driver is then dependent exactly when it cannot act
    prio = None
    if system.driver_rows is not None and system.driver_rows.size:
        prio = np.ones(len(rows))
        prio[np.isin(rows, system.driver_rows)] = 0.0
    return RankFactor(J[rows], groups=system.groups, units=system.units, priority=prio, tol=tol)


# --- the analysis --------------------------------------------------------------------------

def _close(system, q, t, rows, L, max_iter=6, hold=None):
    """Newton (basic steps) from q onto residual[rows] = 0; None when it does not converge.

    `hold`: a column whose coordinate the steps keep (an extra unit row), so that Newton
    does not slide back along the direction it was moved to a singular point.
    """
    tol = CLOSE_TOL * max(1.0, L)
    for _ in range(max_iter):
        r = system.residual(q, t, rows)
        if r is None:
            return None
        if float(np.max(np.abs(r), initial=0.0)) <= tol:
            return q
        J, _ = system.jacobian(q)
        A, b = J[rows], -r
        if hold is not None:
            A = sp.vstack([A, sp.csr_matrix(([1.0], ([0], [hold])), shape=(1, J.shape[1]))],
                          format="csr")
            b = np.append(b, 0.0)
        if J.shape[1] <= DENSE_STEP:   # the minimum-norm step: robust with many free columns
            dx = np.linalg.lstsq(A.toarray(), b, rcond=1e-10)[0]
        else:                          # a basic step of the sparse factorisation, any size
            dx, _ = RankFactor(A, groups=system.groups, units=system.units).solve(b)
        if not np.all(np.isfinite(dx)):
            return None
        q = system.integrate(q, dx)
    r = system.residual(q, t, rows)
    return q if float(np.max(np.abs(r), initial=0.0)) <= tol else None


def mobility(m: Any, q: ArrayLike | None = None, t: float = 0.0) -> MobilityReport:
    """Mobility report of a mechanism at a configuration.

    Parameters
    ----------
    m : Mechanism, or an object with ``jacobian(q)`` and ``constraint_names()``
        (e.g. ``robot.closure(...)``; the optional members it may offer are listed in
        the notes of issue 16: ``residual``, ``q0``, ``integrate``, ``driver_rows``,
        ``motion_bodies``, ``joint_points``, ``column_groups``).
    q : array-like, shape (7 nb,), optional
        Configuration; default the initial poses ``m.q0()``, closed first by Newton's
        method on all rows (joints and drivers at `t`) when they do not satisfy them.
    t : float
        Time of the drivers, [s].

    Returns
    -------
    MobilityReport
        ``str(report)`` is the text ``mbkin check`` prints.
    """
    system = _System(m)
    t = as_scalar(t, "t", "a finite real time [s]")
    note = ""
    if q is None:
        q = system.check_q(system.default_q())
        r = system.residual(q, t)
        if r is not None and r.size and float(np.max(np.abs(r))) > 1e-10:
            J, _ = system.jacobian(q)
            closed = _close(system, q, t, np.arange(J.shape[0]), 1.0, max_iter=25)
            if closed is not None:
                q = closed
                note = "the initial poses were closed by Newton's method before the analysis"
    else:
        q = system.check_q(q)

    J, names = system.jacobian(q)
    n = J.shape[1]
    jr = system.joint_rows
    dr = system.driver_rows
    allrows = np.arange(J.shape[0])
    Fj = _factor(system, J, jr)
    dof = n - Fj.rank
    fast = _drivers_on_null_space(J, jr, dr, Fj, dof)
    Fa: Any = _factor(system, J, allrows) if fast is None else None
    rank_driven = Fa.rank if fast is None else fast.total_rank
    undriven = n - rank_driven
    res = system.residual(q, t)
    residual = float(np.max(np.abs(res), initial=0.0)) if res is not None else None

    bodies = system.bodies(q)
    L = system.size(q, *(bodies[1:] if bodies else (None, None)))
    points = system.joint_points(q, bodies[1], bodies[2]) if bodies else {}

    # singularity: the rank of the driven system at a nearby configuration of the joints
    singular, srows, sbodies = False, [], []
    if undriven > 0 and dof > 0:
        rng = np.random.default_rng(0)
        x = Fj.null_vectors(coefficients=rng.standard_normal(Fj.free_cols.size))[:, 0]
        scale = _motion_size(system, x, bodies, L)
        q2 = None
        if scale > 0 and system.residual(q, t) is not None:
            units = np.abs(x) / np.where(_is_translation(system, n), L, 1.0)
            q2 = _close(system, system.integrate(q, PERTURBATION * x / scale), t, jr, L,
                        hold=int(np.argmax(units)))
        if q2 is not None:
            J2, _ = system.jacobian(q2)
            Fa2 = _factor(system, J2, allrows)
            singular = Fa2.rank > Fa.rank
            if singular:
                srows, sbodies = _involved(system, Fa, Fa2, names, allrows)
        else:
            singular = Fa.rank - Fj.rank < len(dr)
            if not note:
                note = "the singularity test could not leave q along the joints' motions"

    # the undriven motions, then one per independent driver
    texts = []
    if fast is None:
        shown = min(Fa.free_cols.size, DESCRIBED)
        if shown:
            X = Fa.null_vectors(np.arange(shown))
            texts += ["undriven: " + _describe(system, X[:, k], bodies, q, L, points)
                      for k in range(shown)]
        drivers = set(dr.tolist())
        piv_drivers = [int(i) for i in Fa.pivot_rows
                       if int(i) in drivers][:max(0, Fa.rank - Fj.rank)]
        for i in piv_drivers[:max(0, DESCRIBED - shown)]:
            e = np.zeros(J.shape[0])
            e[i] = 1.0
            x, _ = Fa.solve(e)
            texts.append(f"driven by {names[i]}: " + _describe(system, x, bodies, q, L, points))
        dependent = Fa.dependent_rows
    else:
        for k in fast.pivot_rows[:DESCRIBED]:           # x = X_j c with D X_j c = e_k
            e = np.zeros(dr.size)
            e[k] = 1.0
            x = fast.X @ fast.solve(e)[0]
            texts.append(f"driven by {names[dr[k]]}: "
                         + _describe(system, x, bodies, q, L, points))
        dependent = np.sort(np.concatenate([jr[Fj.dependent_rows], dr[fast.dependent_rows]]))
    left = dof - len(texts)
    if left > 0:
        texts.append(f"... and {left} more free motion(s), not described")

    return MobilityReport(
        gruebler=int(n - jr.size), dof=int(dof), undriven=int(undriven),
        redundant=[names[i] for i in dependent.tolist()], free_motions=texts,
        singular=bool(singular), singular_rows=srows, singular_bodies=sbodies,
        n_coordinates=int(n), n_joint_rows=int(jr.size), n_driver_rows=int(len(dr)),
        rank_joints=int(Fj.rank), rank_driven=int(rank_driven), residual=residual,
        q=np.asarray(q, dtype=float),
        title=system.title, note=note)


FAST_DOF = 200   # up to this many dof, the drivers are ranked on ker J_j (one big factorisation)


def _drivers_on_null_space(J, jr, dr, Fj, dof):
    r"""The drivers restricted to :math:`\ker J_j`, when that makes the system fully driven.

    :math:`\operatorname{rank}[J_j; D] = \operatorname{rank} J_j + \operatorname{rank}(D X_j)`
    with :math:`X_j` a basis of :math:`\ker J_j` (n x dof): so for few degrees of freedom a
    small factorisation of :math:`D X_j` (k x dof) replaces the one of all rows. Returns
    that RankFactor (with ``X`` = X_j attached) when it has full column rank (fully
    driven: nothing else to analyse), else None (the caller factors all rows).
    """
    if dr.size == 0 or dof == 0 or dof > FAST_DOF:
        return None
    X = Fj.null_vectors()
    D = J[dr]
    S = np.asarray(D @ X)
    # an entry that is rounding against |D_k| |X_j| is zero (a driver that cannot act at a
    # dead centre): the factorisation equilibrates each row, which would blow it up to 1
    size = np.sqrt(np.asarray(D.multiply(D).sum(axis=1)).ravel())[:, None] * np.linalg.norm(X, axis=0)
    S[np.abs(S) <= RANK_TOL * size] = 0.0
    F = RankFactor(sp.csr_matrix(S))
    if F.rank < dof:
        return None
    F.X = X
    F.total_rank = Fj.rank + F.rank
    return F


def _is_translation(system, n):
    """(n,) bool: the columns that are translations [m] (Mechanism: 3 of each body's 6)."""
    if system.is_mechanism:
        return (np.arange(n) % 6) < 3
    return np.zeros(n, dtype=bool)


def _motion_size(system, x, bodies, L):
    if bodies is None:
        return float(np.abs(x).max()) if x.size else 0.0
    v, w = system.twists(x, bodies[1])
    return float(max(np.abs(v).max() / L, np.abs(w).max())) if v.size else 0.0


def _involved(system, Fa, Fa2, names, rows, limit=400):
    """Rows (and their bodies) of the dependencies at q that have no counterpart at q2.

    The left null space of J at q (basic vectors of its dependent rows) minus its part
    along the left null space at q2 (which moves with the configuration, by O(step)):
    what is left, of dimension rank(q2) - rank(q), is the dependency the singularity
    added; its largest entries name the rows.
    """
    dep, dep2 = Fa.dependent_rows, Fa2.dependent_rows
    extra = dep.size - dep2.size
    if extra <= 0:
        return [], []
    involved = {}
    if dep.size <= limit:
        W = Fa.left_null_vectors(dep)
        W /= np.linalg.norm(W, axis=0, keepdims=True)
        if dep2.size:
            Q2, _ = np.linalg.qr(Fa2.left_null_vectors(dep2))
            W = W - Q2 @ (Q2.T @ W)
        U, _, _ = np.linalg.svd(W, full_matrices=False)
        wt = np.sqrt((U[:, :extra] ** 2).sum(axis=1))
        for i in np.flatnonzero(wt > 1e-3 * wt.max()):
            involved[int(i)] = float(wt[i])
    else:  # too many dependencies to compare: the dependent drivers at least
        for i in dep:
            if int(rows[i]) in set(system.driver_rows.tolist()):
                involved[int(i)] = 1.0
    order = sorted(involved, key=lambda i: -involved[i])
    srows = [names[rows[i]] for i in order]
    sbodies = []
    for i in order:
        for b in system.row_bodies.get(int(rows[i]), []):
            if b not in sbodies:
                sbodies.append(b)
    return srows, sbodies


# --- for the messages of assemble / analyze (public within the package) -----------------

def rank_factor(m, J, tol=RANK_TOL):
    """RankFactor of a Mechanism's J (all rows, 6 nb columns): body groups, joint rows first."""
    J = sp.csr_matrix(J)
    n = J.shape[1]
    prio = None
    joints = getattr(m, "joints", None)
    if joints:
        drivers = [j.driver_row for j in joints.values() if j.driver_row is not None]
        if drivers:
            prio = np.ones(J.shape[0])
            prio[drivers] = 0.0
    return RankFactor(J, groups=np.arange(n) // 6, units=np.arange(n) // 3, priority=prio,
                      tol=tol)


def deficiency(m, J, q, t):
    """(rows involved, free motions, rank or None) of a rank-deficient J of a Mechanism at q.

    The mobility report at q when it finds the rank loss (exactly singular or undriven);
    else (a configuration Newton left ~sqrt(tol) from a singular point) the rank-revealing
    LU with looser tolerances, until a free direction appears. Never raises.
    """
    try:
        n = J.shape[1]
        if q is not None:
            rep = mobility(m, q, t)
            motions = [f[len("undriven: "):] for f in rep.free_motions
                       if f.startswith("undriven: ")]
            if rep.rank_driven < n:
                return (rep.singular_rows if rep.singular else []), motions, rep.rank_driven
        system = _System(m)
        rows, F = _near_dependencies(system, sp.csr_matrix(J), list(m.constraint_names()), n)
        if F is None:
            return [], [], None
        motions = []
        if q is not None:
            qq = system.check_q(q)
            bodies = system.bodies(qq)
            L = system.size(qq, bodies[1], bodies[2])
            points = system.joint_points(qq, bodies[1], bodies[2])
            X = F.null_vectors(np.arange(min(F.free_cols.size, 6)))
            motions = [_describe(system, X[:, k], bodies, qq, L, points) for k in range(X.shape[1])]
        return rows, motions, None
    except Exception:  # the message must not hide the error it explains
        return [], [], None


def _near_dependencies(system, J, names, rank):
    """(rows, F): the rows of the approximate dependencies of J (all rows), and the
    rank-revealing LU that finds them: the first of looser tolerances (1e-7, 1e-5, 1e-3)
    whose rank falls below `rank`, its dependencies that do not hold to RANK_TOL (a
    configuration Newton left ~sqrt(tol) from a singular point); ([], None) if none does."""
    allrows = np.arange(J.shape[0])
    for tol in (1e-7, 1e-5, 1e-3):
        F = _factor(system, J, allrows, tol)
        if F.rank < rank:
            break
    else:
        return [], None
    dep = F.dependent_rows
    W = F.left_null_vectors(dep[:400])
    err = np.abs(J.T @ W).max(axis=0) / np.maximum(np.abs(W).max(axis=0), 1e-300)
    near = np.flatnonzero(err > 1e3 * RANK_TOL) if W.size else np.zeros(0, int)
    involved: dict[int, float] = {}
    for k in (near if near.size else range(W.shape[1])):
        w = np.abs(W[:, k])
        for i in np.flatnonzero(w > 1e-4 * w.max()):
            involved[int(i)] = max(involved.get(int(i), 0.0), float(w[i] / w.max()))
    return [names[i] for i in sorted(involved, key=lambda i: -involved[i])], F


# --- for the messages of a closure (robot.closure: its warnings and singular errors) -------

def describe_motion(m: Any, q: ArrayLike, x: ArrayLike) -> str:
    """The report's text of a motion direction x (n,) of m at q: body by body, rotation axes
    in world and body frames, a rod's spin as a rotation about its own axis."""
    system = _System(m)
    qq = system.check_q(q)
    bodies = system.bodies(qq)
    L = system.size(qq, *(bodies[1:] if bodies else (None, None)))
    points = system.joint_points(qq, bodies[1], bodies[2]) if bodies else {}
    return _describe(system, np.asarray(x, dtype=float), bodies, qq, L, points)


def singular_rows(m: Any, q: ArrayLike, rank: int) -> list:
    """Rows (joint and driver names) involved where all rows of m at q have a rank below
    `rank` (the rank away from singular points): the report's singular rows when it finds q
    singular, else the approximate dependencies of the rank-revealing LU (looser
    tolerances). Never raises ([] when nothing is found)."""
    try:
        rep = mobility(m, q)
        if rep.singular and rep.singular_rows:
            return list(rep.singular_rows)
        system = _System(m)
        J, names = system.jacobian(system.check_q(q))
        return _near_dependencies(system, J, names, rank)[0]
    except Exception:  # the message must not hide the error it explains
        return []
