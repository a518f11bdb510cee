r"""The dense path of the closed-loop solver (private): LAPACK factors and unchecked evaluation.

For a small mechanism (:data:`DENSE_SOLVE_LIMIT` coordinates or fewer) every Newton step and
derivative level of :mod:`mbkin.analysis` works on a dense Jacobian:

- :class:`Evaluator`: the constraint functions of a :class:`~mbkin.mechanism.Mechanism`
  without its argument checks (the solver's own arrays are trusted): residual, the Jacobian
  in π' written into one preallocated dense array (the CSR values of the assembly's fixed
  pattern scattered by a precomputed flat index), the right-hand sides and the update of
  the coordinates;
- :class:`DenseFactor`: the row- and column-equilibrated Jacobian factorised by LAPACK
  (``dgetrf``), solved with the same factors at every order (``dgetrs``), its reciprocal
  1-norm condition number read from the factorisation (``dgecon``). A redundant system
  (more rows than coordinates) is solved by least squares on all rows through the LU of
  the normal matrix :math:`J_s^T J_s`, as the sparse path does.

- :class:`CompiledRun`: the mechanism packed for the compiled kernel
  :func:`mbkin._kernels.closed.run` (all time steps in one call); the pack is made once
  per assembly, and so is the redundancy found by the rank-revealing LU
  (:data:`STRUCTURE`), so that a repeated :func:`mbkin.analyze` of the same model costs
  its time steps, not its set-up.

The sparse path (:class:`mbkin.analysis._Factor`) stays for large mechanisms.
"""

from __future__ import annotations

import math
import weakref
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import lapack

from .mechanism import integrate_poses

__all__ = ["DENSE_SOLVE_LIMIT", "DenseFactor", "Evaluator", "CompiledRun", "column_scales",
           "halving", "STRUCTURE"]

#: Largest number of coordinates 6 nb solved densely. Measured on driven revolute chains
#: (analyze, compiled, CPU time per step): dense / sparse 42 / 1681 µs at 30 coordinates,
#: 964 / 2521 at 240, 2344 / 2662 at 360, 4742 / 3083 at 480.
DENSE_SOLVE_LIMIT = 300

_getrf, _getrs, _gecon = lapack.dgetrf, lapack.dgetrs, lapack.dgecon

#: Per assembly (the evaluation engine of one version of a mechanism's model, rebuilt when
#: the model changes): the redundancy found by the rank-revealing LU at its first assembled
#: configuration, ``(rank, dependent rows)``, reused by later analyses whose first step
#: passed the condition test (a full column rank: the same number of redundant rows).
STRUCTURE: weakref.WeakKeyDictionary[Any, tuple[int, NDArray[np.int_]]] = \
    weakref.WeakKeyDictionary()
_PACKS: weakref.WeakKeyDictionary[Any, tuple[Any, ...]] = weakref.WeakKeyDictionary()


def column_scales(A: NDArray[np.float64]) -> NDArray[np.float64]:
    """Column scales (n,) of a row-scaled dense J: 1 / max |A_.j| over each body's three
    translation columns and its three rotation columns (see ``analysis._column_scales``)."""
    n = A.shape[1]
    cmax = np.abs(A).max(axis=0) if A.shape[0] else np.zeros(n)
    if n % 3 == 0 and n:
        cmax = np.repeat(cmax.reshape(-1, 3).max(axis=1), 3)
    return 1.0 / np.where(cmax > 0, cmax, 1.0)


class DenseFactor:
    """LAPACK LU of the row- and column-equilibrated dense Jacobian J (m, n), m >= n.

    Square J: LU of J. More rows (redundant constraints): LU of :math:`N = J_s^T J_s`, whose
    solution is the least-squares one (exact for consistent right-hand sides). Raises
    RuntimeError when a pivot is exactly zero (as the sparse factor does).
    """

    __slots__ = ("dr", "dc", "normal", "Js", "lu", "piv", "_rc")

    def __init__(self, J: NDArray[np.float64]) -> None:
        m, n = J.shape
        rmax = np.abs(J).max(axis=1) if n else np.zeros(m)
        dr = 1.0 / np.where(rmax > 0, rmax, 1.0)
        Js = J * dr[:, None]
        dc = column_scales(Js)
        Js *= dc
        self.dr, self.dc, self.Js = dr, dc, Js
        self.normal = m != n
        M = Js.T @ Js if self.normal else Js
        lu, piv, info = _getrf(M)
        if info > 0 or not np.all(np.isfinite(lu)):
            raise RuntimeError("Factor is exactly singular")
        self.lu, self.piv = lu, piv
        self._rc: float | None = None
        if n:
            anorm = float(np.abs(M).sum(axis=0).max())
            rc, _ = _gecon(lu, anorm, norm="1")
            self._rc = float(rc)

    def solve(self, b: NDArray[np.float64]) -> NDArray[np.float64]:
        """x with J x = b (least squares, exact when consistent), b (m,) -> (n,)."""
        rhs = self.dr * b
        if self.normal:
            rhs = self.Js.T @ rhs
        x, _ = _getrs(self.lu, self.piv, rhs)
        return self.dc * x

    def rcond(self) -> float:
        """LAPACK's estimate of the reciprocal 1-norm condition number of the equilibrated J
        (the square root of the normal matrix's for a redundant system)."""
        if self._rc is None:
            return 1.0
        return math.sqrt(self._rc) if self.normal else self._rc


