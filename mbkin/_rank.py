r"""Sparse rank-revealing LU of a constraint Jacobian: rank, dependent rows, null spaces, basic solves.

For a sparse :math:`J` (m × n) whose columns come in small groups (the 6 coordinates
of a body, or the coordinates of a joint), :class:`RankFactor` computes

.. math:: P\, D_r J D_c\, Q = L\, U

by eliminating the groups one after the other (a multifrontal LU: each group's front
holds every remaining row that touches it, dense, over the union of their columns)
in their given order (up to :data:`NATURAL_ORDER` groups) or a minimum-degree order
of the group graph, with **threshold complete pivoting
inside each front**: among the front's rows of the highest priority left (joint rows
before drivers, strictly), the entries of the group's columns within a factor
:data:`PIVOT_THRESHOLD` of the largest are candidates, and the pivot is the
candidate whose row has the fewest entries outside the group (Markowitz: the least
fill, which also lets a loop's dependent rows vanish as soon as the loop's bodies are
eliminated instead of travelling on), then the largest. A group column whose largest remaining entry is below :data:`RANK_TOL` gets no
pivot: in exact arithmetic it lies in the span of the columns eliminated before it,
so it is a **free column** and carries one null vector. A row whose every remaining
entry falls below :data:`RANK_TOL` is a **dependent row**: it lies in the span of the
pivot rows. So

- ``rank`` = number of pivots; ``dependent_rows`` (m - rank): a minimal set of rows
  whose removal leaves the rank unchanged (each lies in the span of the others);
- ``null_vectors()``: one basis vector of :math:`\ker J` per free column (1 on it,
  0 on the other free columns, the pivot columns by back substitution through U):
  the basis is local, a vector touches only its free column's group and groups
  eliminated before it;
- ``left_null_vectors(rows)``: for dependent rows, the combination :math:`w` with
  :math:`w^T J = 0`, :math:`w_i = 1` (the rows it depends on), from the stored
  multipliers;
- ``solve(b)``: a basic solution of :math:`J x = b` (0 on the free columns), the
  Newton step of an underdetermined or redundant system.

Rows and columns whose largest entry is below :data:`ZERO_ROW` times the largest of J
are zero (rounding noise, e.g. of a loop row that vanishes identically); the others are
equilibrated to unit max-norm, columns by one scale per unit (the three
translation or the three rotation columns of a body), as the analysis does, so
that the tolerance is relative and a collapsing rotation column is not rescaled away.

Pivoting inside a front is complete (the largest entry of the whole group block),
so the multipliers are bounded by 1 / :data:`PIVOT_THRESHOLD`; between fronts it
is the order of elimination, as in any sparse LU. For the chains of four-bars of
the benchmark (10^3 .. 10^5 coordinates) the fronts stay 10-30 rows wide and the
cost is linear in the size (see ``mbkin bench``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.sparse as sp
import scipy.sparse.csgraph as csgraph
import scipy.sparse.linalg as spla
from numpy.typing import ArrayLike, NDArray

__all__ = ["RankFactor", "RANK_TOL", "PIVOT_THRESHOLD", "equilibrate", "row_scales"]

RANK_TOL = 1e-9          # entries of the equilibrated matrix below this are zero (dependent)
ZERO_ROW = 1e-13         # a row or column below this x the largest entry of J is zero
NATURAL_ORDER = 256      # up to this many groups, eliminate in their given order
PIVOT_THRESHOLD = 0.1    # a pivot may be chosen for its low fill down to 0.1 x the largest entry


def row_scales(J: sp.csr_matrix) -> tuple[NDArray[np.float64], NDArray[np.intp]]:
    """Row scales dr = 1 / max |J_i.| (1 for an empty row) of a CSR J, and its row counts."""
    counts = np.diff(J.indptr)
    rmax = np.zeros(J.shape[0])
    nonempty = counts > 0
    if J.nnz:
        rmax[nonempty] = np.maximum.reduceat(np.abs(J.data), J.indptr[:-1][nonempty])
    return 1.0 / np.where(rmax > 0, rmax, 1.0), counts


def equilibrate(J: Any, units: ArrayLike | None = None) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Row scales dr (m,) and column scales dc (n,) of a sparse J.

    dr = 1 / max |J_i.| (1 for an empty row); dc = 1 / max |(D_r J)_.j| taken over each
    column unit (``units`` (n,) int, columns with equal labels share one scale; default
    one unit per column).
    """
    J = sp.csr_matrix(J)
    n = J.shape[1]
    dr, counts = row_scales(J)
    cmax = np.zeros(n)
    np.maximum.at(cmax, J.indices, np.abs(J.data) * np.repeat(dr, counts))
    if units is not None:
        units = np.asarray(units)
        umax = np.zeros(int(units.max()) + 1 if units.size else 0)
        np.maximum.at(umax, units, cmax)
        cmax = umax[units]
    dc = 1.0 / np.where(cmax > 0, cmax, 1.0)
    return dr, dc


