r"""Forward kinematics of a Pinocchio tree to snap, batched over samples (private).

Each Pinocchio joint is compiled once into one or more *steps* (a universal, a
spherical ZYX or a composite joint is a chain of elementary steps through
intermediate frames). A step moves frame ``c`` (the child) relative to a frame
``P`` fixed on its parent ``λ`` (offset ``p``, rotation ``R_P``):

.. math:: r_c = r_λ + s + d,\quad s = A_λ p,\quad d = A_P t(q),\quad A_c = A_P R_J(q)

The step's relative twist is spanned by a few *directions* ``D_l`` (world
vectors, each fixed on the parent or on the child) with scalar coefficients
that are linear in the joint velocity,

.. math:: \omega_c = \omega_λ + \sum_l c^\omega_l D_l,\qquad
          \dot d = \omega_λ\times d + \sum_l c^v_l D_l

and every order follows from one Leibniz recursion on body-fixed vectors
(:math:`\dot u = \omega\times u`), written once for all joint types and orders:

.. math:: \omega_c^{(k)} = \omega_λ^{(k)} + \sum_j \binom{k}{j}\sum_l D_l^{(k-j)} c^{\omega(j)}_l,\quad
          d^{(k+1)} = \sum_j \binom{k}{j}\Big(\omega_λ^{(j)}\times d^{(k-j)}
          + \sum_l D_l^{(k-j)} c^{v(j)}_l\Big)

Screw steps (revolute, continuous, prismatic, helical) have one direction, the
joint axis, which is fixed on both bodies (so it is carried with the parent's
ω); free-flyer, spherical, translation and planar steps use the three columns of
``A_c`` (carried with the child's ω, one order behind). Loops run over steps and
orders only (and over blocks of ``CHUNK`` samples); every array holds all the
samples of a block, component-first with the samples last (``(3, N)``,
``(3, 3, N)``) so that each arithmetic pass runs over contiguous rows.

The compiled twin is :mod:`mbkin._kernels.tree` (it reads the steps as
:func:`pack` writes them); :meth:`mbkin.robot.Robot.motion` picks one through
:func:`mbkin._kernels.compiled`. Joint types come from the one table
:data:`mbkin.robot.joint_types.JOINT_TYPES`; the binomial table and the
quaternion rotation from :data:`mbkin.kinematics._BINOMIAL` and
:func:`mbkin.rotation._ep_to_rotation`.
"""

from __future__ import annotations

import numpy as np

from .. import _kernels
from .._kernels import buffers as _buffers
from .._kernels import tree_layout as L
from ..errors import UnsupportedJointError
from ..kinematics import BINOMIAL as _BINOM
from ..kinematics import cyclic_extend as _cyclic
from ..kinematics import leibniz_step as _leibniz_step
from ..rotation import ep_to_rotation_unchecked as _ep_to_rotation
from ..rotation import skew_unchecked as _skew
from .joint_types import (
    COMPOSITE,
    FREE,
    JOINT_TYPES,
    PLANAR,
    SCREW,
    SPHERICAL,
    SPHERICAL_ZYX,
    TRANSLATION,
    UNIVERSAL,
)

CHUNK = 2048  # samples evaluated together (cache-sized blocks)

SUPPORTED_TYPES = tuple(sorted(JOINT_TYPES))


class Step:
    """One elementary joint step, with its constants precomputed at load."""

    __slots__ = ("kind", "parent", "out", "iq", "iv", "nq", "nv", "p", "R_P", "KT",
                 "has_rot", "k_w", "k_v", "unbounded", "terms_w", "terms_v", "has_d", "name")

    def __init__(self, kind, parent, out, iq, iv, nq, nv, placement, name):
        self.kind, self.parent, self.out, self.name = kind, parent, out, name
        self.iq, self.iv, self.nq, self.nv = iq, iv, nq, nv
        self.p = np.array(placement.translation, dtype=float)
        self.R_P = np.array(placement.rotation, dtype=float)
        self.unbounded = False


