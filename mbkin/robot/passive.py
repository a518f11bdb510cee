r"""The linear algebra of a closure's passive coordinates (used by :mod:`.closure`).

:class:`PassiveSolver` finds once the structure of the loop rows on the passive columns
(their rank; the redundant rows, warned by a :class:`~mbkin.errors.RedundantConstraintWarning`;
the free motions, warned by a :class:`FreeMotionWarning`; both as the closure's
:func:`mbkin.mobility` report finds and words them, body by body) and gives, sample by
sample, the minimum-norm least-squares inverse of the passive columns at that rank,
raising :class:`~mbkin.SingularConfigurationError` where a further singular value
collapses (naming the report's rows involved and the motion that appears). :func:`taylor_step` is the block predictor of
:meth:`Closure.complete` from the last sample's time derivatives.
"""

from __future__ import annotations

import warnings

import numpy as np

from ..errors import RedundantConstraintWarning, SingularConfigurationError

__all__ = ["PassiveSolver", "FreeMotionWarning", "taylor_step", "RANK_RTOL", "SINGULAR_RTOL"]

RANK_RTOL = 1e-9         # singular values below RANK_RTOL * s_max at the first solve: rank lost
SINGULAR_RTOL = 1e-7     # afterwards: the r-th singular value below this relative size: singular
                         # (1e-7: the normal matrix squares it; as analysis' normal-equations path)


class FreeMotionWarning(UserWarning):
    """The loops leave some passive coordinates free (e.g. a rod's spin); they get no motion."""


