"""Kinematic analysis: closed-form four-bar and slider-crank to snap, redundancy, failures.

The references solve the planar loop-closure equations independently of mbkin: positions
by circle intersection / arcsine, and the derivatives to the 4th order by solving the
differentiated loop equation order by order on truncated Taylor series (jets) of
exp(i theta(t)).
"""

from __future__ import annotations

import math
import re
import warnings

import numpy as np
import pytest

import mbkin
from mbkin.analysis import TOLERANCE, RedundantConstraintWarning, analyze, assemble
from mbkin.mechanism import Mechanism
from mbkin.models import load_mechanism

TWO_PI = 2.0 * math.pi
Z = (0.0, 0.0, 1.0)
O = (0.0, 0.0, 0.0)

# the shipped four-bar (models/fourbar.toml): ground d, crank a, coupler b, rocker c [m]
D4, A4, B4, C4 = 0.30, 0.10, 0.35, 0.25
TH2_0 = math.radians(30.0)           # crank angle at t = 0 [rad], turning at 2 pi rad/s
COUPLER_POINT = np.array([0.175, 0.10, 0.0])
# the shipped slider-crank: crank a, rod b, slider offset e [m]
AS, BS, ES = 0.05, 0.20, 0.01


# --- jets: truncated Taylor series in tau = t - t0, coefficients c[k] (value^(k) = k! c[k]) ---

def _exp_i(c, K):
    """Coefficients of exp(i theta) from those of theta, to order K: E' = i theta' E."""
    E = np.zeros(K + 1, complex)
    E[0] = np.exp(1j * c[0])
    for k in range(1, K + 1):
        E[k] = 1j / k * sum(j * c[j] * E[k - j] for j in range(1, k + 1))
    return E


def _exp_i_partial(c, E, k):
    # E[k] without the term i c[k] E[0] (c[k] unknown yet)
    return 1j / k * sum(j * c[j] * E[k - j] for j in range(1, k))


def fourbar_reference(t, K=4):
    """Crank, coupler, rocker angles and their derivatives to order K; coupler point motion.

    Returns th (3, K+1) [rad/s^k] for crank, coupler, rocker and P (K+1, 2) coupler point.
    """
    th2 = TH2_0 + TWO_PI * t
    B = A4 * np.exp(1j * th2)
    # C on both circles |C - B| = b, |C - O4| = c, the branch with C above the line B O4
    O4 = D4 + 0j
    dist = abs(O4 - B)
    ex = (O4 - B) / dist
    xx = (B4**2 - C4**2 + dist**2) / (2 * dist)
    C = B + ex * (xx + 1j * math.sqrt(B4**2 - xx**2))
    c2 = np.zeros(K + 1)
    c2[0], c2[1] = th2, TWO_PI
    c3, c4 = np.zeros(K + 1), np.zeros(K + 1)
    c3[0], c4[0] = np.angle(C - B), np.angle(C - O4)
    E2 = _exp_i(c2, K)
    E3, E4 = np.zeros(K + 1, complex), np.zeros(K + 1, complex)
    E3[0], E4[0] = np.exp(1j * c3[0]), np.exp(1j * c4[0])
    # loop: a E2 + b E3 - c E4 = d; order k: i b c3_k E3_0 - i c c4_k E4_0 = -(a E2_k + b R3 - c R4)
    for k in range(1, K + 1):
        R3, R4 = _exp_i_partial(c3, E3, k), _exp_i_partial(c4, E4, k)
        rhs = -(A4 * E2[k] + B4 * R3 - C4 * R4)
        u, v = 1j * B4 * E3[0], -1j * C4 * E4[0]
        c3[k], c4[k] = np.linalg.solve([[u.real, v.real], [u.imag, v.imag]], [rhs.real, rhs.imag])
        E3[k], E4[k] = R3 + 1j * c3[k] * E3[0], R4 + 1j * c4[k] * E4[0]
    fact = np.array([math.factorial(k) for k in range(K + 1)])
    th = np.stack([c2, c3, c4]) * fact
    P = (A4 * E2 + complex(COUPLER_POINT[0], COUPLER_POINT[1]) * E3) * fact
    return th, np.stack([P.real, P.imag], axis=1)


