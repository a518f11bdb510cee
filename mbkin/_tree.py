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
orders only; every array holds all samples.
"""

from __future__ import annotations

import numpy as np

from .errors import UnsupportedJointError
from .kinematics import _cross
from .rotation import _ep_to_rotation, _skew

_BINOM = ((1,), (1, 1), (1, 2, 1), (1, 3, 3, 1), (1, 4, 6, 4, 1))

SCREW, FREE, SPHERICAL, TRANSLATION, PLANAR = "screw", "free", "spherical", "translation", "planar"

# shortname -> how the joint is compiled
_SCREW_TYPES = {
    "JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned",
    "JointModelRUBX", "JointModelRUBY", "JointModelRUBZ", "JointModelRevoluteUnboundedUnaligned",
    "JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned",
    "JointModelHX", "JointModelHY", "JointModelHZ", "JointModelHelicalUnaligned",
}
_OTHER_TYPES = {
    "JointModelFreeFlyer": FREE,
    "JointModelSpherical": SPHERICAL,
    "JointModelTranslation": TRANSLATION,
    "JointModelPlanar": PLANAR,
}
SUPPORTED_TYPES = tuple(sorted(_SCREW_TYPES | set(_OTHER_TYPES)
                               | {"JointModelUniversal", "JointModelSphericalZYX",
                                  "JointModelComposite"}))


class Step:
    """One elementary joint step, with its constants precomputed at load."""

    __slots__ = ("kind", "parent", "out", "iq", "iv", "nq", "nv", "p", "R_P", "K",
                 "has_rot", "k_w", "k_v", "unbounded", "C_w", "C_v", "has_d", "name")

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
    # constant columns: [p | R_P a | R_P | R_P a~ | R_P a a^T]; A_c = c R_P + s R_P a~ + (1-c) R_P a a^T
    st.K = np.concatenate([st.p[:, None], Ra[:, None], R, R @ _skew(a), np.outer(Ra, a)], axis=1)
    return st


def _make_other(kind, parent, out, iq, iv, nq, nv, placement, name):
    st = Step(kind, parent, out, iq, iv, nq, nv, placement, name)
    st.has_rot = kind != TRANSLATION
    st.has_d = kind != SPHERICAL
    C_w = np.zeros((3, nv))
    C_v = np.zeros((3, nv))
    if kind == FREE:
        C_v[:, :3], C_w[:, 3:] = np.eye(3), np.eye(3)
    elif kind == SPHERICAL:
        C_w[:, :] = np.eye(3)
    elif kind == TRANSLATION:
        C_v[:, :] = np.eye(3)
    else:  # planar: v = [vx, vy, wz] in the child frame
        C_v[0, 0] = C_v[1, 1] = 1.0
        C_w[2, 2] = 1.0
    st.C_w, st.C_v = C_w, C_v
    st.k_w = 1.0 if st.has_rot else 0.0
    st.K = np.concatenate([st.p[:, None], st.R_P], axis=1)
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
        iq, iv = jm.idx_q, jm.idx_v
        if t in _SCREW_TYPES:
            steps.append(_make_screw(parent, out, iq, iv, jm.nq, placement, _screw_subspace(jm), name))
        elif t in _OTHER_TYPES:
            steps.append(_make_other(_OTHER_TYPES[t], parent, out, iq, iv, jm.nq, jm.nv,
                                     placement, name))
        elif t in ("JointModelUniversal", "JointModelSphericalZYX"):
            if t == "JointModelUniversal":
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
        elif t == "JointModelComposite":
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


def _leibniz(w, F, k):
    # sum_j C(k, j) w^(j) x F^(k - j); w list of (N, 3) (or (N, 1, 3)), F list of arrays
    acc = _cross(w[0], F[k])
    for j in range(1, k + 1):
        acc = acc + _BINOM[k][j] * _cross(w[j], F[k - j])
    return acc


def _combine(D, c):
    # sum_l D_l c_l : D (N, L, 3), c (N, L) -> (N, 3)
    if D.shape[-2] == 1:
        return D[:, 0, :] * c
    return np.einsum("nlk,nl->nk", D, c)


def forward(steps, nslots, q, V):
    """Evaluate all frames. q (N, nq); V list of n arrays (N, nv) = [v, a, jerk, snap][:n].

    Returns pos (S, N, 3), rot (S, N, 3, 3), lin (S, n, N, 3), ang (S, n, N, 3) for S slots.
    """
    N, n = q.shape[0], len(V)
    pos = np.zeros((nslots, N, 3))
    rot = np.empty((nslots, N, 3, 3))
    rot[0] = np.eye(3)
    lin = np.zeros((nslots, n, N, 3))
    ang = np.zeros((nslots, n, N, 3))
    for st in steps:
        _step(st, q, V, n, pos, rot, lin, ang)
    return pos, rot, lin, ang


def _step(st, q, V, n, pos, rot, lin, ang):
    lam, c_ = st.parent, st.out
    A_l = rot[lam]
    N = A_l.shape[0]
    w_l = [ang[lam, k] for k in range(n)]  # parent's w^(k), (N, 3)
    K = (A_l.reshape(3 * N, 3) @ st.K).reshape(N, 3, st.K.shape[1])
    s = K[:, :, 0]  # A_l p
    if st.kind == SCREW:
        if st.unbounded:
            co, si = q[:, st.iq], q[:, st.iq + 1]
            th = np.arctan2(si, co)
        else:
            th = q[:, st.iq]
            co, si = np.cos(th), np.sin(th)
        u = K[:, :, 1]  # joint axis, world: fixed on the parent (and on the child)
        if st.has_rot:
            rot[c_] = (co[:, None, None] * K[:, :, 2:5] + si[:, None, None] * K[:, :, 5:8]
                       + (1.0 - co)[:, None, None] * K[:, :, 8:11])
        else:
            rot[c_] = K[:, :, 2:5]
        rows = [s, u] + ([u * (st.k_v * th)[:, None]] if st.has_d else [])
        # coefficient derivatives c^(j) (N, 1): k_w qdot^(j), k_v qdot^(j)
        qd = [Vk[:, st.iv:st.iv + 1] for Vk in V]
        cw = [st.k_w * x for x in qd] if st.has_rot else None
        cv = [st.k_v * x for x in qd] if st.has_d else None
        child_dirs = False
    else:
        A_P = K[:, :, 1:4]
        Q = q[:, st.iq:st.iq + st.nq]
        if st.kind in (FREE, SPHERICAL):
            qu = Q[:, 3:7] if st.kind == FREE else Q
            R_J = _ep_to_rotation(np.concatenate([qu[:, 3:], qu[:, :3]], axis=1))
            rot[c_] = A_P @ R_J
        elif st.kind == PLANAR:
            co, si = Q[:, 2], Q[:, 3]
            A = np.empty((N, 3, 3))
            A[:, :, 0] = A_P[:, :, 0] * co[:, None] + A_P[:, :, 1] * si[:, None]
            A[:, :, 1] = A_P[:, :, 1] * co[:, None] - A_P[:, :, 0] * si[:, None]
            A[:, :, 2] = A_P[:, :, 2]
            rot[c_] = A
        else:
            rot[c_] = A_P
        rows = [s]
        if st.has_d:
            t = Q[:, :3].copy() if st.kind != PLANAR else np.stack(
                [Q[:, 0], Q[:, 1], np.zeros(N)], axis=1)
            rows.append(np.einsum("nij,nj->ni", A_P, t))
        Vj = [Vk[:, st.iv:st.iv + st.nv] for Vk in V]
        cw = [x @ st.C_w.T for x in Vj] if st.has_rot else None
        cv = [x @ st.C_v.T for x in Vj] if st.has_d else None
        child_dirs = True
    pos[c_] = pos[lam] + s + (rows[-1] if st.has_d else 0.0)
    if n == 0:
        return
    # F: parent-fixed rows (s, [u], [d]) and their derivatives, F[k] (N, R, 3)
    F = [np.stack(rows, axis=1)]
    id_ = len(rows) - 1
    wl_b = [w[:, None, :] for w in w_l]
    if child_dirs:
        D = [np.swapaxes(rot[c_], 1, 2)]  # child-fixed directions: columns of A_c, (N, 3, 3)
    w_c = ang[c_]
    for k in range(n):
        if child_dirs and k >= 1:
            D.append(_leibniz([w_c[j][:, None, :] for j in range(k)], D, k - 1))
        Dk = (lambda m: D[m]) if child_dirs else (lambda m: F[m][:, 1:2, :])
        # angular level k
        if st.has_rot:
            acc = _combine(Dk(k), cw[0])
            for j in range(1, k + 1):
                acc = acc + _BINOM[k][j] * _combine(Dk(k - j), cw[j])
            w_c[k] = w_l[k] + acc
        else:
            w_c[k] = w_l[k]
        # parent-fixed rows, level k + 1
        Fk1 = _leibniz(wl_b, F, k)
        if st.has_d:
            src = _combine(Dk(k), cv[0])
            for j in range(1, k + 1):
                src = src + _BINOM[k][j] * _combine(Dk(k - j), cv[j])
            Fk1[:, id_, :] += src
        F.append(Fk1)
        lin[c_, k] = lin[lam, k] + Fk1[:, 0, :] + (Fk1[:, id_, :] if st.has_d else 0.0)
