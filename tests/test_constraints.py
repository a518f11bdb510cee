"""Every joint of the library on two-body cases whose motion is known in closed form.

The motions are built with a small Taylor "jet" arithmetic (arrays of exact time
derivatives combined by the product and chain rules), independent of mbkin's
kinematics: each body is ``A(t) = Rot(u1, th1(t)) A0 Rot(u2, th2(t))`` (or the
joint's relative motion composed on the other body), so the body-frame angular
velocity and its derivatives come from ``L = A^T A_dot`` by Leibniz. On such a
motion the constraints hold for all t, so residual = 0 and
``J_pi x^(k) = rhs_k`` for k = 1..4, with and without drivers; the 7-coordinate
Jacobian is checked against finite differences at |p| != 1. These run on both the
compiled constraint kernel and the numpy code (fixture ``kernel``).
"""

from __future__ import annotations

from math import comb

import numpy as np
import pytest
from _jets import (
    frame_taking,
    free_motion,
    jconst,
    jmat,
    jmatvec,
    jmul,
    jpoly,
    jrot,
    random_rotation,
    to_qx,
)

from mbkin.mechanism import Mechanism
from mbkin.rotation import _ep_G, _ep_to_rotation, _rotation_to_ep, _skew


def joint_case(kind, rng, t, driven=False, to_ground=False):
    """Two bodies a, b (or ground, b) moving as the joint allows.

    Returns the mechanism (initial poses = the motion at t = 0) and q, x at t.
    """
    si, sj = rng.normal(size=3), rng.normal(size=3)
    hi, hj = rng.normal(size=3), rng.normal(size=3)
    hi, hj = hi / np.linalg.norm(hi), hj / np.linalg.norm(hj)
    alpha_c = rng.normal(size=4)        # relative angle about h_i (polynomial)
    sigma_c = rng.normal(size=4)        # slide along h_i (polynomial)
    beta_c = rng.normal(size=4)         # second angle (universal: about h_j)
    seed = int(rng.integers(1 << 30))

    def motion(tt):
        g = np.random.default_rng(seed)
        if to_ground:
            ri, Ai = jconst(np.zeros(3)), jconst(np.eye(3))
        else:
            ri, Ai = free_motion(g, tt)
        alpha, sigma, beta = jpoly(alpha_c, tt), jpoly(sigma_c, tt), jpoly(beta_c, tt)
        R0 = frame_taking(hj, hi)         # R0 h_j = h_i
        if kind in ("revolute", "cylindrical"):
            Rel = jmat(jrot(hi, alpha), jconst(R0))
        elif kind == "universal":
            h_perp = np.cross(hi, g.normal(size=3))
            R0 = frame_taking(hj, h_perp)   # R0 h_j ⟂ h_i
            Rel = jmat(jmat(jrot(hi, alpha), jconst(R0)), jrot(hj, beta))
        elif kind == "prismatic":
            Rel = jmat(jrot(hi, jconst(g.normal())), jconst(R0))
        elif kind == "weld":
            Rel = jconst(random_rotation(g))
        else:  # spherical, distance: any relative rotation
            Rel = jmat(jrot(g.normal(size=3), alpha), jrot(g.normal(size=3), beta))
        Aj = jmat(Ai, Rel)
        Pi = ri + jmatvec(Ai, si)
        if kind in ("cylindrical", "prismatic"):
            Pi = Pi + jmul(sigma[:, None], jmatvec(Ai, hi))
        if kind == "distance":
            n0 = g.normal(size=3)
            n = jmatvec(jrot(g.normal(size=3), alpha), n0 / np.linalg.norm(n0))
            Pi = Pi + 1.7 * n
        rj = Pi - jmatvec(Aj, sj)
        return (ri, Ai), (rj, Aj)

    (ri0, Ai0), (rj0, Aj0) = motion(0.0)
    (ri, Ai), (rj, Aj) = motion(t)
    m = Mechanism()
    bodies = []
    if not to_ground:
        qa, xa = to_qx(ri0, Ai0)
        m.add_body("a", qa[:3], qa[3:])
        bodies.append(to_qx(ri, Ai))
    qb, _ = to_qx(rj0, Aj0)
    m.add_body("b", qb[:3], qb[3:])
    bodies.append(to_qx(rj, Aj))
    bi = "ground" if to_ground else "a"
    if kind == "spherical":
        m.add_spherical(bi, si, "b", sj, name="J")
    elif kind == "weld":
        m.add_weld(bi, si, "b", sj, name="J")
    elif kind == "distance":
        m.add_distance(bi, si, "b", sj, 1.7, name="J")
    else:
        getattr(m, f"add_{kind}")(bi, si, hi, "b", sj, hj, name="J")
    if driven:
        c = alpha_c.copy() if kind == "revolute" else sigma_c.copy()
        c[0] = 0.0      # zero at the initial poses (t = 0)
        m.add_driver("J", c)
    q = np.concatenate([b[0] for b in bodies])
    x = np.stack([b[1] for b in bodies])               # (nb, K, 6)
    return m, q, x


