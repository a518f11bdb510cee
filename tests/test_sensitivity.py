"""Sensitivities (issue 12): partials of point and frame motion against Pinocchio and finite differences."""

import os

import numpy as np
import pinocchio as pin
import pytest
from _robots import DATA, HAND_BUILT, _rand_se3, robot

import mbkin
from mbkin.robot import Robot
from mbkin.robot import reference as _pinref
from mbkin.robot import sensitivity as _sens

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
WRT = ("q", "v", "a", "jerk", "snap")
PIN_RTOL = 1e-10  # of the reference's largest entry
FD_RTOL = 1e-9  # Richardson central differences: ~1e-12 seen


def _close(got, ref, rtol, what):
    scale = max(np.abs(ref).max(initial=0.0), 1e-300)
    err = np.abs(got - ref).max(initial=0.0)
    assert got.shape == ref.shape, f"{what}: shape {got.shape} != {ref.shape}"
    assert err <= rtol * scale, f"{what}: {err:.3e} > {rtol:g} x {scale:.3e}"


def _with_point_frame(model, frame, offset):
    # a copy of the model with an operational frame at the point (for Pinocchio's frame functions)
    m2 = model.copy()
    fr = model.frames[model.getFrameId(frame)]
    M = fr.placement * pin.SE3(np.eye(3), np.asarray(offset, dtype=float))
    fid = m2.addFrame(pin.Frame("_sens_pt", fr.parentJoint, M, pin.FrameType.OP_FRAME))
    return m2, fid, fr.parentJoint, M


CASES = [("panda", "panda_hand"), ("solo12", "FL_FOOT"), ("xml", "arm2")]


def _robot(name):
    if name == "xml":
        return mbkin.load_robot(os.path.join(DATA, "robot_joints.xml"))
    if name == "urdf":
        return mbkin.load_robot(os.path.join(DATA, "robot_joints.urdf"))
    return robot(name)


# --- Pinocchio, where it computes the same thing ---------------------------------------------

@pytest.mark.parametrize("name,frame", CASES)
def test_orders_0_1_2_and_jdot_against_pinocchio(name, frame, kernel):
    """Order 0/1 vs getFrameJacobian (LWA) and the velocity derivatives; order 2 vs the
    acceleration derivatives; J_dot vs getFrameJacobianTimeVariation (LWA).

    Conventions found by finite differences (and asserted here):
    getPointVelocityDerivatives / getPointClassicAccelerationDerivatives (LWA) are the
    partials of the point's world velocity / classical acceleration; the angular rows of
    getFrameVelocityDerivatives / getFrameAccelerationDerivatives (LWA) those of omega /
    omega_dot; the linear rows of getFrameVelocityDerivatives (LWA) are
    d(r_dot)/dq - omega x J_lin, not d(r_dot)/dq; getFrameJacobianTimeVariation (LWA) is
    d/dt of the LWA frame Jacobian.
    """
    r = _robot(name)
    rng = np.random.default_rng(11)
    offset = rng.normal(scale=0.1, size=3)
    m2, fid, jid, M = _with_point_frame(r.model, frame, offset)
    r2 = Robot.from_model(m2)
    d2 = m2.createData()
    q, v, a, j, s = _pinref.random_state(r.model, rng, (3,))
    sens = r2.motion_derivatives(q, v, a, j, s)
    ps, bs = sens.point(frame, offset), sens.frame("_sens_pt")
    w = sens.motion.frame("_sens_pt").angular[:, 0]
    for i in range(3):
        pin.computeForwardKinematicsDerivatives(m2, d2, q[i], v[i], a[i])
        pin.updateFramePlacements(m2, d2)
        J = pin.getFrameJacobian(m2, d2, fid, LWA)
        _close(ps.partial(0, "q")[i], J[:3], PIN_RTOL, "point J")
        for k in range(5):
            _close(bs.partial(k, WRT[k])[i], J, PIN_RTOL, f"frame d x^({k}) / d {WRT[k]}")
        vq, vv = (np.reshape(x, (3, r.nv)) for x in
                  pin.getPointVelocityDerivatives(m2, d2, jid, M, LWA))
        _close(ps.partial(1, "q")[i], vq, PIN_RTOL, "point d v / dq")
        _close(ps.partial(1, "v")[i], vv, PIN_RTOL, "point d v / dv")
        fq, fv = pin.getFrameVelocityDerivatives(m2, d2, fid, LWA)
        Bq = bs.partial(1, "q")[i]
        _close(Bq[3:], fq[3:], PIN_RTOL, "d omega / dq")
        _close(Bq[:3] - np.cross(w[i][:, None], J[:3], axis=0), fq[:3], PIN_RTOL,
               "d r_dot / dq - omega x J_lin")
        _, aq, av, aa = (np.reshape(x, (3, r.nv)) for x in
                         pin.getPointClassicAccelerationDerivatives(m2, d2, jid, M, LWA))
        for wrt, ref in (("q", aq), ("v", av), ("a", aa)):
            _close(ps.partial(2, wrt)[i], ref, PIN_RTOL, f"point d acc / d {wrt}")
        _, Aq, Av, Aa = pin.getFrameAccelerationDerivatives(m2, d2, fid, LWA)
        for wrt, ref in (("q", Aq), ("v", Av), ("a", Aa)):
            _close(bs.partial(2, wrt)[i, 3:], ref[3:], PIN_RTOL, f"d omega_dot / d {wrt}")
        pin.computeJointJacobiansTimeVariation(m2, d2, q[i], v[i])
        pin.updateFramePlacements(m2, d2)
        dJ = pin.getFrameJacobianTimeVariation(m2, d2, fid, LWA)
        _close(bs.jacobian_derivatives[i, 1], dJ, PIN_RTOL, "J_dot (frame)")
        _close(ps.jacobian_derivatives[i, 1], dJ[:3], PIN_RTOL, "J_dot (point)")


