r"""Compiled twin of the rank-revealing sparse LU of :mod:`mbkin._rank` (private; needs numba).

Each function mirrors numpy code of :mod:`mbkin._rank`, the tested source of truth:

- :func:`eliminate` mirrors :func:`mbkin._rank._eliminate`: the front loop of
  :class:`~mbkin._rank.RankFactor` (gather a group's rows and its children's Schur
  blocks into one dense front, threshold rook pivoting with the Markowitz choice,
  block multipliers, Schur complement handed to the parent group), returning the
  same flat arrays;
- :func:`forward` and :func:`back` mirror :func:`mbkin._rank._forward` and
  :func:`mbkin._rank._back` (the substitutions through L and U of
  :meth:`~mbkin._rank.RankFactor.solve` and
  :meth:`~mbkin._rank.RankFactor.null_vectors`).

The pivot search is the numpy code's operation for operation (same candidates, same
elimination ``A[r] -= (A[r, j] / A[i, j]) A[i]``); the multipliers and the Schur
complement are computed by loops here and by LAPACK/BLAS there, so the two agree to
rounding (a few ulps), which can only change a choice between candidates that are
equal to rounding. ``tests/test_mobility.py`` compares the two and runs the
mobility tests on both (the ``kernel`` fixture of ``tests/conftest.py``).
Importing this module raises ImportError when numba is missing; the choice is made
by :func:`mbkin._kernels.compiled` only.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["eliminate", "forward", "back", "warm"]


@njit(cache=True, nogil=True)
def _grow_i(a, need):  # pragma: no cover - compiled
    if need <= a.shape[0]:
        return a
    b = np.empty(max(need, 2 * a.shape[0]), np.int64)
    b[:a.shape[0]] = a
    return b


@njit(cache=True, nogil=True)
def _grow_f(a, need):  # pragma: no cover - compiled
    if need <= a.shape[0]:
        return a
    b = np.empty(max(need, 2 * a.shape[0]), np.float64)
    b[:a.shape[0]] = a
    return b


@njit(cache=True, nogil=True)
def _lu_solve(A, B):  # pragma: no cover - compiled
    # A X = B in place (A (k, k) destroyed, B (k, r) -> X), Gaussian elimination with
    # partial pivoting (what LAPACK's gesv does for the numpy code)
    k = A.shape[0]
    r = B.shape[1]
    for c in range(k):
        p = c
        best = abs(A[c, c])
        for i in range(c + 1, k):
            if abs(A[i, c]) > best:
                best = abs(A[i, c])
                p = i
        if p != c:
            for j in range(k):
                A[c, j], A[p, j] = A[p, j], A[c, j]
            for j in range(r):
                B[c, j], B[p, j] = B[p, j], B[c, j]
        for i in range(c + 1, k):
            f = A[i, c] / A[c, c]
            if f != 0.0:
                for j in range(c + 1, k):
                    A[i, j] -= f * A[c, j]
                for j in range(r):
                    B[i, j] -= f * B[c, j]
    for c in range(k - 1, -1, -1):
        for j in range(r):
            s = B[c, j]
            for i in range(c + 1, k):
                s -= A[c, i] * B[i, j]
            B[c, j] = s / A[c, c]


@njit(cache=True, nogil=True)
def _eliminate(ptr, ind, data, colpos, gcols, gstart, rorder, rstart, prio, tol,
               thresh):  # pragma: no cover - compiled
    m = ptr.shape[0] - 1
    n = colpos.shape[0]
    ng = gstart.shape[0] - 1
    loc = np.full(n, -1, np.int64)            # column -> local column of the current front
    other = np.empty(64, np.int64)
    # the Schur blocks waiting for their parent group: a list per group (head, tail, next)
    head = np.full(ng, -1, np.int64)
    tail = np.full(ng, -1, np.int64)
    bnext = np.empty(64, np.int64)
    bmeta = np.empty(5 * 64, np.int64)        # rows offset, nrows, cols offset, ncols, vals offset
    prow_pool = np.empty(256, np.int64)
    pcol_pool = np.empty(256, np.int64)
    pval_pool = np.empty(1024, np.float64)
    nb = npr = npc = npv = 0
    # the output (see mbkin._rank._eliminate)
    meta = np.empty((ng, 4), np.int64)
    cols_o = np.empty(256, np.int64)
    pc_o = np.empty(256, np.int64)
    prow_o = np.empty(256, np.int64)
    nprow_o = np.empty(256, np.int64)
    u_o = np.empty(1024, np.float64)
    m_o = np.empty(1024, np.float64)
    free_o = np.empty(n, np.int64)
    dead_o = np.empty(m, np.int64)
    nf = ncol = npiv = nnp = nu = nm = nfree = ndead = 0
    for r in range(m):                       # empty rows are dependent at once
        if ptr[r + 1] == ptr[r]:
            dead_o[ndead] = r
            ndead += 1
    min_pivot = 1.0
    for p in range(ng):
        g0 = gstart[p]
        w = gstart[p + 1] - g0
        r0 = rstart[p]
        nro = rstart[p + 1] - r0
        if nro == 0 and head[p] == -1:
            for k in range(w):
                free_o[nfree] = gcols[g0 + k]
                nfree += 1
            continue
        # the front's columns: the group's, then the others in increasing order
        for k in range(w):
            loc[gcols[g0 + k]] = k
        nother = 0
        nr = nro
        for t in range(r0, r0 + nro):
            r = rorder[t]
            for e in range(ptr[r], ptr[r + 1]):
                c = ind[e]
                if loc[c] == -1:
                    loc[c] = -2
                    other = _grow_i(other, nother + 1)
                    other[nother] = c
                    nother += 1
        b = head[p]
        while b != -1:
            nr += bmeta[5 * b + 1]
            c0 = bmeta[5 * b + 2]
            for k in range(bmeta[5 * b + 3]):
                c = pcol_pool[c0 + k]
                if loc[c] == -1:
                    loc[c] = -2
                    other = _grow_i(other, nother + 1)
                    other[nother] = c
                    nother += 1
            b = bnext[b]
        oth = np.sort(other[:nother])
        nc = w + nother
        cols = np.empty(nc, np.int64)
        for k in range(w):
            cols[k] = gcols[g0 + k]
        for k in range(nother):
            loc[oth[k]] = w + k
            cols[w + k] = oth[k]
        # the dense front: original rows first, then the children's blocks in order
        F = np.zeros((nr, nc))
        rowids = np.empty(nr, np.int64)
        k = 0
        for t in range(r0, r0 + nro):
            r = rorder[t]
            rowids[k] = r
            for e in range(ptr[r], ptr[r + 1]):
                F[k, loc[ind[e]]] = data[e]
            k += 1
        b = head[p]
        while b != -1:
            br0, bnr, bc0, bnc, bv0 = (bmeta[5 * b], bmeta[5 * b + 1], bmeta[5 * b + 2],
                                       bmeta[5 * b + 3], bmeta[5 * b + 4])
            for i in range(bnr):
                rowids[k] = prow_pool[br0 + i]
                for jj in range(bnc):
                    F[k, loc[pcol_pool[bc0 + jj]]] = pval_pool[bv0 + i * bnc + jj]
                k += 1
            b = bnext[b]
        for k in range(nc):
            loc[cols[k]] = -1
        # threshold rook pivoting on F[:, :w], the row operations applied to
        # G = [F | I] (mbkin._rank._eliminate, operation for operation)
        cost = np.zeros(nr, np.int64)
        for i in range(nr):
            for c in range(w, nc):
                if F[i, c] != 0.0:
                    cost[i] += 1
        ncg = nc + nr
        G = np.zeros((nr, ncg))
        for i in range(nr):
            for c in range(nc):
                G[i, c] = F[i, c]
            G[i, nc + i] = 1.0
        pr = np.empty(nr)
        for i in range(nr):
            pr[i] = prio[rowids[i]]
        ranked = pr.min() != pr.max()
        excl = np.zeros(nr, np.bool_)
        kmax = min(w, nr)
        P = np.empty(kmax, np.int64)
        PC = np.empty(kmax, np.int64)
        npv_f = 0
        for _ in range(kmax):
            if ranked:                       # highest priority first, strictly
                anyok = False
                best = 0.0
                for i in range(nr):
                    rm = 0.0
                    for c in range(w):
                        rm = max(rm, abs(G[i, c]))
                    if rm > tol and (not anyok or pr[i] > best):
                        best = pr[i]
                        anyok = True
                if not anyok:
                    break
                for i in range(nr):
                    excl[i] = pr[i] < best
            amax = 0.0
            for i in range(nr):
                if not excl[i]:
                    for c in range(w):
                        amax = max(amax, abs(G[i, c]))
            if not amax > tol:
                break
            th = thresh * amax
            bi = -1
            for i in range(nr):
                if excl[i]:
                    continue
                cand = False
                for c in range(w):
                    if abs(G[i, c]) >= th:
                        cand = True
                        break
                if cand and (bi == -1 or cost[i] < cost[bi]
                             or (cost[i] == cost[bi] and rowids[i] < rowids[bi])):
                    bi = i
            j = 0
            best = abs(G[bi, 0])
            for c in range(1, w):
                if abs(G[bi, c]) > best:
                    best = abs(G[bi, c])
                    j = c
            min_pivot = min(min_pivot, best)
            piv = G[bi, j]
            for r in range(nr):
                if r != bi:
                    f = G[r, j] / piv
                    if f != 0.0:
                        for c in range(ncg):
                            g = G[bi, c]
                            if g != 0.0:
                                G[r, c] -= f * g
            for c in range(ncg):
                G[bi, c] = 0.0
            for r in range(nr):
                G[r, j] = 0.0
            P[npv_f] = bi
            PC[npv_f] = j
            npv_f += 1
        # free columns of the group, the other rows
        live_c = np.ones(w, np.bool_)
        live_r = np.ones(nr, np.bool_)
        for k in range(npv_f):
            live_c[PC[k]] = False
            live_r[P[k]] = False
        for k in range(w):
            if live_c[k]:
                free_o[nfree] = cols[k]
                nfree += 1
        NP = np.flatnonzero(live_r)
        nn = NP.shape[0]
        # store the front
        meta[nf, 0], meta[nf, 1], meta[nf, 2], meta[nf, 3] = nc, w, npv_f, nn
        nf += 1
        cols_o = _grow_i(cols_o, ncol + nc)
        cols_o[ncol:ncol + nc] = cols
        ncol += nc
        pc_o = _grow_i(pc_o, npiv + npv_f)
        prow_o = _grow_i(prow_o, npiv + npv_f)
        u_o = _grow_f(u_o, nu + npv_f * nc)
        for k in range(npv_f):
            pc_o[npiv + k] = PC[k]
            prow_o[npiv + k] = rowids[P[k]]
            for c in range(nc):
                u_o[nu + k * nc + c] = F[P[k], c]
        npiv += npv_f
        nu += npv_f * nc
        nprow_o = _grow_i(nprow_o, nnp + nn)
        m_o = _grow_f(m_o, nm + nn * npv_f)
        for r in range(nn):
            nprow_o[nnp + r] = rowids[NP[r]]
            for c in range(npv_f):
                m_o[nm + r * npv_f + c] = -G[NP[r], nc + P[c]]
        nnp += nn
        nm += nn * npv_f
        if nn == 0:
            continue
        # the Schur complement on the other columns: G[NP, w:nc]
        S = np.empty((nn, nc - w))
        big = np.zeros(nn, np.bool_)
        nbig = 0
        for r in range(nn):
            rm = 0.0
            for c in range(w, nc):
                S[r, c - w] = G[NP[r], c]
                rm = max(rm, abs(G[NP[r], c]))
            if rm > tol:
                big[r] = True
                nbig += 1
            else:
                dead_o[ndead] = rowids[NP[r]]
                ndead += 1
        if nbig == 0:
            continue
        keepc = np.zeros(nc - w, np.bool_)
        nkeep = 0
        parent = ng
        for c in range(nc - w):
            for r in range(nn):
                if big[r] and S[r, c] != 0.0:
                    keepc[c] = True
                    nkeep += 1
                    parent = min(parent, colpos[cols[w + c]])
                    break
        if nkeep == 0:
            for r in range(nn):
                if big[r]:
                    dead_o[ndead] = rowids[NP[r]]
                    ndead += 1
            continue
        # hand the block to the parent group
        bnext = _grow_i(bnext, nb + 1)
        bmeta = _grow_i(bmeta, 5 * (nb + 1))
        prow_pool = _grow_i(prow_pool, npr + nbig)
        pcol_pool = _grow_i(pcol_pool, npc + nkeep)
        pval_pool = _grow_f(pval_pool, npv + nbig * nkeep)
        bmeta[5 * nb], bmeta[5 * nb + 1], bmeta[5 * nb + 2] = npr, nbig, npc
        bmeta[5 * nb + 3], bmeta[5 * nb + 4] = nkeep, npv
        for c in range(nc - w):
            if keepc[c]:
                pcol_pool[npc] = cols[w + c]
                npc += 1
        for r in range(nn):
            if big[r]:
                prow_pool[npr] = rowids[NP[r]]
                npr += 1
                for c in range(nc - w):
                    if keepc[c]:
                        pval_pool[npv] = S[r, c]
                        npv += 1
        bnext[nb] = -1
        if head[parent] == -1:
            head[parent] = nb
        else:
            bnext[tail[parent]] = nb
        tail[parent] = nb
        nb += 1
    return (meta[:nf].copy(), cols_o[:ncol].copy(), pc_o[:npiv].copy(), prow_o[:npiv].copy(),
            nprow_o[:nnp].copy(), u_o[:nu].copy(), m_o[:nm].copy(), free_o[:nfree].copy(),
            dead_o[:ndead].copy(), min_pivot)


def eliminate(ptr, ind, data, colpos, gcols, gstart, rorder, rstart, prio, tol, thresh):
    """The front loop of RankFactor on the equilibrated CSR (ptr, ind, data); see the numpy code."""
    i64 = np.int64
    return _eliminate(np.ascontiguousarray(ptr, i64), np.ascontiguousarray(ind, i64),
                      np.ascontiguousarray(data, np.float64), np.ascontiguousarray(colpos, i64),
                      np.ascontiguousarray(gcols, i64), np.ascontiguousarray(gstart, i64),
                      np.ascontiguousarray(rorder, i64), np.ascontiguousarray(rstart, i64),
                      np.ascontiguousarray(prio, np.float64), float(tol), float(thresh))


@njit(cache=True, nogil=True)
def _forward(meta, pp, qp, mp, prows, nprows, M, y):  # pragma: no cover - compiled
    # y[nprows_f] -= M_f y[prows_f], front by front (y (m, k))
    k = y.shape[1]
    for f in range(meta.shape[0]):
        npv, nn = meta[f, 2], meta[f, 3]
        for r in range(nn):
            i = nprows[qp[f] + r]
            for a in range(npv):
                mu = M[mp[f] + r * npv + a]
                if mu != 0.0:
                    src = prows[pp[f] + a]
                    for c in range(k):
                        y[i, c] -= mu * y[src, c]


def forward(meta, pp, qp, mp, prows, nprows, M, y):
    """In place on y (m, k): the forward substitution through the multipliers."""
    _forward(meta, pp, qp, mp, prows, nprows, M, y)


@njit(cache=True, nogil=True)
def _back(meta, cp, pp, up, cols, pc, prows, U, X, Y, has_y):  # pragma: no cover - compiled
    # front by front from the last: X[cols[pc]] = U_pc^-1 (Y[prows] - U X[cols])
    k = X.shape[1]
    for f in range(meta.shape[0] - 1, -1, -1):
        nc, npv = meta[f, 0], meta[f, 2]
        if npv == 0:
            continue
        A = np.empty((npv, npv))
        B = np.empty((npv, k))
        for a in range(npv):
            row = up[f] + a * nc
            for c in range(k):
                s = Y[prows[pp[f] + a], c] if has_y else 0.0
                for j in range(nc):
                    u = U[row + j]
                    if u != 0.0:
                        s -= u * X[cols[cp[f] + j], c]
                B[a, c] = s
            for b in range(npv):
                A[a, b] = U[row + pc[pp[f] + b]]
        _lu_solve(A, B)
        for b in range(npv):
            col = cols[cp[f] + pc[pp[f] + b]]
            for c in range(k):
                X[col, c] = B[b, c]


def back(meta, cp, pp, up, cols, pc, prows, U, X, Y=None):
    """In place on X (n, k) (zero on the pivot columns): the back substitution through U."""
    has_y = Y is not None
    _back(meta, cp, pp, up, cols, pc, prows, U, X, _NO_Y if Y is None else Y, has_y)


_NO_Y = np.zeros((1, 1))


def warm():
    """Compile (or load) the kernels for the argument types mbkin passes (a 2 x 2 example)."""
    i = np.array([0, 1, 0, 1])
    out = eliminate(np.array([0, 2, 4]), i, np.array([1.0, 0.5, 0.5, 0.25]), np.array([0, 1]),
                    np.array([0, 1]), np.array([0, 1, 2]), np.array([0, 1]), np.array([0, 2, 2]),
                    np.zeros(2), 1e-9, 0.1)
    meta, cols, pc, prows, nprows, U, M = out[:7]
    z = np.zeros(1, np.int64)
    cp, pp, qp, up, mp = (np.concatenate((z, np.cumsum(v))) for v in
                          (meta[:, 0], meta[:, 2], meta[:, 3], meta[:, 0] * meta[:, 2],
                           meta[:, 2] * meta[:, 3]))
    y = np.ones((2, 1))
    forward(meta, pp, qp, mp, prows, nprows, M, y)
    back(meta, cp, pp, up, cols, pc, prows, U, np.zeros((2, 1)), y)
    back(meta, cp, pp, up, cols, pc, prows, U, np.zeros((2, 1)))
