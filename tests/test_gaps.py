"""Gaps an audit of the suite found (issue 14): each test here fails under a mutation that
survived the rest of the suite.

- ``mbkin verify``'s pass threshold: the tolerances are the documented numbers, and a
  result off by 30x a tolerance fails (it would pass with tolerances loosened 1000x).
- The snap-level driver term: closed-form driven motions with degree-5 drivers (revolute
  and prismatic), every level to snap.
- ``angular_to_world``'s snap level: a spatial loop (RSSR) against an independent route
  (the scalar loop equation solved order by order in Taylor jets), to snap.
- Each singularity / redundancy check of the analysis caught by its own case, and a
  mechanism missing two ranks.
"""

import math
import warnings

import numpy as np
import pytest
from _jets import jconst, jmat, jmatvec, jpoly, jrot

import mbkin
from mbkin import SingularConfigurationError
from mbkin import analysis as an
from mbkin.models import load_mechanism
from mbkin.robot import reference

# --- verify's threshold ----------------------------------------------------------------------

DOCUMENTED = {"position": 1e-11, "velocity": 1e-11, "acceleration": 1e-11, "jerk": 1e-10,
              "snap": 1e-6}


def test_verify_tolerances_are_the_documented_numbers():
    assert reference.TOLERANCES == DOCUMENTED
    assert reference.TOLERANCES_FD == dict(DOCUMENTED, jerk=1e-8, snap=1e-5)


@pytest.mark.parametrize("factor, ok", [(30.0, False), (0.03, True)])
def test_verify_fails_a_result_off_by_30_tolerances(monkeypatch, factor, ok):
    robot = mbkin.load_robot("double_pendulum")
    true_ours = reference.ours

    def perturbed(mo, pts):
        out = true_ours(mo, pts)
        # each level off by factor x its tolerance, relative to the level's largest value
        return {lvl: x + factor * DOCUMENTED[lvl] * np.abs(x).max(axis=(-2, -1),
                                                                             keepdims=True)
                for lvl, x in out.items()}

    monkeypatch.setattr(reference, "ours", perturbed)
    rows = reference.compare(robot, samples=3, seed=1)
    assert [r[4] for r in rows] == [ok] * 5, rows


# --- degree-5 drivers: the snap-level driver term --------------------------------------------

COEF = [0.2, 0.9, -0.7, 0.45, -0.3, 0.12]   # degree 5: theta'''' = 24 c4 + 120 c5 t != 0


def _quiet(m, times):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mbkin.RedundantConstraintWarning)
        return mbkin.analyze(m, times, order=4)


def test_revolute_driven_by_degree_5_polynomial_to_snap():
    m = mbkin.Mechanism()
    m.add_body("arm")
    m.add_revolute("ground", (0, 0, 0), (0, 0, 1), "arm", (0, 0, 0), (0, 0, 1), name="A")
    m.add_driver("A", COEF)
    s = np.array([0.7, -0.2, 0.1])
    times = np.linspace(0.0, 1.3, 14)
    sol = mbkin.analyze(m, times, order=4)
    pm, body = sol.point("arm", s), sol.body("arm")
    for i, t in enumerate(times):
        th = jpoly(np.array(COEF)[:, None], t)[:, 0]
        r = jmatvec(jrot([0, 0, 1], th), s)   # (5, 3): position .. snap of the point
        scale = np.abs(r).max(axis=1)
        np.testing.assert_allclose(pm.position[i], r[0], atol=1e-12)
        np.testing.assert_allclose(pm.derivatives[i], r[1:], rtol=0,
                                   atol=1e-10 * scale[1:, None].max())
        np.testing.assert_allclose(body.angular[i][:, 2], th[1:], rtol=1e-11, atol=1e-11)
        np.testing.assert_allclose(body.angular[i][:, :2], 0.0, atol=1e-12)
    # the snap of the driver really is in play (not zero at every time)
    assert np.ptp(body.angular[:, 3, 2]) > 10.0