class Evaluator:
    """The constraint functions of a mechanism, unchecked, for the solver's own arrays.

    Parameters
    ----------
    m : Mechanism
        A :class:`mbkin.Mechanism` (its assembly is used directly), or any object with
        ``residual``, ``jacobian``, ``rhs``, ``integrate`` and ``flipped_joints`` (then
        those public methods are called).
    dense : bool
        ``jacobian`` returns a dense array (one buffer, rewritten at each call: copy it to
        keep it) instead of a ``scipy.sparse`` matrix.
    """

    def __init__(self, m: Any, dense: bool) -> None:
        from .mechanism import Mechanism

        self.m = m
        self.dense = dense
        self.nb = int(m.n_bodies)
        self.asm = m._assembly() if isinstance(m, Mechanism) else None
        self._flat: NDArray[np.intp] | None = None
        self._J: NDArray[np.float64] | None = None

    def residual(self, q: NDArray[np.float64], t: float) -> NDArray[np.float64]:
        """Φ(q, t) (m,)."""
        if self.asm is None:
            return np.asarray(self.m.residual(q, t), dtype=float)
        return self.asm.residual(q.reshape(self.nb, 7), t)

    def jacobian(self, q: NDArray[np.float64]) -> Any:
        """:math:`\\Phi_\\pi` at q: dense (m, 6 nb) when `dense` (a reused buffer), else CSR."""
        if self.asm is None:
            J = self.m.jacobian(q, "pi")
            return J.toarray() if self.dense else J
        if not self.dense:
            return self.m.jacobian(q, "pi")
        data, pat = self.asm.jacobian_data(q.reshape(self.nb, 7), "pi")
        if self._flat is None:
            m, n = pat.shape
            rows = np.repeat(np.arange(m), np.diff(pat.indptr))
            self._flat = rows * n + pat.indices
            self._J = np.zeros((m, n))
        J = self._J
        assert J is not None
        J.ravel()[self._flat] = data
        return J

    def rhs(self, q: NDArray[np.float64], x: NDArray[np.float64] | None, k: int,
            t: float) -> NDArray[np.float64]:
        """rhs_k (m,) from the levels ``x[:, :k-1]`` (nb, n, 6)."""
        if self.asm is None:
            return np.asarray(self.m.rhs(q, x, k, t), dtype=float)
        return self.asm.rhs(q.reshape(self.nb, 7), x, k, t)

    def integrate(self, q: NDArray[np.float64], dx: NDArray[np.float64]) -> NDArray[np.float64]:
        """q (+) dx: translations added, rotations by exp(δπ'), unit Euler parameters."""
        if self.asm is None:
            return np.asarray(self.m.integrate(q, dx), dtype=float)
        return integrate_poses(q.reshape(self.nb, 7), dx.reshape(self.nb, 6))

    def predict(self, times: NDArray[np.float64], i: int, Q: NDArray[np.float64],
                X: NDArray[np.float64]) -> NDArray[np.float64]:
        """The starting guess (7 nb,) at ``times[i]`` from the steps solved before it.

        Q (T, 7 nb) and X (T, nb, order, 6): the positions and levels of the steps < i.
        With levels (order n >= 1), Taylor from step i - 1: r += sum_k h^(k+1)/(k+1)!
        r^(k+1), and one order more from the backward difference of the top level over
        steps i - 2, i - 1; the rotation vector alike from the omega_local levels, with
        the second Magnus term h^3/12 (w' x w'_dot) of A' = A L. Without levels (order
        0): Lagrange extrapolation through the last (up to) four positions, each body's
        Euler parameters normalised. Across a step h more than twice the previous one,
        no extra order (levels) or no extrapolation (order 0: the last position): the
        past steps say little about so long a one.
        """
        t, n = float(times[i]), X.shape[2]
        h = t - float(times[i - 1])
        if h == 0.0:
            return Q[i - 1].copy()
        if n == 0:
            npts = min(i, 4)
            if i >= 2 and not h <= 2.0 * float(times[i - 1] - times[i - 2]):
                npts = 1      # a step much longer than the last ones: the last position
            ts = [float(times[i - 1 - a]) for a in range(npts)]
            q = np.zeros(Q.shape[1])
            for a in range(npts):
                w = 1.0
                for c in range(npts):
                    if c != a:
                        w *= (t - ts[c]) / (ts[a] - ts[c])
                q += w * Q[i - 1 - a]
            P = q.reshape(self.nb, 7)
            e = np.sqrt((P[:, 3:] ** 2).sum(axis=1))
            good = e > 0.0
            P[good, 3:] /= e[good, None]
            P[~good] = Q[i - 1].reshape(self.nb, 7)[~good]
            return q
        x = X[i - 1]
        ck = np.cumprod(h / np.arange(1.0, n + 1.0))          # h^(k+1) / (k+1)!
        dx = np.einsum("k,bkc->bc", ck, x)   # (nb, 6) [dr, dpi']
        if i >= 2 and h <= 2.0 * float(times[i - 1] - times[i - 2]):
            hp = float(times[i - 1] - times[i - 2])
            dx += ck[-1] * (h / (n + 1) / hp) * (x[:, n - 1] - X[i - 2][:, n - 1])
        if n >= 2:
            dx[:, 3:] += h * h * h / 12.0 * np.cross(x[:, 0, 3:], x[:, 1, 3:])
        return self.integrate(Q[i - 1], dx.ravel())

    def flipped(self, q: NDArray[np.float64]) -> list[tuple[str, str]]:
        """:meth:`mbkin.Mechanism.flipped_joints` at q."""
        if self.asm is None:
            return list(self.m.flipped_joints(q))
        return self.m._branches.flipped(self.asm.state(q.reshape(self.nb, 7)).A)