def _screw_subspace(jmodel):
    # the 6-vector S = [linear; angular] of a one-dof joint, constant in its child frame
    import pinocchio as pin

    j = pin.JointModel(jmodel)
    j.setIndexes(1, 0, 0)
    jd = j.createData()
    j.calc(jd, np.array([1.0, 0.0]) if j.nq == 2 else np.zeros(1))
    return np.array(jd.S, dtype=float).reshape(6)


def _make_screw(parent, out, iq, iv, nq, placement, S, name):
    st = Step(SCREW, parent, out, iq, iv, nq, 1, placement, name)
    lin, ang = S[:3], S[3:]
    st.unbounded = nq == 2
    if np.linalg.norm(ang) > 1e-12:  # revolute or helical: axis a, translation (lin . a) a theta
        a = ang / np.linalg.norm(ang)
        st.has_rot, st.k_w, st.k_v = True, float(np.linalg.norm(ang)), float(lin @ a)
        if np.linalg.norm(lin - st.k_v * a) > 1e-12:
            raise UnsupportedJointError(f"joint {name!r}: screw with linear part off its axis",
                                        joint=name, joint_type="screw")
    else:  # prismatic
        a = lin / np.linalg.norm(lin)
        st.has_rot, st.k_w, st.k_v = False, 0.0, float(np.linalg.norm(lin))
    st.has_d = st.k_v != 0.0
    R = st.R_P
    Ra = R @ a
    # constant columns [p | R_P a | R_P a a^T | R_P (I - a a^T) | R_P a~] (Rodrigues:
    # A_c = A_P (a a^T + cos (I - a a^T) + sin a~)), or [p | R_P a | R_P] without rotation
    if st.has_rot:
        aa = np.outer(a, a)
        K = np.concatenate([st.p[:, None], Ra[:, None], R @ aa, R @ (np.eye(3) - aa),
                            R @ _skew(a)], axis=1)
    else:
        K = np.concatenate([st.p[:, None], Ra[:, None], R], axis=1)
    st.KT = np.ascontiguousarray(K.T)
    return st


def _make_other(kind, parent, out, iq, iv, nq, nv, placement, name):
    # directions: the columns l of A_c; coefficient terms (l, row of the joint's v, factor)
    st = Step(kind, parent, out, iq, iv, nq, nv, placement, name)
    st.has_rot = kind != TRANSLATION
    st.has_d = kind != SPHERICAL
    ident = [(0, 0, 1.0), (1, 1, 1.0), (2, 2, 1.0)]
    if kind == FREE:  # v = [linear, angular], child frame
        st.terms_v, st.terms_w = ident, [(0, 3, 1.0), (1, 4, 1.0), (2, 5, 1.0)]
    elif kind == SPHERICAL:
        st.terms_v, st.terms_w = [], ident
    elif kind == TRANSLATION:
        st.terms_v, st.terms_w = ident, []
    else:  # planar: v = [vx, vy, wz] in the child frame
        st.terms_v, st.terms_w = [(0, 0, 1.0), (1, 1, 1.0)], [(2, 2, 1.0)]
    st.k_w = 1.0 if st.has_rot else 0.0
    st.KT = np.ascontiguousarray(np.concatenate([st.p[:, None], st.R_P], axis=1).T)
    return st