def test_prismatic_driven_by_degree_5_polynomial_to_snap():
    m = mbkin.Mechanism()
    m.add_body("slider", position=(0.1, 0.2, 0.0))
    h = np.array([1.0, 2.0, 2.0]) / 3.0
    m.add_prismatic("ground", (0.1, 0.2, 0.0), h, "slider", (0, 0, 0), h, name="P")
    m.add_driver("P", COEF)
    times = np.linspace(0.0, 1.3, 14)
    sol = mbkin.analyze(m, times, order=4)
    sl = sol.body("slider")
    for i, t in enumerate(times):
        x = jpoly(np.array(COEF)[:, None], t)[:, 0]   # the slide from the initial pose
        np.testing.assert_allclose(sl.position[i], [0.1, 0.2, 0.0] + x[0] * h, atol=1e-12)
        np.testing.assert_allclose(sl.linear[i], x[1:, None] * h, rtol=1e-11, atol=1e-11)
        np.testing.assert_allclose(sl.angular[i], 0.0, atol=1e-12)


# --- RSSR to snap against an independent route -----------------------------------------------

def _rssr_geometry():
    m, model = load_mechanism("rssr", return_model=True)
    q0 = m.q0()
    A0 = mbkin.ep_to_rotation(q0[10:14])                          # rocker's initial rotation
    axis = np.array([0.28221626051507914, 0.9407208683835973, 0.18814417367671946])
    return m, A0, axis


def _rssr_jets(t, psi0, A0, axis):
    """Crank-pin B, rocker-pin C jets (5, 3) and the rocker angle jet, at time t.

    The loop equation F = |B - C|^2 - L^2 = 0 is solved for psi order by order: at order
    k, F^(k) is affine in psi^(k) (every other term known), so two evaluations give it.
    """
    th = jpoly(np.array([[math.radians(30.0)], [2.0 * math.pi]]), t)[:, 0]
    B = jmatvec(jrot([0, 0, 1], th), [0.1, 0.0, 0.0])
    O = np.array([0.35, 0.05, 0.12])
    s_w = A0 @ np.array([0.25, 0.0, 0.0])

    def C_of(psi):
        C = jmatvec(jrot(axis, psi), s_w)
        C[0] += O
        return C

    def F_of(psi):
        d = B - C_of(psi)
        return np.array([sum(math.comb(k, j) * d[j] @ d[k - j] for j in range(k + 1))
                         for k in range(5)]) - np.array([0.16, 0, 0, 0, 0])

    psi = np.zeros(5)
    psi[0] = psi0
    for _ in range(60):   # scalar Newton on the position level
        f = F_of(psi)[0]
        e = 1e-7
        p2 = psi.copy()
        p2[0] += e
        df = (F_of(p2)[0] - f) / e
        step = f / df
        psi[0] -= step
        if abs(step) < 1e-15:
            break
    for k in range(1, 5):
        psi[k] = 0.0
        f0 = F_of(psi)[k]
        psi[k] = 1.0
        f1 = F_of(psi)[k]
        psi[k] = -f0 / (f1 - f0)
    assert np.max(np.abs(F_of(psi)) / (1.0 + np.abs(psi) ** 2)) < 1e-12
    return B, C_of(psi), psi


FLAG = [0.1, -0.8, 0.5, 0.3, -0.25, 0.1]   # the flag's driver, degree 5


