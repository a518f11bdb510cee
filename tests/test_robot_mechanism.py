"""robot.mechanism() against Pinocchio: residual, velocity and acceleration levels from
Pinocchio's own kinematics, jerk and snap from robot.motion(...).cartesian(), nullity = nv,
and the MJCF loop closure against Pinocchio's PointAnchorConstraintModel."""

from __future__ import annotations

import os

import numpy as np
import pinocchio as pin
import pytest

import mbkin
from mbkin.rotation import _ep_to_rotation

DATA = os.path.join(os.path.dirname(__file__), "data")
FOURBAR = os.path.join(DATA, "loop_fourbar.xml")
ROBOTS = ["panda", "ur5", "a1", "anymal"]
ROWS = {"revolute": 5, "prismatic": 5, "spherical": 3, "weld": 6}

_cache = {}


def robot_and_mechanism(name):
    if name not in _cache:
        robot = mbkin.load_robot(name)
        _cache[name] = (robot, robot.mechanism())
    return _cache[name]


def random_q(model, rng):
    # a valid configuration from the neutral one by a random tangent step
    return pin.integrate(model, pin.neutral(model), rng.uniform(-np.pi, np.pi, model.nv))


def pinocchio_levels(model, q, v, a):
    """Absolute coordinates from data.oMi and x levels 1, 2 from Pinocchio's own kinematics."""
    data = model.createData()
    pin.forwardKinematics(model, data, q, v, a)
    nb = model.njoints - 1
    qa, x = np.zeros(7 * nb), np.zeros((nb, 2, 6))
    for i in range(1, nb + 1):
        M = data.oMi[i]
        qa[7 * (i - 1): 7 * i] = np.r_[M.translation,
                                       mbkin.ep_from_pin(pin.Quaternion(M.rotation).coeffs())]
        vl = pin.getVelocity(model, data, i, pin.LOCAL)          # linear: joint frame
        x[i - 1, 0] = np.r_[M.rotation @ vl.linear, vl.angular]
        x[i - 1, 1] = np.r_[pin.getClassicalAcceleration(model, data, i,
                                                         pin.LOCAL_WORLD_ALIGNED).linear,
                            pin.getAcceleration(model, data, i, pin.LOCAL).angular]
    return qa, x


def assert_levels_satisfy_constraints(m, q, x):
    """J x^(k) = rhs_k for k = 1..4 (x (nb, 4, 6)) at q (7 nb,); returns J (sparse, "pi" form)."""
    J = m.jacobian(q, "pi")
    for k in (1, 2, 3, 4):
        lhs = J @ x[:, k - 1].ravel()
        np.testing.assert_allclose(lhs, m.rhs(q, x, k),
                                   atol=1e-10 * (1 + np.abs(lhs).max()), err_msg=f"order {k}")
    return J


def test_local_angular_acceleration_is_plain_derivative():
    # the angular part of Pinocchio's LOCAL spatial acceleration is d/dt omega_local
    robot, _ = robot_and_mechanism("panda")
    model = robot.model
    rng = np.random.default_rng(0)
    q, v, a = random_q(model, rng), rng.normal(size=model.nv), rng.normal(size=model.nv)
    h = 1e-6
    _, xp = pinocchio_levels(model, pin.integrate(model, q, h * v + h * h / 2 * a), v + h * a, a)
    _, xm = pinocchio_levels(model, pin.integrate(model, q, -h * v + h * h / 2 * a), v - h * a, a)
    _, x = pinocchio_levels(model, q, v, a)
    np.testing.assert_allclose(x[:, 1, 3:], (xp[:, 0, 3:] - xm[:, 0, 3:]) / (2 * h), atol=1e-6)
    np.testing.assert_allclose(x[:, 1, :3], (xp[:, 0, :3] - xm[:, 0, :3]) / (2 * h), atol=1e-6)