class PassiveSolver:
    """Rank, free motions and pseudo-inverses of the loop rows on the passive columns.

    Parameters
    ----------
    robot : Robot
    pass_v : ndarray of int
        The passive velocity coordinates (columns).
    vjoint : ndarray of int, shape (nv,)
        The Pinocchio joint of each velocity coordinate.
    labels : list of str
        The rows' names.
    """

    def __init__(self, robot, pass_v, vjoint, labels, owner=None):
        self.model = robot.model
        self._pass_v, self._vjoint, self._labels = pass_v, vjoint, labels
        self.owner = owner            # the Closure: its mobility report words the messages
        self.rank = None              # structural rank of the passive columns (found once)
        self.free = []                # descriptions of the free motions

    def pinv(self, J, at=None, provisional=False, q=None):
        r"""Minimum-norm least-squares inverses of the passive columns, (S, n_pass, m).

        With the rank r found once (:meth:`_structure`): from the eigen-decomposition of
        the normal matrix :math:`\Phi_p^T \Phi_p` (its n_pass - r smallest eigenvalues are
        the free directions, dropped), :math:`P = V_r \Lambda_r^{-1} V_r^T \Phi_p^T`. No row
        scaling: a row nearly redundant (an out-of-plane row of a loop that is planar but
        for a small hip roll) would be blown up with its rounding errors, which then grow
        by orders of magnitude from one derivative level to the next.
        """
        Jp = J[:, :, self._pass_v]
        S, m, npas = Jp.shape
        if m == 0 or npas == 0:
            return np.zeros((S, npas, m))
        r = self.rank
        if r is None:
            U, s, Vt = np.linalg.svd(Jp, full_matrices=False)
            if not provisional:
                r = self.structure(Jp[0], s[0], Vt[0], None if q is None else q[0])
            else:
                # Newton before the structure is known (loops open at robot.q0): a loose rank
                keep = s > 1e-6 * s[:, :1]
                inv = np.where(keep, 1.0 / np.where(keep, s, 1.0), 0.0)
                return (Vt.transpose(0, 2, 1) * inv[:, None, :]) @ U.transpose(0, 2, 1)
        if r == 0:
            return np.zeros((S, npas, m))
        JpT = Jp.transpose(0, 2, 1)
        w, V = np.linalg.eigh(JpT @ Jp)                                   # ascending
        f = npas - r
        wk, Vk = w[:, f:], V[:, :, f:]
        wmax = np.where(w[:, -1] > 0, w[:, -1], 1.0)
        bad = ~(wk[:, 0] >= SINGULAR_RTOL ** 2 * wmax)
        if np.any(bad) and not provisional:
            i = int(np.flatnonzero(bad)[0])
            rows, motion = self.singular_cause(Jp[i], Vk[i, :, 0], None if q is None else q[i])
            where = "" if at is None else f" at sample {at + i}"
            raise SingularConfigurationError(
                f"singular configuration{where}: the loop rows lose rank on the passive "
                f"coordinates (singular value {np.sqrt(max(wk[i, 0], 0.0) / wmax[i]):.2g} "
                f"relative, rank {r} elsewhere); rows involved: {', '.join(rows[:12])}"
                + (f"; motion the loops no longer fix: {motion}" if motion else ""),
                constraints=rows)
        wk = np.where(wk > 0, wk, np.inf)
        return ((Vk / wk[:, None, :]) @ Vk.transpose(0, 2, 1)) @ JpT

    def singular_cause(self, Jp, v, q):
        """(rows involved, text of the motion that appears) where the passive columns Jp
        (m, n_pass) lose rank along v (n_pass,) at q: the rows and the motion of the mobility
        report (:func:`mbkin._mobility.singular_rows`, the rank-revealing LU), else (no q)
        the rows of the collapsing left singular vector."""
        rows, motion = [], ""
        if q is not None and self.owner is not None:
            from .._mobility import describe_motion, singular_rows

            nv = self.model.nv
            rows = singular_rows(self.owner, q, self.rank + nv - len(self._pass_v))
            x = np.zeros(nv)
            x[self._pass_v] = v
            try:
                motion = describe_motion(self.owner, q, x)
            except Exception:  # the message must not hide the error it explains
                motion = ""
        if not rows:
            u = np.abs(Jp @ v)                                            # the collapsing row mix
            sel = np.flatnonzero(u >= 1e-3 * u.max()) if u.max() > 0 else np.arange(len(u))
            rows = [self._labels[k] for k in sel[np.argsort(-u[sel])]]
        return rows, motion

    def _report(self, q):
        # the mobility report of the closure at q (None without one: then the SVD's words)
        if q is None or self.owner is None:
            return None
        try:
            from .._mobility import mobility

            return mobility(self.owner, q)
        except Exception:  # a warning must not fail the closure it describes
            return None

    def structure(self, Js, s, Vt, q=None):
        """Rank, redundant rows and free motions of the passive columns Js (m, n_pass), once
        (again at the next configuration when q is singular); returns the rank at q.

        With the configuration q: those of :func:`mbkin.mobility` at q (the sparse
        rank-revealing LU of the loop rows and the input rows): the rank on the passive
        columns is the report's rank of all rows less the inputs; the redundant rows are the
        report's (a redundant input row is an input the loops determine); the free motions
        are its undriven ones, told body by body. Without q, or when the SVD of Js finds it
        square and regular: the SVD's rank.
        """
        import scipy.linalg as sla

        m, npas = Js.shape
        self.free = []
        r = int(np.sum(s > RANK_RTOL * s[0])) if s.size and s[0] > 0 else 0
        if r == m == npas:            # square and regular: nothing to tell, no report needed
            self.rank = r
            return r
        rep = self._report(q)
        inputs: list = []
        if rep is not None:
            r = rep.rank_driven - (self.model.nv - npas)
            labels = set(self._labels)
            names = list(rep.redundant)
            inputs = [nm for nm in names if nm not in labels]
        else:
            names = []
            if r < m:
                _, _, piv = sla.qr(Js.T, mode="economic", pivoting=True)
                names = [self._labels[i] for i in sorted(piv[r:])]
        # at a singular configuration (the report's test at a nearby q) the rank is lower
        # than elsewhere: it serves this configuration only, the structure is found again at
        # the next one solved
        self.rank = None if rep is not None and rep.singular else r
        singular = ""
        if rep is not None and rep.singular:
            singular = (f"; this configuration is singular (the loops lose rank here only; rows "
                        f"involved: {', '.join(rep.singular_rows[:12])}): this structure serves "
                        "it only, and is found again at the next configuration solved")
        if r < m:
            det = (f"; the loops determine the input(s) {', '.join(inputs)} (their rows on the "
                   "passive coordinates are dependent: inputs must agree with the loops)"
                   if inputs and not singular else "")
            warnings.warn(
                f"{m - r} redundant loop row(s) ({m} rows of rank {r} on the {npas} passive "
                f"coordinates): {', '.join(names[:12])}{' ...' if len(names) > 12 else ''}"
                f"{det}; solved by least squares on all rows (exact for consistent loops)"
                f"{singular}",
                RedundantConstraintWarning, stacklevel=6)
        if r < npas:
            if rep is not None:
                self.free = [f[len("undriven: "):] for f in rep.free_motions
                             if f.startswith("undriven: ")]
                if len(self.free) < npas - r:
                    self.free.append(f"{npas - r - len(self.free)} more, not described")
            else:
                self.free = self.describe_free(np.linalg.svd(Js)[2][r:].T)
            warnings.warn(
                f"{npas - r} passive coordinate(s) left free by the loops: "
                f"{'; '.join(self.free)}; they are given no motion (minimum norm; solve keeps "
                f"them at the guess){singular}", FreeMotionWarning, stacklevel=6)
        return r

    def describe_free(self, N):
        """One text per free motion, from a basis N (n_pass, f) of the passive null space:
        the motions of one joint alone first (a rod's spin), then what couples several."""
        model = self.model
        joint_of = np.array([int(self._vjoint[v]) for v in self._pass_v])
        out, found = [], []
        for j in dict.fromkeys(joint_of.tolist()):
            own = joint_of == j
            if not np.any(~own):
                K = np.eye(N.shape[1])
            else:
                _, sv, Wt = np.linalg.svd(N[~own])
                k = int(np.sum(sv > 1e-8))
                K = Wt[k:].T
            for c in range(K.shape[1]):
                vec = (N @ K[:, c])[own]
                jm = model.joints[j]
                text = model.names[j]
                if jm.shortname() in ("JointModelSpherical", "JointModelSphericalZYX") and vec.size == 3:
                    w = vec / np.linalg.norm(vec)
                    w = w * (np.sign(w[np.argmax(np.abs(w))]) or 1.0)
                    text += " turning about [" + ", ".join(f"{x:.3g}" for x in w) + "] (its frame)"
                out.append(text)
                found.append(N @ K[:, c])
        rest = N.shape[1] - len(found)
        if rest > 0:
            # the part of the null space the single-joint motions do not span
            R = N
            if found:
                F = np.linalg.qr(np.array(found).T)[0]
                R = N - F @ (F.T @ N)
            U = np.linalg.svd(R, full_matrices=False)[0][:, :rest]
            a = np.abs(U).max(axis=1)
            joints = dict.fromkeys(model.names[int(joint_of[i])]
                                   for i in np.flatnonzero(a > 1e-6 * a.max()))
            out.append(f"{rest} coupled motion(s) of {', '.join(joints)}")
        return out