def test_rssr_spatial_loop_to_snap_against_taylor_jets():
    # the RSSR of models/ plus a "flag" on the rocker, turning about the rocker's own x axis
    # (a driven revolute): the flag's angular velocity changes direction, so every term of
    # angular_to_world (to snap) is in play, inside a spatial loop
    m, A0, axis = _rssr_geometry()
    q0 = m.q0()
    m.add_body("flag", q0[7:10], q0[10:14])
    m.add_revolute("rocker", (0, 0, 0), (1.0, 0, 0), "flag", (0, 0, 0), (1.0, 0, 0), name="F")
    m.add_driver("F", FLAG)
    times = np.linspace(0.0, 1.0, 21)
    sol = mbkin.analyze(m, times, order=4)
    rocker, flag, pm = sol.body("rocker"), sol.body("flag"), sol.point("rocker_pin")
    fpt = sol.point("flag", (0.0, 0.1, 0.05))
    psi0 = 0.0
    for i, t in enumerate(times):
        _, C, psi = _rssr_jets(t, psi0, A0, axis)
        psi0 = psi[0]
        scale = np.abs(C[1:]).max()
        np.testing.assert_allclose(pm.position[i], C[0], atol=1e-10)
        np.testing.assert_allclose(pm.derivatives[i], C[1:], rtol=0, atol=1e-8 * scale)
        # the rocker turns about a fixed world axis: omega^(k) = psi^(k+1) axis
        w = psi[1:, None] * axis
        np.testing.assert_allclose(rocker.angular[i], w, rtol=0, atol=1e-8 * np.abs(w).max())
        np.testing.assert_allclose(rocker.rotation[i], jrot(axis, psi)[0] @ A0, atol=1e-10)
        # the flag: A = R(axis, psi) A0 Rx(theta); world omega from A_dot A^T, by jets
        th = jpoly(np.array(FLAG)[:, None], t)[:, 0]
        A = jmat(jmat(jrot(axis, psi), jconst(A0)), jrot([1.0, 0, 0], th))
        S = jmat(A[1:], np.swapaxes(A[:-1], 1, 2))     # derivatives 0..3 of skew(omega)
        wf = np.stack([S[:, 2, 1], S[:, 0, 2], S[:, 1, 0]], axis=-1)
        np.testing.assert_allclose(flag.rotation[i], A[0], atol=1e-10)
        np.testing.assert_allclose(flag.angular[i], wf, rtol=0, atol=1e-8 * np.abs(wf).max())
        r = jmatvec(A, [0.0, 0.1, 0.05])
        r[0] += [0.35, 0.05, 0.12]
        np.testing.assert_allclose(fpt.position[i], r[0], atol=1e-10)
        np.testing.assert_allclose(fpt.derivatives[i], r[1:], rtol=0,
                                   atol=1e-8 * np.abs(r[1:]).max())
    # the spatial loop makes every level non-trivial; the flag's axis turns
    assert np.abs(rocker.angular[:, 3]).max() > 1.0
    cross = np.cross(flag.angular[:, 0], flag.angular[:, 1])
    assert np.abs(cross).max() > 0.1


# --- singularity and redundancy checks, one case each ----------------------------------------

def _pendulum_with_distance(target, length):
    """A pendulum of arm 1 about z at the origin, its tip held at `length` from `target`:
    6 equations on 6 coordinates (square)."""
    m = mbkin.Mechanism()
    m.add_body("arm")
    m.add_revolute("ground", (0, 0, 0), (0, 0, 1), "arm", (0, 0, 0), (0, 0, 1), name="R")
    m.add_distance("ground", target, "arm", (1.0, 0, 0), length, name="D")
    return m


def test_square_singular_configuration_named():
    # tip pointing at the target point: the distance row is radial, the rotation tangent
    m = _pendulum_with_distance((2.0, 0, 0), 1.0)
    with pytest.raises(SingularConfigurationError, match="rank-deficient") as info:
        an.assemble(m)
    # the message names the motion the rows leave free: the arm's turn about z
    assert "arm: rotation about (0, 0, 1)" in str(info.value)


def test_linear_newton_convergence_is_a_singular_root(monkeypatch):
    # target out of reach but for one tangent position: a double root, Newton halves its
    # steps; with the plain rcond check disabled, the linear-convergence check alone fires
    monkeypatch.setattr(an, "SINGULAR_RCOND", 0.0)
    m = _pendulum_with_distance((0.0, 2.0, 0), 1.0)
    q = m.q0()
    with pytest.raises(SingularConfigurationError, match="converged only linearly"):
        an.assemble(m, q, tol=1e-14)