def slider_crank_reference(t, K=4):
    """Rod angle and slider position with derivatives to order K: (th3 (K+1,), x (K+1,))."""
    th2 = TH2_0 + TWO_PI * t
    c2 = np.zeros(K + 1)
    c2[0], c2[1] = th2, TWO_PI
    c3 = np.zeros(K + 1)
    c3[0] = math.asin((ES - AS * math.sin(th2)) / BS)
    x = np.zeros(K + 1)
    x[0] = AS * math.cos(th2) + BS * math.cos(c3[0])
    E2 = _exp_i(c2, K)
    E3 = np.zeros(K + 1, complex)
    E3[0] = np.exp(1j * c3[0])
    # loop: a E2 + b E3 = x + i e; order k: i b c3_k E3_0 - x_k = -(a E2_k + b R3)
    for k in range(1, K + 1):
        R3 = _exp_i_partial(c3, E3, k)
        rhs = -(AS * E2[k] + BS * R3)
        u = 1j * BS * E3[0]
        c3[k], x[k] = np.linalg.solve([[u.real, -1.0], [u.imag, 0.0]], [rhs.real, rhs.imag])
        E3[k] = R3 + 1j * c3[k] * E3[0]
    fact = np.array([math.factorial(k) for k in range(K + 1)])
    return c3 * fact, x * fact


def _close(got, ref, tol=1e-9):
    # |got - ref| <= tol * max(1, |ref|max): relative for large derivative levels
    got, ref = np.broadcast_arrays(np.asarray(got, float), np.asarray(ref, float))
    if got.size == 0:
        assert got.shape == ref.shape
        return
    err = float(np.max(np.abs(got - ref)))
    assert err <= tol * max(1.0, float(np.max(np.abs(ref)))), (err, float(np.max(np.abs(ref))))


def _analyze_quiet(m, times, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RedundantConstraintWarning)
        return analyze(m, times, **kw)


def _planar_angle(A):
    return np.unwrap(np.arctan2(A[:, 1, 0], A[:, 0, 0]))


# --- closed forms ----------------------------------------------------------------------

def test_fourbar_against_loop_closure_to_snap(kernel):
    m = load_mechanism("fourbar")
    times = np.linspace(0.0, 1.0, 41)
    sol = _analyze_quiet(m, times)
    refs = [fourbar_reference(t) for t in times]
    th = np.array([r[0] for r in refs])          # (T, 3 links, 5)
    P = np.array([r[1] for r in refs])           # (T, 5, 2)
    for li, name in enumerate(("crank", "coupler", "rocker")):
        body = sol.body(name)
        ang = _planar_angle(body.rotation)
        ref0 = th[:, li, 0]
        _close(ang - ref0 - TWO_PI * np.round((ang[0] - ref0[0]) / TWO_PI), 0.0)
        # world angular velocity .. its 3rd derivative: z = theta^(k+1), x = y = 0
        _close(body.angular[:, :, 2], th[:, li, 1:])
        _close(body.angular[:, :, :2], 0.0)
    pm = sol.point("coupler", COUPLER_POINT)
    _close(pm.position[:, :2], P[:, 0])
    _close(pm.position[:, 2], 0.0)
    for k in range(4):
        _close(pm.derivatives[:, k, :2], P[:, k + 1])
    _close(pm.snap[:, :2], P[:, 4])
    assert sol.residual.max() <= TOLERANCE


def test_fourbar_angles_meet_the_closed_form_to_1e13_at_the_default_tolerance(kernel):
    # Newton stops at max |Phi| <= 1e-11, then polishes: the angles are ~1e-14 off the
    # circle intersection (Freudenstein), not ~1e-10 (the accuracy of the stopping test)
    m = load_mechanism("fourbar")
    times = np.linspace(0.0, 1.0, 201)
    for order in (0, 4):
        sol = _analyze_quiet(m, times, order=order)
        th = np.array([fourbar_reference(t, K=1)[0][:, 0] for t in times])   # (T, 3)
        for li, name in enumerate(("crank", "coupler", "rocker")):
            A = sol.body(name).rotation
            got = np.arctan2(A[:, 1, 0], A[:, 0, 0])
            err = np.abs(np.angle(np.exp(1j * (got - th[:, li]))))
            assert err.max() <= 1e-13 * max(1.0, np.abs(th[:, li]).max()), (name, err.max())
        assert sol.residual.max() <= 1e-13
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RedundantConstraintWarning)
        q = assemble(m, t=0.37)
    assert np.abs(m.residual(q, 0.37)).max() <= 1e-13