def _order(J, groups, ng):
    """Elimination order of the groups: as given up to :data:`NATURAL_ORDER` groups (so that,
    rows of equal fill going first by index, the last rows of a loop are the dependent
    ones), else the minimum degree order of the group graph."""
    m = J.shape[0]
    B = sp.csr_matrix((np.ones(J.nnz), groups[J.indices], J.indptr.copy()), shape=(m, ng))
    B.sum_duplicates()
    B.data[:] = 1.0
    if ng <= NATURAL_ORDER:
        return np.arange(ng)
    G = (B.T @ B).tocsc()
    # SuperLU's multiple minimum degree on the pattern of G + G^T, on a diagonally
    # dominant matrix of that pattern (so the numerical factorisation cannot fail)
    A = G.copy()
    A.data[:] = -1.0
    A = A + sp.diags(np.asarray(abs(A).sum(axis=1)).ravel() + 1.0)
    try:
        lu = spla.splu(A.tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                       options={"SymmetricMode": True})
        order = np.argsort(lu.perm_c)
    except RuntimeError:  # pragma: no cover - fallback, not expected on an M-matrix
        order = csgraph.reverse_cuthill_mckee(G.tocsr(), symmetric_mode=True)[::-1]
    return np.asarray(order, dtype=np.intp)


class _Front:
    """One eliminated group: its pivot rows (U block), multipliers (L block)."""

    __slots__ = ("cols", "pc", "npc", "prows", "nprows", "U", "M")
    cols: NDArray[np.intp]      # the front's columns, the group's first
    pc: NDArray[np.intp]        # local indices of the pivot columns
    npc: NDArray[np.intp]       # the others
    prows: NDArray[np.intp]     # pivot rows (global), in pivot order
    nprows: NDArray[np.intp]    # the other rows of the front
    U: NDArray[np.float64]      # (len(prows), len(cols)): the pivot rows on entry
    M: NDArray[np.float64]      # (len(nprows), len(prows)): block multipliers