def compile_model(model):
    """Steps of every joint of `model`, and the number of frame slots they use.

    Slot i (1 <= i < njoints) holds joint i's frame, slot 0 the world; slots from
    ``njoints`` on hold the intermediate frames of chained joints.
    Raises UnsupportedJointError for any other joint type.
    """
    import pinocchio as pin

    steps = []
    nslots = [model.njoints]

    def new_slot():
        nslots[0] += 1
        return nslots[0] - 1

    def expand(jm, parent, out, placement, name):
        if hasattr(jm, "extract"):  # the variant wrapper -> the concrete joint model
            jm = jm.extract()
        t = jm.shortname()
        kind = JOINT_TYPES[t].tree if t in JOINT_TYPES else None
        iq, iv = jm.idx_q, jm.idx_v
        if kind == SCREW:
            steps.append(_make_screw(parent, out, iq, iv, jm.nq, placement, _screw_subspace(jm), name))
        elif kind in (FREE, SPHERICAL, TRANSLATION, PLANAR):
            steps.append(_make_other(kind, parent, out, iq, iv, jm.nq, jm.nv, placement, name))
        elif kind in (UNIVERSAL, SPHERICAL_ZYX):
            if kind == UNIVERSAL:
                axes = [np.array(jm.axis1, dtype=float), np.array(jm.axis2, dtype=float)]
            else:
                axes = [np.eye(3)[2], np.eye(3)[1], np.eye(3)[0]]
            prev = parent
            for k, ax in enumerate(axes):
                dst = out if k == len(axes) - 1 else new_slot()
                S = np.concatenate([np.zeros(3), ax / np.linalg.norm(ax)])
                steps.append(_make_screw(prev, dst, iq + k, iv + k, 1,
                                         placement if k == 0 else pin.SE3.Identity(), S, name))
                prev = dst
        elif kind == COMPOSITE:
            subs = list(jm.joints)
            places = list(jm.jointPlacements)
            prev = parent
            for k, (sj, sp) in enumerate(zip(subs, places)):
                dst = out if k == len(subs) - 1 else new_slot()
                expand(sj, prev, dst, placement * sp if k == 0 else sp, name)
                prev = dst
        else:
            raise UnsupportedJointError(
                f"joint {name!r} has type {t}, which mbkin does not support "
                f"(supported: {', '.join(s.replace('JointModel', '') for s in SUPPORTED_TYPES)})",
                joint=name, joint_type=t)

    for i in range(1, model.njoints):
        expand(model.joints[i], model.parents[i], i, model.jointPlacements[i], model.names[i])
    _check_composite_indexes(model, steps)
    return steps, nslots[0]


def _check_composite_indexes(model, steps):
    # composite sub-joints must tile their parent's q and v ranges
    for st in steps:
        if st.iq < 0 or st.iq + st.nq > model.nq or st.iv < 0 or st.iv + st.nv > model.nv:
            raise UnsupportedJointError(f"joint {st.name!r}: sub-joint indexes out of range",
                                        joint=st.name, joint_type="composite")


def kernel():
    """The compiled twin :mod:`mbkin._kernels.tree`, or None: :func:`mbkin._kernels.compiled` decides."""
    return _kernels.compiled("tree")


def pack(steps):
    """The steps as the compiled kernel reads them: ``meta`` (nsteps, NMETA) int64, ``cst`` (nsteps, NCONST).

    Columns are those of :mod:`mbkin._kernels.tree_layout`.
    """
    meta = np.full((len(steps), L.NMETA), -1, dtype=np.int64)
    cst = np.zeros((len(steps), L.NCONST))
    for i, st in enumerate(steps):
        screw = st.kind == SCREW
        meta[i, :L.TW0] = (0 if screw else 1, st.parent, st.out, st.iq, st.iv, int(st.has_rot),
                           int(st.has_d), int(st.unbounded), 0, st.iq, 0)
        if not screw:
            if st.kind == FREE:
                meta[i, L.ROTMODE], meta[i, L.QROT], meta[i, L.TMODE] = 1, st.iq + 3, 1
            elif st.kind == SPHERICAL:
                meta[i, L.ROTMODE], meta[i, L.QROT] = 1, st.iq
            elif st.kind == PLANAR:
                meta[i, L.ROTMODE], meta[i, L.QROT], meta[i, L.TMODE] = 2, st.iq + 2, 2
            else:  # translation
                meta[i, L.TMODE] = 1
            for col, terms in ((L.TW0, st.terms_w), (L.TV0, st.terms_v)):
                for l, r, f in terms:
                    if f != 1.0:
                        raise ValueError("kernel: direction factors other than 1 are not supported")
                    meta[i, col + l] = r
        K = st.KT.T  # (3, ncols)
        if screw and not st.has_rot:  # [p | R_P a | R_P] as [p | R_P a | R_P | 0 | 0]: one layout
            K = np.concatenate([K, np.zeros((3, 6))], axis=1)
        cst[i, :3 * K.shape[1]].reshape(3, K.shape[1])[...] = K  # row-major (3, ncols) block
        cst[i, L.KW], cst[i, L.KV] = st.k_w, (st.k_v if screw else 0.0)
    return meta, cst