def test_slider_crank_against_loop_closure_to_snap(kernel):
    m = load_mechanism("slider_crank")
    times = np.linspace(0.0, 1.0, 41)
    sol = _analyze_quiet(m, times)
    refs = [slider_crank_reference(t) for t in times]
    th3 = np.array([r[0] for r in refs])
    x = np.array([r[1] for r in refs])
    rod = sol.body("rod")
    _close(_planar_angle(rod.rotation), th3[:, 0])
    _close(rod.angular[:, :, 2], th3[:, 1:])
    slider = sol.body("slider")
    _close(slider.position[:, 0], x[:, 0])
    _close(slider.position[:, 1:], np.broadcast_to([ES, 0.0], (len(times), 2)))
    _close(slider.linear[:, :, 0], x[:, 1:])
    _close(slider.linear[:, :, 1:], 0.0)
    _close(slider.angular, 0.0)
    # the piston pin is the rod's far end as well: the same motion from both bodies
    pin_rod = sol.point("rod", (BS, 0.0, 0.0))
    _close(pin_rod.derivatives[:, :, 0], x[:, 1:])
    _close(pin_rod.position[:, 0], x[:, 0])


def test_reference_jets_match_finite_differences():
    # the references themselves: the order-k jet against a central difference of order k-1
    h = 1e-4
    for ref in (lambda t: fourbar_reference(t)[0][1], lambda t: slider_crank_reference(t)[1]):
        for t in (0.1, 0.63):
            fd = (ref(t + h) - ref(t - h)) / (2 * h)
            mid = ref(t)
            np.testing.assert_allclose(fd[:-1], mid[1:], rtol=1e-6, atol=1e-6 * np.abs(mid).max())


# --- assembly -------------------------------------------------------------------------

