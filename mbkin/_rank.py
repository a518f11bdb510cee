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
is the order of elimination, as in any sparse LU. The row operations of the pivot
search are applied to the whole front and to an identity beside it, ``[F | I]``: the
rows left without a pivot end as the Schur complement handed to the parent group,
and the identity part holds their block multipliers M (``F_np = M F_p + [0 S]``); a
front keeps its pivot rows as they entered (U) and M, all fronts in flat arrays.

The front loop and the substitutions have a compiled twin
(:mod:`mbkin._kernels.rank`, chosen by :func:`mbkin._kernels.compiled`) doing the
same operations in the same order, so the two give the same bits; the numpy code
here is the reference. For the chains of four-bars of the benchmark (10^3 .. 10^5
coordinates) the fronts stay 10-30 rows wide and the cost is linear in the size
(``mbkin bench --only mobility``: some 10 µs per joint compiled, 150 on numpy).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.sparse as sp
import scipy.sparse.csgraph as csgraph
import scipy.sparse.linalg as spla
from numpy.typing import ArrayLike, NDArray

from . import _kernels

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
    """One eliminated group (a view of the flat arrays, for reading): pivot rows, multipliers."""

    __slots__ = ("cols", "pc", "npc", "prows", "nprows", "U", "M")
    cols: NDArray[np.intp]      # the front's columns, the group's first
    pc: NDArray[np.intp]        # local indices of the pivot columns
    npc: NDArray[np.intp]       # the others
    prows: NDArray[np.intp]     # pivot rows (global), in pivot order
    nprows: NDArray[np.intp]    # the other rows of the front
    U: NDArray[np.float64]      # (len(prows), len(cols)): the pivot rows on entry
    M: NDArray[np.float64]      # (len(nprows), len(prows)): block multipliers