def halving(steps: list[NDArray[np.float64]], count: int) -> bool:
    """True when full Newton steps halve along one direction: a singular root.

    At a regular root Newton converges quadratically. At a singular one (a dead centre:
    the root of a fold, where the Jacobian loses rank) it converges linearly: each step
    is about half the previous one, along the null direction of the Jacobian (for a
    quadratic fold exactly 1/2; (p-1)/p at a root of multiplicity p), and it stops only
    ~sqrt(tol) from the singular point, where the condition number is large but finite.
    """
    if len(steps) < count:
        return False
    for a, b in zip(steps[:-1], steps[1:]):
        na, nb = float(np.linalg.norm(a)), float(np.linalg.norm(b))
        if not (na > 0.0 and nb > 0.0 and 0.3 * na <= nb <= 0.9 * na
                and float(a @ b) >= 0.99 * na * nb):
            return False
    return True


_KIND = {"Point": 0, "Dot1": 1, "Dot2": 2, "Distance": 3, "Angle": 4}


class CompiledRun:
    """The mechanism packed for :func:`mbkin._kernels.closed.run`, with its work arrays.

    Build with :meth:`make` (None when the compiled kernel cannot run this mechanism: no
    numba, a driver given as a Python callable, or not a :class:`mbkin.Mechanism`). The
    pack is made once per assembly (the model's evaluation engine, rebuilt when the model
    changes) and shared; the work arrays are each run's own.
    """

    @classmethod
    def make(cls, m: Any, order: int) -> CompiledRun | None:
        from . import _kernels
        from .mechanism import Mechanism

        if not isinstance(m, Mechanism):
            return None
        kern = _kernels.compiled("closed")
        if kern is None:
            return None
        asm = m._assembly()
        pack = _PACKS.get(asm)
        if pack is None:
            pack = _pack(m, asm)
            _PACKS[asm] = pack
        if pack[0] is None:
            return None
        return cls(kern, pack)

    def __init__(self, kern: Any, pack: tuple[Any, ...]) -> None:
        self.kern = kern
        nb, rows, M, self.P, self.T, self.TF, self.Bc, self.U, self.v0 = pack
        self.nb = nb
        n = 6 * nb
        A = np.zeros((3, 3, nb + 1))
        A[:, :, nb] = np.eye(3)
        self.st = (A, np.zeros((4, nb + 1)), np.ones(nb + 1), np.zeros((5, 3, nb + 1)),
                   np.zeros((4, 3, nb + 1)), np.zeros((5, 3, M)), np.zeros((5, 3, M)))
        self.st[1][0, nb] = 1.0
        self.F = (np.zeros((2, rows, n)), np.ones((2, rows)), np.ones((2, n)),
                  np.zeros((2, n, n)), np.zeros((2, n), dtype=np.int64), np.zeros(2),
                  np.zeros((2, rows, n), dtype=np.int64), np.zeros((2, rows), dtype=np.int64))
        self.J = np.zeros((rows, n))
        self.x = np.zeros((nb, 4, 6))
        self.hint = np.full(1, -1, dtype=np.int64)
        self.normal = rows != n
        self.chord = -1

    def set_chord(self, J: NDArray[np.float64] | None) -> None:
        """The factors of J (dense, m x 6 nb) become the chord of the next step."""
        self.chord = -1
        if J is not None and self.kern._factor(np.ascontiguousarray(J, dtype=float),
                                               self.normal, self.F, 0):
            self.chord = 0

    def run(self, times: NDArray[np.float64], start: int, stop: int, order: int, tol: float,
            max_iter: int, polish: int, floor: float, lim: tuple[float, float, float, float],
            q: NDArray[np.float64], prev_rc: float | None, Q: NDArray[np.float64],
            X: NDArray[np.float64], res: NDArray[np.float64], its: NDArray[np.int_],
            rcs: NDArray[np.float64]) -> tuple[int, int]:
        """Steps start .. stop - 1 from q (the solution at start - 1): (status, next step)."""
        qw = np.array(q, dtype=float)
        status, step, chord = self.kern.run(
            times, start, stop, order, tol, max_iter, polish, floor, lim, self.nb, self.P, self.T,
            self.TF, self.Bc, self.U, self.v0, self.st, self.F, self.chord,
            -1.0 if prev_rc is None else float(prev_rc), qw, self.J, self.x, self.hint, Q, X,
            res, its, rcs)
        self.chord = int(chord)
        return int(status), int(step)