def test_assemble_from_a_perturbed_guess_finds_the_closed_form(kernel):
    rng = np.random.default_rng(5)
    m = load_mechanism("fourbar")
    q0 = m.q0()
    guess = m.integrate(q0, 0.02 * rng.normal(size=q0.size - q0.size // 7))
    with pytest.warns(RedundantConstraintWarning, match="D.revolute"):
        q = assemble(m, guess, t=0.3)
    assert np.abs(m.residual(q, 0.3)).max() <= TOLERANCE
    np.testing.assert_allclose(np.linalg.norm(q.reshape(3, 7)[:, 3:], axis=1), 1.0, atol=1e-14)
    th, _ = fourbar_reference(0.3)
    A = mbkin.ep_to_rotation(q.reshape(3, 7)[:, 3:])
    got = np.arctan2(A[:, 1, 0], A[:, 0, 0])
    np.testing.assert_allclose(np.angle(np.exp(1j * (got - th[:, 0]))), 0.0, atol=1e-10)


def test_assemble_square_system_without_warning():
    m = load_mechanism("rssr")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        q = assemble(m, t=0.37)
    assert np.abs(m.residual(q, 0.37)).max() <= TOLERANCE


def _ep_z(th):
    return (math.cos(th / 2), 0.0, 0.0, math.sin(th / 2))


def _fourbar_bodies(m, a, b, c, d, th2, branch):
    # closed poses by circle intersection; link frames: x along each link from its first pin
    B = a * np.exp(1j * th2)
    O4 = d + 0j
    dist = abs(O4 - B)
    ex = (O4 - B) / dist
    xx = (b * b - c * c + dist * dist) / (2 * dist)
    C = B + ex * (xx + branch * 1j * math.sqrt(max(b * b - xx * xx, 0.0)))
    m.add_body("crank", (0, 0, 0), _ep_z(th2))
    m.add_body("coupler", (B.real, B.imag, 0.0), _ep_z(np.angle(C - B)))
    m.add_body("rocker", (d, 0.0, 0.0), _ep_z(np.angle(C - O4)))


def _proper_fourbar(a=A4, b=B4, c=C4, d=D4, drive=True, th2=TH2_0, branch=1.0):
    """The four-bar with exactly 18 independent equations: R (crank), S, U, R (rocker)."""
    m = Mechanism()
    _fourbar_bodies(m, a, b, c, d, th2, branch)
    m.add_revolute("ground", O, Z, "crank", O, Z, name="A")
    m.add_spherical("crank", (a, 0, 0), "coupler", O, name="B")
    # universal: coupler z and the rocker's x (along the rocker): locks the coupler's spin
    m.add_universal("coupler", (b, 0, 0), Z, "rocker", (c, 0, 0), (1.0, 0.0, 0.0), name="C")
    m.add_revolute("ground", (d, 0, 0), Z, "rocker", O, Z, name="D")
    if drive:
        m.add_driver("A", [0.0, TWO_PI])
    return m


def _revolute_fourbar(a=A4, b=B4, c=C4, d=D4, drive=True, th2=TH2_0, branch=1.0):
    """The four-bar as users model it: four revolutes (20 equations of rank 17)."""
    m = Mechanism()
    _fourbar_bodies(m, a, b, c, d, th2, branch)
    m.add_revolute("ground", O, Z, "crank", O, Z, name="A")
    m.add_revolute("crank", (a, 0, 0), Z, "coupler", O, Z, name="B")
    m.add_revolute("coupler", (b, 0, 0), Z, "rocker", (c, 0, 0), Z, name="C")
    m.add_revolute("ground", (d, 0, 0), Z, "rocker", O, Z, name="D")
    if drive:
        m.add_driver("A", [0.0, TWO_PI])
    return m


def test_redundant_fourbar_moves_like_the_properly_constrained_one(kernel):
    times = np.linspace(0.0, 1.0, 61)
    with pytest.warns(RedundantConstraintWarning) as rec:
        red = analyze(load_mechanism("fourbar"), times)
    assert len([w for w in rec if issubclass(w.category, RedundantConstraintWarning)]) == 1
    assert "3 redundant" in str(rec[0].message)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        proper = analyze(_proper_fourbar(), times)
    assert len(red.redundant) == 3 and proper.redundant == []
    _close(red.q, proper.q)
    for k in range(4):
        _close(red.x[:, :, k], proper.x[:, :, k])
    assert proper.residual.max() <= TOLERANCE and red.residual.max() <= TOLERANCE


def test_analyze_orders_and_solution_api():
    m = load_mechanism("slider_crank")
    times = np.linspace(0.0, 0.5, 11)
    full = _analyze_quiet(m, times, order=4)
    for order in (0, 2):
        sol = _analyze_quiet(m, times, order=order)
        assert sol.x.shape == (11, 3, order, 6) and sol.order == order
        _close(sol.q, full.q)
        _close(sol.x, full.x[:, :, :order])
    assert full.q.shape == (11, 21) and full.residual.shape == (11,)
    assert full.body("ground").position.shape == (11, 3)
    _close(full.body("ground").linear, 0.0)
    # a named point of the model file, by name alone
    named = full.point("piston_pin")
    direct = full.point("slider", (0.0, 0.0, 0.0))
    _close(named.derivatives, direct.derivatives)
    _close(full.body(2).position, full.body("slider").position)
    with pytest.raises(mbkin.InputError, match="unknown body"):
        full.body("nope")
    with pytest.raises(mbkin.InputError, match="named point"):
        full.point("nope")
    with pytest.raises(mbkin.InputError, match="order"):
        analyze(m, times, order=5)
    with pytest.raises(mbkin.InputError, match="increasing"):
        analyze(m, [0.0, 0.2, 0.1])


# --- failures -------------------------------------------------------------------------

def test_a_linkage_that_cannot_close_raises_assembly_error():
    # rocker 0.10 and coupler 0.05 cannot reach from the crank pin to O4 (0.2 m away)
    m = Mechanism()
    m.add_body("crank", (0, 0, 0), (math.cos(TH2_0 / 2), 0, 0, math.sin(TH2_0 / 2)))
    m.add_body("coupler", (0.0866, 0.05, 0.0))
    m.add_body("rocker", (0.3, 0.0, 0.0), (math.cos(0.8), 0, 0, math.sin(0.8)))
    m.add_revolute("ground", O, Z, "crank", O, Z, name="A")
    m.add_spherical("crank", (0.1, 0, 0), "coupler", O, name="B")
    m.add_universal("coupler", (0.05, 0, 0), Z, "rocker", (0.1, 0, 0), (1.0, 0, 0), name="C")
    m.add_revolute("ground", (0.3, 0, 0), Z, "rocker", O, Z, name="D")
    m.add_driver("A", [0.0, TWO_PI])
    with pytest.raises(mbkin.AssemblyError, match="did not converge") as ei:
        assemble(m)
    err = ei.value
    assert err.residual_norm > 1e-3 and err.iterations > 0
    assert err.worst and all(isinstance(w, str) for w in err.worst)
    assert any(w.startswith(("B.", "C.")) for w in err.worst[:2])


@pytest.mark.parametrize("branch", [1.0, -1.0], ids=["parallelogram", "crossed"])
@pytest.mark.parametrize("redundant", [False, True], ids=["proper", "all-revolute"])
def test_driving_through_a_dead_centre_raises_singular_at_that_time(redundant, branch):
    # a = c, b = d (parallelogram or crossed): at crank angle pi all four links are
    # collinear (a change point); the crank reaches it at t = 2 s (60 deg + 60 deg/s)
    a, b = 0.1, 0.3
    th0, w = math.pi / 3, math.pi / 3
    build = _revolute_fourbar if redundant else _proper_fourbar
    m = build(a=a, b=b, c=a, d=b, drive=False, th2=th0, branch=branch)
    m.add_driver("A", [0.0, w])
    times = np.arange(25) * 0.1   # t = 2.0 exactly on the grid
    q = _analyze_quiet(m, times[:20]).q   # before the dead centre all is well
    assert np.isfinite(q).all()
    with pytest.raises(mbkin.SingularConfigurationError, match=r"t = 2 s") as ei:
        _analyze_quiet(m, times)
    assert ei.value.time == pytest.approx(2.0)
    assert ei.value.constraints and all(isinstance(c, str) for c in ei.value.constraints)


def _slider_driven_crank(redundant=False):
    """Slider-crank (crank a, rod b, offset e) pushed at the slider at 1 cm/s; t* of its reach.

    At t* the slider reaches a + b (crank and rod collinear): a turning-point dead centre,
    where the crank's rotation about its axis is the only direction the Jacobian loses.
    """
    a, b, e, v = AS, BS, ES, 0.01
    th = math.radians(30.0)
    xs = a * math.cos(th) + math.sqrt(b * b - (e - a * math.sin(th)) ** 2)
    m = Mechanism()
    m.add_body("crank", O, _ep_z(th))
    if redundant:   # a rod body with revolutes at both ends (3 redundant rows)
        B = a * np.exp(1j * th)
        m.add_body("rod", (B.real, B.imag, 0.0), _ep_z(np.angle(xs + 1j * e - B)))
    m.add_body("slider", (xs, e, 0.0))
    m.add_revolute("ground", O, Z, "crank", O, Z, name="A")
    m.add_prismatic("ground", (0, e, 0), (1, 0, 0), "slider", O, (1, 0, 0), name="P")
    if redundant:
        m.add_revolute("crank", (a, 0, 0), Z, "rod", O, Z, name="B")
        m.add_revolute("rod", (b, 0, 0), Z, "slider", O, Z, name="C")
    else:
        m.add_distance("crank", (a, 0, 0), "slider", O, b, name="rod")
    m.add_driver("P", [0.0, v])
    t_dead = (math.sqrt((a + b) ** 2 - e * e) - xs) / v
    return m, xs, v, t_dead


@pytest.mark.parametrize("redundant", [False, True], ids=["distance-rod", "revolute-rod"])
def test_a_turning_point_dead_centre_raises_singular_in_assemble_and_analyze(redundant):
    # before the fix the column equilibration hid the collapse of the crank's spin column
    # (condition estimate 0.25 at every step) and the run returned |x| ~ 1e30
    m, xs, v, t_dead = _slider_driven_crank(redundant)
    when = f"t = {t_dead:.9g} s"
    with pytest.raises(mbkin.SingularConfigurationError, match=re.escape(when)) as ei:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RedundantConstraintWarning)
            assemble(m, t=t_dead)
    assert ei.value.time == pytest.approx(t_dead)
    for steps in (2, 5, 21, 201):
        with pytest.raises(mbkin.SingularConfigurationError, match=re.escape(when)) as ei:
            _analyze_quiet(m, np.linspace(0.0, t_dead, steps))
        assert ei.value.time == pytest.approx(t_dead)
        assert ei.value.constraints


def test_just_before_a_turning_point_the_crank_speed_matches_the_closed_form(kernel):
    # the same slider-crank up to 99.9 % of t*: no error, and the crank speed from
    # implicit differentiation of (x - a cos th)^2 + (e - a sin th)^2 = b^2
    m, xs, v, t_dead = _slider_driven_crank()
    times = np.linspace(0.0, 0.999 * t_dead, 41)
    sol = _analyze_quiet(m, times, order=1)
    A = mbkin.ep_to_rotation(sol.q[:, 3:7])
    th = np.arctan2(A[:, 1, 0], A[:, 0, 0])
    x = xs + v * times
    F_th = 2 * (x - AS * np.cos(th)) * AS * np.sin(th) - 2 * (ES - AS * np.sin(th)) * AS * np.cos(th)
    F_x = 2 * (x - AS * np.cos(th))
    w_ref = -F_x * v / F_th                                  # [rad/s]
    _close(sol.x[:, 0, 0, 5], w_ref, 1e-8)
    assert abs(w_ref[-1]) > 10 * abs(w_ref[0])               # really close to the dead centre


def test_a_long_ill_conditioned_chain_is_not_mistaken_for_a_singular_one():
    # 100 driven revolute links: reciprocal condition ~ 6e-5 (< LINEAR_RCOND), yet a
    # regular root that Newton reaches quadratically from a perturbed guess
    from mbkin.bench import build_mechanism

    rng = np.random.default_rng(11)
    n = 100
    m = build_mechanism(n, "revolute", False)
    for k in range(n):
        m.add_driver(f"J{k}", [0.0, 0.1 * (k % 3)])
    guess = m.integrate(m.q0(), 0.02 * rng.standard_normal(6 * n))
    q = assemble(m, guess, t=0.5)
    assert np.abs(m.residual(q, 0.5)).max() <= TOLERANCE
    A = mbkin.ep_to_rotation(q.reshape(n, 7)[:, 3:])
    rel = np.diff(np.concatenate([[0.0], np.arctan2(A[:, 1, 0], A[:, 0, 0])]))
    drive = 0.05 * (np.arange(n) % 3)                        # 0.1 (k % 3) t at t = 0.5
    np.testing.assert_allclose(np.angle(np.exp(1j * (rel - drive))), 0.0, atol=1e-9)


def test_inconsistent_drivers_raise():
    times = np.linspace(0.0, 0.2, 5)
    # driving the rocker too, with a speed that contradicts the crank's: consistent at
    # t = 0 (both zero at the initial poses) but not at the velocity level
    m = _proper_fourbar()
    m.add_driver("D", [0.0, 1.0])
    with pytest.warns(RedundantConstraintWarning), pytest.raises(
            mbkin.AssemblyError, match="inconsistent.*velocity level"):
        analyze(m, times)
    # and contradictory positions: Newton cannot converge
    m = _proper_fourbar()
    m.add_driver("D", [0.3])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RedundantConstraintWarning)
        with pytest.raises(mbkin.AssemblyError):
            assemble(m)