def _eliminate(ptr, ind, data, colpos, gcols, gstart, rorder, rstart, prio, tol, thresh):
    """The front loop of :class:`RankFactor` (numpy reference of ``_kernels.rank.eliminate``).

    On the equilibrated CSR (ptr, ind, data) (m, n): ``colpos`` (n,) the elimination
    position of each column's group, ``gcols[gstart[p]:gstart[p + 1]]`` the columns of
    the group eliminated p-th, ``rorder[rstart[p]:rstart[p + 1]]`` the rows whose first
    group is the p-th. Returns the fronts as flat arrays, in elimination order:
    ``meta`` (nf, 4) [columns, group width, pivots, other rows] per front and the
    concatenated columns, local pivot columns, pivot rows, other rows, U blocks
    (pivots x columns, row-major), M blocks (other rows x pivots), then the free
    columns, the dependent rows (unsorted) and the smallest pivot.
    """
    ng = gstart.size - 1
    counts = np.diff(ptr)
    pending: dict[int, list[tuple[Any, Any, Any]]] = {}
    meta, out = [], [[] for _ in range(6)]   # cols, pc, prows, nprows, U, M
    free_cols = []
    dead = [np.flatnonzero(counts == 0)]
    min_pivot = 1.0
    for p in range(ng):
        gc = gcols[gstart[p]:gstart[p + 1]]                # this group's columns
        rows_o = rorder[rstart[p]:rstart[p + 1]]           # original rows starting here
        blocks = pending.pop(p, [])
        if rows_o.size == 0 and not blocks:
            free_cols.append(gc)
            continue
        # union of the columns, this group's first
        sel = _ranges(ptr[rows_o], ptr[rows_o + 1])
        ucols = np.unique(np.concatenate([gc, ind[sel]] + [b[1] for b in blocks]))
        cols = np.concatenate([gc, ucols[colpos[ucols] != p]])
        w = gc.size
        srt = np.argsort(cols)
        nr = rows_o.size + sum(b[0].size for b in blocks)
        F = np.zeros((nr, cols.size))
        rl = np.repeat(np.arange(rows_o.size), counts[rows_o])
        F[rl, srt[np.searchsorted(cols[srt], ind[sel])]] = data[sel]
        rowids = np.concatenate([rows_o] + [b[0] for b in blocks])
        k = rows_o.size
        for brows, bcols, bvals in blocks:
            F[k:k + brows.size][:, srt[np.searchsorted(cols[srt], bcols)]] = bvals
            k += brows.size
        # threshold complete pivoting on the group's block F[:, :w], the row operations
        # applied to [F | I]: the other rows end as the Schur complement (columns w..)
        # and minus their multipliers on the pivot rows (the identity part)
        nc = cols.size
        G = np.hstack([F, np.eye(nr)])
        pr = prio[rowids]
        ranked = pr.min() != pr.max()
        # Markowitz cost of a pivot row: its entries outside the group (the fill it makes)
        cost = np.count_nonzero(F[:, w:], axis=1)
        rank_r = np.empty(nr)                         # (fill, row index), lexicographic
        rank_r[np.lexsort((rowids, cost))] = np.arange(nr)
        Pl: list[int] = []
        PCl: list[int] = []
        a = np.abs(G[:, :w])
        for _ in range(min(w, nr)):
            if ranked:                                # highest priority first, strictly
                ok = a.max(axis=1) > tol
                if not ok.any():
                    break
                a[pr < pr[ok].max()] = 0.0
            amax = a.max()
            if not amax > tol:
                break
            # candidates: within the threshold; the least fill, then the earliest row,
            # then the largest entry of that row
            cand = (a >= thresh * amax).any(axis=1)
            i = int(np.argmin(np.where(cand, rank_r, np.inf)))
            j = int(np.argmax(a[i]))
            Pl.append(i)
            PCl.append(j)
            min_pivot = min(min_pivot, float(a[i, j]))
            G -= np.outer(G[:, j] / G[i, j], G[i])
            G[i] = 0.0                                # pivot row and column: done
            G[:, j] = 0.0
            a = np.abs(G[:, :w])
        P, PC = np.asarray(Pl, dtype=np.intp), np.asarray(PCl, dtype=np.intp)
        live_r = np.ones(nr, dtype=bool)
        live_r[P] = False
        live_c = np.ones(w, dtype=bool)
        live_c[PC] = False
        NP = np.flatnonzero(live_r)
        free_cols.append(gc[live_c])
        U = F[P]
        # block multipliers: F[NP] = M F[P] + [0 S] (M = F_np,pc F_p,pc^-1)
        M = -G[NP][:, nc + P]
        S = G[NP][:, w:nc]
        meta.append((cols.size, w, P.size, NP.size))
        for lst, v in zip(out, (cols, PC, rowids[P], rowids[NP], U.ravel(), M.ravel())):
            lst.append(v)
        if NP.size == 0:
            continue
        rest = cols[w:]
        big = np.abs(S).max(axis=1) > tol if rest.size else np.zeros(NP.size, bool)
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
    meta_a = np.asarray(meta, dtype=np.intp).reshape(-1, 4)
    flat = [_cat(v) if k < 4 else (np.concatenate(v) if v else np.zeros(0))
            for k, v in enumerate(out)]
    return (meta_a, *flat, _cat(free_cols), _cat(dead), min_pivot)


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
    fronts : list of _Front
        The eliminated groups, in order (built on first access, for reading).
    kernel : str
        ``"compiled"`` or ``"numpy"``: which twin factored (and substitutes).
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
                | (cmax0 <= ZERO_ROW * gmax)[J.indices] | (J.data == 0.0)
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
        gcols = np.argsort(colpos, kind="stable")
        gstart = np.searchsorted(colpos[gcols], np.arange(ng + 1))
        # rows by the position of their first group
        first = np.full(m, ng, dtype=np.intp)
        if J.nnz:
            nonempty = counts > 0
            first[nonempty] = np.minimum.reduceat(colpos[J.indices], J.indptr[:-1][nonempty])
        rorder = np.argsort(first, kind="stable")
        rstart = np.searchsorted(first[rorder], np.arange(ng + 1))

        # the compiled twin; while it compiles in the background (a fresh install), small
        # jobs run on the numpy reference, which gives the same bits
        _kernels.prefetch("rank")
        self._kern = _kernels.compiled("rank", J.nnz)
        self.kernel = "numpy" if self._kern is None else "compiled"
        run = _eliminate if self._kern is None else self._kern.eliminate
        (self._meta, self._cols, self._pc, prows, self._nprows, self._U, self._M, free, dead,
         min_pivot) = run(J.indptr, J.indices, data, colpos, gcols, gstart, rorder, rstart, prio,
                          self.tol, PIVOT_THRESHOLD)
        meta = self._meta
        # offsets of each front's columns, pivots, other rows, U and M blocks
        self._cp, self._pp, self._qp = (np.concatenate([[0], np.cumsum(meta[:, k])]).astype(np.intp)
                                        for k in (0, 2, 3))
        self._up = np.concatenate([[0], np.cumsum(meta[:, 0] * meta[:, 2])]).astype(np.intp)
        self._mp = np.concatenate([[0], np.cumsum(meta[:, 2] * meta[:, 3])]).astype(np.intp)
        self.pivot_rows = np.asarray(prows, dtype=np.intp)
        self.pivot_cols = self._cols[np.repeat(self._cp[:-1], meta[:, 2]) + self._pc] \
            .astype(np.intp)
        self.free_cols = np.asarray(free, dtype=np.intp)
        self.dependent_rows = np.sort(dead).astype(np.intp)
        self.rank = int(self.pivot_rows.size)
        self.min_pivot = float(min_pivot)
        self._L: tuple[Any, Any] | None = None
        self._fronts: list[_Front] | None = None

    def __getstate__(self) -> dict:
        # picklable: the kernel module is looked up again on load (same bits either way)
        state = dict(self.__dict__)
        state["_kern"] = None
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        if self.kernel == "compiled":
            self._kern = _kernels.compiled("rank")
            self.kernel = "numpy" if self._kern is None else "compiled"

    @property
    def fronts(self) -> list[_Front]:
        """The eliminated groups in order (views of the flat arrays)."""
        if self._fronts is None:
            self._fronts = [self._front(f) for f in range(self._meta.shape[0])]
        return self._fronts

    def _front(self, f: int) -> _Front:
        nc, _, npv, _ = (int(v) for v in self._meta[f])
        fr = _Front()
        fr.cols = self._cols[self._cp[f]:self._cp[f + 1]]
        fr.pc = self._pc[self._pp[f]:self._pp[f + 1]]
        keep = np.ones(nc, dtype=bool)
        keep[fr.pc] = False
        fr.npc = np.flatnonzero(keep)
        fr.prows = self.pivot_rows[self._pp[f]:self._pp[f + 1]]
        fr.nprows = self._nprows[self._qp[f]:self._qp[f + 1]]
        fr.U = self._U[self._up[f]:self._up[f + 1]].reshape(npv, nc)
        fr.M = self._M[self._mp[f]:self._mp[f + 1]].reshape(-1, npv) if npv else \
            np.zeros((fr.nprows.size, 0))
        return fr

    def _back(self, X, Y=None):
        """X (n, k), zero on the pivot columns: set them by back substitution through U
        (X_pc = U_pc^-1 (Y_prows - U X_cols), front by front from the last)."""
        if self._kern is not None:
            self._kern.back(self._meta, self._cp, self._pp, self._up, self._cols, self._pc,
                            self.pivot_rows, self._U, X, Y)
            return
        for f in range(self._meta.shape[0] - 1, -1, -1):
            nc, _, npv, _ = self._meta[f]
            if npv:
                cols = self._cols[self._cp[f]:self._cp[f + 1]]
                pc = self._pc[self._pp[f]:self._pp[f + 1]]
                U = self._U[self._up[f]:self._up[f + 1]].reshape(npv, nc)
                rhs = -(U @ X[cols])
                if Y is not None:
                    rhs += Y[self.pivot_rows[self._pp[f]:self._pp[f + 1]]]
                X[cols[pc]] = np.linalg.solve(U[:, pc], rhs)

    def _forward(self, y):
        """y (m, k) in place: y_nprows -= M y_prows, front by front."""
        if self._kern is not None:
            self._kern.forward(self._meta, self._pp, self._qp, self._mp, self.pivot_rows,
                               self._nprows, self._M, y)
            return
        for f in range(self._meta.shape[0]):
            npv, nn = self._meta[f, 2], self._meta[f, 3]
            if npv and nn:
                M = self._M[self._mp[f]:self._mp[f + 1]].reshape(nn, npv)
                y[self._nprows[self._qp[f]:self._qp[f + 1]]] -= \
                    M @ y[self.pivot_rows[self._pp[f]:self._pp[f + 1]]]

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
        self._back(X)
        return X * self.dc[:, None]

    def solve(self, b: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """A basic solution x (n,) of J x = b (0 on the free columns); exact when consistent.

        Returns (x, r) with r (m - rank,) the residual left on the dependent rows
        (equilibrated units): zero when b is consistent with J.
        """
        y = (np.asarray(b, dtype=float) * self.dr).reshape(-1, 1)
        self._forward(y)
        x = np.zeros((self.shape[1], 1))
        self._back(x, y)
        return x[:, 0] * self.dc, y[self.dependent_rows, 0]

    def left_null_vectors(self, rows: ArrayLike) -> NDArray[np.float64]:
        """For dependent rows i: w (m,) with w^T J ≈ 0, w_i = 1; shape (m, k)."""
        m = self.shape[0]
        rows = np.asarray(rows, dtype=np.intp)
        if self._L is None:
            # time index of each pivot row; L[i, p] = multiplier of pivot p in row i
            t = np.full(m, -1, dtype=np.intp)
            t[self.pivot_rows] = np.arange(self.rank)
            npv, nn = self._meta[:, 2], self._meta[:, 3]
            fid = np.repeat(np.arange(npv.size), npv * nn)     # front of each multiplier
            k = np.arange(self._M.size) - self._mp[fid]         # its index in the front's M
            a, b = k // np.maximum(npv[fid], 1), k % np.maximum(npv[fid], 1)
            ri = self._nprows[self._qp[fid] + a]
            ci = t[self.pivot_rows[self._pp[fid] + b]]
            Lall = sp.csr_matrix((self._M, (ri, ci)), shape=(m, self.rank))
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