def _pack(m: Any, asm: Any) -> tuple[Any, ...]:
    """(nb, rows, slots, P, T, TF, Bc, U, v0) of :func:`mbkin._kernels.closed.run` for the
    assembly `asm` of mechanism `m`, or (None,) when a driver is not a SineMotion."""
    from .models import SineMotion

    for P in asm.prims:
        if not all(isinstance(f, SineMotion) for _, f, _ in getattr(P, "callables", ())):
            return (None,)
    nb = asm.nb
    kind, row, bi, bj, slot, scal, tf, coefs, sines = [], [], [], [], [], [], [], [], []
    ncoef = 0
    for P in asm.prims:
        N = P.n
        kind.append(np.full(N, _KIND[type(P).__name__], dtype=np.int64))
        row.append(P.row.astype(np.int64))
        bi.append(P.bi.astype(np.int64))
        bj.append(P.bj.astype(np.int64))
        sl = np.full((N, 3), -1, dtype=np.int64)
        for k, f in enumerate(P.fields):
            sl[:, k] = P.sl[f].start + np.arange(N)
        slot.append(sl)
        sc = np.zeros(N)
        if type(P).__name__ == "Dot2":
            sc = np.asarray(P.offset, dtype=float)
        elif type(P).__name__ == "Distance":
            sc = np.asarray(P.length, dtype=float) ** 2
        scal.append(sc)
        if hasattr(P, "coef"):
            tf.append(ncoef + np.arange(N, dtype=np.int64))
            coefs.append(P.coef)
            sn = np.zeros((N, 4))
            for k, f, _ in P.callables:
                sn[k] = (f.amplitude, f.omega, f.phase, f.offset)
            sines.append(sn)
            ncoef += N
        else:
            tf.append(np.full(N, -1, dtype=np.int64))

    def cat(a: list[Any], dt: Any) -> NDArray[Any]:
        return np.concatenate(a).astype(dt) if a else np.zeros(0, dt)

    Pk = (cat(kind, np.int64), cat(row, np.int64), cat(bi, np.int64), cat(bj, np.int64),
          np.concatenate(slot) if slot else np.zeros((0, 3), np.int64), cat(scal, float),
          cat(tf, np.int64))
    deg = max([c.shape[1] for c in coefs], default=1)
    coef = np.zeros((max(ncoef, 1), deg))
    r0 = 0
    for c in coefs:
        coef[r0:r0 + c.shape[0], :c.shape[1]] = c
        r0 += c.shape[0]
    TF = (coef, np.concatenate(sines) if sines else np.zeros((1, 4)))
    tab = asm.table
    T = (np.ascontiguousarray(tab.body, dtype=np.int64), np.ascontiguousarray(tab.vec, dtype=float),
         int(tab.p0))
    checks = m._branches._checks
    C = len(checks)
    Bc = np.array([[nb if e[2] < 0 else e[2] for e in checks],
                   [nb if e[3] < 0 else e[3] for e in checks]], dtype=np.int64).reshape(2, C)
    U = np.zeros((3, 2, C))
    for k, e in enumerate(checks):
        U[:, 0, k], U[:, 1, k] = e[4], e[5]
    v0 = np.array([e[6] for e in checks], dtype=float)
    for a in (*Pk, *TF, T[0], T[1], Bc, U, v0):
        a.flags.writeable = False
    return (nb, asm.m, tab.body.shape[0], Pk, T, TF, Bc, U, v0)