def test_under_driven_mechanisms_say_how_many_dofs_remain():
    m = _proper_fourbar(drive=False)          # 17 equations on 18 coordinates
    with pytest.raises(mbkin.MbkinError, match=r"not fully driven.*1 degree"):
        analyze(m, [0.0, 0.1])
    m = _revolute_fourbar(drive=False)        # 20 equations of rank 17 on 18 coordinates
    with pytest.raises(mbkin.MbkinError, match=r"1 degree\(s\) of freedom are not driven"):
        assemble(m)


def test_example_runs(capsys):
    import runpy
    from pathlib import Path

    path = Path(__file__).resolve().parent.parent / "examples" / "fourbar_analysis.py"
    runpy.run_path(str(path), run_name="__main__")
    out = capsys.readouterr().out
    assert "3 redundant" in out and "max |snap|" in out
    # the example prints the residual of its run: below the tolerance
    phi = float(out.split("max |Phi| =")[1].split()[0])
    assert phi <= TOLERANCE


def test_progress_callback_gets_each_step_and_the_core_prints_nothing(capsys):
    m = load_mechanism("rssr")
    calls = []
    sol = analyze(m, np.linspace(0.0, 0.1, 5), order=1, progress=lambda d, n: calls.append((d, n)))
    assert calls == [(1, 5), (2, 5), (3, 5), (4, 5), (5, 5)]
    ref = analyze(m, np.linspace(0.0, 0.1, 5), order=1, progress=False)
    np.testing.assert_array_equal(sol.x, ref.x)
    out = capsys.readouterr()
    assert out.err == "" and out.out == ""
    with pytest.raises(mbkin.InputError, match=r"progress: expected a callable"):
        analyze(m, [0.0, 0.1], progress=True)