def forward_compiled(kern, packed, nbodies, q, V, out=None):
    """The outputs of :func:`forward` from the compiled twin `kern` and :func:`pack`'s `packed`."""
    if out is None:
        out = empty_outputs(q.shape[0], int(nbodies), len(V))
    return kern.forward(*packed, nbodies, q, V, out)


def empty_outputs(N, nb, n):
    """Uninitialised pos (N, nb, 3), rot (N, nb, 3, 3), lin, ang (N, nb, n, 3), C-contiguous.

    The four are views of one block: one allocation (large enough for numpy to ask
    the system for huge pages), so that fresh results cost a few page faults
    rather than one per 4 KiB page (page faults are most of the cost of new
    memory in a virtual machine); a block of an earlier call that no result uses
    any more is handed out again (:func:`mbkin._kernels.buffers.block`).
    """
    m = int(N) * int(nb)
    if m <= 4096:  # small: four plain arrays cost less than one block and four views
        return (np.empty((N, nb, 3)), np.empty((N, nb, 3, 3)), np.empty((N, nb, n, 3)),
                np.empty((N, nb, n, 3)))
    a, b, c = 3 * m, 12 * m, (12 + 3 * n) * m
    block = _buffers.block((12 + 6 * n) * m)
    return (block[:a].reshape(N, nb, 3), block[a:b].reshape(N, nb, 3, 3),
            block[b:c].reshape(N, nb, n, 3), block[c:].reshape(N, nb, n, 3))


def forward(steps, nslots, nbodies, q, V, out=None):
    """Evaluate all bodies with numpy (the reference implementation). q (N, nq); V list of n arrays (N, nv): v, a, jerk, snap (first n).

    Samples are evaluated in blocks of `CHUNK` through component-first work arrays
    (slot, component, sample); each block's bodies (slots 1..nbodies) are then
    written to the sample-major outputs

    pos (N, nb, 3), rot (N, nb, 3, 3), lin (N, nb, n, 3) = r^(1..n),
    ang (N, nb, n, 3) = w^(0..n-1), world frame; `out`: optional arrays of these
    shapes, filled and returned instead of new ones.
    """
    N, n = q.shape[0], len(V)
    nb = nbodies
    if out is None:
        out = empty_outputs(N, nb, n)
    pos, rot, lin, ang = out
    B = max(1, min(CHUNK, N))
    scratch = _Scratch(n, B)
    wpos, wrot = np.empty((nslots, 3, B)), np.empty((nslots, 3, 3, B))
    # the angular levels are stored cyclically extended ([x, y, z, x, y], for
    # kinematics._leibniz_step); the outputs take their first three components
    wlin, wang = np.empty((nslots, n, 3, B)), np.empty((nslots, n, 5, B))
    wpos[0], wrot[0], wlin[0], wang[0] = 0.0, np.eye(3)[:, :, None], 0.0, 0.0
    for lo in range(0, N, B):  # blocks of samples stay in cache through the whole tree
        hi = min(lo + B, N)
        m = hi - lo
        qt = np.ascontiguousarray(q[lo:hi].T)  # (nq, m)
        Vt = [np.ascontiguousarray(x[lo:hi].T) for x in V]  # (nv, m)
        work = (wpos[..., :m], wrot[..., :m], wlin[..., :m], wang[..., :m])
        for st in steps:
            _step(st, qt, Vt, n, scratch.view(m), *work)
        pos[lo:hi] = np.moveaxis(work[0][1:nb + 1], -1, 0)
        rot[lo:hi] = np.moveaxis(work[1][1:nb + 1], -1, 0)
        lin[lo:hi] = np.transpose(work[2][1:nb + 1], (3, 0, 1, 2))
        ang[lo:hi] = np.transpose(work[3][1:nb + 1, :, :3], (3, 0, 1, 2))
    return pos, rot, lin, ang


