r"""Kinematic analysis of mechanisms in absolute coordinates: position by Newton, then velocity to snap.

Position analysis (:func:`assemble`) solves :math:`\Phi(q, t) = 0` by Newton–Raphson in
the virtual rotations π' (Haug): each iteration solves

.. math:: \Phi_\pi(q)\, \delta x = -\Phi(q, t), \qquad
          r_b \leftarrow r_b + \delta r_b, \quad A_b \leftarrow A_b \exp(\widetilde{\delta\pi'_b})

so the Euler parameters stay unit (``Mechanism.integrate``). The derivative levels then
follow from one factorisation of :math:`\Phi_\pi` at the converged configuration
(:func:`analyze`):

.. math:: \Phi_\pi\, x^{(k)} = \text{rhs}_k(q, x^{(1)}, \dots, x^{(k-1)}, t), \qquad k = 1 \dots 4.

Redundant constraints (a planar linkage modelled with revolute joints only gives more
equations than coordinates, yet moves) are found once by the sparse rank-revealing LU of
the Jacobian (:class:`mbkin._rank.RankFactor`, any size); mbkin warns once naming them
(:class:`RedundantConstraintWarning`). Such a system (m > 6 nb rows of full column rank) is
solved at every order by least squares on all rows, through a sparse LU of the normal
matrix :math:`J^T J` (the solution is the exact one when the rows are consistent), and the
residual of every row is checked at every order, so that inconsistent (not merely
redundant) constraints raise. A fully driven mechanism without redundancy has a square
Jacobian, factorised sparsely (SuperLU of J itself) with no dense step. Rows are
equilibrated (scaled to unit max-norm) before factorising, and columns by one scale per
body and unit (its three translation columns, its three rotation columns), so that the
condition estimate sees a single column's collapse at a dead centre.

Small mechanisms (6 nb <= ``mbkin._solver.DENSE_SOLVE_LIMIT`` = 300 coordinates) are
solved on a dense Jacobian: LAPACK LU of the equilibrated J (or of its normal matrix),
the condition estimate read from the factors; with numba, all time steps of
:func:`analyze` run in one compiled call (:mod:`mbkin._kernels.closed`), and a step it
does not pass is repeated here (the errors and messages are this module's). Larger ones
keep the sparse LU. Once Newton meets the tolerance, up to :data:`POLISH_STEPS` = 2 more
steps with the last factorisation (the second only while max |Phi| > :data:`POLISH_FLOOR`
x tol) take the residual from ~tol to rounding level (~1e-15): nearly free, not counted
in the iterations.

Tolerances (documented defaults, overridable per call):

- :data:`TOLERANCE` = 1e-11: Newton stops when :math:`\max_i |\Phi_i| \le` tol (rows in
  [m] for point equations, dimensionless for dot products, [rad] for angle drivers:
  meant for mechanisms sized in metres);
- :data:`MAX_ITERATIONS` = 25 Newton iterations;
- :data:`SINGULAR_RCOND` = 1e-11: a (row- and column-equilibrated) square Jacobian whose
  estimated reciprocal 1-norm condition number is below it is singular (1e-7 for the
  normal-equations path of redundant systems, whose condition number is squared);
- along a motion (:func:`analyze`), a step where the reciprocal condition falls below
  :data:`DROP_RCOND` = 1e-6 and by a factor of more than 1e4 (:data:`DROP_RATIO`) from
  the previous step is singular too: Newton converges only about sqrt(tol) close to an
  isolated singular point, where the condition is finite but collapses;
- a configuration reached by full Newton steps that each halved along one direction
  (at least :data:`LINEAR_STEPS` = 3 in a row, ratios 0.3 .. 0.9: linear convergence, the
  signature of a singular root such as a dead centre, where Newton converges only
  linearly and stops ~sqrt(tol) from it) is singular when its reciprocal condition is
  below :data:`LINEAR_RCOND` = 1e-4 (at a regular root Newton converges quadratically);
- :data:`RANK_RTOL` = 1e-9: size of a pivot of the (row- and column-equilibrated)
  rank-revealing LU below which a row is dependent on the others
  (:data:`mbkin._rank.RANK_TOL`).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import ArrayLike, NDArray

from ._rank import row_scales
from ._solver import DENSE_SOLVE_LIMIT, STRUCTURE, CompiledRun, DenseFactor, Evaluator, halving
from ._validate import as_array, as_count, as_positive, as_scalar
from .errors import (
    AssemblyError,
    InputError,
    MbkinError,
    RedundantConstraintWarning,
    SingularConfigurationError,
)
from .kinematics import BodyMotion, PointMotion, angular_to_world, point_motion
from .rotation import ep_to_rotation

if TYPE_CHECKING:
    from .mechanism import Mechanism

#: ``progress(done, total)``: called by :func:`analyze` after each solved time step.
Progress = Callable[[int, int], None]

__all__ = ["assemble", "analyze", "Solution", "RedundantConstraintWarning",
           "TOLERANCE", "MAX_ITERATIONS", "SINGULAR_RCOND", "DROP_RCOND", "DROP_RATIO",
           "LINEAR_RCOND", "RANK_RTOL"]

TOLERANCE = 1e-11        # max |Phi_i| at convergence
MAX_ITERATIONS = 25      # Newton iterations per position analysis
MAX_ITER_LIMIT = 10 ** 4  # the largest max_iter accepted (10^6 took minutes to give up)
# the largest tol accepted (a residual of centimetres is not assembled), and the bound of
# |times| [s] (t^k of larger times overflow the predictor)
MAX_TOLERANCE, MAX_TIME = 1e-2, 1e12
SINGULAR_RCOND = 1e-11   # reciprocal condition (1-norm, equilibrated) below which J is singular
RANK_RTOL = 1e-9         # equilibrated pivot below which a row is dependent (_rank.RANK_TOL)
DROP_RCOND = 1e-6        # along a motion: singular if rcond falls below this ...
DROP_RATIO = 1e-4        # ... by more than this factor in one time step
LINEAR_RCOND = 1e-4      # singular below this when Newton converged linearly (a singular root)
LINEAR_STEPS = 3         # full Newton steps, each 0.3 .. 0.9 of the last along one direction
POLISH_STEPS = 2         # Newton steps past the tolerance (residual ~tol -> rounding level)
POLISH_FLOOR = 1e-3      # ... the second one only while max |Phi| > POLISH_FLOOR x tol
DENSE_LIMIT = 3000       # largest 6 nb for the dense minimum-norm Newton step
_NAMES_SHOWN = 12
_CHUNK = 64               # compiled steps between two progress reports


def _names_text(names, limit=_NAMES_SHOWN):
    names = list(names)
    more = len(names) - limit
    return ", ".join(names[:limit]) + (f", ... ({more} more)" if more > 0 else "")


class _Factor:
    """Sparse LU of the row- and column-equilibrated Jacobian J (m, n), m >= n.

    Square J: LU of J. More rows than columns (redundant constraints): LU of the normal
    matrix N = Js^T Js, whose solution is the least-squares one, exact for consistent
    right-hand sides, so the redundant rows are used consistently at every order.
    """

    def __init__(self, J):
        J = sp.csr_matrix(J)
        m, n = J.shape
        # row scales 1 / max |J_i.|, then column scales per body and unit (_column_scales)
        dr, counts = row_scales(J)
        data = J.data * np.repeat(dr, counts)
        dc = _column_scales(J.indices, data, n)
        data *= dc[J.indices]
        self.Js = sp.csr_matrix((data, J.indices, J.indptr), shape=(m, n)).tocsc()
        self.dr, self.dc = dr, dc
        self.normal = J.shape[0] != J.shape[1]
        self.JsT = self.Js.T.tocsc() if self.normal else None
        self.M = (self.JsT @ self.Js).tocsc() if self.normal else self.Js
        self.lu = spla.splu(self.M)  # RuntimeError when exactly singular
        d = np.abs(self.lu.U.diagonal())
        if d.size and (not np.all(np.isfinite(d)) or d.min() == 0.0):
            raise RuntimeError("Factor is exactly singular")

    def solve(self, b):
        """x with J x = b (least squares, exact when consistent), b (m,) -> (n,)."""
        rhs = self.dr * b
        if self.normal:
            rhs = self.JsT @ rhs
        return self.dc * self.lu.solve(rhs)

    def rcond(self):
        """Estimated reciprocal 1-norm condition number of the equilibrated J (sqrt of N's)."""
        n = self.M.shape[0]
        if n == 0:
            return 1.0
        if n <= 4:
            norm_inv = np.abs(self.lu.solve(np.eye(n))).sum(axis=0).max()
        else:
            inv = spla.LinearOperator((n, n), matvec=self.lu.solve, dtype=float,
                                      rmatvec=lambda v: self.lu.solve(v, trans="T"))
            norm_inv = spla.onenormest(inv)
        norm = abs(self.M).sum(axis=0).max()
        rc = 1.0 / (norm * norm_inv) if norm_inv > 0 else 0.0
        return math.sqrt(rc) if self.normal else rc


def _column_scales(indices, data, n):
    """Column scales (n,) of the row-scaled J, one per body and unit: 1 / max |(D J)_.j| over
    the three columns of each body's translation [dr] and of its rotation [dpi'].

    A scale per column would hide a singular direction: at a dead centre the one column of
    a crank's rotation about its axis collapses (a single entry ~ sqrt(tol)), and scaling
    that column to unit norm makes the scaled Jacobian look well conditioned. A common
    scale for the three rotation columns of a body is invariant under a rotation of the
    body frame and still makes the analysis independent of the length unit.
    """
    cmax = np.zeros(n)
    np.maximum.at(cmax, indices, np.abs(data))
    if n % 3 == 0 and n:
        cmax = np.repeat(cmax.reshape(-1, 3).max(axis=1), 3)
    return 1.0 / np.where(cmax > 0, cmax, 1.0)


def _rank_revealing(J, m=None):
    """Rank-revealing sparse LU of J (:class:`mbkin._rank.RankFactor`, joint rows pivoting
    before driver rows, as :func:`mbkin.mobility` does): (rank, dependent rows, sorted)."""
    if J.shape[0] == 0:
        return 0, np.zeros(0, int)
    from ._mobility import rank_factor

    F = rank_factor(m, J)
    return F.rank, F.dependent_rows


def _free_motions_text(m):
    """'; free motions at the initial poses: ...' from :func:`mbkin.mobility` ('' if it fails)."""
    try:
        from ._mobility import mobility

        rep = mobility(m)
    except Exception:  # the message must not hide the error it explains
        return ""
    free = [f[len("undriven: "):] for f in rep.free_motions if f.startswith("undriven: ")]
    return (f"; free motions at the initial poses ({rep.undriven}): "
            + "; ".join(free[:6]) + (" ..." if len(free) > 6 else "")) if free else ""


class _Solver:
    """Factorisations, Newton iterations and derivative levels for one mechanism."""

    def __init__(self, m, tol=TOLERANCE, max_iter=MAX_ITERATIONS):
        _check_mechanism(m)
        self.m = m
        self.names = list(m.constraint_names())
        self.nrows = len(self.names)
        self.n = 6 * m.n_bodies
        self.tol = float(tol)
        self.max_iter = int(max_iter)
        self.redundant = np.zeros(0, dtype=int)   # rows found dependent (reported, kept)
        self.structured = False                   # redundancy checked at an assembled q
        self.rcond = None                         # of the last accepted factorisation
        self.dense = self.n <= DENSE_SOLVE_LIMIT   # LAPACK on a dense Jacobian
        self.ev = Evaluator(m, self.dense)
        if self.nrows < self.n:
            raise MbkinError(
                f"the mechanism is not fully driven: {self.nrows} constraint equations (joints "
                f"and drivers) for {self.n} coordinates (6 x {m.n_bodies} bodies), so at least "
                f"{self.n - self.nrows} degree(s) of freedom remain; add drivers (Mechanism."
                "add_driver) until the mechanism cannot move" + _free_motions_text(m))

    # -- linear algebra -------------------------------------------------------------------

    def factor(self, J):
        """DenseFactor (dense J) or _Factor (sparse J) of J, or None when exactly singular."""
        try:
            return _Factor(J) if sp.issparse(J) else DenseFactor(J)
        except RuntimeError:
            return None

    def newton_step(self, J, phi, F=None):
        """(dx, F): the Newton correction dx (6 nb,) from J and the residual phi, and the
        factorisation of J it used (None for the minimum-norm step of a singular J)."""
        if F is None:
            F = self.factor(J)
        if F is not None:
            dx = F.solve(-phi)
            if np.all(np.isfinite(dx)):
                return dx, F
        # exactly singular (a loop that cannot close, a singular point): minimum-norm step
        if self.n > DENSE_LIMIT:  # a basic step (0 on the free columns), any size
            from ._mobility import rank_factor

            return rank_factor(self.m, J).solve(-phi)[0], None
        A = J.toarray() if sp.issparse(J) else np.array(J)
        dx, *_ = sla.lstsq(A, -phi, lapack_driver="gelsd", cond=RANK_RTOL)
        return dx, None

    def factor_checked(self, J, t, prev_rcond=None, linear=False, q=None):
        """Factor J at an assembled configuration; detect redundancy once; raise when singular.

        Singular: the estimated reciprocal condition is below the limit; or Newton
        converged linearly (`linear`, :func:`mbkin._solver.halving`) to a configuration whose
        reciprocal condition is below :data:`LINEAR_RCOND`; or (along a motion,
        `prev_rcond` given) it fell below :data:`DROP_RCOND` by a factor of more than
        :data:`DROP_RATIO` in one step: Newton lands only ~sqrt(tol) close to an
        isolated singular point, so the condition there is finite but collapses.
        """
        m, n = J.shape
        if not self.structured:
            self.structure(J, t, stacklevel=5, q=q)
        F = self.factor(J)
        limit = SINGULAR_RCOND if m == n else max(SINGULAR_RCOND, 1e-7)
        rc = F.rcond() if F is not None else 0.0
        if rc < limit or (linear and rc < LINEAR_RCOND):
            raise self._singular(J, t, None, rc, linear, q=q)
        if prev_rcond is not None and rc < DROP_RCOND and rc < DROP_RATIO * prev_rcond:
            raise self._singular(J, t, None, rc, q=q)
        self.rcond = rc
        return F

    def structure(self, J, t, stacklevel=4, q=None, reuse=False):
        """Once, at the first assembled configuration: find the redundant rows of J (more
        rows than coordinates; the sparse rank-revealing LU), warn naming them, raise when J is
        rank-deficient. J: the Jacobian (m, 6 nb) at the configuration q, or a function
        returning it (called only when needed).

        With `reuse` (J already passed the condition test: full column rank), the rows
        found by an earlier analysis of the same model (:data:`mbkin._solver.STRUCTURE`)
        are taken again instead of a new rank-revealing LU (some 0.9 ms on the four-bar)."""
        m, n = self.nrows, self.n
        self.structured = True
        if m > n:
            jac = J if callable(J) else (lambda: J)
            asm = self.ev.asm
            found = STRUCTURE.get(asm) if reuse and asm is not None else None
            if found is None:
                found = _rank_revealing(jac(), self.m)
            rank, drop = found
            if rank < n:
                raise self._singular(jac(), t, rank, q=q)
            if asm is not None:
                STRUCTURE[asm] = (rank, drop)
            self.redundant = drop
            warnings.warn(
                f"{len(drop)} redundant constraint row(s) ({m} equations of rank {rank} on "
                f"{n} coordinates): {_names_text(self.names[i] for i in drop)}; the "
                "mechanism is analysed with all rows by least squares (exact for "
                "consistent constraints), and every order is checked for consistency",
                RedundantConstraintWarning, stacklevel=stacklevel)

    def _singular(self, J, t, rank, rc=None, linear=False, q=None):
        from ._mobility import deficiency

        m, n = J.shape
        names, motions, found = deficiency(self.m, J, q, t)
        if rank is None and found is not None and found < n:
            rank = found
        when = f" at t = {t:.9g} s" if t is not None else ""
        if rank is not None and rank < n:
            rank_text = f"rank {rank} < {n} coordinates"
            dof = n - rank
        else:
            rank_text = "numerically: reciprocal condition " + (f"{rc:.2g}" if rc else "0")
            if linear:
                rank_text += (", and Newton converged only linearly, the steps halving along "
                              "one direction")
            dof = 1
        msg = (f"singular configuration{when}: the constraint Jacobian is rank-deficient "
               f"({rank_text}); the configuration is singular (a dead centre, a change "
               f"point) or {dof} degree(s) of freedom are not driven"
               + (f"; rows involved: {_names_text(names)}" if names else "")
               + (f"; free motion(s): {'; '.join(motions)}" if motions else ""))
        return SingularConfigurationError(msg, constraints=names, time=t)

    # -- position -------------------------------------------------------------------------

    def newton(self, q, t, F=None):
        """Newton iterations from q; F: a factorisation to reuse (chord steps) while it converges.

        Returns (q, iterations, linear, max |Phi(q)|): `linear` is True when the last full
        Newton steps converged linearly towards a singular root (:func:`mbkin._solver.halving`). Raises
        AssemblyError when it does not converge.

        Once ``max |Phi| <= tol``, one more step with the last factorisation (the chord
        one, or that of the last full step; at a start that already meets the tolerance, a
        fresh one) takes the residual from ~tol to rounding level: nearly free (one solve,
        one residual), it is kept when it does not increase the residual and not counted
        in the iterations.
        """
        ev = self.ev
        phi = ev.residual(q, t)
        norm = float(np.max(np.abs(phi))) if phi.size else 0.0
        it = 0
        steps: list[NDArray[np.float64]] = []   # the last full Newton steps, in a row (a chord step clears them)
        last = F                                # the factorisation of the last step
        while norm > self.tol:
            if it >= self.max_iter or not math.isfinite(norm):
                raise self._not_converged(q, t, phi, it)
            if F is not None:
                dx = F.solve(-phi)
                steps = []
            else:
                dx, last = self.newton_step(ev.jacobian(q), phi)
                steps = steps[-(LINEAR_STEPS - 1):] + [dx]
            q = ev.integrate(q, dx)
            phi = ev.residual(q, t)
            new = float(np.max(np.abs(phi)))
            if F is not None and not new <= 0.25 * norm:
                F = None  # the chord (previous Jacobian) converges too slowly: full Newton
            norm = new
            it += 1
        if phi.size and math.isfinite(norm):
            q, norm = self.polish(q, t, phi, norm, last)
        flips = ev.flipped(q)
        if flips:
            raise self._mirror_branch(q, t, flips, norm, it)
        return q, it, halving(steps, LINEAR_STEPS), norm

    def polish(self, q, t, phi, norm, G=None):
        """Up to :data:`POLISH_STEPS` Newton steps past the tolerance with the factorisation
        G (a fresh one when None): (q, max |Phi(q)|). A step is kept when it lowers the
        residual; the next is taken only when it at least halved it and the residual is
        still above :data:`POLISH_FLOOR` x tol."""
        ev = self.ev
        if G is None:
            G = self.factor(ev.jacobian(q))
            if G is None:
                return q, norm
        for _ in range(POLISH_STEPS):
            q1 = ev.integrate(q, G.solve(-phi))
            phi1 = ev.residual(q1, t)
            new = float(np.max(np.abs(phi1)))
            if not new <= norm:
                break
            q, phi, norm, old = q1, phi1, new, norm
            if not new <= 0.5 * old or new <= POLISH_FLOOR * self.tol:
                break
        return q, norm

    def _mirror_branch(self, q, t, flips, norm, it):
        # the dot-1 rows also vanish on discrete mirror poses (axes anti-parallel, a weld
        # turned half a turn): a root of Phi that is not the joint modelled
        what = "; ".join(f"{name}: {reason}" for name, reason in flips)
        return AssemblyError(
            f"position analysis at t = {t:.9g} s converged to a mirror branch of "
            f"{len(flips)} joint(s), where the residual vanishes too but the joint is not the "
            f"one modelled ({what}); start from a guess nearer the intended pose",
            residual_norm=norm, iterations=it, worst=[name for name, _ in flips])

    def _not_converged(self, q, t, phi, it):
        a = np.abs(phi)
        a = np.where(np.isfinite(a), a, np.inf)
        worst = [self.names[i] for i in np.argsort(-a)[:5]]
        norm = float(np.max(a)) if a.size else 0.0
        return AssemblyError(
            f"position analysis did not converge at t = {t:.9g} s: max |Phi| = {norm:.3g} "
            f"after {it} Newton iterations (tolerance {self.tol:g}); worst rows: "
            f"{', '.join(worst)}. The constraints may be impossible to satisfy (a link too "
            "short to close the loop, a driver beyond reach, contradictory constraints) or "
            "the initial guess too far", residual_norm=norm, iterations=it, worst=worst)

    def _inconsistent(self, res, t, order):
        a = np.abs(res)
        idx = np.argsort(-a)
        worst = [self.names[i] for i in idx[:5]]
        level = ("position", "velocity", "acceleration", "jerk", "snap")[order]
        return AssemblyError(
            f"inconsistent constraints at t = {t:.9g} s ({level} level): rows "
            f"{', '.join(worst)} cannot hold together (violated by up to {float(a.max()):.3g}); "
            "the constraints are contradictory, not merely redundant",
            residual_norm=float(a.max()), iterations=0, worst=worst)

    # -- derivative levels ----------------------------------------------------------------

    def derivatives(self, q, J, F, t, order):
        """x (nb, order, 6) from the factorisation F of J at q: velocity .. snap."""
        nb = self.m.n_bodies
        x = np.zeros((nb, order, 6))
        for k in range(1, order + 1):
            b = self.ev.rhs(q, x[:, :k - 1] if k > 1 else None, k, t)
            xk = F.solve(b)
            x[:, k - 1] = xk.reshape(nb, 6)
            if F.normal:  # redundant rows: the least-squares solution must satisfy all rows
                res = J @ xk - b
                scale = 1.0 + float(np.max(np.abs(b))) + float(np.max(np.abs(xk)))
                if float(np.max(np.abs(res))) > 1e-8 * scale:
                    raise self._inconsistent(res, t, k)
        return x


def _check_newton_args(tol, max_iter):
    """The public Newton settings: tol a finite real in (0, 1e-2], max_iter an integer in
    1 .. 10^4."""
    return (as_positive(tol, "tol", maximum=MAX_TOLERANCE),
            as_count(max_iter, "max_iter", 1, MAX_ITER_LIMIT))


def _check_mechanism(m):
    for attr in ("residual", "jacobian", "rhs", "integrate", "q0", "constraint_names", "n_bodies"):
        if not hasattr(m, attr):
            raise InputError(f"m: expected a mbkin.Mechanism, got {type(m).__name__} "
                             f"(no attribute {attr!r})")


def _q_start(m, q_guess, name="q_guess"):
    """The starting configuration: m.q0(), or q_guess checked, its Euler parameters normalised."""
    if q_guess is None:
        return np.asarray(m.q0(), dtype=float)
    q = as_array(q_guess, name, ())
    nb = m.n_bodies
    if q.shape != (7 * nb,):
        raise InputError(f"{name}: expected shape ({7 * nb},) = 7 x {nb} "
                         f"bodies [r_b, ep_b], got {q.shape}")
    ep = q.reshape(nb, 7)[:, 3:]
    big = np.max(np.abs(ep), axis=1) if nb else np.zeros(0)
    with np.errstate(invalid="ignore", divide="ignore"):   # scaled: 1e200 entries do not overflow
        norm = big * np.linalg.norm(ep / np.where(big > 0, big, 1.0)[:, None], axis=1)
    bad = np.flatnonzero(~(norm > 1e-12))
    if bad.size:
        b = int(bad[0])
        raise InputError(f"{name}: the Euler parameters of body {m.body_names[b]!r} (entries "
                         f"{7 * b + 3}..{7 * b + 6}) are {ep[b].tolist()}, of norm "
                         f"{norm[b]:.3g}: expected a rotation (non-zero [e0, e1, e2, e3], "
                         "normalised here)")
    q = q.copy()
    q.reshape(nb, 7)[:, 3:] = (ep / big[:, None]) / (norm / big)[:, None]
    return q


def _solve_position(solver, q, t, F=None, prev_rcond=None):
    """Newton (with one polishing step), then the checked factorisation at the solution.

    Returns (q, iterations, J, F, max |Phi(q)|): J and its factors F at q.
    """
    q, it, linear, norm = solver.newton(q, t, F)
    J = solver.ev.jacobian(q)
    return q, it, J, solver.factor_checked(J, t, prev_rcond, linear, q=q), norm


def assemble(m: Mechanism, q_guess: ArrayLike | None = None, t: float = 0.0, *,
             tol: float = TOLERANCE, max_iter: int = MAX_ITERATIONS) -> NDArray[np.float64]:
    r"""Position analysis: the configuration q with :math:`\Phi(q, t) = 0`, by Newton–Raphson.

    Newton iterations in the virtual rotations π' (:math:`\Phi_\pi \delta x = -\Phi`,
    rotations updated by :math:`A \leftarrow A \exp(\widetilde{\delta\pi'})`, so the Euler
    parameters stay unit), on a sparse LU of the Jacobian. Redundant rows are detected
    (sparse rank-revealing LU) and reported by a :class:`RedundantConstraintWarning`; the
    system is then solved in the least-squares sense on all rows (exact when consistent).

    Parameters
    ----------
    m : Mechanism
        A fully driven mechanism (as many independent equations as 6 nb).
    q_guess : array-like, shape (7 nb,), optional
        Starting configuration ``[r_b, ep_b]`` (default ``m.q0()``, the initial poses);
        each body's Euler parameters are normalised (a zero ``ep_b`` is refused).
    t : float
        Time of the drivers, [s].
    tol : float
        Convergence: ``max |Phi_i| <= tol`` (default :data:`TOLERANCE` = 1e-11; at most
        1e-2).
    max_iter : int
        Newton iteration limit (default :data:`MAX_ITERATIONS` = 25; at most 10^4).

    Returns
    -------
    ndarray, shape (7 nb,)
        The assembled configuration, unit Euler parameters.

    Raises
    ------
    InputError
        `q_guess` of the wrong length, not finite, or with a zero ``ep_b`` (names the body).
    AssemblyError
        Newton did not converge (carries ``residual_norm``, ``iterations`` and the
        ``worst`` constraint names), or the constraints contradict each other.
    SingularConfigurationError
        The Jacobian at the solution is rank-deficient (names the rows involved).
    MbkinError
        The mechanism is not fully driven (fewer equations than coordinates).
    """
    t = as_scalar(t, "t")
    tol, max_iter = _check_newton_args(tol, max_iter)
    getattr(m, "_check_driver_range", lambda *_: None)(abs(t), 0)   # polynomials overflowing
    solver = _Solver(m, tol, max_iter)
    if solver.n == 0:   # no bodies: nothing to assemble (LAPACK refuses a 0 x 0 matrix)
        return _q_start(m, q_guess)
    q, _, _, _, _ = _solve_position(solver, _q_start(m, q_guess), t)
    return q


def analyze(m: Mechanism, times: ArrayLike, order: int = 4, *, q0: ArrayLike | None = None,
            tol: float = TOLERANCE, max_iter: int = MAX_ITERATIONS,
            progress: Progress | None = None) -> Solution:
    r"""Kinematic analysis over time: positions, then velocity, acceleration, jerk and snap.

    At each time the position is found by Newton, warm-started by a predictor from the
    steps before: Taylor from the previous step's position and ``order`` derivative levels,
    plus one order from the backward difference of the top level; at order 0, Lagrange
    extrapolation through the last four positions. The Jacobian at the
    converged configuration is factorised once and gives every derivative level
    :math:`\Phi_\pi x^{(k)} = \text{rhs}_k`, k = 1 .. `order`. While it converges fast,
    Newton reuses the previous step's factorisation (chord iterations), so a step costs
    one factorisation.

    Parameters
    ----------
    m : Mechanism
        A fully driven mechanism.
    times : array-like, shape (T,)
        Strictly increasing times, [s], within +-1e12 s.
    order : int
        Derivative levels carried, 0 .. 4 (4: to snap).
    q0 : array-like, shape (7 nb,), optional
        Starting guess at ``times[0]`` (default ``m.q0()``), checked as `q_guess` of
        :func:`assemble`.
    tol, max_iter :
        As in :func:`assemble`.
    progress : callable ``progress(done, total)``, optional
        Called after each solved time step with the number of steps done and T (e.g.
        to drive a progress bar; ``mbkin analyze`` passes a tqdm bar). None (or False):
        no reporting. The analysis itself prints nothing.

    Returns
    -------
    Solution

    Raises
    ------
    AssemblyError
        Newton did not converge at some time (the message gives the time).
    SingularConfigurationError
        The mechanism reaches a singular configuration (the time is in the message and in
        ``error.time``).

    Examples
    --------
    A progress bar from tqdm::

        from tqdm import tqdm
        with tqdm(total=len(times), unit="step") as bar:
            sol = analyze(m, times, progress=lambda done, total: bar.update(1))
    """
    t_arr = as_array(times, "times", ())
    tol, max_iter = _check_newton_args(tol, max_iter)
    if t_arr.ndim != 1 or t_arr.size == 0:
        raise InputError(f"times: expected a non-empty 1-D array of times [s], got shape "
                         f"{t_arr.shape}")
    if t_arr.size > 1 and not np.all(np.diff(t_arr) > 0):
        raise InputError("times: expected strictly increasing times")
    if np.max(np.abs(t_arr)) > MAX_TIME:
        raise InputError(f"times: expected times within +-{MAX_TIME:g} s, got "
                         f"{float(np.max(np.abs(t_arr))):.3g}")
    getattr(m, "_check_driver_range", lambda *_: None)(   # a polynomial overflowing over the times
        float(np.max(np.abs(t_arr))), order if isinstance(order, int) else 4)
    if isinstance(order, bool) or not isinstance(order, (int, np.integer)) or not 0 <= order <= 4:
        raise InputError(f"order: expected an integer 0 .. 4 (4: to snap), got {order!r}")
    order = int(order)
    if progress is False:
        progress = None
    if progress is not None and not callable(progress):
        raise InputError(f"progress: expected a callable progress(done, total) or None, got "
                         f"{progress!r} (for a bar, pass e.g. a tqdm bar's update: see the "
                         "docstring)")
    solver = _Solver(m, tol, max_iter)
    nb, T = m.n_bodies, t_arr.size
    Q = np.empty((T, 7 * nb))
    X = np.empty((T, nb, order, 6))
    res = np.empty(T)
    its = np.empty(T, dtype=int)
    rcs = np.empty(T)
    q = _q_start(m, q0, "q0")
    F = None
    x = np.zeros((nb, order, 6))
    fast = CompiledRun.make(m, order) if solver.dense else None
    limits = (SINGULAR_RCOND if solver.nrows == solver.n else max(SINGULAR_RCOND, 1e-7),
              LINEAR_RCOND, DROP_RCOND, DROP_RATIO)
    i = 0
    while i < T:
        if fast is not None:
            # the compiled dense path: many steps per call; a step it does not pass is
            # repeated below on the reference path (which raises with the full message)
            stop = T if progress is None else min(T, i + _CHUNK)
            status, j = fast.run(t_arr, i, stop, order, solver.tol, solver.max_iter,
                                 POLISH_STEPS, POLISH_FLOOR * solver.tol, limits, q,
                                 rcs[i - 1] if i else None, Q, X, res, its, rcs)
            if j > 0 and not solver.structured:   # the redundancy check and its warning
                solver.structure(lambda: solver.ev.jacobian(Q[0]), float(t_arr[0]),
                                 stacklevel=3, q=Q[0], reuse=True)
            if progress is not None:
                for k in range(i, j):
                    progress(k + 1, T)
            if j > i:
                q, x, i = Q[j - 1], X[j - 1], j
                solver.rcond = float(rcs[j - 1])
                F = None
            if status == 0:
                continue
        t = float(t_arr[i])
        if i:
            q = solver.ev.predict(t_arr, i, Q, X)
        q, it, J, F, res[i] = _solve_position(solver, q, t, F, solver.rcond if i else None)
        x = solver.derivatives(q, J, F, t, order)
        Q[i], X[i], its[i], rcs[i] = q, x, it, solver.rcond
        if fast is not None:
            fast.set_chord(J)
        i += 1
        if progress is not None:
            progress(i, T)
    return Solution(m, t_arr.copy(), Q, X, res, its,
                    [solver.names[i] for i in solver.redundant])


class Solution:
    """Result of :func:`analyze`: positions and derivative levels of every body over time.

    Attributes
    ----------
    times : ndarray, shape (T,)
        [s].
    q : ndarray, shape (T, 7 nb)
        ``[r_b, ep_b]`` per body.
    x : ndarray, shape (T, nb, order, 6)
        ``x[:, b, k] = [r_b^(k+1), omega_local_b^(k)]`` (world linear, body-frame angular).
    residual : ndarray, shape (T,)
        max |Phi_i| of all rows (joints and drivers) at the solution.
    iterations : ndarray of int, shape (T,)
        Newton iterations at each time.
    redundant : list of str
        Names of constraint rows found redundant (dependent on the others; empty when none).
    order : int
    body_names : tuple of str
    mechanism : Mechanism
    """

    def __init__(self, mechanism: Mechanism, times: NDArray[np.float64], q: NDArray[np.float64],
                 x: NDArray[np.float64], residual: NDArray[np.float64],
                 iterations: NDArray[np.int_], redundant: Sequence[str] = ()) -> None:
        self.mechanism = mechanism
        self.times, self.q, self.x = times, q, x
        self.residual, self.iterations = residual, iterations
        self.redundant = list(redundant)
        self.body_names = tuple(mechanism.body_names)

    @property
    def order(self) -> int:
        """Derivative levels carried by ``x``: 1 velocity … 4 snap."""
        return self.x.shape[2]

    def __len__(self) -> int:
        return self.times.size

    def __repr__(self) -> str:
        return (f"Solution({len(self)} times {self.times[0]:g}..{self.times[-1]:g} s, "
                f"{len(self.body_names)} bodies, order {self.order})")

    def _index(self, name: str | int) -> int:
        if isinstance(name, (int, np.integer)) and not isinstance(name, bool) \
                and 0 <= name < len(self.body_names):
            return int(name)
        if name == "ground":
            return -1
        if name in self.body_names:
            return self.body_names.index(name)
        raise InputError(f"body: unknown body {name!r}; bodies: "
                         f"{', '.join(('ground',) + self.body_names)}")

    def body(self, name: str | int) -> BodyMotion:
        """Motion of a body over time (BodyMotion of batch shape (T,), world frame).

        Parameters
        ----------
        name : str or int
            Body name or index (``"ground"``: the fixed frame).

        Returns
        -------
        BodyMotion
            position (T, 3) [m]; rotation (T, 3, 3); linear (T, order, 3) [m/s^k];
            angular (T, order, 3) world [rad/s^k], converted from the body-frame
            levels ``omega_local^(k)`` (:func:`mbkin.angular_to_world`).
        """
        b = self._index(name)
        T, n = len(self), self.order
        # fresh, writable arrays of one batch shape (T,): the trusted constructor
        if b < 0:
            z = np.zeros((T, n, 3))
            return BodyMotion._trusted(np.zeros((T, 3)), np.broadcast_to(np.eye(3), (T, 3, 3)).copy(),
                                       z, z.copy())
        r = self.q[:, 7 * b:7 * b + 3]
        A = ep_to_rotation(self.q[:, 7 * b + 3:7 * b + 7])          # (T, 3, 3)
        lin = self.x[:, b, :, :3]
        ang = angular_to_world(A, self.x[:, b, :, 3:])
        return BodyMotion._trusted(r.copy(), A, lin.copy(), ang)

    def point(self, body: str | int, s_local: ArrayLike | None = None) -> PointMotion:
        """Motion of a point fixed in a body over time.

        Parameters
        ----------
        body : str or int
            Body name or index, or, with `s_local` omitted, the name of a named point of
            the model file the mechanism came from.
        s_local : array-like, shape (3,), optional
            The point in the body frame, [m].

        Returns
        -------
        PointMotion
            position (T, 3) [m], derivatives (T, order, 3) [m/s^k], world frame.
        """
        if s_local is None:
            pts = self.points()
            if not isinstance(body, str) or body not in pts:
                raise InputError(f"s_local: missing; {body!r} is not a named point of the model"
                                 + (f" (named points: {', '.join(pts)})" if pts else ""))
            body, s_local = pts[str(body)]
        s = as_array(s_local, "s_local", (3,))
        bm = self.body(body)
        return point_motion(bm, s)

    def points(self) -> dict[str, tuple[str, NDArray[np.float64]]]:
        """Named points of the model file, ``{name: (body, s_local)}`` (empty without a model).

        They come from :attr:`Mechanism.model <mbkin.Mechanism>`, set by
        :func:`mbkin.load_mechanism`.
        """
        model = self.mechanism.model
        if model is None:
            return {}
        return {n: (p.body, p.s_local) for n, p in model.points.items()}