_NO_TQDM = """
import sys, warnings
sys.modules["tqdm"] = None            # import tqdm -> ImportError
import numpy as np
import mbkin
warnings.simplefilter("ignore")
sol = mbkin.analyze(mbkin.load_mechanism("fourbar"), np.linspace(0.0, 0.2, 3), progress=False)
print(float(sol.residual.max()), "tqdm" in sys.modules and sys.modules["tqdm"] is not None)
"""


def test_analyze_runs_without_tqdm():
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-c", _NO_TQDM], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stderr
    residual, loaded = r.stdout.split()
    assert float(residual) <= TOLERANCE and loaded == "False"


def test_q_guess_is_checked_up_front_and_its_euler_parameters_normalised():
    rng = np.random.default_rng(12)
    m = load_mechanism("rssr")
    nb = m.n_bodies
    with warnings.catch_warnings():
        warnings.simplefilter("error")      # no RuntimeWarning leaks from integrate
        with pytest.raises(mbkin.InputError, match=rf"q_guess: .*body '{m.body_names[0]}'"):
            assemble(m, q_guess=np.zeros(7 * nb))
        with pytest.raises(mbkin.InputError, match=r"q0: .*body"):
            analyze(m, [0.0, 0.1], q0=np.zeros(7 * nb))
    with pytest.raises(mbkin.InputError, match=rf"q_guess: expected shape \({7 * nb},\)"):
        assemble(m, q_guess=np.zeros(7 * nb - 1))
    bad = m.q0()
    bad[2] = np.nan
    with pytest.raises(mbkin.InputError, match="q_guess: expected finite"):
        assemble(m, q_guess=bad)
    # Euler parameters off unit norm (scaled by 3 .. 0.2) are normalised: same solution
    guess = m.q0()
    scaled = guess.reshape(nb, 7).copy()
    scaled[:, 3:] *= rng.uniform(0.2, 3.0, (nb, 1))
    np.testing.assert_allclose(assemble(m, scaled.ravel(), t=0.2), assemble(m, guess, t=0.2),
                               atol=1e-12)