def _matmul_into(A, B, out):
    # out[:, k] = sum_j A[:, j] B[j, k], all (3, 3, N)
    for k in range(3):
        np.multiply(A[:, 0], B[0, k], out=out[:, k])
        out[:, k] += A[:, 1] * B[1, k]
        out[:, k] += A[:, 2] * B[2, k]


def _step(st, qt, Vt, n, scratch, pos, rot, lin, ang):
    lam, c_ = st.parent, st.out
    K = np.matmul(st.KT, rot[lam])  # (3, ncols, N): A_l times the step's constant columns
    s = K[:, 0]  # A_l p, (3, N)
    A_c = rot[c_]
    if st.kind == SCREW:
        if st.unbounded:
            co, si = qt[st.iq], qt[st.iq + 1]
            th = np.arctan2(si, co) if st.has_d else None
        else:
            th = qt[st.iq]
            co, si = (np.cos(th), np.sin(th)) if st.has_rot else (None, None)
        if st.has_rot:
            np.multiply(K[:, 5:8], co, out=A_c)
            A_c += K[:, 2:5]
            A_c += K[:, 8:11] * si
        else:
            A_c[...] = K[:, 2:5]
        u = K[:, 1]  # joint axis, world: fixed on the parent (and on the child)
        if st.has_d:  # rows s, d, u
            F0 = np.empty((3, 3) + s.shape[1:])
            F0[:, 0], F0[:, 2] = s, u
            np.multiply(u, st.k_v * th, out=F0[:, 1])
        else:  # rows s, u
            F0 = K[:, 0:2]
    else:
        A_P = K[:, 1:4]
        Q = qt[st.iq:st.iq + st.nq]
        if st.kind in (FREE, SPHERICAL):
            qu = Q[3:7] if st.kind == FREE else Q
            # Pinocchio's quaternion [x, y, z, w] is the Euler parameters [w, x, y, z]
            _matmul_into(A_P, _ep_to_rotation((qu[3], qu[0], qu[1], qu[2]), first=True), A_c)
        elif st.kind == PLANAR:
            co, si = Q[2], Q[3]
            np.multiply(A_P[:, 0], co, out=A_c[:, 0])
            A_c[:, 0] += A_P[:, 1] * si
            np.multiply(A_P[:, 1], co, out=A_c[:, 1])
            A_c[:, 1] -= A_P[:, 0] * si
            A_c[:, 2] = A_P[:, 2]
        else:
            A_c[...] = A_P
        if st.has_d:  # rows s, d = A_P t
            F0 = np.empty((3, 2) + s.shape[1:])
            F0[:, 0] = s
            d0 = F0[:, 1]
            np.multiply(A_P[:, 0], Q[0], out=d0)
            d0 += A_P[:, 1] * Q[1]
            if st.kind != PLANAR:
                d0 += A_P[:, 2] * Q[2]
        else:  # row s
            F0 = K[:, 0:1]
    np.add(pos[lam], s, out=pos[c_])
    if st.has_d:
        pos[c_] += F0[:, 1]
    if n:
        _derivatives(st, Vt, n, scratch, F0, A_c, lin, ang)


def _combine_terms(D, Vj, k, terms):
    # sum_j C(k, j) sum_(l, r, f) f D_l^(k-j) v_r^(j)
    acc = None
    for j in range(k + 1):
        Dm = D[k - j]
        for l, r, f in terms:
            g = f * _BINOM[k][j]
            coef = Vj[j][r] if g == 1.0 else g * Vj[j][r]
            if acc is None:
                acc = Dm[:, l] * coef
            else:
                acc += Dm[:, l] * coef
    return acc