KINDS = ["spherical", "revolute", "universal", "cylindrical", "prismatic", "weld", "distance"]
ROWS = {"spherical": 3, "revolute": 5, "universal": 4, "cylindrical": 4, "prismatic": 5,
        "weld": 6, "distance": 1}


def check_p_form(m, q, t, rng, h=1e-6):
    """The 7-coordinate Jacobian at |p| != 1 two ways: finite differences of the residual
    (which uses p/|p|) and 2 [.pi] G(p) / |p|^2 per body."""
    Q = q.reshape(-1, 7).copy()
    Q[:, 3:] *= rng.uniform(0.6, 1.8, size=(len(Q), 1))
    qs = Q.ravel()
    Jp = m.jacobian(qs, "p").toarray()
    fd = np.empty(Jp.shape)
    for c in range(Jp.shape[1]):
        dq = np.zeros(Jp.shape[1])
        dq[c] = h
        fd[:, c] = (m.residual(qs + dq, t) - m.residual(qs - dq, t)) / (2 * h)
    np.testing.assert_allclose(Jp, fd, rtol=0, atol=1e-7 * (1.0 + np.abs(fd).max()))
    Jpi = m.jacobian(qs, "pi").toarray()
    for b in range(len(Q)):
        p = Q[b, 3:]
        np.testing.assert_allclose(Jp[:, 7 * b + 3:7 * b + 7],
                                   2 * Jpi[:, 6 * b + 3:6 * b + 6] @ _ep_G(p) / (p @ p),
                                   rtol=0, atol=1e-12 * (1.0 + np.abs(Jpi).max()))
        np.testing.assert_allclose(Jp[:, 7 * b:7 * b + 3], Jpi[:, 6 * b:6 * b + 3], rtol=0, atol=0)


def test_jets_against_finite_differences(kernel):
    # the jet machinery itself: derivatives of a composed rotation against central differences
    rng = np.random.default_rng(1)
    seed = int(rng.integers(1 << 30))

    def A_at(tt):
        return free_motion(np.random.default_rng(seed), tt)[1]

    t, h = 0.4, 1e-3
    A = A_at(t)
    fd1 = (A_at(t + h)[0] - A_at(t - h)[0]) / (2 * h)
    fd2 = (A_at(t + h)[1] - A_at(t - h)[1]) / (2 * h)
    fd4 = (A_at(t + h)[3] - A_at(t - h)[3]) / (2 * h)
    np.testing.assert_allclose(A[1], fd1, atol=1e-5 * np.abs(A[1]).max())
    np.testing.assert_allclose(A[2], fd2, atol=1e-5 * np.abs(A[2]).max())
    np.testing.assert_allclose(A[4], fd4, atol=1e-5 * np.abs(A[4]).max())
    np.testing.assert_allclose(A[0].T @ A[0], np.eye(3), atol=1e-13)


@pytest.mark.parametrize("to_ground", [False, True])
@pytest.mark.parametrize("kind", KINDS)
def test_joint_closed_form_motion(kind, to_ground, kernel):
    rng = np.random.default_rng(100 + KINDS.index(kind) + 10 * to_ground)
    for t in (0.0, 0.37, -0.8):
        m, q, x = joint_case(kind, np.random.default_rng(rng.integers(1 << 30)), t,
                             to_ground=to_ground)
        assert m.n_constraints == ROWS[kind]
        np.testing.assert_allclose(m.residual(q, t), 0.0, atol=1e-11)
        J = m.jacobian(q, "pi")
        for k in range(1, 5):
            lhs = J @ x[:, k - 1].ravel()
            rhs = m.rhs(q, x, k, t)
            scale = 1.0 + np.abs(lhs).max()
            np.testing.assert_allclose(lhs, rhs, atol=1e-10 * scale, err_msg=f"order {k}")
        check_p_form(m, q, t, rng)