def test_joint_frame_body_against_pinocchio(kernel):
    r = robot("solo12")
    rng = np.random.default_rng(12)
    q, v, a = _pinref.random_state(r.model, rng, (2,))[:3]
    sens = r.motion_derivatives(q, v, a)
    d = r.model.createData()
    for jid in (1, 4, r.model.njoints - 1):
        bs = sens.body(jid)
        by_name = sens.body(r.model.names[jid])
        for i in range(2):
            pin.computeJointJacobians(r.model, d, q[i])
            J = pin.getJointJacobian(r.model, d, jid, LWA)
            _close(bs.partial(0, "q")[i], J, PIN_RTOL, f"joint {jid} J")
        np.testing.assert_array_equal(by_name.partial(2, "q"), bs.partial(2, "q"))


# --- finite differences of robot.motion, every order and input -------------------------------

def _levels(mo, frame, offset, body):
    # (..., n + 1, rows): the point (or frame origin + angular) and its derivatives
    if not body:
        pm = mo.point(frame, offset)
        return np.concatenate([pm.position[..., None, :], pm.derivatives], axis=-2)
    f = mo.frame(frame)
    lin = np.concatenate([f.position[..., None, :], f.linear], axis=-2)
    ang = np.concatenate([np.zeros(f.angular.shape[:-2] + (1, 3)), f.angular], axis=-2)
    return np.concatenate([lin, ang], axis=-1), f.rotation


def _fd_partials(r, X, frame, offset, body, h=1e-3):
    """Central differences (Richardson, O(h^4)) of every level wrt every input, one state.

    Returns (n + 1 inputs, n + 1 levels, rows, nv); for a frame the angular rows of level
    0 are the world rotation vector's increment, log(R(+) R(-)^T).
    """
    model, n, nv = r.model, len(X) - 1, r.nv
    steps = np.array([h, -h, 2 * h, -2 * h])
    states = [[np.broadcast_to(x, (n + 1, nv, 4) + x.shape).copy() for x in X]]
    Xs = states[0]
    for c in range(nv):
        for t, dt in enumerate(steps):
            e = np.zeros(nv)
            e[c] = dt
            Xs[0][0, c, t] = pin.integrate(model, X[0], e)
            for m in range(1, n + 1):
                Xs[m][m, c, t] = X[m] + e
    mo = r.motion(*Xs)
    out = _levels(mo, frame, offset, body)
    lv = out[0] if body else out
    rows = lv.shape[-1]
    f = lv  # (n+1 inputs, nv, 4, n+1 levels, rows)
    d1 = (f[:, :, 0] - f[:, :, 1]) / (2 * h)
    d2 = (f[:, :, 2] - f[:, :, 3]) / (4 * h)
    fd = (4 * d1 - d2) / 3  # (inputs, nv, levels, rows)
    if body:
        R = out[1]  # (inputs, nv, 4, 3, 3)
        rv1 = np.array([[pin.log3(R[m, c, 0] @ R[m, c, 1].T) for c in range(nv)]
                        for m in range(n + 1)]) / (2 * h)
        rv2 = np.array([[pin.log3(R[m, c, 2] @ R[m, c, 3].T) for c in range(nv)]
                        for m in range(n + 1)]) / (4 * h)
        fd[:, :, 0, 3:] = (4 * rv1 - rv2) / 3
    del rows
    return np.transpose(fd, (0, 2, 3, 1))  # (inputs, levels, rows, nv)