class _Scratch:
    """Work arrays of :func:`_derivatives`, allocated once per :func:`forward` call.

    Levels are stored cyclically extended (axis 1 of length 5) for
    :func:`mbkin.kinematics._leibniz_step`: F (n + 1, 5, 3, B) the parent-fixed rows,
    D (n, 5, 3, B) the child-fixed directions, and the step's two (3, 3, B) product
    buffers.
    """

    def __init__(self, n, B):
        self.F = np.empty((n + 1, 5, 3, B))
        self.D = np.empty((max(n, 1), 5, 3, B))
        self.work = (np.empty((3, 3, B)), np.empty((3, 3, B)))

    def view(self, m):
        # the arrays cut to the m samples of a (last, shorter) block
        if m == self.F.shape[-1]:
            return self
        out = object.__new__(_Scratch)
        out.F, out.D = self.F[..., :m], self.D[..., :m]
        out.work = tuple(x[..., :m] for x in self.work)
        return out


def _derivatives(st, Vt, n, scratch, F0, A_c, lin, ang):
    # orders 1..n of the step's child frame from its parent's (see the module docstring);
    # every level of a body-fixed vector by kinematics._leibniz_step, on cyclically
    # extended levels (axis 1 of length 5)
    lam, c_ = st.parent, st.out
    w_l, w_c = ang[lam], ang[c_]  # (n, 5, N): extended levels
    R = F0.shape[1]
    W_l, W_c = w_l[:, :, None], w_c[:, :, None]  # (n, 5, 1, N) against rows (5, R, N)
    w_l, w_c = w_l[:, :3], w_c[:, :3]
    F5 = scratch.F[:, :, :R]  # parent-fixed rows and their derivatives
    F5[0, :3] = F0
    _cyclic(F5[0])
    F = F5[:, :3]
    screw = st.kind == SCREW
    if screw:
        qd = [x[st.iv] for x in Vt]  # (N,) joint rate and its derivatives
        iu = F0.shape[1] - 1  # row of the axis
    else:
        D5 = scratch.D  # child-fixed directions: the columns of A_c
        D5[0, :3] = A_c
        _cyclic(D5[0])
        D = D5[:, :3]
        Vj = [x[st.iv:st.iv + st.nv] for x in Vt]
    for k in range(n):
        if screw:
            # acc = sum_j C(k, j) u^(k-j) qdot^(j); w_c = w_l + k_w acc, d source = k_v acc
            acc = F[k][:, iu] * qd[0]
            for j in range(1, k + 1):
                acc += F[k - j][:, iu] * (_BINOM[k][j] * qd[j])
            if st.has_rot:
                np.multiply(acc, st.k_w, out=w_c[k])
                w_c[k] += w_l[k]
            else:
                w_c[k] = w_l[k]
            src = acc * st.k_v if st.has_d else None
        else:
            if k >= 1:
                _leibniz_step(W_c, D5, k - 1, k, scratch.work)
                _cyclic(D5[k])
            if st.has_rot:
                np.add(w_l[k], _combine_terms(D, Vj, k, st.terms_w), out=w_c[k])
            else:
                w_c[k] = w_l[k]
            src = _combine_terms(D, Vj, k, st.terms_v) if st.has_d else None
        _cyclic(ang[c_, k])  # the child's omega level k, extended for its own children
        rows = F0.shape[1] if k < n - 1 else (2 if st.has_d else 1)  # last level: s, [d]
        Fr = F5[:, :, :rows]
        _leibniz_step(W_l, Fr, k, k + 1, tuple(x[:, :rows] for x in scratch.work))
        Fk1 = F[k + 1]
        if src is not None:
            Fk1[:, 1] += src
        if k < n - 1:
            _cyclic(Fr[k + 1])
        np.add(lin[lam, k], Fk1[:, 0], out=lin[c_, k])
        if st.has_d:
            lin[c_, k] += Fk1[:, 1]