@pytest.mark.parametrize("kind", ["revolute", "prismatic"])
def test_driven_joint_closed_form_motion(kind, kernel):
    rng = np.random.default_rng(7 if kind == "revolute" else 8)
    for t in (0.0, 0.45, 1.3):
        m, q, x = joint_case(kind, np.random.default_rng(rng.integers(1 << 30)), t, driven=True)
        assert m.constraint_names()[-1] == "J.driver[0]"
        np.testing.assert_allclose(m.residual(q, t), 0.0, atol=1e-11)
        J = m.jacobian(q, "pi")
        for k in range(1, 5):
            lhs = J @ x[:, k - 1].ravel()
            np.testing.assert_allclose(lhs, m.rhs(q, x, k, t),
                                       atol=1e-10 * (1.0 + np.abs(lhs).max()), err_msg=f"order {k}")
        check_p_form(m, q, t, rng)


def test_driver_with_callable_equals_polynomial():
    rng = np.random.default_rng(11)
    m, q, x = joint_case("revolute", rng, 0.6, driven=True)
    c = np.polynomial.polynomial.Polynomial(m._specs[-1][1]["motion"])
    m2 = Mechanism()
    for name, r0, p0 in zip(m.body_names, m._r0, m._p0):
        m2.add_body(name, r0, p0)
    j = m.joints["J"]
    m2.add_revolute(j.body_i, j.point_i, j.axis_i, j.body_j, j.point_j, j.axis_j, name="J")
    m2.add_driver("J", lambda t, k: c.deriv(k)(t) if k else c(t))
    for k in range(1, 5):
        np.testing.assert_allclose(m2.rhs(q, x, k, 0.6), m.rhs(q, x, k, 0.6), atol=1e-12)
    np.testing.assert_allclose(m2.residual(q, 0.6), 0.0, atol=1e-11)


def _rot_derivative(u, rate, t, k):
    """k-th time derivative of Rot(u, rate t) (Rodrigues, by hand): (3, 3)."""
    U = _skew(np.asarray(u, float))
    th = rate * t
    if k == 0:
        return np.eye(3) + np.sin(th) * U + (1 - np.cos(th)) * U @ U
    return rate ** k * (np.sin(th + k * np.pi / 2) * U - np.cos(th + k * np.pi / 2) * U @ U)


