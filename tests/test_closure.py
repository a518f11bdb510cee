"""robot.closure: loop closure in joint coordinates, passive joints to snap.

References: finite differences along pin.integrate, Pinocchio's joint Jacobians and constraint
Jacobian (getConstraintsJacobian), MuJoCo's equality rows (efc_J), finite differences of the
completed trajectory (pin.difference), and the absolute-coordinate route through
robot.mechanism() (Mechanism's own rows and right-hand sides).
"""

from __future__ import annotations

import contextlib
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from _mujoco import FLOATING, equality_rows, forward, load, to_pin

import mbkin
from mbkin.analysis import RedundantConstraintWarning
from mbkin.robot.closure import FreeMotionWarning
from mbkin.robot.integrate import Integrator

MODELS_DIR = Path(__file__).resolve().parent.parent / "models"
LEG = str(MODELS_DIR / "cassie_leg.xml")
DELTA = str(MODELS_DIR / "delta_joint.xml")
MOTORS = ["hip_roll", "hip_pitch", "knee", "toe_motor"]
PIN_ROD = [0.065, 0.0, -0.285]        # the plantar rod's far end, rod frame [m]
PIN_TOE = [-0.05, 0.0, 0.015]         # the pin on the toe, toe frame [m]


@contextlib.contextmanager
def quiet():
    """Drop the structure warnings (tested in test_free_and_redundant_rows_are_warned_once)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FreeMotionWarning)
        warnings.simplefilter("ignore", RedundantConstraintWarning)
        yield


def leg(plantar=True):
    robot = mbkin.load_robot(LEG)
    if plantar:
        robot.add_loop("revolute", "plantar_rod", PIN_ROD, "toe", PIN_TOE, [0, 1, 0], [0, 1, 0],
                       name="plantar_pin")
    return robot


def leg_closure(plantar=True):
    robot = leg(plantar)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return robot, robot.closure(MOTORS)


def q_index(robot, names):
    return [robot.model.joints[robot.model.getJointId(n)].idx_q for n in names]


def perturbed(robot, rng, scale, n):
    return np.stack([pin.integrate(robot.model, robot.q0, rng.normal(scale=scale, size=robot.nv))
                     for _ in range(n)])


# --- the batched pin.integrate ---------------------------------------------------------------

def test_batched_integrate_is_pinocchio_integrate():
    model = pin.Model()
    j = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Random(), "free")
    j = model.addJoint(j, pin.JointModelSpherical(), pin.SE3.Random(), "ball")
    j = model.addJoint(j, pin.JointModelRX(), pin.SE3.Random(), "rx")
    j = model.addJoint(j, pin.JointModelRUBZ(), pin.SE3.Random(), "rubz")
    j = model.addJoint(j, pin.JointModelPY(), pin.SE3.Random(), "py")
    model.addJoint(j, pin.JointModelRevoluteUnaligned(0.3, -0.5, 0.8), pin.SE3.Random(), "ru")
    rng = np.random.default_rng(1)
    q = np.stack([pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
                  for _ in range(20)])
    dv = rng.normal(size=(20, model.nv)) * np.repeat([[1.0], [1e-9], [1e-5]], [8, 6, 6], axis=0)
    got = Integrator(model)(q, dv)
    want = np.stack([pin.integrate(model, a, b) for a, b in zip(q, dv)])
    np.testing.assert_allclose(got, want, atol=1e-14)


# --- rows and Jacobian -------------------------------------------------------------------------

def test_rows_are_the_mechanism_loop_rows():
    # one implementation: the closure rows are robot.mechanism()'s rows of the same loops
    robot, cl = leg_closure()
    m = robot.mechanism()
    names = m.constraint_names()
    rows = [names.index(n) for n in cl.constraint_names()]
    rng = np.random.default_rng(2)
    for q in perturbed(robot, rng, 0.2, 3):
        q_abs, _ = robot.motion(q, np.zeros(robot.nv)).cartesian()
        np.testing.assert_allclose(cl.residual(q), m.residual(q_abs)[rows], atol=1e-14)
    assert cl.n_rows == 3 + 6 + 5 and len(cl.constraint_names()) == cl.n_rows
    assert cl.constraint_names()[0] == "achilles.spherical[0]"


@pytest.mark.parametrize("which", ["leg", "delta"])
def test_jacobian_is_the_derivative_along_pin_integrate(which):
    if which == "leg":
        robot, cl = leg_closure()
    else:
        robot = mbkin.load_robot(DELTA)
        with quiet():
            cl = robot.closure(["shoulder1", "shoulder2", "shoulder3"])
    rng = np.random.default_rng(3)
    h = 1e-6
    for q in perturbed(robot, rng, 0.2, 3):
        J = cl.jacobian(q)
        assert J.shape == (cl.n_rows, robot.nv)
        fd = np.column_stack([(cl.residual(pin.integrate(robot.model, q, h * e))
                               - cl.residual(pin.integrate(robot.model, q, -h * e))) / (2 * h)
                              for e in np.eye(robot.nv)])
        np.testing.assert_allclose(J, fd, atol=1e-8)
        assert np.abs(J).max() > 0.1


def test_jacobian_batches_like_single_calls():
    robot, cl = leg_closure()
    qs = perturbed(robot, np.random.default_rng(4), 0.1, 6).reshape(2, 3, robot.nq)
    J = cl.jacobian(qs)
    r = cl.residual(qs)
    assert J.shape == (2, 3, cl.n_rows, robot.nv) and r.shape == (2, 3, cl.n_rows)
    np.testing.assert_allclose(J[1, 2], cl.jacobian(qs[1, 2]), atol=1e-15)
    np.testing.assert_allclose(r[0, 1], cl.residual(qs[0, 1]), atol=1e-15)


def _row_space_distance(A, B):
    # largest distance of a unit row combination of B from the row space of A, and back
    def proj(X, Y):
        U, s, Vt = np.linalg.svd(X)
        V = Vt[:int(np.sum(s > 1e-9 * s[0]))]
        Yn = Y / np.linalg.norm(Y, axis=1, keepdims=True)
        return np.abs(Yn - Yn @ V.T @ V).max()
    keep = lambda X: X[np.linalg.norm(X, axis=1) > 1e-12]          # noqa: E731
    A, B = keep(A), keep(B)
    return max(proj(A, B), proj(B, A)), np.linalg.matrix_rank(A, 1e-9), \
        np.linalg.matrix_rank(B, 1e-9)


@pytest.mark.parametrize("name", ["fourbar", "bennett"])
def test_row_space_is_pinocchio_constraint_jacobian(name):
    # models whose joints sit at their bodies' origins: Pinocchio reads the anchors as MuJoCo
    robot = mbkin.load_robot(str(MODELS_DIR / f"{name}.xml"))
    with quiet():
        cl = robot.closure([robot.bodies[0]])
    q = robot.q0
    model, data = robot.model, robot.model.createData()
    cms = robot.constraint_models
    cds = [c.createData() for c in cms]
    pin.computeJointJacobians(model, data, q)
    for c, d in zip(cms, cds):
        c.calc(model, data, d)
    Jp = pin.getConstraintsJacobian(model, data, cms, cds)
    dist, ra, rb = _row_space_distance(cl.jacobian(q), Jp)
    assert dist < 1e-10 and ra == rb


@pytest.mark.parametrize("which", ["leg", "floating"])
def test_row_space_is_mujoco_efc_j_with_joint_offsets(tmp_path, which):
    # the leg's achilles ball and knee spring sit off their bodies' origins (joint pos):
    # Pinocchio's reading of the anchors differs there; MuJoCo's rows are the reference
    from _mujoco import velocity_map
    if which == "leg":
        path = LEG
    else:
        path = str(tmp_path / "floating.xml")
        (tmp_path / "floating.xml").write_text(FLOATING)
    robot = mbkin.load_robot(path)
    act = ["hip_pitch"] if which == "leg" else ["hip"]
    with quiet():
        cl = robot.closure(act)
    m, d = load(path)
    rng = np.random.default_rng(5)
    if which == "leg":
        qs = [robot.q0] + list(cl.solve(perturbed(robot, rng, 0.05, 2)))
    else:   # a rigid structure but for its free base: move the base, the loops stay closed
        qs = [robot.q0] + [pin.integrate(robot.model, robot.q0, np.r_[rng.normal(size=6),
                                                                       np.zeros(robot.nv - 6)])
                           for _ in range(2)]
    for q in qs:
        assert np.abs(cl.residual(q)).max() < 1e-10                      # closed: welds compare
        qpos = np.array(m.qpos0)
        # Pinocchio q -> MuJoCo qpos (quaternions [x y z w] -> [w x y z])
        k = 0
        for jn in range(m.njnt):
            a, t = m.jnt_qposadr[jn], m.jnt_type[jn]
            n = {0: 7, 1: 4}.get(int(t), 1)
            blk = q[k:k + n]
            if n == 7:
                blk = np.concatenate([blk[:3], blk[6:7], blk[3:6]])
            elif n == 4:
                blk = np.concatenate([blk[3:4], blk[:3]])
            qpos[a:a + n] = blk
            k += n
        np.testing.assert_allclose(to_pin(m, qpos), q, atol=1e-15)
        forward(m, d, qpos)
        rows = np.vstack([r for _, r in equality_rows(m, d).values()])
        J = cl.jacobian(q)
        Jmj = rows @ velocity_map(m, robot, q)                            # in Pinocchio's v
        dist, ra, rb = _row_space_distance(J, Jmj)
        assert dist < 1e-9 and ra == rb


# --- solve --------------------------------------------------------------------------------------

def test_solve_closes_the_loops_from_perturbed_guesses_and_keeps_the_actuated():
    robot, cl = leg_closure()
    rng = np.random.default_rng(6)
    guesses = perturbed(robot, rng, 0.08, 12)
    q = cl.solve(guesses)
    assert q.shape == guesses.shape
    assert np.abs(cl.residual(q)).max() <= 1e-10
    act = q_index(robot, MOTORS)
    np.testing.assert_array_equal(q[:, act], guesses[:, act])
    one = cl.solve(guesses[3])
    np.testing.assert_allclose(one, q[3], atol=1e-12)


def test_solve_keeps_a_free_spin_at_the_guess():
    # the achilles rod (ball joint + connect) may spin about its axis: solve leaves it there
    robot, cl = leg_closure()
    q = robot.q0
    axis = np.array([0.0605, 0.0, 0.998])
    axis /= np.linalg.norm(axis)
    dv = np.zeros(robot.nv)
    iv = robot.model.joints[robot.model.getJointId("achilles_rod")].idx_v
    dv[iv:iv + 3] = 0.7 * axis
    q_spun = pin.integrate(robot.model, q, dv)
    assert np.abs(cl.residual(q_spun)).max() < 1e-3                       # still nearly closed
    q_sol = cl.solve(q_spun)
    # the spin stays (to first order in the correction): not undone back to q0
    assert np.linalg.norm(pin.difference(robot.model, q_spun, q_sol)) < 1e-2 * 0.7
    assert np.abs(cl.residual(q_sol)).max() <= 1e-10


def _undriven(rep):
    return [f[len("undriven: "):] for f in rep.free_motions if f.startswith("undriven: ")]


def _dense_rank(A):
    # rank of the row-equilibrated dense A by SVD (independent of mbkin._rank)
    A = np.asarray(A, dtype=float)
    rmax = np.abs(A).max(axis=1, initial=0.0)
    A = A[rmax > 1e-13 * rmax.max()]
    if not A.size:
        return 0
    A = A / np.abs(A).max(axis=1, keepdims=True)
    s = np.linalg.svd(A, compute_uv=False)
    return int(np.sum(s > 1e-8 * s[0]))


def test_free_and_redundant_rows_are_warned_once_naming_them():
    robot = leg()
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        cl = robot.closure(MOTORS)
        qa = robot.q0[q_index(robot, MOTORS)]
        cl.complete(qa[None] + 0.01, np.zeros((1, 4)))
        cl.solve(robot.q0)
    free = [w for w in rec if issubclass(w.category, FreeMotionWarning)]
    red = [w for w in rec if issubclass(w.category, RedundantConstraintWarning)]
    assert len(free) == 1 and len(red) == 1
    # the messages name what the mobility report names (the same rank-revealing LU)
    rep = mbkin.mobility(cl, robot.q0)
    (spin,) = _undriven(rep)
    assert cl.free_motions == [spin]
    assert spin.startswith("achilles_rod: rotation about its own axis (0.0605, 0, 0.998)")
    assert spin.endswith("the line through achilles_rod and achilles")
    assert f"left free by the loops: {spin};" in str(free[0].message)
    assert "8 redundant loop row(s) (14 rows of rank 6 on the 7 passive" in str(red[0].message)
    assert f"coordinates): {', '.join(rep.redundant)};" in str(red[0].message)
    # a minimal set: without the rows named, the loop rows keep their rank on the passive
    # columns (dense SVD), and it is the rank the message states
    Jp = cl.jacobian(robot.q0)[:, cl._pass_v]
    keep = [i for i, n in enumerate(cl.constraint_names()) if n not in rep.redundant]
    assert len(keep) == _dense_rank(Jp) == _dense_rank(Jp[keep]) == 6


def test_a_redundant_loop_row_and_a_determined_input_are_named():
    # the shipped four-bar as a robot: a planar loop in 3-D, one row of its ball is redundant
    robot = mbkin.load_robot(str(MODELS_DIR / "fourbar.xml"))
    from mbkin.robot.closure_demo import choose_actuated

    act = choose_actuated(robot)
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        cl = robot.closure(act)
    (red,) = [w for w in rec if issubclass(w.category, RedundantConstraintWarning)]
    rep = mbkin.mobility(cl)
    (row,) = rep.redundant
    assert f"1 redundant loop row(s) (3 rows of rank 2 on the 2 passive coordinates): {row};" \
        in str(red.message)
    Jp = cl.jacobian(robot.q0)[:, cl._pass_v]
    keep = [i for i, n in enumerate(cl.constraint_names()) if n != row]
    assert _dense_rank(Jp) == _dense_rank(Jp[keep]) == 2
    # driving the tarsus as well as the knee: the achilles loop determines one of them
    robot = leg()
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        cl = robot.closure(MOTORS + ["tarsus"])
    (red,) = [w for w in rec if issubclass(w.category, RedundantConstraintWarning)]
    rep = mbkin.mobility(cl, robot.q0)
    inputs = [n for n in rep.redundant if n not in cl.constraint_names()]
    assert inputs in (["tarsus.actuated[0]"], ["knee.actuated[0]"])
    text = str(red.message)
    assert text.startswith("9 redundant loop row(s) (14 rows of rank 5 on the 6 passive")
    assert f"the loops determine the input(s) {inputs[0]} " in text
    dnames, D = cl.driver_rows(robot.q0)
    A = np.vstack([cl.jacobian(robot.q0), D])
    names = cl.constraint_names() + dnames
    keep = [i for i, n in enumerate(names) if n not in rep.redundant]
    assert _dense_rank(A) == _dense_rank(A[keep]) == len(keep) == 5 + 5


def test_joint_points_and_the_rod_spin_about_its_own_axis():
    # the rod's spin is told as a rotation about the line through its two joint points,
    # found here from Pinocchio's placement of the rod's body frame and the MJCF's points
    # (the ball joint's pos, the connect anchor: both in the rod's body frame)
    robot, cl = leg_closure()
    model, data = robot.model, robot.model.createData()
    q = robot.q0.copy()
    for name, dq in (("hip_pitch", 0.3), ("hip_roll", -0.2), ("knee", 0.25)):
        q[robot.model.joints[robot.model.getJointId(name)].idx_q] += dq
    with quiet():
        q = cl.solve(q)
    pin.framesForwardKinematics(model, data, q)
    M = data.oMf[model.getFrameId("achilles_rod", pin.FrameType.BODY)]
    ball, anchor = M.act(np.array([0.02, 0.0, 0.33])), M.act(np.array([-0.02, 0.0, -0.33]))
    pts = dict(cl.joint_points(q)["achilles_rod"])
    assert set(pts) == {"achilles_rod", "achilles"}
    np.testing.assert_allclose(pts["achilles_rod"], ball, atol=1e-12)
    np.testing.assert_allclose(pts["achilles"], anchor, atol=1e-9)     # the loop, closed at q
    # the tree joints' origins are points of the body and of its parent
    thigh = dict(cl.joint_points(q)["hip_pitch"])
    np.testing.assert_allclose(thigh["achilles_rod"], ball, atol=1e-12)
    np.testing.assert_allclose(thigh["knee"], data.oMi[model.getJointId("knee")].translation,
                               atol=1e-12)
    rep = mbkin.mobility(cl, q)
    (spin,) = _undriven(rep)
    import re

    found = re.fullmatch(r"achilles_rod: rotation about its own axis \(([^)]*)\) \[body "
                         r"\(([^)]*)\)\], the line through achilles_rod and achilles", spin)
    assert found, spin
    world, body = (np.array([float(c) for c in g.split(",")]) for g in found.groups())
    u = (ball - anchor) / np.linalg.norm(ball - anchor)
    u *= np.sign(u[np.argmax(np.abs(u))])
    ub = M.rotation.T @ u
    ub *= np.sign(ub[np.argmax(np.abs(ub))])
    np.testing.assert_allclose(world, u, atol=6e-3)           # 3 significant digits printed
    np.testing.assert_allclose(body, ub, atol=6e-3)
    assert np.abs(world - body).max() > 0.05                  # the rod is turned at this q
    with pytest.raises(mbkin.InputError, match=r"q: expected one configuration"):
        cl.joint_points(np.stack([q, q]))


# --- complete -----------------------------------------------------------------------------------

def _poly_levels(coef, t, base, order=4):
    # value and derivatives 1..order of base + sum_j coef[:, j-1] t^j (j = 1..4), (T, n) each
    out = []
    for k in range(order + 1):
        val = np.zeros((len(t), coef.shape[0])) + (base if k == 0 else 0.0)
        for j in range(max(k, 1), coef.shape[1] + 1):
            f = float(np.prod(np.arange(j - k + 1, j + 1)))
            val = val + f * t[:, None] ** (j - k) * coef[:, j - 1]
        out.append(val)
    return out


COEF = np.array([[0.1, -0.2, 0.15, -0.05], [0.3, -0.1, 0.2, 0.1], [-0.4, 0.3, 0.2, -0.3],
                 [0.5, -0.2, -0.3, 0.4]])


def _fd(f, h):
    # 4th-order central difference of samples f (5, ...) at the centre
    return (f[0] - 8 * f[1] + 8 * f[3] - f[4]) / (12 * h)


def test_complete_along_a_polynomial_trajectory(kernel):
    # on both kernels (the conftest fixture): robot.motion and the primitives
    robot, cl = leg_closure()
    act = q_index(robot, MOTORS)
    h = 1e-3
    centres = [0.105, 0.455, 0.905]                                      # off the grid below
    t = np.concatenate([c + h * np.arange(-2, 3) for c in centres] + [np.linspace(0, 1, 101)])
    t.sort()
    levels = _poly_levels(COEF, t, robot.q0[act])
    q, v, a, jerk, snap = cl.complete(*levels)
    assert q.shape == (len(t), robot.nq) and snap.shape == (len(t), robot.nv)
    assert np.abs(cl.residual(q)).max() <= 1e-10
    iv = [robot.model.joints[robot.model.getJointId(n)].idx_v for n in MOTORS]
    np.testing.assert_array_equal(q[:, act], levels[0])
    for lv, got in zip(levels[1:], (v, a, jerk, snap)):
        np.testing.assert_array_equal(got[:, iv], lv)
    # each level against a 4th-order central difference of the level below
    for c in centres:
        i = int(np.argmin(np.abs(t - c)))
        sl = slice(i - 2, i + 3)
        np.testing.assert_allclose(t[sl], c + h * np.arange(-2, 3), atol=1e-15)
        dq = np.stack([pin.difference(robot.model, q[i], qj) for qj in q[sl]])
        for lower, upper, tol in ((dq, v, 1e-8), (v[sl], a, 1e-7), (a[sl], jerk, 1e-6),
                                  (jerk[sl], snap, 1e-5)):
            ref = _fd(lower, h)
            scale = max(1.0, np.abs(upper[i]).max())
            np.testing.assert_allclose(upper[i], ref, atol=tol * scale)
    assert np.abs(snap).max() > 1.0                                       # a real test


def test_complete_satisfies_the_mechanism_at_every_order():
    # the absolute-coordinate route: robot.motion(...).cartesian() against robot.mechanism()
    robot, cl = leg_closure()
    m = robot.mechanism()
    t = np.linspace(0.0, 1.0, 9)
    levels = _poly_levels(COEF, t, robot.q0[q_index(robot, MOTORS)])
    out = cl.complete(*levels)
    q_abs, x = robot.motion(*out).cartesian()
    for s in range(len(t)):
        assert np.abs(m.residual(q_abs[s])).max() <= 1e-10
        J = m.jacobian(q_abs[s]).toarray()
        for k in range(1, 5):
            lhs = J @ x[s, :, k - 1].ravel()
            rhs = m.rhs(q_abs[s], x[s], k)
            np.testing.assert_allclose(lhs, rhs, atol=1e-9 * max(1.0, np.abs(rhs).max()))


def test_complete_gives_free_spins_no_motion():
    robot, cl = leg_closure()
    t = np.linspace(0.0, 1.0, 5)
    q, v, a = cl.complete(*_poly_levels(COEF, t, robot.q0[q_index(robot, MOTORS)], order=2))
    iv = robot.model.joints[robot.model.getJointId("achilles_rod")].idx_v
    pas = cl._pass_v
    for s in range(len(t)):
        J = cl.jacobian(q[s])[:, pas]
        N = np.linalg.svd(J)[2][-1]                                     # the spin direction
        assert np.abs(J @ N).max() < 1e-10
        for u in (v[s], a[s]):
            assert abs(N @ u[pas]) < 1e-10
        assert np.abs(v[s, iv:iv + 3]).max() > 1e-3                      # the rod does move


def test_complete_returns_as_many_levels_as_given_and_batches():
    robot, cl = leg_closure()
    base = robot.q0[q_index(robot, MOTORS)]
    t = np.linspace(0.0, 0.5, 6)
    q, v = cl.complete(*_poly_levels(COEF, t, base, order=1))
    assert q.shape == (6, robot.nq) and v.shape == (6, robot.nv)
    lv = [x.reshape(2, 3, 4) for x in _poly_levels(COEF, t, base, order=2)]
    q2, v2, a2 = cl.complete(*lv)
    assert q2.shape == (2, 3, robot.nq) and a2.shape == (2, 3, robot.nv)
    np.testing.assert_allclose(q2.reshape(6, -1), q, atol=1e-12)
    one = cl.complete(base, np.zeros(4))
    assert one[0].shape == (robot.nq,) and one[1].shape == (robot.nv,)


def test_complete_follows_the_branch_of_the_guess_over_a_long_fast_trajectory():
    # blocks of samples predicted together must not jump: compare with one sample at a time
    robot, cl = leg_closure()
    t = np.linspace(0.0, 1.0, 400)
    levels = _poly_levels(COEF, t, robot.q0[q_index(robot, MOTORS)], order=1)
    q, v = cl.complete(*levels)
    idx = list(range(1, len(t), 37))
    q_seq = [cl.complete(levels[0][s], levels[1][s], q_guess=q[s - 1])[0] for s in idx]
    np.testing.assert_allclose(np.array(q_seq), q[idx], atol=1e-9)
    steps = np.linalg.norm(np.diff(q, axis=0), axis=1)
    assert steps.max() < 20 * np.median(steps)                            # no jump


def test_held_joints_keep_their_coordinates(tmp_path):
    # the leg on a floating pelvis (a free joint on a root body with pos): held at the guess
    text = open(LEG).read().replace('<body name="pelvis" pos="0 0 1.15">',
                                    '<body name="pelvis" pos="0 0 1.15" quat="0.98 0 0.2 0">'
                                    '<freejoint name="pelvis"/>')
    text = text[:text.index("<keyframe>")] + text[text.index("</keyframe>") + 11:]
    p = tmp_path / "floating_leg.xml"
    p.write_text(text)
    robot = mbkin.load_robot(str(p))
    robot.add_loop("revolute", "plantar_rod", PIN_ROD, "toe", PIN_TOE, [0, 1, 0], [0, 1, 0],
                   name="plantar_pin")
    with quiet():
        cl = robot.closure(MOTORS, held=["pelvis"])
    assert cl.held == ("pelvis",) and "pelvis" not in cl.passive
    q_guess = pin.integrate(robot.model, robot.q0, np.r_[0.1, 0.2, 0.3, 0.2, -0.1, 0.3,
                                                           np.zeros(robot.nv - 6)])
    t = np.linspace(0.0, 0.3, 4)
    q, v, a = cl.complete(*_poly_levels(COEF, t, robot.q0[q_index(robot, MOTORS)], order=2),
                          q_guess=q_guess)
    np.testing.assert_allclose(q[:, :7], np.broadcast_to(q_guess[:7], (4, 7)), atol=1e-15)
    np.testing.assert_array_equal(v[:, :6], 0.0)
    np.testing.assert_array_equal(a[:, :6], 0.0)
    assert np.abs(cl.residual(q)).max() <= 1e-10
    # the mechanism holds it by a weld, and the completed motion satisfies it
    m = robot.mechanism(held=["pelvis"])
    assert m.joints["pelvis"].kind == "weld"
    q_abs, x = robot.motion(q, v, a).cartesian()
    assert np.abs(m.residual(q_abs[1])).max() > 1e-3         # welded at q0, not at the guess
    m0 = robot.mechanism()
    assert np.abs(m0.residual(q_abs[1])).max() <= 1e-10


def test_delta_in_joint_coordinates():
    robot = mbkin.load_robot(DELTA)
    assert robot.loops == ["ball1b", "ball2a", "ball2b", "ball3a", "ball3b"]
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        cl = robot.closure(["shoulder1", "shoulder2", "shoulder3"])
    free = [w for w in rec if issubclass(w.category, FreeMotionWarning)]
    assert len(free) == 1 and "6 passive coordinate(s)" in str(free[0].message)
    t = np.linspace(0.0, 1.0, 21)
    base = robot.q0[q_index(robot, ["shoulder1", "shoulder2", "shoulder3"])]
    coef = np.array([[0.2, 0, -0.1, 0], [-0.1, 0.2, 0, 0], [0.15, -0.1, 0, 0.05]])
    q, v, a, jerk, snap = cl.complete(*_poly_levels(coef, t, base))
    assert np.abs(cl.residual(q)).max() <= 1e-10
    # the platform only translates (parallelograms)
    mo = robot.motion(q, v)
    R = mo.frame("platform").rotation
    np.testing.assert_allclose(R, np.broadcast_to(R[0], R.shape), atol=1e-9)


# --- bad input ----------------------------------------------------------------------------------

def test_add_loop_refuses_bad_input_naming_it():
    robot = leg(plantar=False)
    with pytest.raises(mbkin.InputError, match=r"frame_i: unknown frame 'plantar_ro'.*plantar_rod"):
        robot.add_loop("spherical", "plantar_ro", PIN_ROD, "toe", PIN_TOE)
    with pytest.raises(mbkin.InputError, match=r"kind: expected one of spherical, revolute"):
        robot.add_loop("prismatic", "plantar_rod", PIN_ROD, "toe", PIN_TOE, [0, 1, 0], [0, 1, 0])
    with pytest.raises(mbkin.InputError, match=r"axis_i: a revolute loop needs axis_i"):
        robot.add_loop("revolute", "plantar_rod", PIN_ROD, "toe", PIN_TOE)
    with pytest.raises(mbkin.InputError, match=r"axis_j: expected a non-zero axis"):
        robot.add_loop("revolute", "plantar_rod", PIN_ROD, "toe", PIN_TOE, [0, 1, 0], [0, 0, 0])
    with pytest.raises(mbkin.InputError, match=r"frame_j: 'plantar_rod' is fixed on the same body"):
        robot.add_loop("spherical", "plantar", PIN_ROD, "plantar_rod", PIN_TOE)
    with pytest.raises(mbkin.InputError, match=r"name: 'toe' is a joint of the robot"):
        robot.add_loop("spherical", "plantar_rod", PIN_ROD, "toe", PIN_TOE, name="toe")
    with pytest.raises(mbkin.InputError, match=r"point_i: expected shape \(3,\)"):
        robot.add_loop("spherical", "plantar_rod", [0, 1], "toe", PIN_TOE)
    robot.add_loop("spherical", "plantar_rod", PIN_ROD, "toe", PIN_TOE, name="p")
    with pytest.raises(mbkin.InputError, match=r"name: loop 'p' already exists"):
        robot.add_loop("spherical", "plantar_rod", PIN_ROD, "toe", PIN_TOE, name="p")
    assert robot.loops == ["achilles", "knee_spring_lock", "p"]


def test_closure_refuses_bad_actuated_naming_the_joint():
    robot = leg()
    with pytest.raises(mbkin.InputError, match=r"actuated: joint 'achilles_rod' is a "
                                               r"JointModelSpherical with 3 degrees of freedom"):
        robot.closure(["hip_pitch", "achilles_rod"])
    with pytest.raises(mbkin.InputError, match=r"actuated: unknown joint 'kne'.*knee"):
        robot.closure(["kne"])
    with pytest.raises(mbkin.InputError, match=r"actuated: joint names repeated"):
        robot.closure(["knee", "knee"])
    with pytest.raises(mbkin.InputError, match=r"held: joints \['knee'\] are also actuated"):
        robot.closure(["knee"], held=["knee"])
    with pytest.raises(mbkin.InputError, match=r"actuated: expected joint names \(str\)"):
        robot.closure([3])


def test_closure_methods_refuse_bad_shapes_naming_the_argument():
    robot, cl = leg_closure()
    with pytest.raises(mbkin.InputError, match=r"q: expected shape \(\.\.\., nq=12\)"):
        cl.residual(np.zeros(11))
    with pytest.raises(mbkin.InputError, match=r"q_guess: expected shape"):
        cl.solve(np.zeros((2, 5)))
    with pytest.raises(mbkin.InputError, match=r"q: the quaternion of joint 'achilles_rod'"):
        cl.jacobian(np.ones(12))
    with pytest.raises(mbkin.InputError, match=r"q_act: expected shape \(\.\.\., n_act=4\)"):
        cl.complete(np.zeros((3, 3)), np.zeros((3, 3)))
    with pytest.raises(mbkin.InputError, match=r"v_act: expected the shape of q_act"):
        cl.complete(np.zeros((3, 4)), np.zeros((2, 4)))
    with pytest.raises(mbkin.InputError, match=r"jerk_act: given without a_act"):
        cl.complete(np.zeros(4), np.zeros(4), None, np.zeros(4))
    with pytest.raises(mbkin.InputError, match=r"tol: expected a positive finite tolerance"):
        cl.solve(robot.q0, tol=float("nan"))
    with pytest.raises(mbkin.InputError, match=r"q_act: expected finite values"):
        cl.complete(np.full(4, np.nan), np.zeros(4))


def test_a_loop_that_cannot_close_raises_assembly_error_naming_it():
    robot = leg()
    robot.add_loop("distance", "toe", [0, 0, 0], "universe", [0, 0, 0], length=3.0, name="tether")
    with quiet():
        cl = robot.closure(MOTORS)
    with pytest.raises(mbkin.AssemblyError, match=r"loop\(s\) tether.*cannot close") as exc:
        cl.solve(robot.q0)
    assert exc.value.worst[0] == "tether.distance[0]"
    with pytest.raises(mbkin.AssemblyError, match=r"at sample 0.*tether"):
        cl.complete(robot.q0[q_index(robot, MOTORS)][None], np.zeros((1, 4)))


def test_an_actuated_joint_the_loops_determine_is_inconsistent():
    # the tarsus follows the knee through the achilles rod: driving both contradicts the loop
    robot = leg()
    with quiet():
        cl = robot.closure(MOTORS + ["tarsus"])
    base = robot.q0[q_index(robot, MOTORS + ["tarsus"])]
    with pytest.raises(mbkin.AssemblyError, match=r"inconsistent loop rows at sample 0 "
                                                  r"\(velocity level\).*achilles"):
        cl.complete(base, np.array([0.0, 0.0, 0.0, 0.0, 1.0]))


def test_a_singular_configuration_raises_naming_the_rows(tmp_path):
    # a planar 3R arm whose tip is pinned to the world; joint 1 driven; at the pose where
    # links 2 and 3 are stretched in line the passive joints lose rank
    text = """<mujoco><worldbody><body name="base">
  <body name="l1"><joint name="j1" type="hinge" axis="0 0 1"/>
    <geom type="capsule" fromto="0 0 0 1 0 0" size="0.02"/>
    <body name="l2" pos="1 0 0" euler="0 0 60"><joint name="j2" type="hinge" axis="0 0 1"/>
      <geom type="capsule" fromto="0 0 0 1 0 0" size="0.02"/>
      <body name="l3" pos="1 0 0" euler="0 0 -120"><joint name="j3" type="hinge" axis="0 0 1"/>
        <geom type="capsule" fromto="0 0 0 1 0 0" size="0.02"/>
      </body></body></body></body></worldbody></mujoco>"""
    p = tmp_path / "arm.xml"
    p.write_text(text)
    robot = mbkin.load_robot(str(p))
    tip = robot.motion(robot.q0).point("l3", [1.0, 0, 0]).position
    robot.add_loop("spherical", "l3", [1.0, 0, 0], "universe", tip, name="pin")
    with quiet():
        cl = robot.closure(["j1"])
    # stretched: |tip - P2| = 2 with P2 = (cos t1, sin t1, 0)
    g = np.hypot(tip[0], tip[1])
    phi = np.arctan2(tip[1], tip[0])
    t1 = phi + np.arccos((g * g - 3.0) / (2.0 * g))
    P2 = np.array([np.cos(t1), np.sin(t1)])
    alpha = np.arctan2(tip[1] - P2[1], tip[0] - P2[0])
    q = np.array([t1, alpha - t1 - np.pi / 3, 2 * np.pi / 3])
    assert np.abs(cl.residual(q)).max() < 1e-12                          # closed, stretched
    # the report finds q singular: all rows lose a rank there (dense SVD), not nearby
    rep = mbkin.mobility(cl, q)
    dnames, D = cl.driver_rows(q)
    assert _dense_rank(np.vstack([cl.jacobian(q), D])) == 2 and rep.undriven == 1
    assert rep.singular and "pin.spherical[0]" in rep.singular_rows
    with pytest.raises(mbkin.SingularConfigurationError, match=r"rows involved: .*pin\.spherical"
                       ) as ei:
        cl.solve(q)
    # the error names the report's rows, and the motion the loops no longer fix: link 2
    # turning about joint 2 (at P2), link 3 about the pinned tip, both about z
    assert ei.value.constraints == rep.singular_rows
    text = str(ei.value)
    assert "rows involved: " + ", ".join(rep.singular_rows) + ";" in text
    motion = text[text.index("motion the loops no longer fix: "):]
    assert "2 bodies move together" in motion
    assert f"j2: rotation about (0, 0, 1) [body (0, 0, 1)] through ({P2[0]:.3g}, {P2[1]:.3g}, 0) m" \
        in motion
    assert f"j3: rotation about (0, 0, 1) [body (0, 0, 1)] through ({tip[0]:.3g}, 0, 0) m " \
        "(joint pin)" in motion
    # near the singular point (where Newton lands, ~sqrt(tol) away) the report sees full
    # rank; the looser rank-revealing LU names the same rows (not the planar loop's
    # redundant out-of-plane row pin.spherical[2])
    from mbkin._mobility import singular_rows

    q_near = q.copy()
    q_near[0] -= 1e-9
    q_near = cl.solve(q_near)
    assert 0 < np.abs(q_near - q).max() < 1e-3 and not mbkin.mobility(cl, q_near).singular
    assert sorted(singular_rows(cl, q_near, 3)) == sorted(rep.singular_rows)


def test_a_singular_reference_pose_is_named_in_the_structure_warnings(tmp_path):
    # the 3R arm of the test above with links 2 and 3 in line at robot.q0 (its tip pinned
    # there): the loops lose rank at q0 only; the warnings say so with the report's rows
    text = """<mujoco><worldbody><body name="base">
  <body name="l1"><joint name="j1" type="hinge" axis="0 0 1"/>
    <body name="l2" pos="1 0 0" euler="0 0 60"><joint name="j2" type="hinge" axis="0 0 1"/>
      <body name="l3" pos="1 0 0"><joint name="j3" type="hinge" axis="0 0 1"/>
        <geom type="sphere" size="0.02"/>
      </body></body></body></body></worldbody></mujoco>"""
    p = tmp_path / "arm.xml"
    p.write_text(text)
    robot = mbkin.load_robot(str(p))
    tip = robot.motion(robot.q0).point("l3", [1.0, 0, 0]).position
    robot.add_loop("spherical", "l3", [1.0, 0, 0], "universe", tip, name="pin")
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        cl = robot.closure(["j1"])
    rep = mbkin.mobility(cl)
    dnames, D = cl.driver_rows(robot.q0)
    assert _dense_rank(np.vstack([cl.jacobian(robot.q0), D])) == 2          # 3 elsewhere
    assert rep.singular and rep.singular_rows
    note = ("this configuration is singular (the loops lose rank here only; rows involved: "
            + ", ".join(rep.singular_rows) + ")")
    (free,) = [str(w.message) for w in rec if issubclass(w.category, FreeMotionWarning)]
    (red,) = [str(w.message) for w in rec if issubclass(w.category, RedundantConstraintWarning)]
    assert note in free and note in red
    assert "determine the input" not in red             # not an input the loops fix: singular
    (motion,) = _undriven(rep)
    assert f"left free by the loops: {motion};" in free
    np.testing.assert_allclose(tip, [2.0, 3 ** 0.5, 0.0], atol=1e-12)        # P2 + 2 (cos 60, sin 60)
    assert "j3: rotation about (0, 0, 1) [body (0, 0, 1)] through (2, 1.73, 0) m (joint pin)" \
        in motion and "j2: rotation about (0, 0, 1) [body (0, 0, 1)] through (1, 0, 0) m" in motion
    # the structure of q0 serves q0 only: a motion away from it finds the rank of 2 there
    qa = robot.q0[[0]] + np.linspace(0.05, 0.3, 11)[:, None]
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        q, v = cl.complete(qa, np.ones_like(qa))
    (red,) = [str(w.message) for w in rec if issubclass(w.category, RedundantConstraintWarning)]
    assert red.startswith("1 redundant loop row(s) (3 rows of rank 2 on the 2 passive")
    assert cl.free_motions == [] and cl._passive.rank == 2
    assert np.abs(cl.residual(q)).max() <= 1e-10
    assert np.abs(np.einsum("tmv,tv->tm", cl.jacobian(q), v)).max() <= 1e-9
    np.testing.assert_allclose(q[:, 0], qa[:, 0], atol=0)


# --- the demonstration motion of `mbkin view --animate` --------------------------------------

@pytest.mark.parametrize("path", [LEG, DELTA, str(MODELS_DIR / "fourbar.xml")])
def test_demo_motion_is_loop_consistent(path):
    from mbkin.robot.closure_demo import choose_actuated, demo_motion

    robot = mbkin.load_robot(path)
    t = np.linspace(0.0, 2.0, 41)
    q, (v, a, jerk, snap) = demo_motion(robot, t, 2.0)
    act = choose_actuated(robot)
    with quiet():
        cl = robot.closure(act)
    assert np.abs(cl.residual(q)).max() <= 1e-10
    assert np.abs(np.einsum("tmv,tv->tm", cl.jacobian(q), v)).max() <= 1e-9
    iv = [robot.model.joints[robot.model.getJointId(n)].idx_v for n in act]
    assert np.abs(v[:, iv]).max() > 0.05                                  # it moves
    dq = np.stack([pin.difference(robot.model, q[i - 1], q[i + 1]) for i in (10, 20, 30)])
    np.testing.assert_allclose(dq / (t[2] - t[0]), v[[10, 20, 30]], atol=0.05 * np.abs(v).max())


def test_cli_view_animates_a_closed_chain(tmp_path, capsys):
    from mbkin.cli import main

    out = tmp_path / "leg.html"
    code = main(["view", LEG, "--html", str(out), "--animate", "--frames", "11"])
    err = capsys.readouterr().err
    assert code == 0, err
    assert out.stat().st_size > 10_000


def test_example_closed_chain_leg_runs(tmp_path, monkeypatch, capsys):
    import runpy
    import sys

    path = MODELS_DIR.parent / "examples" / "closed_chain_leg.py"
    monkeypatch.setattr(sys, "argv", [str(path), str(tmp_path)])
    g = runpy.run_path(str(path), run_name="__main__")
    out = capsys.readouterr().out
    assert "max loop residual over the motion" in out
    assert np.abs(g["cl"].residual(g["q"])).max() <= 1e-10
    assert (tmp_path / "closed_chain_leg.png").stat().st_size > 10_000
    assert (tmp_path / "closed_chain_leg.html").stat().st_size > 10_000
    assert sorted(p.name for p in tmp_path.iterdir()) == ["closed_chain_leg.html",
                                                          "closed_chain_leg.png"]


def test_readme_closed_chain_snippet_runs():
    import re

    text = (MODELS_DIR.parent / "README.md").read_text()
    section = text[text.index("### Closed chains in joint coordinates"):]
    code = re.findall(r"```python\n(.*?)```", section, flags=re.S)[0]
    ns = {"np": np, "mbkin": mbkin}
    with quiet():
        exec(compile(code, "README.md", "exec"), ns)  # noqa: S102 - our own README
    assert ns["q_leg"].shape == (101, 12) and ns["snap_leg"].shape == (101, 11)
    assert np.abs(ns["cl"].residual(ns["q_leg"])).max() <= 1e-10
    iv = ns["leg"].model.joints[ns["leg"].model.getJointId("knee")].idx_v
    np.testing.assert_allclose(ns["v_leg"][:, iv], ns["da"][0][:, 2], atol=0)


def test_the_mobility_protocol_members():
    # what mbkin.mobility reads of a closure (notes of issue 16): driver rows, groups, bodies
    robot, cl = leg_closure()
    names, D = cl.driver_rows(robot.q0)
    assert names == [f"{j}.actuated[0]" for j in MOTORS] and D.shape == (4, robot.nv)
    iv = [robot.model.joints[robot.model.getJointId(n)].idx_v for n in MOTORS]
    np.testing.assert_array_equal(D[np.arange(4), iv], 1.0)
    assert D.sum() == 4.0
    groups = cl.column_groups()
    assert groups.shape == (robot.nv,) and len(set(groups.tolist())) == len(robot.bodies)
    dv = np.random.default_rng(9).normal(size=robot.nv)
    np.testing.assert_allclose(cl.integrate(robot.q0, dv), pin.integrate(robot.model, robot.q0, dv),
                               atol=1e-15)
    bnames, R, r, J = cl.motion_bodies(robot.q0)
    assert bnames == robot.bodies and J.shape == (len(bnames), 6, robot.nv)
    # the body Jacobians against the closure's own columns (world angular = R omega_local)
    rr, RR, Xg = cl._columns(robot.q0[None])
    k = list(cl._body).index(robot.bodies.index("tarsus"))
    b = robot.bodies.index("tarsus")
    X = Xg[:-1].reshape(len(cl._body), 6, robot.nv)[k]
    np.testing.assert_allclose(X[:3], J[b, :3], atol=1e-14)
    np.testing.assert_allclose(R[b] @ X[3:], J[b, 3:], atol=1e-14)