def _hand_built_robot(kinds, seed):
    # a chain through the given joint types (each followed by a revolute), plus a side branch
    rng = np.random.default_rng(seed)
    m = pin.Model()
    parent = m.addJoint(0, pin.JointModelRX(), _rand_se3(rng), "a")
    for k, kind in enumerate(kinds):
        parent = m.addJoint(parent, HAND_BUILT[kind](rng), _rand_se3(rng), f"j{k}_{kind}")
        parent = m.addJoint(parent, pin.JointModelRY(), _rand_se3(rng), f"r{k}")
    m.addFrame(pin.Frame("tip", parent, _rand_se3(rng), pin.FrameType.OP_FRAME))
    m.addJoint(1, pin.JointModelPZ(), _rand_se3(rng), "side")
    return Robot.from_model(m, name="+".join(kinds))


FD_CASES = [("panda", "panda_hand"), ("solo12", "FL_FOOT"), ("xml", "arm2"), ("urdf", "tool"),
            ("spherical+planar+free_mid", "tip"),
            ("composite+universal+spherical_zyx+translation", "tip"),
            ("helical_unaligned+continuous_unaligned+continuous_y+helical_x", "tip")]


def _fd_robot(name):
    return _hand_built_robot(name.split("+"), 21) if "+" in name else _robot(name)


@pytest.mark.parametrize("name,frame", FD_CASES)
@pytest.mark.parametrize("body", [False, True], ids=["point", "frame"])
def test_every_order_and_input_against_finite_differences(name, frame, body, kernel):
    r = _fd_robot(name)
    rng = np.random.default_rng(13)
    X = _pinref.random_state(r.model, rng)
    offset = np.zeros(3) if body else rng.normal(scale=0.2, size=3)
    sens = r.motion_derivatives(*X)
    S = sens.frame(frame) if body else sens.point(frame, offset)
    fd = _fd_partials(r, X, frame, offset, body)
    scale = max(np.abs(fd).max(), 1.0)
    for m, wrt in enumerate(WRT):
        for k in range(5):
            got = S.partial(k, wrt)
            err = np.abs(got - fd[m, k]).max()
            assert err <= FD_RTOL * scale, f"d x^({k}) / d {wrt}: {err:.3e}"


@pytest.mark.parametrize("name,frame", [("solo12", "FL_FOOT"),
                                        ("spherical+planar+free_mid", "tip"),
                                        ("composite+universal+spherical_zyx+translation", "tip")])
def test_jacobian_derivatives_are_time_derivatives_along_a_path(name, frame, kernel):
    """J_dot, J_ddot, J_dddot against central differences in time of the level below along
    the manifold path q(t) = q (+) w(t) of v(t) = v + a t + j t^2/2 + s t^3/6."""
    r = _fd_robot(name)
    rng = np.random.default_rng(14)
    q, v, a, j, s = _pinref.random_state(r.model, rng)
    h = 1e-3

    def jd(t, n):
        X = (q, v, a, j, s) if t == 0.0 else _pinref.path(r.model, q, v, a, j, s, t)  # (q, v, a, jerk)
        sens = r.motion_derivatives(*X[:n + 1])
        return sens.frame(frame).jacobian_derivatives, sens.point(frame, [0.1, 0, 0]).jacobian_derivatives

    base = jd(0.0, 4)
    f = {t: jd(t, 3) for t in (-2 * h, -h, h, 2 * h)}
    for which in range(2):
        d1 = (f[h][which] - f[-h][which]) / (2 * h)
        d2 = (f[2 * h][which] - f[-2 * h][which]) / (4 * h)
        fd = (4 * d1 - d2) / 3  # d/dt [J, J', J'']
        for lvl in range(1, 4):
            _close(base[which][lvl], fd[lvl - 1], 1e-8, f"J^({lvl}) ({'frame' if which == 0 else 'point'})")


# --- structure --------------------------------------------------------------------------------

