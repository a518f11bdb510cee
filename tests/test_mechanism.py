"""Mechanism assembly: Jacobians against finite differences (both forms, off the manifold),
[.p] = 2 [.pi] G, ranks, right-hand sides against finite differences along arbitrary
motions, the sparse pattern, integrate, names and bad input."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from _fallback import HOWS, run_without_numba

import mbkin
from mbkin.mechanism import Mechanism
from mbkin.rotation import _ep_G, _ep_to_rotation

ROWS = {"spherical": 3, "revolute": 5, "universal": 4, "cylindrical": 4, "prismatic": 5,
        "weld": 6, "distance": 1}


def unit(v):
    return np.asarray(v, float) / np.linalg.norm(v)


def random_mechanism(rng, nb=5):
    """Every joint kind between random bodies (and the ground) at random poses, two drivers."""
    m = Mechanism()
    for b in range(nb):
        m.add_body(f"b{b}", rng.normal(size=3), unit(rng.normal(size=4)))
    n = rng.normal
    m.add_spherical("ground", n(size=3), "b0", n(size=3), name="S")
    m.add_revolute("b0", n(size=3), n(size=3), "b1", n(size=3), n(size=3), name="R")
    m.add_cylindrical("b1", n(size=3), n(size=3), 2, n(size=3), n(size=3), name="C")
    m.add_prismatic("b2", n(size=3), n(size=3), "b3", n(size=3), n(size=3), name="P")
    m.add_weld("b3", n(size=3), "b4", n(size=3), name="W")
    m.add_distance("b4", n(size=3), "ground", n(size=3), 1.3, name="D")
    m.add_revolute("ground", n(size=3), n(size=3), "b4", n(size=3), n(size=3), name="R2")
    # universal: axis_j perpendicular to axis_i at the initial poses
    hi = unit(n(size=3))
    Ai, Aj = _ep_to_rotation(m.q0()[3:7]), _ep_to_rotation(m.q0()[7 + 3:14])
    hj = Aj.T @ Ai @ unit(np.cross(hi, n(size=3)))
    m.add_universal("b0", n(size=3), hi, "b1", n(size=3), hj, name="U")
    m.add_driver("R", [0.1, 0.3, -0.2, 0.05, 0.01])
    m.add_driver("P", lambda t, k: (np.sin(t), np.cos(t), -np.sin(t), -np.cos(t), np.sin(t))[k])
    return m


def perturbed(m, rng, scale=0.2):
    # a configuration off the constraint manifold, unit Euler parameters
    return m.integrate(m.q0(), scale * rng.normal(size=6 * m.n_bodies))


def test_jacobian_pi_against_finite_differences_off_manifold(kernel):
    rng = np.random.default_rng(0)
    m = random_mechanism(rng)
    q, t, h = perturbed(m, rng), 0.3, 1e-6
    assert np.abs(m.residual(q, t)).max() > 1e-2       # really off the manifold
    J = m.jacobian(q, "pi")
    assert sp.issparse(J) and J.shape == (m.n_constraints, 6 * m.n_bodies)
    fd = np.empty(J.shape)
    for c in range(J.shape[1]):
        dx = np.zeros(J.shape[1])
        dx[c] = h
        fd[:, c] = (m.residual(m.integrate(q, dx), t) - m.residual(m.integrate(q, -dx), t)) / (2 * h)
    np.testing.assert_allclose(J.toarray(), fd, atol=1e-7)


def test_jacobian_p_against_finite_differences_off_unit_sphere(kernel):
    rng = np.random.default_rng(1)
    m = random_mechanism(rng)
    q = perturbed(m, rng)
    Q = q.reshape(-1, 7)
    Q[:, 3:] *= rng.uniform(0.8, 1.2, size=(len(Q), 1))   # |p| != 1: the residual uses p/|p|
    q, t, h = Q.ravel(), -0.4, 1e-6
    J = m.jacobian(q, "p")
    assert J.shape == (m.n_constraints, 7 * m.n_bodies)
    fd = np.empty(J.shape)
    for c in range(J.shape[1]):
        dq = np.zeros(J.shape[1])
        dq[c] = h
        fd[:, c] = (m.residual(q + dq, t) - m.residual(q - dq, t)) / (2 * h)
    np.testing.assert_allclose(J.toarray(), fd, atol=1e-7)


def test_p_form_is_twice_pi_form_times_G(kernel):
    rng = np.random.default_rng(2)
    m = random_mechanism(rng)
    q = perturbed(m, rng)
    Jpi, Jp = m.jacobian(q, "pi").toarray(), m.jacobian(q, "p").toarray()
    for b in range(m.n_bodies):
        G = _ep_G(q[7 * b + 3: 7 * b + 7])
        np.testing.assert_allclose(Jp[:, 7 * b: 7 * b + 3], Jpi[:, 6 * b: 6 * b + 3], atol=1e-15)
        np.testing.assert_allclose(Jp[:, 7 * b + 3: 7 * b + 7], 2 * Jpi[:, 6 * b + 3: 6 * b + 6] @ G,
                                   atol=1e-13)
        # and back: [.pi] = 1/2 [.p] G^T
        np.testing.assert_allclose(0.5 * Jp[:, 7 * b + 3: 7 * b + 7] @ G.T,
                                   Jpi[:, 6 * b + 3: 6 * b + 6], atol=1e-13)


def test_normalisation_rows():
    rng = np.random.default_rng(3)
    m = random_mechanism(rng)
    Q = m.q0().reshape(-1, 7).copy()
    Q[:, 3:] *= 1.1
    q = Q.ravel()
    r = m.residual(q, normalize=True)
    np.testing.assert_allclose(r[m.n_constraints:], 1.21 - 1.0, atol=1e-14)
    J = m.jacobian(q, "p", normalize=True).toarray()
    assert J.shape == (m.n_constraints + m.n_bodies, 7 * m.n_bodies)
    for b in range(m.n_bodies):
        row = np.zeros(7 * m.n_bodies)
        row[7 * b + 3: 7 * b + 7] = 2 * Q[b, 3:]
        np.testing.assert_allclose(J[m.n_constraints + b], row, atol=1e-15)
    names = m.constraint_names(normalize=True)
    assert names[-1] == f"b{m.n_bodies - 1}.ep_norm[0]" and len(names) == J.shape[0]
    with pytest.raises(mbkin.InputError, match="normalize"):
        m.jacobian(q, "pi", normalize=True)


def test_rank_of_each_joint_rows():
    rng = np.random.default_rng(4)
    m = random_mechanism(rng)
    J = m.jacobian(perturbed(m, rng, 0.05), "pi").toarray()
    for j in m.joints.values():
        assert len(j.rows) == ROWS[j.kind]
        assert np.linalg.matrix_rank(J[list(j.rows)], tol=1e-9) == ROWS[j.kind], j.name


def test_rhs_against_finite_differences_along_a_motion(kernel):
    # along an arbitrary (not admissible) motion, d^k Phi/dt^k = J x^(k) - rhs_k; the
    # derivatives of Phi(t) from its Chebyshev interpolant at 25 Chebyshev points on
    # [t - h, t + h] (Phi is analytic there: resolved to the last coefficients)
    from _jets import free_motion, to_qx
    from numpy.polynomial import chebyshev as C

    rng = np.random.default_rng(5)
    m = random_mechanism(rng)
    seeds = rng.integers(1 << 30, size=m.n_bodies)

    def state(tt):
        qx = [to_qx(*free_motion(np.random.default_rng(s), tt)) for s in seeds]
        return np.concatenate([a for a, _ in qx]), np.stack([b for _, b in qx])

    t, h, n = 0.2, 0.2, 25
    z = np.cos(np.pi * (np.arange(n) + 0.5) / n)                  # Chebyshev points on [-1, 1]
    phis = np.stack([m.residual(state(t + h * zz)[0], t + h * zz) for zz in z])   # (n, m)
    coef = C.chebfit(z, phis, n - 1)                              # interpolant (n, m)
    assert np.abs(coef[-4:]).max() < 1e-12 * np.abs(coef).max()   # converged: no wrap, no kink
    q, x = state(t)
    J = m.jacobian(q, "pi")
    for k, tol in ((1, 1e-12), (2, 1e-10), (3, 1e-9), (4, 3e-8)):
        dk = C.chebval(0.0, C.chebder(coef, k)) / h ** k
        assert np.abs(dk).max() > 1.0                             # a real motion off the manifold
        pred = J @ x[:, k - 1].ravel() - m.rhs(q, x, k, t)
        np.testing.assert_allclose(pred, dk, rtol=0, atol=tol * np.abs(dk).max(), err_msg=f"k={k}")


def test_pattern_is_fixed_and_refilled():
    rng = np.random.default_rng(6)
    m = random_mechanism(rng)
    q1, q2 = perturbed(m, rng), perturbed(m, rng)
    J1, J2 = m.jacobian(q1), m.jacobian(q2)
    np.testing.assert_array_equal(J1.indices, J2.indices)
    np.testing.assert_array_equal(J1.indptr, J2.indptr)
    assert not np.allclose(J1.data, J2.data)
    # no column of another body than the joint's two: the revolute R rows touch b0 and b1
    rows = list(m.joints["R"].rows)
    cols = np.unique(J1[rows].nonzero()[1])
    assert set(cols) <= set(range(0, 12))
    # adding a body invalidates and recomputes the pattern (more columns)
    m.add_body("extra")
    q = np.concatenate([q1, [0, 0, 0, 1, 0, 0, 0]])
    assert m.jacobian(q).shape == (m.n_constraints, 6 * m.n_bodies)
    np.testing.assert_allclose(m.jacobian(q).toarray()[:, :-6], J1.toarray(), atol=1e-15)


def test_integrate_applies_body_frame_rotation():
    rng = np.random.default_rng(7)
    m = random_mechanism(rng, nb=5)
    q = m.q0()
    dx = rng.normal(size=6 * m.n_bodies)
    q2 = m.integrate(q, dx)
    for b in range(m.n_bodies):
        th = dx[6 * b + 3: 6 * b + 6]
        a = np.linalg.norm(th)
        U = mbkin.skew(th / a)
        expw = np.eye(3) + np.sin(a) * U + (1 - np.cos(a)) * U @ U
        np.testing.assert_allclose(_ep_to_rotation(q2[7 * b + 3: 7 * b + 7]),
                                   _ep_to_rotation(q[7 * b + 3: 7 * b + 7]) @ expw, atol=1e-13)
        np.testing.assert_allclose(q2[7 * b: 7 * b + 3], q[7 * b: 7 * b + 3] + dx[6 * b: 6 * b + 3])
        assert abs(np.linalg.norm(q2[7 * b + 3: 7 * b + 7]) - 1) < 1e-14


def test_names_and_rows():
    m = Mechanism()
    m.add_body("crank", position=(0.5, 0, 0))
    assert m.add_revolute("ground", (0, 0, 0), (0, 0, 1), "crank", (-0.5, 0, 0), (0, 0, 1),
                          name="A") == "A"
    assert m.add_spherical("crank", (0.5, 0, 0), "ground", (1, 0, 0)) == "spherical0"
    assert m.add_driver("A", [0.0, 1.0]) == "A.driver[0]"
    assert m.constraint_names() == [f"A.revolute[{k}]" for k in range(5)] + \
        [f"spherical0.spherical[{k}]" for k in range(3)] + ["A.driver[0]"]
    assert m.joints["A"].rows == range(0, 5) and m.joints["A"].driver_row == 8
    assert m.body_names == ("crank",) and m.n_bodies == 1 and m.body_index("crank") == 0
    # pendulum: residual 0 at q0 and t = 0 except the second spherical (1 m off)
    r = m.residual(m.q0())
    np.testing.assert_allclose(r[:5], 0.0, atol=1e-15)
    np.testing.assert_allclose(r[8], 0.0, atol=1e-15)
    np.testing.assert_allclose(m.residual(m.q0(), t=0.3)[8], -0.3, atol=1e-14)


def test_revolute_driver_measures_relative_angle():
    # body j turned by 0.4 rad about axis_i (world z) from its initial pose: angle 0.4
    m = Mechanism()
    m.add_body("arm", position=(1, 0, 0))
    m.add_revolute("ground", (0, 0, 0), (0, 0, 2), "arm", (-1, 0, 0), (0, 0, 1), name="A")
    m.add_driver("A", [0.4])
    th = 0.4
    q = np.array([np.cos(th), np.sin(th), 0, np.cos(th / 2), 0, 0, np.sin(th / 2)])
    np.testing.assert_allclose(m.residual(q), 0.0, atol=1e-15)
    q_neg = np.array([np.cos(th), -np.sin(th), 0, np.cos(th / 2), 0, 0, -np.sin(th / 2)])
    np.testing.assert_allclose(m.residual(q_neg)[-1], -0.8, atol=1e-14)


def test_prismatic_driver_measures_slide():
    m = Mechanism()
    m.add_body("slider", position=(0, 0, 1))
    m.add_prismatic("ground", (0, 0, 0), (0, 0, 3), "slider", (0, 0, 0), (0, 0, 1), name="P")
    m.add_driver("P", [0.0, 2.0])
    q = np.array([0, 0, 1.6, 1, 0, 0, 0])
    np.testing.assert_allclose(m.residual(q, t=0.3), 0.0, atol=1e-15)
    x = np.zeros((1, 1, 6))
    x[0, 0, 2] = 2.0
    np.testing.assert_allclose(m.jacobian(q) @ x[:, 0].ravel(), m.rhs(q, None, 1, 0.3), atol=1e-15)


def _pendulum():
    m = Mechanism()
    m.add_body("link", position=(0.5, 0, 0))
    m.add_revolute("ground", (0, 0, 0), (0, 0, 1), "link", (-0.5, 0, 0), (0, 0, 1), name="A")
    return m


@pytest.mark.parametrize("call, match", [
    (lambda m: m.add_spherical("nope", (0, 0, 0), "link", (0, 0, 0), name="J"),
     r"joint 'J'.*body_i.*unknown body 'nope'.*ground, link"),
    (lambda m: m.add_spherical("link", (0, 0, 0), 3, (0, 0, 0), name="J"),
     r"joint 'J'.*body_j.*unknown body 3"),
    (lambda m: m.add_revolute("ground", (0, 0, 0), (0, 0, 0), "link", (0, 0, 0), (0, 0, 1),
                              name="J"), r"joint 'J'.*axis_i.*non-zero"),
    (lambda m: m.add_prismatic("ground", (0, 0, 0), (0, 0, 1), "link", (0, 0, 0), (0, 0, 0),
                               name="J"), r"joint 'J'.*axis_j.*non-zero"),
    (lambda m: m.add_universal("ground", (0, 0, 0), (0, 0, 1), "link", (0, 0, 0), (0, 1, 1),
                               name="J"), r"joint 'J'.*axis_j.*perpendicular"),
    (lambda m: m.add_spherical("link", (0, 0), "ground", (0, 0, 0), name="J"),
     r"joint 'J'.*point_i.*shape"),
    (lambda m: m.add_spherical("link", (0, 0, 0), "link", (0, 0, 0), name="J"),
     r"joint 'J'.*body_j"),
    (lambda m: m.add_distance("link", (0, 0, 0), "ground", (0, 0, 0), 0.0, name="J"),
     r"joint 'J'.*length"),
    (lambda m: m.add_weld("link", (0, 0, 0), "ground", (0, 0, 0), name="J", frame_i=np.ones((3, 3))),
     r"joint 'J'.*frame_i"),
    (lambda m: m.add_spherical("link", (0, 0, 0), "ground", (0, 0, 0), name="A"),
     r"name.*'A' already exists"),
    (lambda m: m.add_body("link"), r"name.*'link' already exists"),
    (lambda m: m.add_body("b", ep=(1, 1, 0, 0)), r"ep"),
    (lambda m: m.add_driver("B", [0, 1]), r"joint_name.*unknown joint 'B'.*A"),
    (lambda m: m.residual(np.zeros(6)), r"q: expected shape \(7,\).*got \(6,\)"),
    (lambda m: m.jacobian(np.zeros(8)), r"q: expected shape \(7,\)"),
    (lambda m: m.jacobian(m.q0(), wrt="x"), r"wrt"),
    (lambda m: m.rhs(m.q0(), None, 2), r"x: expected shape \(1, n, 6\)"),
    (lambda m: m.rhs(m.q0(), np.zeros((2, 1, 6)), 2), r"x: expected shape \(1, n, 6\)"),
    (lambda m: m.rhs(m.q0(), None, 5), r"order"),
    (lambda m: m.integrate(m.q0(), np.zeros(5)), r"dx"),
    (lambda m: m.add_driver("A", [[0, 1]]), r"joint 'A'.*motion"),
    (lambda m: m.jacobian(np.r_[m.q0()[:3], 0.0, 0, 0, 0]), r"q: Euler parameters of body 'link'.*zero"),
    (lambda m: m.residual(np.r_[m.q0()[:3], 0.0, 0, 0, 0]), r"q: Euler parameters.*zero"),
    (lambda m: m.rhs(np.r_[m.q0()[:3], 0.0, 0, 0, 0], np.zeros((1, 3, 6)), 4),
     r"q: Euler parameters.*zero"),
    (lambda m: m.residual(m.q0(), t=np.nan), r"t: expected a finite float time \[s\], got nan"),
    (lambda m: m.residual(m.q0(), t=np.inf), r"t: expected a finite float time"),
    (lambda m: m.residual(m.q0(), t="a"), r"t: expected a finite float time.*'a'"),
    (lambda m: m.residual(m.q0(), t=[0.1, 0.2]), r"t: expected a finite float time"),
    (lambda m: m.residual(m.q0(), t=True), r"t: expected a finite float time"),
    (lambda m: m.rhs(m.q0(), None, 1, t=np.nan), r"t: expected a finite float time"),
    (lambda m: m.rhs(m.q0(), np.zeros((1, 3, 6)), 4, t="a"), r"t: expected a finite float time"),
    (lambda m: m.rhs(m.q0(), np.zeros((1, 3, 6)), 2.0), r"order: expected 1, 2, 3 or 4"),
    (lambda m: m.rhs(m.q0(), np.zeros((1, 3, 6)), True), r"order: expected 1, 2, 3 or 4"),
    (lambda m: m.rhs(m.q0(), np.zeros((1, 6)), 2), r"x: expected shape \(1, n, 6\).*got \(1, 6\)"),
    (lambda m: m.rhs(m.q0(), np.zeros((1, 1, 6)), 3), r"x: expected shape \(1, n, 6\) with n >= 2"),
    (lambda m: m.rhs(m.q0(), np.full((1, 1, 6), np.nan), 2), r"x: expected finite values"),
])
def test_bad_input(call, match):
    m = _pendulum()
    with pytest.raises(mbkin.InputError, match=match):
        call(m)


@pytest.mark.parametrize("value", ["x", None, [1.0, 2.0], np.nan, "1.5"])
def test_callable_driver_returning_a_non_number(value):
    m = _pendulum()
    m.add_driver("A", lambda t, k: value)
    with pytest.raises(mbkin.InputError, match=r"joint 'A': driver motion: expected f\(t, k\) "
                                               r"to return a finite float.*k = 0"):
        m.residual(m.q0(), t=0.5)
    x = np.zeros((1, 3, 6))
    with pytest.raises(mbkin.InputError, match=r"joint 'A': driver motion.*k = 4"):
        m.rhs(m.q0(), x, 4, t=0.5)


def test_time_accepts_numpy_and_int_scalars():
    m = _pendulum()
    m.add_driver("A", [0.0, 1.0])                       # theta = t
    q = m.q0()
    ref = m.residual(q, 0.25)
    assert abs(ref[-1] + 0.25) < 1e-15                 # wrap(0 - t)
    for t in (np.float64(0.25), np.array(0.25), np.float32(0.25)):
        np.testing.assert_allclose(m.residual(q, t), ref, atol=1e-15)
    np.testing.assert_allclose(m.rhs(q, None, 1, t=np.int64(2)), m.rhs(q, None, 1, t=2.0), atol=0)


def test_joint_points_and_axes_are_public_and_read_only():
    m = _pendulum()
    m.add_body("ball", position=(2, 0, 0))
    m.add_spherical("link", (0.5, 0, 0), "ball", (-1, 0, 0), name="S")
    m.add_prismatic("ground", (1, 2, 3), (0, 0, 2), "ball", (0, 0, 0), (0, 3, 4), name="P")
    A, S, P = m.joints["A"], m.joints["S"], m.joints["P"]
    np.testing.assert_array_equal(A.point_i, [0, 0, 0])
    np.testing.assert_array_equal(A.point_j, [-0.5, 0, 0])
    np.testing.assert_array_equal(S.point_i, [0.5, 0, 0])
    assert S.axis_i is None and S.axis_j is None
    np.testing.assert_allclose(P.axis_i, [0, 0, 1], atol=1e-15)          # normalised
    np.testing.assert_allclose(P.axis_j, [0, 0.6, 0.8], atol=1e-15)
    np.testing.assert_array_equal(P.point_i, [1, 2, 3])
    with pytest.raises(ValueError):
        P.point_i[0] = 5.0
    with pytest.raises(ValueError):
        P.axis_j[:] = 0.0
    np.testing.assert_array_equal(m.joints["P"].point_i, [1, 2, 3])
    with pytest.raises(AttributeError):
        P.point_i = np.zeros(3)


def test_driver_on_a_joint_that_cannot_take_one():
    m = _pendulum()
    m.add_body("ball", position=(2, 0, 0))
    m.add_spherical("link", (0.5, 0, 0), "ball", (-1, 0, 0), name="S")
    with pytest.raises(mbkin.MbkinError, match=r"'S' is a spherical joint.*cannot take a driver"):
        m.add_driver("S", [0, 1])
    m.add_driver("A", [0, 1])
    with pytest.raises(mbkin.MbkinError, match=r"'A' already has a driver"):
        m.add_driver("A", [0, 2])


def test_slider_crank_example(capsys):
    # the hand-built slider-crank: every level of the slider against its closed form
    import os
    import runpy

    path = os.path.join(os.path.dirname(__file__), "..", "examples", "slider_crank_by_hand.py")
    ns = runpy.run_path(path, run_name="__main__")
    out = capsys.readouterr().out
    assert "snap" in out
    i, x, q = ns["i"], ns["x"], ns["q"]
    assert abs(q[7 * i] - ns["slider_x"](ns["t"])) < 1e-12
    np.testing.assert_allclose(x[i, :, 0], ns["ref"], rtol=1e-10, atol=0)
    # the example's exact (Taylor-series) reference against Cauchy's integral formula
    # f^(k)(t) = k!/(2 pi i) \oint f(z)/(z - t)^(k+1) dz of the analytic closed form,
    # on a circle of radius 0.4 s (trapezoidal rule, exponentially accurate)
    from math import factorial

    f, t, r = ns["slider_x"], ns["t"], 0.4
    phi = 2 * np.pi * np.arange(64) / 64
    fz = f(t + r * np.exp(1j * phi))
    cauchy = [(factorial(k) / (64 * r**k) * np.sum(fz * np.exp(-1j * k * phi))).real
              for k in range(1, 5)]
    np.testing.assert_allclose(ns["ref"], cauchy, rtol=1e-12, atol=0)
    assert "relative difference" in out
    np.testing.assert_allclose(x[i, :, 1:], 0.0, atol=1e-12)      # the slider only slides


# --- the compiled kernels (numba) against the numpy reference ------------------------------

def test_compiled_kernels_equal_numpy_reference():
    from mbkin import _kernels
    from mbkin.constraints.primitives import BodyState

    def numpy_side(f, *args):
        with _kernels.use("numpy"):
            return f(*args)

    rng = np.random.default_rng(21)
    m = random_mechanism(rng)
    nb = m.n_bodies
    Q = perturbed(m, rng).reshape(nb, 7)
    Q[:, 3:] *= rng.uniform(0.7, 1.3, size=(nb, 1))          # |p| != 1
    x = rng.normal(size=(nb, 4, 6))
    m.residual(Q.ravel())                                      # compiles the model
    table = m._compiled.table
    with _kernels.use("compiled"):                              # also under MBKIN_NUMBA=0
        _check_body_states_and_tables(BodyState, table, Q, x, numpy_side)


def _check_body_states_and_tables(BodyState, table, Q, x, numpy_side):
    for order in range(5):
        ref, fast = numpy_side(BodyState, Q, x, order), BodyState(Q, x, order)
        for attr in ("A", "p", "n2", "S", "W"):
            a, b = getattr(ref, attr), getattr(fast, attr)
            assert a.shape == b.shape, attr
            np.testing.assert_allclose(b, a, rtol=0, atol=1e-14 * (1 + np.abs(a).max(initial=0)),
                                       err_msg=f"{attr} order {order}")
        for offsets in (False, True):
            for npl in (None, 0, order):
                L0, off0 = numpy_side(table.evaluate, ref, order, offsets, npl)
                L1, off1 = table.evaluate(ref, order, offsets, npl)
                assert L0.shape == L1.shape == (order + 1, 3, table.body.size)
                np.testing.assert_allclose(L1, L0, rtol=0, atol=1e-13 * (1 + np.abs(L0).max()))
                if offsets:
                    np.testing.assert_allclose(off1, off0, rtol=0, atol=1e-14 * np.abs(off0).max())


def test_mechanism_without_numba_gives_the_same_numbers():
    from mbkin import _kernels

    rng = np.random.default_rng(22)
    m = random_mechanism(rng)
    q, x, t = perturbed(m, rng), rng.normal(size=(m.n_bodies, 4, 6)), 0.4
    calls = {"residual": lambda: m.residual(q, t, normalize=True),
             "pi": lambda: m.jacobian(q).toarray(),
             "p": lambda: m.jacobian(q, "p", normalize=True).toarray()}
    calls.update({f"rhs{k}": (lambda k=k: m.rhs(q, x, k, t)) for k in range(1, 5)})
    with _kernels.use("compiled"):
        fast = {k: f() for k, f in calls.items()}
    for k, f in calls.items():
        with _kernels.use("numpy"):
            ref = f()
        np.testing.assert_allclose(fast[k], ref, rtol=0, atol=1e-12 * (1 + np.abs(ref).max()),
                                   err_msg=k)


_CHILD = """
import sys
{block}
import numpy as np
from mbkin.mechanism import Mechanism
from mbkin import _kernels
m = Mechanism()
m.add_body("a", (1.0, 0, 0))
m.add_revolute("ground", (0, 0, 0), (0, 0, 1), "a", (-1.0, 0, 0), (0, 0, 1))
q = m.q0() + 0.01
x = np.full((1, 3, 6), 0.5)
print(_kernels.compiled("constraints") is None, sys.modules.get("numba") is not None,
      repr(float(np.abs(m.rhs(q, x, 4)).sum() + np.abs(m.jacobian(q).data).sum())))