@pytest.mark.parametrize("name", ROBOTS)
def test_robot_levels_against_pinocchio(name, kernel):
    robot, m = robot_and_mechanism(name)
    model = robot.model
    assert list(m.body_names) == list(robot.bodies)
    rng = np.random.default_rng(ROBOTS.index(name))
    for _ in range(3):
        q = random_q(model, rng)
        v, a = rng.normal(size=model.nv), rng.normal(size=model.nv)
        qa, x = pinocchio_levels(model, q, v, a)
        np.testing.assert_allclose(m.residual(qa), 0.0, atol=1e-12)
        J = m.jacobian(qa, "pi")
        np.testing.assert_allclose(J @ x[:, 0].ravel(), m.rhs(qa, None, 1), atol=1e-12)
        np.testing.assert_allclose(J @ x[:, 1].ravel(), m.rhs(qa, x, 2), atol=1e-11)


@pytest.mark.parametrize("name", ROBOTS)
def test_robot_jerk_and_snap_levels(name, kernel):
    # robot.motion and the mechanism on the compiled kernels and on the numpy code (the reference)
    robot, m = robot_and_mechanism(name)
    model = robot.model
    rng = np.random.default_rng(10 + ROBOTS.index(name))
    T = 3
    qs = np.stack([random_q(model, rng) for _ in range(T)])
    v, a, jerk, snap = rng.normal(size=(4, T, model.nv))
    q_abs, x = robot.motion(qs, v, a, jerk, snap).cartesian()
    assert q_abs.shape == (T, 7 * m.n_bodies) and x.shape == (T, m.n_bodies, 4, 6)
    for s in range(T):
        qa, xp = pinocchio_levels(model, qs[s], v[s], a[s])
        np.testing.assert_allclose(x[s, :, :2], xp, atol=1e-10)       # same levels 1, 2
        np.testing.assert_allclose(m.residual(q_abs[s]), 0.0, atol=1e-12)
        assert_levels_satisfy_constraints(m, q_abs[s], x[s])


@pytest.mark.parametrize("name", ROBOTS)
def test_nullity_is_nv_and_joint_ranks(name):
    robot, m = robot_and_mechanism(name)
    model = robot.model
    rng = np.random.default_rng(20 + ROBOTS.index(name))
    qa, _ = pinocchio_levels(model, random_q(model, rng), np.zeros(model.nv), np.zeros(model.nv))
    J = m.jacobian(qa, "pi").toarray()
    s = np.linalg.svd(J, compute_uv=False)
    rank = int(np.sum(s > 1e-9 * s[0]))
    assert J.shape[1] - rank == model.nv
    for j in m.joints.values():
        assert np.linalg.matrix_rank(J[list(j.rows)], tol=1e-9) == ROWS[j.kind] == len(j.rows)
    # and the velocity nullspace is spanned by Pinocchio's joint velocities
    X = np.stack([pinocchio_levels(model, pin.integrate(model, pin.neutral(model), np.zeros(model.nv)),
                                   e, np.zeros(model.nv))[1][:, 0].ravel()
                  for e in np.eye(model.nv)])
    qn, _ = pinocchio_levels(model, pin.neutral(model), np.zeros(model.nv), np.zeros(model.nv))
    np.testing.assert_allclose(m.jacobian(qn).toarray() @ X.T, 0.0, atol=1e-12)
    assert np.linalg.matrix_rank(X) == model.nv