def test_structure_jacobian_zeros_and_shapes(kernel):
    assert (_sens.kernel() is None) == (kernel == "numpy")  # the fixture selects the twin
    r = robot("panda")
    rng = np.random.default_rng(15)
    X = _pinref.random_state(r.model, rng, (4,))
    for n in range(5):
        sens = r.motion_derivatives(*X[:n + 1]) if n else r.motion_derivatives(X[0], None)
        assert sens.order == n
        ps, bs = sens.point("panda_hand", [0, 0, 0.1]), sens.body("panda_joint5")
        assert ps.jacobian_derivatives.shape == (4, n, 3, r.nv)
        assert bs.jacobian_derivatives.shape == (4, n, 6, r.nv)
        for S, rows in ((ps, 3), (bs, 6)):
            J = S.partial(0, "q")
            assert J.shape == (4, rows, r.nv)
            np.testing.assert_array_equal(S.jacobian, J)
            for k in range(1, n + 1):
                np.testing.assert_array_equal(S.partial(k, WRT[k]), J)
                for m in range(k + 1, 5):
                    z = S.partial(k, WRT[m])
                    assert z.shape == J.shape and not z.any()
            if n:
                np.testing.assert_array_equal(S.jacobian_derivatives[:, 0], J)
    # joints below panda_joint5 do not move it: their columns are zero at every order
    sens = r.motion_derivatives(*X)
    bs = sens.body("panda_joint5")
    for k in range(5):
        for wrt in WRT:
            assert not bs.partial(k, wrt)[..., 5:].any()


@pytest.mark.parametrize("batch", [(), (5,), (2, 3)])
def test_batch_equals_single_calls(batch, kernel):
    r = robot("solo12")
    rng = np.random.default_rng(16)
    X = _pinref.random_state(r.model, rng, batch)
    off = np.array([0.01, 0.02, 0.03])
    sens = r.motion_derivatives(*X)
    assert sens.batch_shape == batch and sens.motion.batch_shape == batch
    ps, bs = sens.point("FL_FOOT", off), sens.body("FR_KFE")
    flat = [x.reshape((-1, x.shape[-1])) for x in X]
    for i, idx in enumerate(np.ndindex(*batch)):
        one = r.motion_derivatives(*(x[i] for x in flat))
        p1, b1 = one.point("FL_FOOT", off), one.body("FR_KFE")
        for k in range(5):
            for wrt in WRT:
                np.testing.assert_allclose(ps.partial(k, wrt)[idx], p1.partial(k, wrt),
                                           rtol=0, atol=1e-13)
                np.testing.assert_allclose(bs.partial(k, wrt)[idx], b1.partial(k, wrt),
                                           rtol=0, atol=1e-13)
        np.testing.assert_allclose(ps.jacobian_derivatives[idx], p1.jacobian_derivatives,
                                   rtol=0, atol=1e-13)
        assert p1.partial(3, "q").shape == (3, r.nv)
    # a batch of offsets broadcasts against the motion's batch
    if batch:
        offs = rng.normal(size=batch + (3,))
        pb = sens.point("FL_FOOT", offs)
        first = sens.point("FL_FOOT", offs[(0,) * len(batch)])
        np.testing.assert_allclose(pb.partial(4, "q")[(0,) * len(batch)],
                                   first.partial(4, "q")[(0,) * len(batch)], rtol=0, atol=1e-13)


def test_bad_inputs_name_the_argument():
    r = robot("panda")
    X = _pinref.random_state(r.model, np.random.default_rng(17), (2,))
    sens = r.motion_derivatives(*X[:3])
    with pytest.raises(mbkin.MbkinError, match="frame"):
        sens.point("no_such_frame", [0, 0, 0])
    with pytest.raises(mbkin.MbkinError, match="name_or_joint_id"):
        sens.body("no_such_body")
    with pytest.raises(mbkin.MbkinError, match="name_or_joint_id"):
        sens.body(99)
    with pytest.raises(mbkin.MbkinError, match="offset"):
        sens.point("panda_hand", [0, 0])
    with pytest.raises(mbkin.MbkinError, match="offset"):
        sens.point("panda_hand", np.zeros((3, 3)))
    ps = sens.point("panda_hand")
    with pytest.raises(mbkin.MbkinError, match="k: expected an integer order in 0..2"):
        ps.partial(3, "q")
    with pytest.raises(mbkin.MbkinError, match="k"):
        ps.partial(-1, "q")
    with pytest.raises(mbkin.MbkinError, match="wrt"):
        ps.partial(1, "x")
    with pytest.raises(mbkin.MbkinError, match="q"):
        r.motion_derivatives(X[0][:, :3], X[1])
    with pytest.raises(mbkin.MbkinError, match="v"):
        r.motion_derivatives(X[0], X[1][:, :3])
    with pytest.raises(mbkin.MbkinError, match="sequence"):
        r.motion_derivatives(X[0], X[1], None, X[3])
    with pytest.raises(ValueError):  # InputError is a ValueError
        ps.partial(1, "qq")