def test_assemble_refuses_a_mirror_branch():
    # a weld's three dot-1 rows also vanish with the body half a turn about x
    m = mbkin.Mechanism()
    m.add_body("b")
    m.add_weld("ground", (0, 0, 0), "b", (0, 0, 0), name="W")
    th = np.radians(150)
    with pytest.raises(mbkin.AssemblyError, match="mirror branch.*W: frames 180") as info:
        mbkin.assemble(m, q_guess=np.r_[0.1, 0, 0, np.cos(th / 2), np.sin(th / 2), 0, 0])
    assert info.value.worst == ["W"]
    assert info.value.residual_norm <= 1e-11
    # from a guess on the right side it assembles to the initial pose
    q = mbkin.assemble(m, q_guess=np.r_[0.1, 0, 0, np.cos(0.3), np.sin(0.3), 0, 0])
    assert np.abs(q - m.q0()).max() < 1e-10  # assemble stops at max |Phi| <= 1e-11


@pytest.mark.parametrize("name", ["stewart", "delta"])
def test_taylor_predictor_lands_within_one_newton_iteration(name):
    # the predictor q(t + h) = q (+) (h x1 + h^2/2 x2 + ...) of analyze: with it, one Newton
    # iteration per step on these smooth, square systems (without it, four or more)
    sol = mbkin.analyze(mbkin.load_mechanism(name), np.linspace(0.0, 1.0, 51))
    assert np.mean(sol.iterations[1:]) <= 1.2
    assert sol.residual.max() <= 1e-11


def test_named_points_come_from_the_public_model_attribute():
    # load_mechanism sets Mechanism.model; a mechanism built in code has none
    m, model = load_mechanism("slider_crank", return_model=True)
    assert m.model is model and "piston_pin" in model.points
    assert Mechanism().model is None
    sol = _analyze_quiet(m, np.linspace(0.0, 0.2, 3), order=2)
    body, s = sol.points()["piston_pin"]
    assert body == model.points["piston_pin"].body
    np.testing.assert_array_equal(s, model.points["piston_pin"].s_local)
    m.model = None                                     # detached: no named points any more
    assert sol.points() == {}
    with pytest.raises(mbkin.InputError, match="not a named point"):
        sol.point("piston_pin")


def test_redundant_constraint_warning_lives_in_errors():
    from mbkin import errors

    assert RedundantConstraintWarning is errors.RedundantConstraintWarning
    assert issubclass(RedundantConstraintWarning, UserWarning)
    with pytest.warns(errors.RedundantConstraintWarning, match="redundant constraint row"):
        assemble(load_mechanism("fourbar"))


# --- the compiled dense path against the reference path ----------------------------------

