"""Robots through Pinocchio: every body, frame and point to snap against Pinocchio and finite differences."""

import os

import numpy as np
import pinocchio as pin
import pytest
from _robots import DATA, HAND_BUILT, ROBOTS, _chain_with, _rand_se3, robot

import mbkin
from mbkin.robot import Robot
from mbkin.robot import reference as _pinref


def _frames_and_points(model, rng, nframes=4):
    """Joint frames of all bodies, plus a few Pinocchio frames with random offsets."""
    pts = [(j, pin.SE3.Identity()) for j in range(1, model.njoints)]
    fids = rng.choice(np.arange(1, model.nframes), size=min(nframes, model.nframes - 1),
                      replace=False)
    for f in fids:
        fr = model.frames[int(f)]
        off = pin.SE3(np.eye(3), rng.normal(scale=0.2, size=3))
        pts.append((fr.parentJoint, fr.placement * off))
    return pts


NUMPY_ROBOTS = ("panda", "anymal")  # the numpy runs (3x slower) on a subset of the robots


def _assert_rows(rows):
    for lvl, _, rel, tol, ok in rows:
        assert rel <= tol, f"{lvl}: worst relative error {rel:.3e} > {tol:g}"
        assert ok


@pytest.mark.parametrize("name,kernel", [(n, "compiled") for n in ROBOTS]
                         + [(n, "numpy") for n in NUMPY_ROBOTS], indirect=["kernel"])
def test_example_robots_against_pinocchio(name, kernel):
    rng = np.random.default_rng(1)
    r = robot(name)
    rows = _pinref.compare(r, samples=3, seed=7, points=_frames_and_points(r.model, rng))
    assert [row[0] for row in rows] == list(_pinref.LEVELS)
    _assert_rows(rows)


@pytest.mark.parametrize("path", ["robot_joints.xml", "robot_joints.urdf"])
def test_small_files_every_parsed_joint_type(path, kernel):
    rng = np.random.default_rng(2)
    r = mbkin.load_robot(os.path.join(DATA, path))
    types = {r.model.joints[i].shortname() for i in range(1, r.model.njoints)}
    assert "JointModelFreeFlyer" in types  # in the middle of the tree
    assert r.model.parents[r.model.getJointId("free_mid" if path.endswith("xml") else "float_mid")] > 0
    rows = _pinref.compare(r, samples=4, seed=3, points=_frames_and_points(r.model, rng, 6))
    _assert_rows(rows)


@pytest.mark.parametrize("kind", sorted(HAND_BUILT))
def test_hand_built_joint_types(kind, kernel):
    rng = np.random.default_rng(4)
    model = _chain_with(HAND_BUILT[kind](rng), rng)
    r = Robot.from_model(model)
    pts = [(j, pin.SE3.Identity()) for j in range(1, model.njoints)] + [(3, _rand_se3(rng))]
    rows = _pinref.compare(r, samples=3, seed=5, points=pts)
    _assert_rows(rows)
    if kind in ("universal", "spherical_zyx", "composite"):
        assert _pinref.needs_fd_jerk(model) == ["b"]


def _fd_levels(r, q, v, a, j, s, frame, offset, h=1e-3):
    """Our own point acceleration and jerk differentiated along the manifold path (central, Richardson)."""
    def at(t):
        qt, vt, at_, jt = _pinref._path(r.model, q, v, a, j, s, t)
        return r.motion(qt, vt, at_, jt).point(frame, offset).derivatives

    f = {t: at(t) for t in (-2 * h, -h, h, 2 * h)}
    d1 = (f[h] - f[-h]) / (2 * h)
    d2 = (f[2 * h] - f[-2 * h]) / (4 * h)
    return (4 * d1 - d2) / 3  # d/dt of [v, a, jerk]


@pytest.mark.parametrize("name,frame", [("anymal", "LF_FOOT"), ("panda", "panda_hand"),
                                        ("urdf", "tool")])
def test_each_order_is_the_time_derivative_of_the_one_below(name, frame, kernel):
    rng = np.random.default_rng(6)
    r = mbkin.load_robot(os.path.join(DATA, "robot_joints.urdf")) if name == "urdf" else robot(name)
    q, v, a, j, s = _pinref.random_state(r.model, rng)
    off = rng.normal(scale=0.1, size=3)
    mine = r.motion(q, v, a, j, s).point(frame, off).derivatives  # (4, 3)
    fd = _fd_levels(r, q, v, a, j, s, frame, off)
    scale = np.abs(mine).max()
    np.testing.assert_allclose(fd[1:], mine[2:], atol=1e-7 * scale, rtol=0)  # jerk, snap
    np.testing.assert_allclose(fd[0], mine[1], atol=1e-8 * scale, rtol=0)  # acceleration


