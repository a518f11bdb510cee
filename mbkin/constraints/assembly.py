r"""Sparse assembly of a mechanism's constraints: residual, CSR Jacobian and right-hand sides.

An :class:`Assembly` is built once from the primitive specifications of a
:class:`~mbkin.mechanism.Mechanism` (and again after the model changes). It stacks
the specifications into one :mod:`.primitives` object per kind, shares one
:class:`~.primitives.VectorTable` between them, and evaluates, for one
configuration,

- the residual :math:`\Phi(q, t)` (m,),
- the CSR ``data`` of the Jacobian :math:`\Phi_\pi` (m × 6 nb) or
  :math:`\Phi_p` (m × 7 nb, optionally with the nb normalisation rows
  :math:`2 p_b^T`), written straight into a :class:`Pattern` computed once per
  (``wrt``, ``normalize``): every value of every primitive has a fixed position
  in ``data``, so no COO → CSR conversion happens per call,
- the right-hand side of order k of :math:`\Phi_\pi x^{(k)} = \text{rhs}_k`.

The data flow is one way: the mechanism validates its inputs and calls the
assembly; the assembly gathers the body state and calls each primitive (which
writes its values, through the compiled kernel when there is one).
Bodies are indices ``0 .. nb-1``; index ``nb`` is the ground.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import InputError
from .primitives import PRIMITIVES, BodyState, Distance, Dot2, Evaluation, Point, VectorTable

__all__ = ["Assembly", "Pattern", "KIND_ORDER"]

#: The order in which the primitive kinds are stacked (and their Jacobian values laid out).
KIND_ORDER = ("point", "dot1", "dot2", "distance", "angle")


class Pattern:
    """CSR pattern of the Jacobian for one (wrt, normalize), with where each value goes.

    Attributes
    ----------
    nnz : int
        Number of stored entries.
    indices, indptr : ndarray of int32
        The CSR structure (read-only by convention: shared by every call).
    shape : (int, int)
        (m, 6 nb) or (m [+ nb], 7 nb).
    template : ndarray, shape (nnz + 1,)
        The constant entries (the ±I blocks of point rows, zeros); entry ``nnz`` is
        the spare slot that receives the values of the ground, which are dropped.
    rot, trans : list of ndarray
        Per primitive (in :attr:`Assembly.prims` order), the data positions of its
        rotational (w - 3, R, 2, N) and translational (3, R, 2, N) values.
    norm : ndarray, shape (nb, 4), or None
        Positions of the normalisation rows' values.
    """

    __slots__ = ("nnz", "indices", "indptr", "shape", "template", "rot", "trans", "norm")

    nnz: int
    indices: NDArray[np.int32]
    indptr: NDArray[np.int32]
    shape: tuple[int, int]
    template: NDArray[np.float64]
    rot: list[NDArray[np.intp]]
    trans: list[NDArray[np.intp]]
    norm: NDArray[np.intp] | None


class Assembly:
    """Primitive arrays, the shared vector table and sparsity patterns for one state of a model.

    Parameters
    ----------
    body_names : sequence of str
        The moving bodies, in coordinate order (names appear in error messages).
    n_rows : int
        Number of constraint rows m.
    specs : sequence of (str, dict)
        ``(primitive kind, spec)`` with the spec's ``row`` and bodies ``bi``, ``bj``
        (-1: the ground), as :mod:`.joints` builds them.
    """

    def __init__(self, body_names: Sequence[str], n_rows: int,
                 specs: Sequence[tuple[str, dict[str, Any]]]) -> None:
        self.body_names = tuple(body_names)
        nb = self.nb = len(self.body_names)
        self.m = int(n_rows)
        by_kind: dict[str, list[dict[str, Any]]] = {k: [] for k in KIND_ORDER}
        for kind, spec in specs:
            s = dict(spec)
            s["bi"] = nb if s["bi"] < 0 else s["bi"]
            s["bj"] = nb if s["bj"] < 0 else s["bj"]
            by_kind[kind].append(s)
        self.table = VectorTable()
        self.prims = [PRIMITIVES[k](v, self.table) for k, v in by_kind.items() if v]
        self.table.freeze()
        for P in self.prims:
            P.bind(self.table)
        self.offsets = any(isinstance(P, (Dot2, Distance)) for P in self.prims)
        self.patterns: dict[tuple[str, bool], Pattern] = {}

    # --- evaluation ------------------------------------------------------------------------

    def state(self, Q: NDArray[np.float64], x: NDArray[np.float64] | None = None,
              order: int = 0) -> BodyState:
        """The body state at ``Q`` (nb, 7) (and levels ``x`` (nb, n, 6) for rhs of `order`).

        Raises InputError (argument ``q``) when a body's Euler parameters are zero.
        """
        st = BodyState(Q, x, order)
        if not np.all(st.n2 >= 1e-24):
            b = int(np.argmin(np.where(np.isnan(st.n2), -1.0, st.n2)))
            raise InputError(f"q: Euler parameters of body {self.body_names[b]!r} "
                             f"(q[{7 * b + 3}:{7 * b + 7}]) are zero")
        return st

    def residual(self, Q: NDArray[np.float64], t: float,
                 normalize: bool = False) -> NDArray[np.float64]:
        """Φ(q, t) (m,), with the nb rows |p_b|^2 - 1 appended when `normalize`."""
        st = self.state(Q)
        ev = Evaluation(st, self.table)
        out = self._scatter([P.residual(ev, t) for P in self.prims])
        if normalize:
            out = np.concatenate([out, st.n2[:-1] - 1.0])
        return out

    def jacobian_data(self, Q: NDArray[np.float64], wrt: str = "pi",
                      normalize: bool = False) -> tuple[NDArray[np.float64], Pattern]:
        """CSR ``data`` (nnz,) of the Jacobian at ``Q`` and its fixed :class:`Pattern`.

        ``data`` is new at each call; the pattern's arrays are the same objects at every
        call of this assembly, so a caller may keep a symbolic factorisation built on them.
        `wrt` is ``"pi"`` or ``"p"``, `normalize` only with ``"p"`` (not checked here).
        """
        st = self.state(Q)
        ev = Evaluation(st, self.table, 0, self.offsets)
        pat = self.pattern(wrt, normalize)
        data = pat.template.copy()
        pform = wrt == "p"
        for P, pos_rot, pos_trans in zip(self.prims, pat.rot, pat.trans):
            P.fill_jacobian(ev, data, pos_rot, pos_trans, pform)
        if normalize:
            data[pat.norm] = 2.0 * Q[:, 3:]
        return data[:pat.nnz], pat

    def rhs(self, Q: NDArray[np.float64], x: NDArray[np.float64] | None, order: int,
            t: float) -> NDArray[np.float64]:
        """rhs_k (m,) for k = `order` (1..4), from the levels ``x[:, :order-1]``."""
        st = self.state(Q, x, order)
        # points need r^(l) below the top level only for dot-2 and distance rows
        ev = Evaluation(st, self.table, order, point_levels=order if self.offsets else 0)
        return self._scatter([P.rhs(ev, order, t) for P in self.prims])

    # --- the CSR pattern -------------------------------------------------------------------

    def pattern(self, wrt: str, normalize: bool) -> Pattern:
        """The :class:`Pattern` of the Jacobian in `wrt` (computed once, then cached)."""
        key = (wrt, normalize)
        if key in self.patterns:
            return self.patterns[key]
        w = 6 if wrt == "pi" else 7
        rows, cols, bases = [], [], []
        base = 0
        for P in self.prims:
            R = P.rows
            shape = (R, 2, w, P.n)                                  # the value layout
            r = np.broadcast_to(P.row + np.arange(R)[:, None, None, None], shape)
            body = P.B[None, :, None, :]                            # (1, 2, 1, N)
            c = np.broadcast_to(w * body + np.arange(w)[:, None], shape)
            c = np.where(np.broadcast_to(body, shape) == self.nb, -1, c)   # ground: dropped
            rows.append(r.ravel())
            cols.append(c.ravel())
            bases.append(base)
            base += r.size
        m = self.m
        if normalize:
            b = np.arange(self.nb)
            rows.append(np.repeat(m + b, 4))
            cols.append((7 * b[:, None] + 3 + np.arange(4)).ravel())
            m = m + self.nb
        all_rows = np.concatenate(rows) if rows else np.zeros(0, np.intp)
        all_cols = np.concatenate(cols) if cols else np.zeros(0, np.intp)
        keep = np.flatnonzero(all_cols >= 0)
        take = keep[np.lexsort((all_cols[keep], all_rows[keep]))]   # CSR order -> value index
        pat = Pattern()
        pat.nnz = nnz = len(take)
        pos = np.full(len(all_rows), nnz, dtype=np.intp)            # value index -> CSR position
        pos[take] = np.arange(nnz)
        indptr = np.zeros(m + 1, dtype=np.int32)
        np.cumsum(np.bincount(all_rows[take], minlength=m), out=indptr[1:])
        pat.indices, pat.indptr = all_cols[take].astype(np.int32), indptr
        pat.shape = (m, w * self.nb)
        pat.template = np.zeros(nnz + 1)
        pat.rot, pat.trans = [], []
        for P, b0 in zip(self.prims, bases):
            F = pos[b0:b0 + P.rows * 2 * w * P.n].reshape(P.rows, 2, w, P.n)
            pat.rot.append(np.ascontiguousarray(F[:, :, 3:].transpose(2, 0, 1, 3)))
            trans = np.ascontiguousarray(F[:, :, :3].transpose(2, 0, 1, 3))
            pat.trans.append(trans)
            if isinstance(P, Point):                                # [I, -I]
                eye = np.eye(3)[:, :, None, None] * np.array([1.0, -1.0])[:, None]
                pat.template[trans] = np.broadcast_to(eye, trans.shape)
        pat.template[nnz] = 0.0
        pat.norm = pos[base:].reshape(-1, 4) if normalize else None
        self.patterns[key] = pat
        return pat

    def _scatter(self, values: list[NDArray[np.float64]]) -> NDArray[np.float64]:
        # per-primitive row values ((N,) or (rows, N)) into one (m,) vector
        out = np.empty(self.m)
        for P, v in zip(self.prims, values):
            out[P.rowidx] = v
        return out