def test_cylinder_on_a_spinning_body(kernel):
    # body a spins at W about the tilted world axis u and translates; the cylinder's axis h
    # (fixed in a) turns with it, and body b slides along it as sigma(t) while spinning at w
    # about it: A_a = Rot(u, W t), A_b = A_a Rot(h, w t),
    # r_b = r_a + A_a (s_i + sigma h) - A_b s_j. Every level in closed form by hand:
    # omega'_a = W u, omega'_b = W Rot(h, -w t) u + w h, r^(k) by Leibniz on the products.
    W, w, t = 1.3, -2.1, 0.7
    u, h = unit3([1.0, -0.4, 2.0]), unit3([0.3, 1.0, -0.5])
    si, sj = np.array([0.2, -0.1, 0.4]), np.array([-0.3, 0.5, 0.1])
    ra_c = np.array([[0.1, -0.2, 0.3], [0.4, 0.1, -0.2], [-0.3, 0.2, 0.5]])   # r_a = sum c t^k
    sg = np.array([0.25, 0.6, -0.8])                                          # sigma = sum c t^k

    def poly(c, k, tt):         # k-th derivative of sum_j c_j t^j
        return sum((c[j] * np.prod(np.arange(j - k + 1, j + 1)) * tt ** (j - k)
                    for j in range(k, len(c))), 0.0 * c[0])

    def r_b(k):
        out = poly(ra_c, k, t)
        for n in range(k + 1):
            y = (si + poly(sg, 0, t) * h) if k - n == 0 else poly(sg, k - n, t) * h
            out = out + comb(k, n) * _rot_derivative(u, W, t, n) @ y
            out = out - comb(k, n) * _rot_derivative(u, W, t, n) @ _rot_derivative(h, w, t, k - n) @ sj
        return out

    def omega_b(k):             # body-frame angular velocity of b, k-th derivative
        out = W * _rot_derivative(h, -w, t, k) @ u
        return out + w * h if k == 0 else out

    m = Mechanism()
    Aa0, Ab0 = _rot_derivative(u, W, 0, 0), _rot_derivative(u, W, 0, 0) @ _rot_derivative(h, w, 0, 0)
    m.add_body("a", poly(ra_c, 0, 0.0), _rotation_to_ep(Aa0))
    m.add_body("b", poly(ra_c, 0, 0.0) + Aa0 @ (si + sg[0] * h) - Ab0 @ sj, _rotation_to_ep(Ab0))
    m.add_cylindrical("a", si, 2 * h, "b", sj, -3 * h, name="C")      # any lengths, either sense
    Aa, Ab = _rot_derivative(u, W, t, 0), _rot_derivative(u, W, t, 0) @ _rot_derivative(h, w, t, 0)
    q = np.concatenate([poly(ra_c, 0, t), _rotation_to_ep(Aa), r_b(0), _rotation_to_ep(Ab)])
    x = np.zeros((2, 4, 6))
    for k in range(1, 5):
        x[0, k - 1] = np.r_[poly(ra_c, k, t), W * u if k == 1 else np.zeros(3)]
        x[1, k - 1] = np.r_[r_b(k), omega_b(k - 1)]
    np.testing.assert_allclose(m.residual(q), 0.0, atol=1e-14)
    J = m.jacobian(q).toarray()
    for k in range(1, 5):
        rhs = m.rhs(q, x, k)
        # a non-trivial check at every order: the moving axis makes each row's rhs non-zero
        # (order 1: nu = 0 without drivers, but each body's part of J x^(1) is not)
        Ja = J[:, :6] @ x[0, k - 1]
        assert np.abs(Ja if k == 1 else rhs).min() > 0.05, (k, rhs, Ja)
        lhs = J @ x[:, k - 1].ravel()
        scale = np.abs(Ja).max() + np.abs(rhs).max()
        np.testing.assert_allclose(lhs, rhs, rtol=0, atol=1e-13 * scale, err_msg=f"order {k}")
    # the velocity level leaves b exactly the slide along and the spin about the axis
    assert np.linalg.matrix_rank(J[:, 6:]) == 4
    slide = np.r_[Aa @ h, 0, 0, 0]
    P = r_b(0) + Ab @ sj                                  # b's point, on the axis
    spin = np.r_[np.cross(Aa @ h, r_b(0) - P), h]          # omega' = h, the point P fixed
    np.testing.assert_allclose(J[:, 6:] @ slide, 0.0, atol=1e-14)
    np.testing.assert_allclose(J[:, 6:] @ spin, 0.0, atol=1e-14)


def unit3(v):
    return np.asarray(v, float) / np.linalg.norm(v)


# --- mirror branches of the dot-1 rows: Mechanism.flipped_joints -----------------------------

def rot(u, th):
    return jrot(u, jconst(th))[0]


def turned(m, q, body, P, R):
    """q with body b turned by the world rotation R about the world point P."""
    q = q.copy()
    b = m.body_index(body)
    r, A = q[7 * b:7 * b + 3], _ep_to_rotation(q[7 * b + 3:7 * b + 7])
    q[7 * b:7 * b + 3] = P + R @ (r - P)
    q[7 * b + 3:7 * b + 7] = _rotation_to_ep(R @ A)
    return q


def joint_frame(m, q, kind):
    """World point P_j and world f_i, g_i, h_i (or the weld's frame_i axes) of joint J at q."""
    from mbkin.constraints.joints import perpendicular_pair

    j = m.joints["J"]
    Q = q.reshape(-1, 7)
    bi, bj = m.body_index(j.body_i), m.body_index(j.body_j)
    Ai = np.eye(3) if bi < 0 else _ep_to_rotation(Q[bi, 3:])
    Aj = _ep_to_rotation(Q[bj, 3:])
    P = Q[bj, :3] + Aj @ j.point_j
    if kind == "weld":
        return P, Ai @ j._params["Ri"]
    f, g = perpendicular_pair(j.axis_i)
    return P, Ai @ np.stack([f, g, j.axis_i], axis=1)