"""


@pytest.mark.parametrize("how", HOWS)
def test_numpy_fallback_in_a_fresh_process(how):
    no_kernel, numba_loaded, value = run_without_numba(_CHILD, how)
    assert no_kernel == "True" and numba_loaded == "False"
    # the same numbers as this process (kernel) computes
    m = Mechanism()
    m.add_body("a", (1.0, 0, 0))
    m.add_revolute("ground", (0, 0, 0), (0, 0, 1), "a", (-1.0, 0, 0), (0, 0, 1))
    q, x = m.q0() + 0.01, np.full((1, 3, 6), 0.5)
    ref = float(np.abs(m.rhs(q, x, 4)).sum() + np.abs(m.jacobian(q).data).sum())
    assert abs(float(value) - ref) <= 1e-13 * ref


def test_jacobian_data_fast_path_reuses_its_pattern():
    rng = np.random.default_rng(23)
    m = random_mechanism(rng)
    q1, q2 = perturbed(m, rng), perturbed(m, rng)
    for wrt, normalize in (("pi", False), ("p", False), ("p", True)):
        d1, pat1 = m._jacobian_data(q1, wrt, normalize)
        d2, pat2 = m._jacobian_data(q2, wrt, normalize)
        assert pat1.indices is pat2.indices and pat1.indptr is pat2.indptr
        assert not np.shares_memory(d1, d2)
        J = m.jacobian(q2, wrt, normalize)
        np.testing.assert_array_equal(J.indices, pat2.indices)
        np.testing.assert_array_equal(J.indptr, pat2.indptr)
        np.testing.assert_array_equal(J.data, d2)
        assert J.shape == pat2.shape and J.has_sorted_indices
        # a matrix changed in place (eliminate_zeros edits indices/indptr) leaves the pattern intact
        J.data[:3] = 0.0
        J.eliminate_zeros()
        np.testing.assert_array_equal(m.jacobian(q2, wrt, normalize).toarray(),
                                      sp.csr_matrix((d2, pat2.indices, pat2.indptr),
                                                    shape=pat2.shape).toarray())
        assert m.jacobian(q2, wrt, normalize).nnz == d2.size


@pytest.mark.parametrize("name", ["ur5", "panda", "anymal"])
def test_no_flipped_joints_on_robot_configurations(name):
    # any configuration of the robot's own joints is on the branch of its neutral pose
    import pinocchio as pin

    robot = mbkin.load_robot(name)
    m = robot.mechanism()
    model = robot.model
    rng = np.random.default_rng(["ur5", "panda", "anymal"].index(name) + 70)
    qs = np.stack([pin.integrate(model, pin.neutral(model), rng.uniform(-np.pi, np.pi, model.nv))
                   for _ in range(20)])
    q_abs, _ = robot.motion(qs).cartesian()
    kinds = {j.kind for j in m.joints.values()}
    assert kinds & {"revolute", "prismatic", "weld"}
    for q in q_abs:
        assert np.abs(m.residual(q)).max() < 1e-12
        assert m.flipped_joints(q) == []
    # and a hinge of the arm turned over (axis reversed) is named
    j = next(j for j in m.joints.values() if j.kind == "revolute" and j.body_i != "ground")
    b = m.body_index(j.body_j)
    q = q_abs[0].copy()
    A = _ep_to_rotation(q[7 * b + 3:7 * b + 7])
    P = q[7 * b:7 * b + 3] + A @ j.point_j
    n = np.cross(A @ j.axis_j, rng.normal(size=3))
    n /= np.linalg.norm(n)
    R = 2 * np.outer(n, n) - np.eye(3)                      # half-turn about n
    q[7 * b:7 * b + 3] = P + R @ (q[7 * b:7 * b + 3] - P)
    q[7 * b + 3:7 * b + 7] = mbkin.rotation_to_ep(R @ A)
    assert np.abs(m.residual(q)[list(j.rows)]).max() < 1e-12
    assert [n for n, _ in m.flipped_joints(q)][:1] == [j.name]


def test_mjcf_weld_turned_over_by_the_ball_is_named():
    # loop_fourbar.xml: an arm on a ball joint welded to the rocker; the ball turned by 180°
    # about z keeps the weld's point and its dot-1 rows satisfied, on the mirror branch
    import os

    import pinocchio as pin

    robot = mbkin.load_robot(os.path.join(os.path.dirname(__file__), "data", "loop_fourbar.xml"))
    m, model = robot.mechanism(), robot.model
    ball = next(j for j in model.joints if j.nq == 4)
    rows = list(m.joints["weld0"].rows)
    rng = np.random.default_rng(77)
    for xyzw, expected in (([0, 0, 0, 1], []), ([0, 0, 1, 0], ["weld0"])):
        for _ in range(3):
            q = pin.integrate(model, pin.neutral(model), rng.uniform(-np.pi, np.pi, model.nv))
            q[ball.idx_q:ball.idx_q + 4] = xyzw
            qa, _ = robot.motion(q).cartesian()
            assert np.abs(m.residual(qa)[rows]).max() < 1e-12
            flips = m.flipped_joints(qa)
            assert [n for n, _ in flips] == expected
            if expected:
                assert flips[0][1] == "frames 180° apart about z (of frame_i)"