def test_joint_types_of_a_hand_built_model():
    model = pin.Model()
    rng = np.random.default_rng(30)

    def placement():
        return pin.SE3(pin.Quaternion(*(lambda p: p / np.linalg.norm(p))(rng.normal(size=4)))
                       .toRotationMatrix(), rng.normal(size=3))

    j1 = model.addJoint(0, pin.JointModelRevoluteUnaligned(np.array([0.0, 0.6, 0.8])),
                        placement(), "rev_unaligned")
    j2 = model.addJoint(j1, pin.JointModelRUBX(), placement(), "continuous")
    j3 = model.addJoint(j2, pin.JointModelPrismaticUnaligned(np.array([0.6, 0.0, 0.8])),
                        placement(), "prism_unaligned")
    j4 = model.addJoint(j3, pin.JointModelSphericalZYX(), placement(), "zyx")
    model.addJoint(j4, pin.JointModelPY(), placement(), "py")
    model.addJoint(0, pin.JointModelFreeFlyer(), placement(), "free")
    robot = mbkin.Robot.from_model(model)
    m = robot.mechanism()
    assert [j.kind for j in m.joints.values()] == ["revolute", "revolute", "prismatic",
                                                   "spherical", "prismatic"]
    for _ in range(3):
        q, v, a = random_q(model, rng), rng.normal(size=model.nv), rng.normal(size=model.nv)
        qa, x = pinocchio_levels(model, q, v, a)
        np.testing.assert_allclose(m.residual(qa), 0.0, atol=1e-12)
        J = m.jacobian(qa)
        np.testing.assert_allclose(J @ x[:, 0].ravel(), m.rhs(qa, None, 1), atol=1e-12)
        np.testing.assert_allclose(J @ x[:, 1].ravel(), m.rhs(qa, x, 2), atol=1e-11)
        assert J.shape[1] - np.linalg.matrix_rank(J.toarray(), tol=1e-9) == model.nv
    # a driver on a robot joint: zero at the neutral configuration, Pinocchio's q otherwise
    m.add_driver("continuous", [0.3])
    q = pin.neutral(model)
    q[model.joints[j2].idx_q: model.joints[j2].idx_q + 2] = [np.cos(0.3), np.sin(0.3)]
    qa, _ = pinocchio_levels(model, q, np.zeros(model.nv), np.zeros(model.nv))
    np.testing.assert_allclose(m.residual(qa), 0.0, atol=1e-12)


def _perpendicular_axes(rng):
    a1 = rng.normal(size=3)
    a1 /= np.linalg.norm(a1)
    a2 = np.cross(a1, rng.normal(size=3))
    return a1, a2 / np.linalg.norm(a2)


def test_universal_joints_of_a_hand_built_model():
    # Pinocchio's universal joint: R(axis1, q0) R(axis2, q1) in the joint placement frame.
    # Two of them in a chain with a revolute, at random placements and axes; before, refused
    # as UnsupportedJointError
    model = pin.Model()
    rng = np.random.default_rng(31)

    def placement():
        return pin.SE3(pin.exp3(rng.normal(size=3)), rng.normal(size=3))

    j1 = model.addJoint(0, pin.JointModelUniversal(*_perpendicular_axes(rng)), placement(), "u1")
    j2 = model.addJoint(j1, pin.JointModelRY(), placement(), "ry")
    model.addJoint(j2, pin.JointModelUniversal(*_perpendicular_axes(rng)), placement(), "u2")
    robot = mbkin.Robot.from_model(model)
    m = robot.mechanism()
    assert [j.kind for j in m.joints.values()] == ["universal", "revolute", "universal"]
    assert m.n_constraints == 4 + 5 + 4
    T = 4
    qs = np.stack([random_q(model, rng) for _ in range(T)])
    v, a, jerk, snap = rng.normal(size=(4, T, model.nv))
    q_abs, x = robot.motion(qs, v, a, jerk, snap).cartesian()
    for s in range(T):
        qa, xp = pinocchio_levels(model, qs[s], v[s], a[s])
        Pa, Pb = q_abs[s].reshape(-1, 7), qa.reshape(-1, 7)      # same poses (ep up to sign)
        np.testing.assert_allclose(Pa[:, :3], Pb[:, :3], atol=1e-12)
        np.testing.assert_allclose(_ep_to_rotation(Pa[:, 3:]), _ep_to_rotation(Pb[:, 3:]), atol=1e-12)
        np.testing.assert_allclose(x[s, :, :2], xp, atol=1e-10)     # Pinocchio's levels 1, 2
        np.testing.assert_allclose(m.residual(q_abs[s]), 0.0, atol=1e-12)
        J = assert_levels_satisfy_constraints(m, q_abs[s], x[s])
        sv = np.linalg.svd(J.toarray(), compute_uv=False)
        assert J.shape[1] - int(np.sum(sv > 1e-9 * sv[0])) == model.nv
    # a turn of u1's body about the one direction its joint forbids (child frame: axis1 as
    # seen from the child, crossed with axis2) violates the joint's rows by about the angle
    u1 = model.joints[j1].extract()
    A_rel = np.asarray(model.jointPlacements[j1].rotation).T @ _ep_to_rotation(q_abs[0, 3:7])
    n = np.cross(A_rel.T @ u1.axis1, u1.axis2)
    dx = np.zeros(6 * m.n_bodies)
    dx[3:6] = 1e-3 * n / np.linalg.norm(n)
    res = m.residual(m.integrate(q_abs[0], dx))[list(m.joints["u1"].rows)]
    np.testing.assert_allclose(res[:3], 0.0, atol=1e-12)             # the centre stays put
    assert abs(abs(res[3]) - np.sin(1e-3)) < 1e-9                     # axis_i . axis_j