# --- the compiled twin against the numpy reference ------------------------------------------

KERNEL_CASES = ["panda", "solo12", "xml", "urdf", "spherical+planar+free_mid",
                "composite+universal+spherical_zyx+translation"]


@pytest.mark.parametrize("name", KERNEL_CASES)
def test_compiled_twin_equals_numpy_reference(name):
    from mbkin._kernels import sensitivity as ks

    r = _fd_robot(name)
    rng = np.random.default_rng(18)
    X = _pinref.random_state(r.model, rng, (9,))
    frames = [f.name for f in r.model.frames][1:]
    for n in range(5):
        sens = r.motion_derivatives(*X[:n + 1]) if n else r.motion_derivatives(X[0], None)
        cols = _sens._columns(r)
        for fname in (frames[-1], frames[len(frames) // 2]):
            j, p, R = sens.motion._frame_parts(fname)
            s_body = np.ascontiguousarray(np.broadcast_to(p + R @ [0.1, -0.2, 0.05], (9, 3)))
            for rows in (3, 6):
                ref = _sens.partials(cols, sens._fwd, sens._V, j, s_body, n, rows)
                got = _sens.partials_compiled(ks, cols, sens._fwd, sens._V, j, s_body, n, rows)
                for x, y in zip(ref, got):
                    assert x.shape == y.shape
                    _close(y, x, 1e-13, f"{name} {fname} order {n} rows {rows}")


# --- the example ------------------------------------------------------------------------------

def _example():
    import importlib.util

    path = os.path.join(os.path.dirname(__file__), "..", "examples", "minimum_jerk_panda.py")
    spec = importlib.util.spec_from_file_location("minimum_jerk_panda", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_example_gradient_matches_finite_differences_of_its_cost():
    ex = _example()
    problem = ex.Problem(robot("panda"), duration=1.5, samples=10, basis=2)
    c = np.random.default_rng(19).normal(scale=0.05, size=int(np.prod(problem.shape)))
    f, g = problem.cost_and_gradient(c)
    assert f == pytest.approx(problem.cost(c), rel=1e-13)
    h = 1e-5
    fd = np.array([(problem.cost(c + h * e) - problem.cost(c - h * e)) / (2 * h)
                   for e in np.eye(c.size)])
    np.testing.assert_allclose(g, fd, rtol=0, atol=1e-7 * np.abs(fd).max())


def test_example_runs_on_a_short_horizon(tmp_path, monkeypatch, capsys):
    ex = _example()
    plot = tmp_path / "jerk.png"
    problem, results = ex.main(["--samples", "8", "--basis", "1", "--plot", str(plot)])
    out = capsys.readouterr().out
    assert "exact gradient" in out and "finite differences" in out and str(plot) in out
    assert plot.stat().st_size > 1000 and os.listdir(tmp_path) == ["jerk.png"]
    c0 = np.zeros(int(np.prod(problem.shape)))
    for _, res in results:
        assert res.fun < problem.cost(c0)  # both optimisations lower the cost
    assert results[0][1].fun == pytest.approx(results[1][1].fun, rel=1e-4)
    # without --plot the figure goes to a new temporary folder, not the working directory
    import tempfile

    work, tmp = tmp_path / "cwd", tmp_path / "tmp"
    work.mkdir()
    tmp.mkdir()
    monkeypatch.chdir(work)
    monkeypatch.setattr(tempfile, "tempdir", str(tmp))
    ex.main(["--samples", "6", "--basis", "1"])
    assert os.listdir(work) == []
    (made,) = os.listdir(tmp)
    assert os.listdir(tmp / made) == ["minimum_jerk_panda.png"]


# --- mbkin verify's sensitivity rows ----------------------------------------------------------

SENS_ROWS = ["sens J", "sens vel", "sens acc", "sens J_dot", "sens jerk fd", "sens snap fd"]


def test_verify_prints_the_sensitivity_rows(capsys, monkeypatch):
    from mbkin.cli import main

    assert main(["verify", "double_pendulum", "--samples", "2", "--seed", "3"]) == 0
    lines = capsys.readouterr().out.splitlines()
    rows = {" ".join(ln.split()[:-4]): ln.split()[-4:] for ln in lines if ln.startswith("sens ")}
    assert list(rows) == SENS_ROWS
    for label, (_, rel, tol, result) in rows.items():
        assert float(rel) <= float(tol) and result == "pass"
        assert float(tol) == (_pinref.SENS_TOLERANCE_FD if label.endswith("fd")
                              else _pinref.SENS_TOLERANCE)
    monkeypatch.setattr(_pinref, "SENS_TOLERANCE_FD", 1e-30)
    assert main(["verify", "double_pendulum", "--samples", "2"]) == 1
    out = capsys.readouterr().out
    assert "sens jerk fd" in out and "FAIL" in out and "FAILED" in out


@pytest.mark.parametrize("name", ["composite+universal+spherical_zyx+translation",
                                  "spherical+planar+free_mid"])
def test_verify_sensitivity_rows_on_every_joint_type(name, kernel):
    r = _fd_robot(name)
    tip = r.model.frames[r.model.getFrameId("tip")]
    rows = _pinref.compare_sensitivities(r, samples=2, seed=5,
                                         point=(tip.parentJoint, [0.1, 0.2, -0.1]))
    fd = "composite" in name  # Pinocchio's kinematic derivatives skip these joints: differences
    assert [row[0] for row in rows] == [lbl + (" fd" if fd and lbl in ("sens vel", "sens acc", "sens J_dot")
                                               else "") for lbl in SENS_ROWS]
    for label, _, rel, tol, ok in rows:
        assert rel <= tol and ok, f"{label}: {rel:.3e} > {tol:g}"


def test_world_frame_has_zero_partials_and_results_are_read_only(kernel):
    r = robot("panda")
    X = _pinref.random_state(r.model, np.random.default_rng(20), (3,))
    sens = r.motion_derivatives(*X)
    world = sens.frame("universe")
    for k in range(5):
        for wrt in WRT:
            g = world.partial(k, wrt)
            assert g.shape == (3, 6, r.nv) and not g.any()
    ps = sens.point("panda_hand")
    with pytest.raises(ValueError, match="read-only"):
        ps.partial(2, "q")[...] = 0.0
    J = ps.partial(0, "q").copy()
    np.testing.assert_array_equal(ps.partial(4, "snap"), J)


def test_sensitivity_bench_reports_both_timings():
    out = _sens.sensitivity_bench(robot("double_pendulum"), samples=50, repeat=1)
    assert out["body"] == robot("double_pendulum").bodies[-1] and out["nv"] == 2
    for key in ("forward", "derivatives", "point", "frame", "all_partials"):
        assert np.isfinite(out[key]) and out[key] > 0.0
    assert out["ratio"] == pytest.approx(out["all_partials"] / out["forward"])


def test_one_dof_robot(kernel):
    m = pin.Model()
    j = m.addJoint(0, pin.JointModelRY(), _rand_se3(np.random.default_rng(22)), "only")
    m.addFrame(pin.Frame("tip", j, pin.SE3(np.eye(3), np.array([0.3, 0.1, -0.2])),
                         pin.FrameType.OP_FRAME))
    r = Robot.from_model(m, name="one")
    X = _pinref.random_state(m, np.random.default_rng(23))
    S = r.motion_derivatives(*X).point("tip")
    fd = _fd_partials(r, X, "tip", np.zeros(3), False)
    for mi, wrt in enumerate(WRT):
        for k in range(5):
            if mi <= k:
                _close(S.partial(k, wrt), fd[mi, k], FD_RTOL, f"d x^({k}) / d {wrt}")
            else:  # the level does not depend on the input: exact zeros on both sides
                assert not S.partial(k, wrt).any() and not fd[mi, k].any()
    rows = _pinref.compare_sensitivities(r, samples=2, seed=1)
    assert all(row[4] for row in rows), rows


def test_bench_prints_the_sensitivity_section():
    import io

    from mbkin import bench

    buf = io.StringIO()
    res = bench.run(robots=["double_pendulum"], quick=True, sections=("sensitivity",), out=buf)
    assert res["failed"] == [] and len(res["sensitivity"]) == 1
    text = buf.getvalue()
    sec = text[text.index("== 5. sensitivities"):]
    (row,) = [ln.split() for ln in sec.splitlines() if ln.startswith("double_pendulum")]
    assert row[1:4] == ["2", "50", "joint2"]
    assert float(row[-1]) == pytest.approx(float(row[-2]) / float(row[4]), rel=1e-2)