class RankFactor:
    """Rank-revealing sparse LU of J (m, n); see the module docstring.

    Parameters
    ----------
    J : scipy.sparse matrix or ndarray, shape (m, n)
    groups : array-like of int, shape (n,), optional
        Group of each column (columns of a group are eliminated together: the 6 of a
        body, the coordinates of a joint); default one group per column.
    units : array-like of int, shape (n,), optional
        Column scaling units (see :func:`equilibrate`); default one per column.
    priority : array-like of int, shape (m,), optional
        Pivot preference of each row (higher first, strictly: a row of lower priority
        pivots only where no row of higher priority can); default 0.
    tol : float
        :data:`RANK_TOL`.

    Attributes
    ----------
    rank : int
    pivot_rows, pivot_cols : ndarray of int, shape (rank,)
    dependent_rows : ndarray of int, shape (m - rank,), sorted
    free_cols : ndarray of int, shape (n - rank,), in elimination order
    dr, dc : ndarray
        Row and column scales.
    min_pivot : float
        Smallest accepted pivot of the equilibrated matrix (1.0 without pivots).
    """

    def __init__(self, J: Any, groups: ArrayLike | None = None, units: ArrayLike | None = None,
                 priority: ArrayLike | None = None, tol: float = RANK_TOL) -> None:
        J = sp.csr_matrix(J, dtype=float, copy=True)
        J.sum_duplicates()
        m, n = J.shape
        # rows and columns that are zero but for rounding (<= ZERO_ROW x max |J|) are zero:
        # equilibrating them would blow their noise up to unit size
        if J.nnz:
            counts0 = np.diff(J.indptr)
            nz = counts0 > 0
            rmax0 = np.zeros(m)
            rmax0[nz] = np.maximum.reduceat(np.abs(J.data), J.indptr[:-1][nz])
            gmax = float(np.abs(J.data).max())
            cmax0 = np.zeros(n)
            np.maximum.at(cmax0, J.indices, np.abs(J.data))
            drop = np.repeat(rmax0 <= ZERO_ROW * gmax, counts0) \
                | (cmax0 <= ZERO_ROW * gmax)[J.indices]
            if drop.any():
                J.data[drop] = 0.0
                J.eliminate_zeros()
        self.shape = (m, n)
        self.tol = float(tol)
        groups = np.arange(n) if groups is None else np.asarray(groups, dtype=np.intp)
        if groups.shape != (n,):
            raise ValueError(f"groups: expected shape ({n},), got {groups.shape}")
        _, groups = np.unique(groups, return_inverse=True)
        groups = groups.astype(np.intp)
        ng = int(groups.max()) + 1 if n else 0
        self.dr, self.dc = equilibrate(J, units)
        counts = np.diff(J.indptr)
        data = J.data * np.repeat(self.dr, counts) * self.dc[J.indices]
        prio = np.zeros(m) if priority is None else np.asarray(priority, dtype=float)

        order = _order(J, groups, ng) if n else np.zeros(0, np.intp)
        pos = np.empty(ng, dtype=np.intp)
        pos[order] = np.arange(ng)
        colpos = pos[groups]                                   # (n,) elimination position
        gcols_sorted = np.argsort(colpos, kind="stable")
        gstart = np.searchsorted(colpos[gcols_sorted], np.arange(ng + 1))

        # rows by the position of their first group; empty rows are dependent at once
        nonempty = counts > 0
        first = np.full(m, ng, dtype=np.intp)
        if J.nnz:
            first[nonempty] = np.minimum.reduceat(colpos[J.indices], J.indptr[:-1][nonempty])
        rorder = np.argsort(first, kind="stable")
        rstart = np.searchsorted(first[rorder], np.arange(ng + 1))

        pending: dict[int, list[tuple[Any, Any, Any]]] = {}
        fronts = []
        pivot_rows, pivot_cols, free_cols = [], [], []
        dead = [np.flatnonzero(~nonempty)]
        min_pivot = 1.0
        ind, ptr = J.indices, J.indptr
        for p in range(ng):
            gc = gcols_sorted[gstart[p]:gstart[p + 1]]         # this group's columns
            rows_o = rorder[rstart[p]:rstart[p + 1]]           # original rows starting here
            blocks = pending.pop(p, [])
            if rows_o.size == 0 and not blocks:
                free_cols.append(gc)
                continue
            # union of the columns, this group's first
            parts = [gc]
            if rows_o.size:
                sel = _ranges(ptr[rows_o], ptr[rows_o + 1])
                parts.append(ind[sel])
            parts += [b[1] for b in blocks]
            ucols = np.unique(np.concatenate(parts))
            cols = np.concatenate([gc, ucols[colpos[ucols] != p]])
            w = gc.size
            srt = np.argsort(cols)
            nr = rows_o.size + sum(b[0].size for b in blocks)
            F = np.zeros((nr, cols.size))
            rowids = np.empty(nr, dtype=np.intp)
            k = 0
            if rows_o.size:
                rl = np.repeat(np.arange(rows_o.size), counts[rows_o])
                cl = srt[np.searchsorted(cols[srt], ind[sel])]
                F[rl, cl] = data[sel]
                rowids[:rows_o.size] = rows_o
                k = rows_o.size
            for brows, bcols, bvals in blocks:
                cl = srt[np.searchsorted(cols[srt], bcols)]
                F[k:k + brows.size][:, cl] = bvals
                rowids[k:k + brows.size] = brows
                k += brows.size
            # threshold complete pivoting on the group's block F[:, :w]
            A = F[:, :w].copy()
            pr = prio[rowids]
            ranked = pr.min() != pr.max()
            # Markowitz cost of a pivot row: its entries outside the group (the fill it makes)
            cost = np.count_nonzero(F[:, w:], axis=1)
            rank_r = np.empty(nr)                         # (fill, row index), lexicographic
            rank_r[np.lexsort((rowids, cost))] = np.arange(nr)
            Pl: list[int] = []
            PCl: list[int] = []
            a = np.abs(A)
            for _ in range(min(w, nr)):
                if ranked:                                # highest priority first, strictly
                    ok = a.max(axis=1) > self.tol
                    if not ok.any():
                        break
                    a[pr < pr[ok].max()] = 0.0
                amax = a.max()
                if not amax > self.tol:
                    break
                # candidates: within the threshold; the least fill, then the earliest row,
                # then the largest entry of that row
                cand = (a >= PIVOT_THRESHOLD * amax).any(axis=1)
                i = int(np.argmin(np.where(cand, rank_r, np.inf)))
                j = int(np.argmax(a[i]))
                Pl.append(i)
                PCl.append(j)
                min_pivot = min(min_pivot, float(a[i, j]))
                A -= np.outer(A[:, j] / A[i, j], A[i])
                A[i] = 0.0                                # pivot row and column: done
                A[:, j] = 0.0
                a = np.abs(A)
            live_r = np.ones(nr, dtype=bool)
            live_r[Pl] = False
            live_c = np.ones(w, dtype=bool)
            live_c[PCl] = False
            P = np.asarray(Pl, dtype=np.intp)
            PC = np.asarray(PCl, dtype=np.intp)
            NP = np.flatnonzero(live_r)
            free_cols.append(gc[live_c])
            f = _Front()
            f.cols = cols
            f.pc = PC
            keep = np.ones(cols.size, dtype=bool)
            keep[PC] = False
            f.npc = np.flatnonzero(keep)
            f.prows = rowids[P]
            f.nprows = rowids[NP]
            f.U = F[P]
            pivot_rows.append(f.prows)
            pivot_cols.append(cols[PC])
            if P.size and NP.size:
                # block multipliers M = F_np,pc F_p,pc^-1 and the Schur complement
                f.M = np.linalg.solve(f.U[:, PC].T, F[NP][:, PC].T).T
                S = F[NP] - f.M @ f.U
            else:
                f.M = np.zeros((NP.size, P.size))
                S = F[NP]
            fronts.append(f)
            if NP.size == 0:
                continue
            S = S[:, w:]
            rest = cols[w:]
            big = np.abs(S).max(axis=1) > self.tol if rest.size else np.zeros(NP.size, bool)
            dead.append(rowids[NP[~big]])
            if not big.any():
                continue
            S = S[big]
            keepc = np.any(S != 0.0, axis=0)
            S, rest = S[:, keepc], rest[keepc]
            if rest.size == 0:  # pragma: no cover - rows above tol keep a column
                dead.append(rowids[NP[big]])
                continue
            parent = int(colpos[rest].min())
            pending.setdefault(parent, []).append((rowids[NP[big]], rest, S))

        self.fronts = fronts
        self.pivot_rows = _cat(pivot_rows).astype(np.intp)
        self.pivot_cols = _cat(pivot_cols).astype(np.intp)
        self.free_cols = _cat(free_cols).astype(np.intp)
        self.dependent_rows = np.sort(_cat(dead)).astype(np.intp)
        self.rank = int(self.pivot_rows.size)
        self.min_pivot = min_pivot
        self._L: tuple[Any, Any] | None = None

    # -- null spaces ------------------------------------------------------------------

    def null_vectors(self, free: ArrayLike | None = None,
                     coefficients: ArrayLike | None = None) -> NDArray[np.float64]:
        """Basis vectors of ker J, shape (n, d): one per free column (J @ X ≈ 0).

        Parameters
        ----------
        free : array-like of int, optional
            Indices into ``free_cols`` (default: all).
        coefficients : ndarray, shape (n - rank, k), optional
            Instead: the k null vectors with these values on the free columns.
        """
        n = self.shape[1]
        if coefficients is None:
            idx = np.arange(self.free_cols.size) if free is None else np.asarray(free, np.intp)
            X = np.zeros((n, idx.size))
            X[self.free_cols[idx], np.arange(idx.size)] = 1.0
        else:
            C = np.asarray(coefficients, dtype=float).reshape(self.free_cols.size, -1)
            X = np.zeros((n, C.shape[1]))
            X[self.free_cols] = C
        for f in reversed(self.fronts):
            if f.pc.size:
                rhs = f.U[:, f.npc] @ X[f.cols[f.npc]]
                X[f.cols[f.pc]] = -np.linalg.solve(f.U[:, f.pc], rhs)
        return X * self.dc[:, None]

    def solve(self, b: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """A basic solution x (n,) of J x = b (0 on the free columns); exact when consistent.

        Returns (x, r) with r (m - rank,) the residual left on the dependent rows
        (equilibrated units): zero when b is consistent with J.
        """
        y = np.asarray(b, dtype=float) * self.dr
        y = y.copy()
        for f in self.fronts:
            if f.prows.size and f.nprows.size:
                y[f.nprows] -= f.M @ y[f.prows]
        x = np.zeros(self.shape[1])
        for f in reversed(self.fronts):
            if f.pc.size:
                rhs = y[f.prows] - f.U[:, f.npc] @ x[f.cols[f.npc]]
                x[f.cols[f.pc]] = np.linalg.solve(f.U[:, f.pc], rhs)
        return x * self.dc, y[self.dependent_rows]

    def left_null_vectors(self, rows: ArrayLike) -> NDArray[np.float64]:
        """For dependent rows i: w (m,) with w^T J ≈ 0, w_i = 1; shape (m, k)."""
        m = self.shape[0]
        rows = np.asarray(rows, dtype=np.intp)
        if self._L is None:
            # time index of each pivot row; L[i, p] = multiplier of pivot p in row i
            t = np.full(m, -1, dtype=np.intp)
            t[self.pivot_rows] = np.arange(self.rank)
            parts = [(np.repeat(f.nprows, f.prows.size), np.tile(t[f.prows], f.nprows.size),
                      f.M.ravel()) for f in self.fronts if f.M.size]
            ri = _cat([p[0] for p in parts])
            ci = _cat([p[1] for p in parts])
            vals = np.concatenate([p[2] for p in parts]) if parts else np.zeros(0)
            Lall = sp.csr_matrix((vals, (ri, ci)), shape=(m, self.rank))
            piv = Lall[self.pivot_rows]                        # rows in time order
            Lpp = (sp.identity(self.rank, format="csc") + piv.tocsc()).tocsc()
            self._L = (Lall, Lpp)
        Lall, Lpp = self._L
        W = np.zeros((m, rows.size))
        W[rows, np.arange(rows.size)] = 1.0
        if self.rank and rows.size:
            l = Lall[rows].toarray().T                          # (rank, k)
            # y^T (I + L_pp) = l^T  ->  (I + L_pp)^T y = l
            y = spla.spsolve_triangular(Lpp.T.tocsr(), l, lower=False,
                                        unit_diagonal=True)
            W[self.pivot_rows] -= np.asarray(y).reshape(self.rank, rows.size)
        return W * self.dr[:, None]


def _cat(xs):
    return np.concatenate(xs) if xs else np.zeros(0, np.intp)


def _ranges(starts, stops):
    """Concatenated aranges [starts[k], stops[k]) (vectorised)."""
    lens = stops - starts
    total = int(lens.sum())
    if total == 0:
        return np.zeros(0, np.intp)
    offs = np.repeat(stops - lens.cumsum(), lens)
    return np.arange(total) + offs