def test_universal_with_oblique_axes_is_refused():
    model = pin.Model()
    model.addJoint(0, pin.JointModelUniversal(np.array([1.0, 0.0, 0.0]),
                                              np.array([0.6, 0.8, 0.0])), pin.SE3.Identity(), "u")
    with pytest.raises(mbkin.UnsupportedJointError, match=r"'u'.*not perpendicular") as e:
        mbkin.Robot.from_model(model).mechanism()
    assert e.value.joint == "u" and e.value.joint_type == "JointModelUniversal"


@pytest.mark.parametrize("joint", [pin.JointModelHelicalUnaligned(np.array([0.0, 0.0, 1.0]), 0.1),
                                   pin.JointModelHZ(0.1), pin.JointModelPlanar(),
                                   pin.JointModelTranslation()],
                         ids=lambda j: j.shortname())
def test_helical_planar_translation_stay_unsupported(joint):
    model = pin.Model()
    model.addJoint(0, joint, pin.SE3.Identity(), "j")
    with pytest.raises(mbkin.UnsupportedJointError, match=joint.shortname()):
        mbkin.Robot.from_model(model).mechanism()


def test_unsupported_joint():
    model = pin.Model()
    model.addJoint(0, pin.JointModelPlanar(), pin.SE3.Identity(), "flat")
    with pytest.raises(mbkin.UnsupportedJointError, match=r"'flat'.*JointModelPlanar") as e:
        mbkin.Robot.from_model(model).mechanism()
    assert e.value.joint == "flat" and e.value.joint_type == "JointModelPlanar"
    robot = mbkin.Robot.from_model(pin.Model())
    robot.equalities = [{"name": "tie", "kind": "joint", "body1": None, "body2": None,
                         "anchor": None, "relpose": None, "attrib": {}}]
    with pytest.raises(mbkin.UnsupportedJointError, match=r"equality 'tie'.*<joint>"):
        robot.mechanism()


def _fourbar():
    if "fourbar" not in _cache:
        robot = mbkin.load_robot(FOURBAR)
        _cache["fourbar"] = (robot, robot.mechanism())
    return _cache["fourbar"]


def test_mjcf_equalities_become_joints():
    robot, m = _fourbar()
    assert list(m.joints) == ["j_crank", "j_coupler", "j_rocker", "j_arm", "loop", "weld0"]
    assert m.joints["loop"].kind == "spherical" and m.joints["weld0"].kind == "weld"
    assert m.constraint_names()[-7:] == ["loop.spherical[2]"] + [f"weld0.weld[{k}]" for k in range(6)]
    # the weld holds at the neutral pose; the connect anchor is 0.4 m along the coupler
    qa, _ = pinocchio_levels(robot.model, pin.neutral(robot.model), np.zeros(6), np.zeros(6))
    np.testing.assert_allclose(m.residual(qa)[list(m.joints["weld0"].rows)], 0.0, atol=1e-12)
    np.testing.assert_allclose(m.joints["loop"]._params["si"], [0, 0, 0.4], atol=1e-15)