def _python_steps(monkeypatch):
    # counts the time steps solved by the reference (Python) path
    from mbkin import analysis

    calls = []
    orig = analysis._Solver.derivatives

    def counted(self, *a, **k):
        calls.append(1)
        return orig(self, *a, **k)

    monkeypatch.setattr(analysis._Solver, "derivatives", counted)
    return calls


@pytest.mark.parametrize("name", mbkin.models.available_models())
def test_compiled_dense_path_equals_the_reference_path(name, monkeypatch):
    from mbkin import _kernels

    m = load_mechanism(name)
    times = np.linspace(0.0, 0.5, 26)
    calls = _python_steps(monkeypatch)
    with _kernels.use("compiled"):
        fast = _analyze_quiet(m, times)
    assert calls == []                      # every step on the compiled path
    with _kernels.use("numpy"):
        ref = _analyze_quiet(m, times)
    assert len(calls) == len(times)         # every step on the reference path
    _close(fast.q, ref.q, 1e-13)
    for k in range(4):
        _close(fast.x[:, :, k], ref.x[:, :, k], 1e-11)
    np.testing.assert_array_equal(fast.iterations, ref.iterations)
    assert fast.redundant == ref.redundant
    assert fast.residual.max() <= 1e-13 and ref.residual.max() <= 1e-13


def test_a_python_driver_takes_the_reference_path_with_the_same_numbers(monkeypatch):
    times = np.linspace(0.0, 0.5, 11)
    poly = analyze(_proper_fourbar(), times)
    m = _proper_fourbar(drive=False)

    def crank(t, k):   # the polynomial [0, 2 pi] as a Python function: 2 pi t and derivatives
        return (TWO_PI * t, TWO_PI)[k] if k < 2 else 0.0

    m.add_driver("A", crank)
    calls = _python_steps(monkeypatch)
    sol = analyze(m, times)
    assert len(calls) == len(times)
    _close(sol.q, poly.q, 1e-13)
    _close(sol.x, poly.x, 1e-11)


@pytest.mark.parametrize("order", [0, 2, 4])
def test_compiled_and_reference_predictors_agree_on_uneven_steps(order, monkeypatch):
    # uneven times, with steps ten and fifty times the previous one: the predictors of both
    # paths (Taylor plus one order; Lagrange at order 0; neither across the long steps)
    from mbkin import _kernels
    from mbkin.bench.closed_loop import freudenstein

    m = load_mechanism("fourbar")
    times = np.concatenate([np.linspace(0.0, 0.1, 21), [0.13, 0.16, 0.5, 0.51, 0.52, 0.53]])
    calls = _python_steps(monkeypatch)
    with _kernels.use("compiled"):
        fast = _analyze_quiet(m, times, order=order)
    assert calls == []
    with _kernels.use("numpy"):
        ref = _analyze_quiet(m, times, order=order)
    np.testing.assert_array_equal(fast.iterations, ref.iterations)
    _close(fast.q, ref.q, 1e-13)
    for k in range(order):
        _close(fast.x[:, :, k], ref.x[:, :, k], 1e-11)
    rocker = 2.0 * np.arctan2(fast.q[:, 20], fast.q[:, 17])
    err = np.abs(np.remainder(rocker - freudenstein(times) + np.pi, 2 * np.pi) - np.pi)
    assert err.max() <= 2e-13


def test_a_second_analysis_reuses_the_redundancy_found_and_still_warns(monkeypatch):
    from mbkin import analysis

    found = []
    orig = analysis._rank_revealing

    def counted(J, m=None):
        found.append(1)
        return orig(J, m)

    monkeypatch.setattr(analysis, "_rank_revealing", counted)
    m = load_mechanism("fourbar")
    times = np.linspace(0.0, 0.2, 11)
    texts = []
    for _ in range(2):
        with pytest.warns(RedundantConstraintWarning) as rec:
            sol = analyze(m, times)
        texts.append([str(w.message) for w in rec if issubclass(w.category,
                                                                 RedundantConstraintWarning)])
        assert len(sol.redundant) == 3
    assert texts[0] == texts[1] and len(texts[0]) == 1
    kernel_ran = mbkin._kernels.compiled("closed") is not None
    assert len(found) == (1 if kernel_ran else 2)   # the compiled path keeps it per model
    # a new model (a fresh mechanism) is analysed afresh
    with pytest.warns(RedundantConstraintWarning):
        analyze(load_mechanism("fourbar"), times)
    assert len(found) == (2 if kernel_ran else 3)