# (kind, rotation about P_j: (column of the joint frame or "diag", angle), expected reason)
FLIPS = [
    ("revolute", (0, np.pi), r"axis_j anti-parallel to axis_i \(axis_i·axis_j = -1.00, \+1.00"),
    ("revolute", (1, np.pi), r"axis_j anti-parallel"),
    ("cylindrical", (0, np.pi), r"axis_j anti-parallel"),
    ("prismatic", (2, np.pi), r"^turned 180° about the axis from the initial poses$"),
    ("prismatic", (1, np.pi), r"^axis_j anti-parallel to axis_i[^;]*$"),          # g_i kept
    ("prismatic", (0, np.pi), r"axis_j anti-parallel.*; turned 180° about the axis"),
    ("weld", (0, np.pi), r"^frames 180° apart about x \(of frame_i\)$"),
    ("weld", (1, np.pi), r"^frames 180° apart about y"),
    ("weld", (2, np.pi), r"^frames 180° apart about z"),
    ("weld", ("diag", 2 * np.pi / 3), r"^frames 120° apart about \[0.577, 0.577, 0.577\]"),
]


@pytest.mark.parametrize("to_ground", [False, True])
@pytest.mark.parametrize("kind, flip, reason", FLIPS)
def test_flipped_joint_is_named(kind, flip, reason, to_ground):
    import re

    rng = np.random.default_rng(300 + FLIPS.index((kind, flip, reason)) + 50 * to_ground)
    m, q, _ = joint_case(kind, rng, 0.6, to_ground=to_ground)
    assert m.flipped_joints(q) == [] and m.flipped_joints(m.q0()) == []
    P, F = joint_frame(m, q, kind)
    col, angle = flip
    axis = F.sum(axis=1) if col == "diag" else F[:, col]
    qf = turned(m, q, "b", P, rot(axis, angle))
    # a mirror solution: the residual vanishes there, yet the joint is on another branch
    np.testing.assert_allclose(m.residual(qf, 0.6), 0.0, atol=1e-12)
    assert np.abs(qf - q).max() > 0.5
    flips = m.flipped_joints(qf)
    assert [n for n, _ in flips] == ["J"], flips
    assert re.search(reason, flips[0][1]), flips[0][1]


@pytest.mark.parametrize("kind", KINDS)
def test_no_flip_along_admissible_motions(kind):
    # every pose the joint allows continuously from the initial poses: no flip, and for the
    # kinds without a mirror branch, not even after large turns that keep the residual zero
    rng = np.random.default_rng(400 + KINDS.index(kind))
    for t in (0.0, 0.9, -1.7, 2.5):
        m, q, _ = joint_case(kind, np.random.default_rng(rng.integers(1 << 30)), t)
        np.testing.assert_allclose(m.residual(q, t), 0.0, atol=1e-10)
        assert m.flipped_joints(q) == []
    P, F = joint_frame(m, q, "revolute") if kind not in ("spherical", "weld", "distance") \
        else (None, None)
    if kind == "universal":      # the half-turn about h_i reverses h_j: a real motion, no flip
        qf = turned(m, q, "b", P, rot(F[:, 2], np.pi))
        np.testing.assert_allclose(m.residual(qf, t), 0.0, atol=1e-12)
        assert m.flipped_joints(qf) == []
    if kind in ("revolute", "cylindrical"):   # a half-turn about the axis is the joint's motion
        qf = turned(m, q, "b", P, rot(F[:, 2], np.pi))
        np.testing.assert_allclose(m.residual(qf, t), 0.0, atol=1e-12)
        assert m.flipped_joints(qf) == []


def test_flip_reference_is_the_initial_poses():
    # a revolute whose axes are anti-parallel at the initial poses: that is its branch
    m = Mechanism()
    m.add_body("b", position=(0, 0, 1))
    m.add_revolute("ground", (0, 0, 0), (0, 0, 1), "b", (0, 0, -1), (0, 0, -1), name="R")
    m.add_driver("R", [0.0, 1.0])
    assert m.flipped_joints(m.q0()) == []
    q = np.r_[0, 0, -1, 0, 1, 0, 0]                 # turned 180° about x about the hinge
    np.testing.assert_allclose(m.residual(q)[:5], 0.0, atol=1e-15)
    assert m.flipped_joints(q) == [("R", "axis_j parallel to axis_i (axis_i·axis_j = +1.00, "
                                         "-1.00 at the initial poses)")]


def test_flipped_joints_bad_input():
    import mbkin

    m, q, _ = joint_case("weld", np.random.default_rng(3), 0.2)
    with pytest.raises(mbkin.InputError, match=r"q: expected shape \(14,\)"):
        m.flipped_joints(q[:7])
    with pytest.raises(mbkin.InputError, match=r"q: expected finite values"):
        m.flipped_joints(np.full(14, np.nan))
    assert Mechanism().flipped_joints(np.zeros(0)) == []