def _pin_anchor(robot, q, v):
    model = robot.model
    data = model.createData()
    cm = robot.constraint_models[0]
    cd = cm.createData()
    pin.forwardKinematics(model, data, q, v)
    pin.computeJointJacobians(model, data, q)
    cm.calc(model, data, cd)
    return cm, cd, pin.getConstraintJacobian(model, data, cm, cd), data


def test_mjcf_loop_rows_against_point_anchor_constraint():
    robot, m = _fourbar()
    model = robot.model
    rng = np.random.default_rng(40)
    rows = list(m.joints["loop"].rows)
    # off the loop: Pinocchio's rows are the derivative of the anchor error in frame c1,
    # e = R_c1^T (p2 - p1):  Jc v = R_c1^T (p2_dot - p1_dot) - omega_c1_local x e
    for _ in range(3):
        q, v = random_q(model, rng), rng.normal(size=model.nv)
        cm, cd, Jc, data = _pin_anchor(robot, q, v)
        qa, x = pinocchio_levels(model, q, v, np.zeros(model.nv))
        mb = m.jacobian(qa).toarray()[rows] @ x[:, 0].ravel()      # d/dt (p1 - p2), world
        np.testing.assert_allclose(m.residual(qa)[rows], -cd.oMc1.rotation @ cd.constraint_position_error,
                                   atol=1e-12)
        R1 = cd.oMc1.rotation
        w1 = R1.T @ data.oMi[cm.joint1_id].rotation @ x[cm.joint1_id - 1, 0, 3:]
        np.testing.assert_allclose(Jc @ v, -R1.T @ mb - np.cross(w1, cd.constraint_position_error),
                                   atol=1e-12)
    # on the loop (closed by Gauss-Newton on Pinocchio's residual) the rows agree up to the
    # frame: Jc = -R_c1^T [mbkin rows] T(v -> x), checked on every column of T
    q = random_q(model, rng)
    for _ in range(40):
        cm, cd, Jc, _ = _pin_anchor(robot, q, np.zeros(model.nv))
        q = pin.integrate(model, q, -np.linalg.pinv(Jc) @ cd.constraint_position_error)
    cm, cd, Jc, _ = _pin_anchor(robot, q, np.zeros(model.nv))
    assert np.abs(cd.constraint_position_error).max() < 1e-12
    T = np.stack([pinocchio_levels(model, q, e, np.zeros(model.nv))[1][:, 0].ravel()
                  for e in np.eye(model.nv)], axis=1)              # (6 nb, nv): x = T v
    qa, _ = pinocchio_levels(model, q, np.zeros(model.nv), np.zeros(model.nv))
    np.testing.assert_allclose(m.residual(qa)[rows], 0.0, atol=1e-12)
    np.testing.assert_allclose(Jc, -cd.oMc1.rotation.T @ m.jacobian(qa).toarray()[rows] @ T,
                               atol=1e-12)