def taylor_step(dv, da, act_levels, levels, pas):
    r"""Passive entries of predicted steps dv (n, nv) from the last sample's time derivatives.

    Each sample's time offset :math:`\tau` is fitted to its actuated displacement da (n, n_act),
    :math:`\sum_k a^{(k)} \tau^k / k! = \delta` (Gauss-Newton from the first-order
    :math:`\tau`), and its passive step is :math:`\sum_k u^{(k)}_p \tau^k / k!`. Samples whose
    fit fails (actuated joints at rest, a displacement off the actuated curve) keep the
    first-order step already in dv.
    """
    D = np.array(act_levels)                                           # (K, n_act)
    U = np.array(levels)[:, pas]                                       # (K, n_pass)
    d1 = float(D[0] @ D[0])
    if not d1 > 0.0:
        return
    K = len(D)
    fac = np.array([float(np.prod(np.arange(1, k + 2))) for k in range(K)])   # (k+1)!
    tau = (da @ D[0]) / d1                                             # (n,)
    for _ in range(4):
        pw = tau[:, None] ** np.arange(1, K + 1)                       # tau^(k+1)
        f = (pw / fac) @ D - da
        dpw = np.concatenate([np.ones((len(tau), 1)), pw[:, :-1]], axis=1) / \
            np.concatenate([[1.0], fac[:-1]])
        g = dpw @ D
        gg = np.einsum("ij,ij->i", g, g)
        tau = tau - np.einsum("ij,ij->i", g, f) / np.where(gg > 0, gg, 1.0)
    pw = tau[:, None] ** np.arange(1, K + 1)
    fit = np.linalg.norm((pw / fac) @ D - da, axis=1)
    ok = fit <= 1e-6 * np.maximum(np.linalg.norm(da, axis=1), 1e-300)
    if np.any(ok):
        dv[np.ix_(ok, pas)] = (pw[ok] / fac) @ U