@pytest.mark.parametrize("batch", [(), (1,), (2, 3, 2)])
def test_batch_equals_loop_of_single_calls(batch):
    rng = np.random.default_rng(8)
    r = robot("anymal")
    q, v, a, j, s = _pinref.random_state(r.model, rng, batch)
    mo = r.motion(q, v, a, j, s)
    assert mo.batch_shape == batch
    bm = mo.bodies
    nb = len(r.bodies)
    assert bm.position.shape == batch + (nb, 3) and bm.linear.shape == batch + (nb, 4, 3)
    pm = mo.point("RF_FOOT", [0.01, 0.02, 0.03])
    for idx in np.ndindex(*batch):
        one = r.motion(q[idx], v[idx], a[idx], j[idx], s[idx])
        b1 = one.bodies
        np.testing.assert_allclose(bm.position[idx], b1.position, rtol=0, atol=1e-14)
        np.testing.assert_allclose(bm.rotation[idx], b1.rotation, rtol=0, atol=1e-14)
        np.testing.assert_allclose(bm.linear[idx], b1.linear, rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(bm.angular[idx], b1.angular, rtol=1e-13, atol=1e-13)
        p1 = one.point("RF_FOOT", [0.01, 0.02, 0.03])
        np.testing.assert_allclose(pm.derivatives[idx], p1.derivatives, rtol=1e-13, atol=1e-13)


def test_orders_and_broadcasting():
    rng = np.random.default_rng(9)
    r = robot("ur5")
    q, v, a, j, s = _pinref.random_state(r.model, rng, (5,))
    full = r.motion(q, v, a, j, s)
    for n in range(0, 4):
        mo = r.motion(q, *[v, a, j, s][:n])
        assert mo.order == n
        b, bf = mo.body("wrist_3_joint"), full.body("wrist_3_joint")
        np.testing.assert_allclose(b.linear, bf.linear[..., :n, :], rtol=0, atol=1e-14)
        np.testing.assert_allclose(b.position, bf.position, rtol=0, atol=1e-15)
    # one configuration, many velocities: q broadcasts against v
    mo = r.motion(q[0], v)
    assert mo.batch_shape == (5,)
    np.testing.assert_allclose(mo.body(6).angular[2], r.motion(q[0], v[2]).body(6).angular,
                               rtol=0, atol=1e-15)


def test_body_frame_and_names():
    rng = np.random.default_rng(10)
    r = robot("panda")
    q, v, a = _pinref.random_state(r.model, rng, (3,))[:3]
    mo = r.motion(q, v, a)
    jid = r.model.getJointId("panda_joint4")
    by_id, by_name = mo.body(jid), mo.body("panda_joint4")
    np.testing.assert_array_equal(by_id.position, by_name.position)
    # the child link of the joint is its BODY frame: same motion as the joint frame here
    link = mo.body("panda_link4")
    np.testing.assert_allclose(link.position, by_id.position, rtol=0, atol=1e-15)
    np.testing.assert_allclose(link.linear, by_id.linear, rtol=0, atol=1e-15)
    # frame() against data.oMf
    d = r.model.createData()
    fid = r.model.getFrameId("panda_hand_tcp")
    fm = mo.frame("panda_hand_tcp")
    for i in range(3):
        pin.framesForwardKinematics(r.model, d, q[i])
        np.testing.assert_allclose(fm.position[i], d.oMf[fid].translation, rtol=0, atol=1e-14)
        np.testing.assert_allclose(fm.rotation[i], d.oMf[fid].rotation, rtol=0, atol=1e-14)
    assert r.bodies == list(r.model.names)[1:]
    with pytest.raises(mbkin.MbkinError, match="panda_hand"):
        mo.frame("panda_hnd")
    with pytest.raises(mbkin.MbkinError, match="panda_joint4"):
        mo.body("panda_jiont4")
    with pytest.raises(mbkin.InputError, match="joint id"):
        mo.body(99)


def test_cartesian_coordinates():
    rng = np.random.default_rng(12)
    r = robot("a1")
    q, v, a, j = _pinref.random_state(r.model, rng, (2,))[:4]
    mo = r.motion(q, v, a, j)
    q_abs, x = mo.cartesian()
    nb = len(r.bodies)
    assert q_abs.shape == (2, 7 * nb) and x.shape == (2, nb, 3, 6)
    qb = q_abs.reshape(2, nb, 7)
    bm = mo.bodies
    np.testing.assert_allclose(qb[..., :3], bm.position, rtol=0, atol=1e-15)
    np.testing.assert_allclose(mbkin.ep_to_rotation(qb[..., 3:]), bm.rotation, rtol=0, atol=1e-13)
    assert np.all(qb[..., 3] >= 0)
    np.testing.assert_allclose(x[..., :3], bm.linear, rtol=0, atol=1e-15)
    # omega_local = A^T omega, and its derivative against a finite difference along the path
    wl = np.einsum("...ji,...j->...i", bm.rotation, bm.angular[..., 0, :])
    np.testing.assert_allclose(x[..., 0, 3:], wl, rtol=0, atol=1e-13)
    h = 1e-4
    f = {}
    for t in (-h, h):
        st = _pinref._path(r.model, q[0], v[0], a[0], j[0], np.zeros(r.nv), t)
        f[t] = r.motion(*st[:2]).cartesian()[1][:, 0, 3:]
    np.testing.assert_allclose((f[h] - f[-h]) / (2 * h), x[0, :, 1, 3:], rtol=0, atol=1e-7)


def test_mjcf_equalities_kept():
    r = mbkin.load_robot(os.path.join(DATA, "robot_joints.xml"))
    assert len(r.constraint_models) == 1
    assert r.equalities == [{"name": "tie", "kind": "connect", "body1": "tip", "body2": "arm2",
                             "anchor": [0.0, 0.1, 0.0], "relpose": None,
                             "attrib": {"name": "tie", "body1": "tip", "body2": "arm2",
                                        "anchor": "0 0.1 0"}}]
    u = mbkin.load_robot(os.path.join(DATA, "robot_joints.urdf"))
    assert u.constraint_models == [] and u.equalities == []


def test_load_errors(tmp_path):
    with pytest.raises(mbkin.MbkinError, match="panda") as exc:
        mbkin.load_robot("pandaa")
    assert "unknown robot" in str(exc.value)
    bad = tmp_path / "broken.urdf"
    bad.write_text("<robot name='x'><link name='a'/><joint name='j' type='revolute'>")
    with pytest.raises(mbkin.MbkinError, match="broken.urdf"):
        mbkin.load_robot(str(bad))
    badx = tmp_path / "broken.xml"
    badx.write_text("<mujoco><worldbody><body name='b'><joint type='hinge'/>")
    with pytest.raises(mbkin.MbkinError, match="broken.xml"):
        mbkin.load_robot(str(badx))
    with pytest.raises(mbkin.MbkinError, match="does not exist"):
        mbkin.load_robot(str(tmp_path / "missing.urdf"))
    with pytest.raises(mbkin.MbkinError, match="cassie"):
        mbkin.load_robot("cassie")  # its loader needs SDF support


def test_unsupported_joint_is_named():
    m = pin.Model()
    m.addJoint(0, pin.JointModelRX(), pin.SE3.Identity(), "fine")
    m.addJoint(1, pin.JointModelEllipsoid(0.1, 0.2, 0.3), pin.SE3.Identity(), "odd")
    with pytest.raises(mbkin.UnsupportedJointError, match="odd.*Ellipsoid") as exc:
        Robot.from_model(m)
    assert exc.value.joint == "odd" and exc.value.joint_type == "JointModelEllipsoid"


def test_bad_inputs():
    r = robot("anymal")
    q, v = _pinref.random_state(r.model, np.random.default_rng(13), (2,))[:2]
    with pytest.raises(mbkin.InputError, match="nq=19"):
        r.motion(q[:, :-1], v)
    with pytest.raises(mbkin.InputError, match="nv=18"):
        r.motion(q, v[:, :-1])
    qq = q.copy()
    qq[1, 3:7] *= 1.01
    with pytest.raises(mbkin.InputError, match="normalise"):
        r.motion(qq, v)
    vn = v.copy()
    vn[0, 2] = np.nan
    with pytest.raises(mbkin.InputError, match="finite"):
        r.motion(q, vn)
    with pytest.raises(mbkin.InputError, match="sequence"):
        r.motion(q, v, jerk=v)
    with pytest.raises(mbkin.InputError, match="broadcast"):
        r.motion(q, np.zeros((3, r.nv)))
    d = robot("double_pendulum")
    with pytest.raises(mbkin.InputError, match="nq=2"):
        d.motion(np.zeros(3), np.zeros(2))
    c = mbkin.load_robot("double_pendulum_continuous")  # RUBX: q holds (cos, sin) pairs
    with pytest.raises(mbkin.InputError, match=r"\(cos, sin\) pair of joint 'joint1'"):
        c.motion([1.0, 0.1, 1.0, 0.0], [0.0, 0.0])


def test_example_script_runs(capsys):
    import runpy

    path = os.path.join(os.path.dirname(__file__), "..", "examples", "robot_point_snap.py")
    runpy.run_path(path, run_name="__main__")
    out = capsys.readouterr().out
    err = float(out.split("|velocity - Pinocchio| = ")[1].split()[0])
    assert err < 1e-12 and "snap" in out


def test_motion_chunks_equal_one_call():
    rng = np.random.default_rng(14)
    r = robot("anymal")
    T = 23
    q, v, a, j, s = _pinref.random_state(r.model, rng, (T,))
    full = r.motion(q, v, a, j, s).bodies
    starts = []
    for sl, mo in r.motion_chunks(q, v, a, j, s, chunk=5):
        starts.append((sl.start, sl.stop))
        assert mo.batch_shape == (sl.stop - sl.start,) and mo.order == 4
        b = mo.bodies
        for x, y in ((b.position, full.position), (b.rotation, full.rotation),
                     (b.linear, full.linear), (b.angular, full.angular)):
            assert np.abs(x - y[sl]).max() == 0.0
    assert starts == [(0, 5), (5, 10), (10, 15), (15, 20), (20, 23)]
    # one configuration broadcast against T velocities; a chunk larger than T
    [(sl, mo)] = list(r.motion_chunks(q[3], v, chunk=100))
    assert sl == slice(0, T)
    np.testing.assert_array_equal(mo.bodies.angular, r.motion(q[3], v).bodies.angular)
    assert list(r.motion_chunks(np.zeros((0, r.nq)), np.zeros((0, r.nv)))) == []


def test_motion_chunks_reuse_one_set_of_arrays(kernel):
    rng = np.random.default_rng(16)
    r = robot("a1")
    q, v, a = _pinref.random_state(r.model, rng, (11,))[:3]
    full = r.motion(q, v, a).bodies
    first = None
    for sl, mo in r.motion_chunks(q, v, a, chunk=4, reuse=True):
        b = mo.bodies
        first = b.linear if first is None else first
        assert np.shares_memory(first, b.linear)  # written into the same arrays
        assert np.abs(b.linear - full.linear[sl]).max() == 0.0
        assert np.abs(b.rotation - full.rotation[sl]).max() == 0.0


def test_motion_chunks_errors_at_the_call():
    r = robot("anymal")
    q, v = _pinref.random_state(r.model, np.random.default_rng(15), (2, 3))[:2]
    with pytest.raises(mbkin.InputError, match="one sample axis"):
        r.motion_chunks(q, v)  # (2, 3) batch: refused before iterating
    with pytest.raises(mbkin.InputError, match="one sample axis"):
        r.motion_chunks(q[0, 0], v[0, 0])
    for bad in (0, -3, 2.5, True):
        with pytest.raises(mbkin.InputError, match="chunk"):
            r.motion_chunks(q[0], v[0], chunk=bad)
    qq = q[0].copy()
    qq[1, 3:7] *= 1.01
    with pytest.raises(mbkin.InputError, match="normalise"):
        r.motion_chunks(qq, v[0])


def test_load_robot_bad_names_are_value_errors():
    with pytest.raises(mbkin.MbkinError, match="name_or_path") as info:
        mbkin.load_robot(3)
    assert isinstance(info.value, ValueError)
    with pytest.raises(mbkin.MbkinError, match="closest names") as info:
        mbkin.load_robot("pandda")
    assert isinstance(info.value, ValueError)
    with pytest.raises(mbkin.MbkinError, match="does not exist") as info:
        mbkin.load_robot("/no/such/robot.urdf")
    assert isinstance(info.value, ValueError)


def test_body_refuses_a_boolean_id():
    robot = mbkin.load_robot("double_pendulum")
    mo = robot.motion(np.zeros(robot.nq), np.zeros(robot.nv))
    with pytest.raises(mbkin.MbkinError, match="name_or_joint_id"):
        mo.body(True)
    assert np.abs(mo.body(1).position - mo.body(robot.bodies[0]).position).max() == 0.0


def test_verify_notes_the_loop_closures_it_does_not_check(capsys):
    from mbkin.cli import main

    fourbar = os.path.join(os.path.dirname(__file__), "..", "models", "fourbar.xml")
    assert mbkin.load_robot(fourbar).equalities[0]["name"] == "C"
    assert main(["verify", fourbar, "--samples", "2"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[1] == ("# note: only the open kinematic tree is checked: the random states do not "
                        "satisfy the file's loop closures (1: C)")
    assert main(["verify", "double_pendulum", "--samples", "2"]) == 0
    assert "note" not in capsys.readouterr().out


def test_verify_help_states_the_exit_codes(capsys):
    from mbkin.cli import main

    assert main(["verify", "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    assert ("exit status: 0 when every order is within its tolerance, 1 when some order exceeds "
            "it, 2 for a usage error") in text