def test_rcond_collapse_along_a_motion(monkeypatch):
    # the slider of an offset-free slider-crank driven into the dead centre: with the other
    # checks disabled, the one-step collapse of the condition alone fires
    monkeypatch.setattr(an, "SINGULAR_RCOND", 0.0)
    monkeypatch.setattr(an, "LINEAR_RCOND", 0.0)
    m = mbkin.Mechanism()
    m.add_body("crank", ep=mbkin.rotation_to_ep(jrot([0, 0, 1], [0.6, 0, 0, 0, 0])[0]))
    a, b = 0.1, 0.3
    x0 = a * math.cos(0.6) + math.sqrt(b ** 2 - (a * math.sin(0.6)) ** 2)
    phi = -math.asin(a * math.sin(0.6) / b)
    m.add_body("rod", position=(a * math.cos(0.6), a * math.sin(0.6), 0),
               ep=mbkin.rotation_to_ep(jrot([0, 0, 1], [phi, 0, 0, 0, 0])[0]))
    m.add_body("slider", position=(x0, 0, 0))
    z, x = (0, 0, 1.0), (1.0, 0, 0)
    m.add_revolute("ground", (0, 0, 0), z, "crank", (0, 0, 0), z, name="A")
    m.add_revolute("crank", (a, 0, 0), z, "rod", (0, 0, 0), z, name="B")
    m.add_revolute("rod", (b, 0, 0), z, "slider", (0, 0, 0), z, name="C")
    m.add_prismatic("ground", (0, 0, 0), x, "slider", (0, 0, 0), x, name="P")
    m.add_driver("P", [0.0, (a + b - x0)])     # reaches the dead centre x = a + b at t = 1
    times = np.concatenate([np.linspace(0.0, 0.9, 10), [1.0 - 1e-12]])
    with pytest.raises(SingularConfigurationError, match="reciprocal condition") as info:
        _quiet(m, times)
    assert info.value.time == pytest.approx(1.0 - 1e-12)
    # and it is that check: without it the run goes through (rcond ~ 3e-7 is no exact zero)
    monkeypatch.setattr(an, "DROP_RCOND", 0.0)
    assert len(_quiet(m, times)) == len(times)


def test_overdetermined_rank_deficiency_is_refused():
    # a planar four-bar of revolutes without a driver: 20 rows on 18 coordinates, rank 17
    m = load_mechanism("fourbar")
    m2 = mbkin.Mechanism()
    q0 = m.q0()
    for i, name in enumerate(m.body_names):
        m2.add_body(name, q0[7 * i:7 * i + 3], q0[7 * i + 3:7 * i + 7])
    for j in m.joints.values():
        m2.add_revolute(m.body_names[j._bodies[0]] if j._bodies[0] >= 0 else "ground",
                        j.point_i, j.axis_i,
                        m.body_names[j._bodies[1]] if j._bodies[1] >= 0 else "ground",
                        j.point_j, j.axis_j, name=j.name)
    with pytest.raises(SingularConfigurationError, match=r"rank 17 < 18 coordinates") as info:
        an.assemble(m2)
    assert "1 degree(s) of freedom" in str(info.value)


def test_mechanism_missing_two_ranks():
    # a planar five-bar of revolutes (2 dof), not driven: 25 rows on 24 coordinates, rank 22
    m = mbkin.Mechanism()
    z = (0, 0, 1.0)
    pts = [(0.0, 0.0), (0.0, 0.2), (0.25, 0.3), (0.5, 0.2), (0.5, 0.0)]
    for k in range(4):
        (x1, y1), (x2, y2) = pts[k], pts[k + 1]
        ang = math.atan2(y2 - y1, x2 - x1)
        m.add_body(f"L{k}", position=(x1, y1, 0),
                   ep=(math.cos(ang / 2), 0, 0, math.sin(ang / 2)))
    m.add_revolute("ground", (0, 0, 0), z, "L0", (0, 0, 0), z, name="J0")
    for k in range(3):
        (x1, y1), (x2, y2) = pts[k], pts[k + 1]
        m.add_revolute(f"L{k}", (math.hypot(x2 - x1, y2 - y1), 0, 0), z, f"L{k + 1}", (0, 0, 0),
                       z, name=f"J{k + 1}")
    (x1, y1), (x2, y2) = pts[3], pts[4]
    m.add_revolute("L3", (math.hypot(x2 - x1, y2 - y1), 0, 0), z, "ground", (0.5, 0, 0), z,
                   name="J4")
    with pytest.raises(SingularConfigurationError, match=r"rank 22 < 24 coordinates") as info:
        an.assemble(m)
    assert "2 degree(s) of freedom" in str(info.value)


def test_redundant_rows_warned_and_named():
    m = load_mechanism("fourbar")
    with pytest.warns(mbkin.RedundantConstraintWarning, match=r"3 redundant constraint row"):
        an.assemble(m)