def test_mjcf_weld_frames_match_pinocchio_frame_anchor():
    # the weld keeps body2's frame fixed in body1's: the relative pose of mbkin's solution
    # equals Pinocchio's FrameAnchor placement pair (joint1_placement, joint2_placement)
    robot, m = _fourbar()
    fms = pin.buildModelAndConstraintsFromMJCF(FOURBAR)[2]
    fm = fms[0]
    qa = m.q0()
    j1, j2 = fm.joint1_id - 1, fm.joint2_id - 1
    A1, A2 = _ep_to_rotation(qa[7 * j1 + 3: 7 * j1 + 7]), _ep_to_rotation(qa[7 * j2 + 3: 7 * j2 + 7])
    r1, r2 = qa[7 * j1: 7 * j1 + 3], qa[7 * j2: 7 * j2 + 3]
    c1 = r1 + A1 @ fm.joint1_placement.translation
    c2 = r2 + A2 @ fm.joint2_placement.translation
    np.testing.assert_allclose(c1, c2, atol=1e-12)
    np.testing.assert_allclose(A1 @ fm.joint1_placement.rotation, A2 @ fm.joint2_placement.rotation,
                               atol=1e-12)
    np.testing.assert_allclose(m.residual(qa)[list(m.joints["weld0"].rows)], 0.0, atol=1e-12)
    # and on the weld's manifold (ball at rest, other joints random) the weld rows span the
    # row space of Pinocchio's FrameAnchor Jacobian: rank 3 each and stacked
    model = robot.model
    rng = np.random.default_rng(41)
    rows = list(m.joints["weld0"].rows)
    ball = model.joints[fm.joint1_id]
    for _ in range(3):
        q = random_q(model, rng)
        q[ball.idx_q: ball.idx_q + 4] = [0, 0, 0, 1]
        data = model.createData()
        pin.forwardKinematics(model, data, q)
        pin.computeJointJacobians(model, data, q)
        fd = fm.createData()
        fm.calc(model, data, fd)
        Jf = pin.getConstraintJacobian(model, data, fm, fd)
        T = np.stack([pinocchio_levels(model, q, e, np.zeros(model.nv))[1][:, 0].ravel()
                      for e in np.eye(model.nv)], axis=1)
        qa, _ = pinocchio_levels(model, q, np.zeros(model.nv), np.zeros(model.nv))
        Jw = m.jacobian(qa).toarray()[rows] @ T
        assert np.linalg.matrix_rank(Jw, tol=1e-9) == np.linalg.matrix_rank(Jf, tol=1e-9) == 3
        assert np.linalg.matrix_rank(np.vstack([Jw, Jf]), tol=1e-9) == 3


def test_close_loop_example(capsys):
    # the example closes a loop on the UR5 (URDF) with a revolute joint to the ground and
    # analyses it to snap: the tool point stays on the hinge
    import runpy

    path = os.path.join(os.path.dirname(__file__), "..", "examples", "close_loop_on_urdf.py")
    ns = runpy.run_path(path, run_name="__main__")
    out = capsys.readouterr().out
    assert float(out.split("max residual over the run: ")[1].split()[0]) < 1e-10
    assert float(out.split("drift from the hinge [m]: ")[1].split()[0]) < 1e-10
    sol, m = ns["sol"], ns["m"]
    # the tool's velocity .. snap vanish (it sits on a fixed hinge axis point) and the
    # flange's hinge axis stays fixed in the world
    tool = ns["tool"]
    np.testing.assert_allclose(tool.derivatives, 0.0, atol=1e-8)
    b = m.body_index(ns["wrist"])
    A = _ep_to_rotation(sol.q[:, 7 * b + 3: 7 * b + 7])
    np.testing.assert_allclose(A @ ns["y_local"], np.broadcast_to(ns["axis_world"], (len(sol.q), 3)),
                               atol=1e-10)
    # the driven pan angle follows the driver: Pinocchio's q of the pan joint from the poses
    pan_body = m.body_index("shoulder_pan_joint")
    Ap = _ep_to_rotation(sol.q[:, 7 * pan_body + 3: 7 * pan_body + 7])
    A0 = _ep_to_rotation(m.q0()[7 * pan_body + 3: 7 * pan_body + 7])
    rel = np.swapaxes(A0, -1, -2) @ Ap                 # rotation about the pan axis (local z)
    ang = np.arctan2(rel[:, 1, 0], rel[:, 0, 0])
    np.testing.assert_allclose(ang, [ns["pan"](t, 0) for t in sol.times], atol=1e-10)
