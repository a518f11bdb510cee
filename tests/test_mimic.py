"""load_robot(..., mimic=True): URDF mimic joints imposed as Pinocchio's JointModelMimic.

References: Pinocchio's own mimic model (frame placements, velocities, classical
accelerations, Jacobians), the non-mimic robot of the same file fed with coordinates
expanded here from the file's numbers (jerk, snap, every partial), and finite
differences of Pinocchio's mimic accelerations along a path (``reference.compare``).
``tests/data/robot_mimic.urdf`` has a revolute mimicking a revolute (multiplier -1.5,
offset 0.3), a prismatic mimicking a revolute, a prismatic mimicking a prismatic and a
continuous joint mimicking a continuous one (multiplier 0.5).
"""

import os
import pickle

import numpy as np
import pinocchio as pin
import pytest

import mbkin
from mbkin import InputError, UnsupportedJointError
from mbkin.cli import main
from mbkin.robot import reference

DATA = os.path.join(os.path.dirname(__file__), "data")
URDF = os.path.join(DATA, "robot_mimic.urdf")
# the file's <mimic> tags: joint -> (mimicked, multiplier, offset), typed in from the file
TAGS = {"j2": ("j1", -1.5, 0.3), "j3": ("j1", 0.5, -0.05), "j5": ("j4", 2.0, 0.02),
        "j7": ("j6", 0.5, 0.4)}
LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_CACHE = {}


def robots():
    if not _CACHE:
        _CACHE["mimic"] = mbkin.load_robot(URDF, mimic=True)
        _CACHE["plain"] = mbkin.load_robot(URDF)
    return _CACHE["mimic"], _CACHE["plain"]


def file_state(mimic_model, file_model, q, derivs, tags=TAGS):
    """The file model's (q, [v, a, ..]) for the mimic model's, from the tags alone."""
    qf, Vf = pin.neutral(file_model), [np.zeros(file_model.nv) for _ in derivs]
    for j in range(1, file_model.njoints):
        fj, name = file_model.joints[j], file_model.names[j]
        src, s, o = tags.get(name, (name, 1.0, 0.0))
        mj = mimic_model.joints[mimic_model.getJointId(src)]
        if name in tags and fj.nq == 2:     # continuous: the angle is mimicked
            th = s * np.arctan2(q[mj.idx_q + 1], q[mj.idx_q]) + o
            qf[fj.idx_q:fj.idx_q + 2] = np.cos(th), np.sin(th)
        elif name in tags:
            qf[fj.idx_q] = s * q[mj.idx_q] + o
        else:
            qf[fj.idx_q:fj.idx_q + fj.nq] = q[mj.idx_q:mj.idx_q + fj.nq]
        for Vk, x in zip(Vf, derivs):
            Vk[fj.idx_v:fj.idx_v + fj.nv] = s * x[mj.idx_v:mj.idx_v + fj.nv]
    return qf, Vf


def tag_E(mimic_model, file_model, tags=TAGS):
    """(file nv, nv): the file's v of the mimic model's v, from the tags alone."""
    return np.stack([file_state(mimic_model, file_model, pin.neutral(mimic_model), [e])[1][0]
                     for e in np.eye(mimic_model.nv)], axis=1)


def random_states(model, rng, T, angles=()):
    q = np.stack([pin.integrate(model, pin.neutral(model), rng.uniform(-3, 3, model.nv))
                  for _ in range(T)])
    for t, th in enumerate(angles):   # the continuous master near its branch cut (+-pi)
        jm = model.joints[model.getJointId("j6")]
        q[t, jm.idx_q:jm.idx_q + 2] = np.cos(th), np.sin(th)
    return q, list(rng.normal(size=(4, T, model.nv)))


# --- the model ------------------------------------------------------------------------------

def test_sizes_listing_and_pinocchios_mimic_model():
    r, plain = robots()
    assert (r.nq, r.nv, plain.nq, plain.nv) == (4, 3, 9, 7)
    assert r.bodies == plain.bodies
    assert {m["joint"]: (m["mimicked"], m["multiplier"], m["offset"]) for m in r.mimic} == TAGS
    assert r.model == pin.buildModelFromUrdf(URDF, mimic=True)
    full = r.mimic_map.full_model
    assert (full.nq, full.nv) == (plain.nq - 1, plain.nv)   # j7 is revolute there (angle)
    assert r.mimic_map.E.shape == (7, 3)
    np.testing.assert_array_equal(r.mimic_map.E, tag_E(r.model, plain.model))


def test_plain_model_is_the_files(kernel):
    r, plain = robots()
    p = r.mimic_map.plain_model()
    assert (p.nq, p.nv) == (plain.nq, plain.nv)
    rng = np.random.default_rng(1)
    q, _ = random_states(r.model, rng, 3)
    for qi in q:
        qf, _ = file_state(r.model, plain.model, qi, [])
        d1, d2 = p.createData(), plain.model.createData()
        pin.forwardKinematics(p, d1, qf)
        pin.forwardKinematics(plain.model, d2, qf)
        for i in range(1, p.njoints):
            np.testing.assert_allclose(d1.oMi[i].homogeneous, d2.oMi[i].homogeneous, atol=1e-14)


# --- motion against Pinocchio's mimic model and the file robot --------------------------------

def test_levels_against_pinocchio_mimic_model(kernel):
    r, _ = robots()
    model, data = r.model, r.model.createData()
    rng = np.random.default_rng(2)
    T = 6
    q, (v, a, _, _) = random_states(model, rng, T, angles=(3.1, -3.1, np.pi))
    mo = r.motion(q, v, a)
    names = [f.name for f in model.frames][1:]
    for t in range(T):
        pin.forwardKinematics(model, data, q[t], v[t], a[t])
        pin.updateFramePlacements(model, data)
        for name in names:
            fid = model.getFrameId(name)
            fm = mo.frame(name)
            np.testing.assert_allclose(fm.position[t], data.oMf[fid].translation, atol=1e-14)
            np.testing.assert_allclose(fm.rotation[t], data.oMf[fid].rotation, atol=1e-14)
            vel = pin.getFrameVelocity(model, data, fid, LWA)
            acc = pin.getFrameClassicalAcceleration(model, data, fid, LWA)
            ang = pin.getFrameAcceleration(model, data, fid, LWA).angular
            np.testing.assert_allclose(fm.linear[t, 0], vel.linear, atol=1e-13)
            np.testing.assert_allclose(fm.angular[t, 0], vel.angular, atol=1e-13)
            np.testing.assert_allclose(fm.linear[t, 1], acc.linear, atol=1e-12)
            np.testing.assert_allclose(fm.angular[t, 1], ang, atol=1e-12)


def test_every_order_against_the_file_robot(kernel):
    # jerk and snap: the non-mimic robot of the same file, fed with the tags' coordinates
    r, plain = robots()
    rng = np.random.default_rng(3)
    T = 5
    q, d = random_states(r.model, rng, T, angles=(3.0, -2.9))
    mo = r.motion(q, *d)
    for t in range(T):
        qf, Vf = file_state(r.model, plain.model, q[t], [x[t] for x in d])
        ref = plain.motion(qf, *Vf).bodies
        got = mo.bodies
        np.testing.assert_allclose(got.position[t], ref.position, atol=1e-14)
        np.testing.assert_allclose(got.rotation[t], ref.rotation, atol=1e-14)
        for k in range(4):
            scale = 1 + np.abs(ref.linear[:, k]).max()
            np.testing.assert_allclose(got.linear[t, :, k], ref.linear[:, k], atol=1e-13 * scale)
            np.testing.assert_allclose(got.angular[t, :, k], ref.angular[:, k], atol=1e-13 * scale)


def test_jerk_and_snap_against_differences_of_pinocchio():
    # reference.compare: Richardson differences of Pinocchio's mimic-model accelerations along
    # the path, with its tolerances (the mimic joints take the finite-difference reference)
    r, _ = robots()
    assert set(reference.needs_fd_jerk(r.model)) >= set(TAGS)
    rows = reference.compare(r, samples=4, seed=5)
    assert [row[0] for row in rows] == ["position", "velocity", "acceleration", "jerk", "snap"]
    for lvl, _, rel, tol, ok in rows:
        assert rel <= tol and ok, (lvl, rel, tol)


def test_fast_path_batches_chunks_and_out(kernel):
    r, _ = robots()
    rng = np.random.default_rng(4)
    q, d = random_states(r.model, rng, 7)
    mo = r.motion(q, *d)
    for t in (0, 6):   # T = 1: (nq,), (nv,) float64 arrays, and plain lists (general route)
        one = r.motion(q[t], *[x[t] for x in d])
        lst = r.motion(q[t].tolist(), *[x[t].tolist() for x in d])
        for m1 in (one, lst):
            np.testing.assert_allclose(m1.bodies.linear, mo.bodies.linear[t], rtol=0, atol=1e-13)
            np.testing.assert_allclose(m1.bodies.position, mo.bodies.position[t], atol=1e-15)
    out = r.motion(q[:1], *[x[:1] for x in d])
    again = r.motion(q[3:4], *[x[3:4] for x in d], out=out)
    assert again is out
    np.testing.assert_allclose(out.bodies.angular[0], mo.bodies.angular[3], atol=1e-13)
    for sl, chunk in r.motion_chunks(q, *d, chunk=3):
        np.testing.assert_allclose(chunk.bodies.linear, mo.bodies.linear[sl], atol=1e-13)
    two = r.motion(q.reshape(7, 1, 4)[:6].reshape(2, 3, 4), *[x[:6].reshape(2, 3, 3) for x in d])
    np.testing.assert_allclose(two.bodies.linear.reshape(6, 7, 4, 3), mo.bodies.linear[:6],
                               atol=1e-13)


def test_point_against_pinocchio_and_the_file_robot(kernel):
    r, plain = robots()
    model, data = r.model, r.model.createData()
    rng = np.random.default_rng(6)
    q, d = random_states(r.model, rng, 3)
    off = np.array([0.1, -0.05, 0.2])
    pm = r.motion(q, *d).point("tool", off)
    fid = model.getFrameId("tool")
    for t in range(3):
        pin.forwardKinematics(model, data, q[t], d[0][t], d[1][t])
        pin.updateFramePlacements(model, data)
        M = data.oMf[fid]
        np.testing.assert_allclose(pm.position[t], M.act(off), atol=1e-14)
        vel = pin.getFrameVelocity(model, data, fid, LWA)
        u = M.rotation @ off
        np.testing.assert_allclose(pm.derivatives[t, 0], vel.linear + np.cross(vel.angular, u),
                                   atol=1e-13)
        qf, Vf = file_state(r.model, plain.model, q[t], [x[t] for x in d])
        ref = plain.motion(qf, *Vf).point("tool", off)
        np.testing.assert_allclose(pm.derivatives[t], ref.derivatives,
                                   atol=1e-13 * (1 + np.abs(ref.derivatives).max()))


# --- sensitivities ----------------------------------------------------------------------------

def test_sensitivities_against_pinocchio_and_the_file_robot(kernel):
    r, plain = robots()
    model = r.model
    rng = np.random.default_rng(7)
    q, d = random_states(model, rng, 3, angles=(2.8,))
    E = tag_E(model, plain.model)
    off = np.array([0.02, 0.03, -0.04])
    ps = r.motion_derivatives(q, *d).point("tool", off)
    bs = r.motion_derivatives(q, *d).body("j7")
    m2 = model.copy()
    fid = m2.addFrame(pin.Frame("pt", model.frames[model.getFrameId("tool")].parentJoint,
                                model.frames[model.getFrameId("tool")].placement
                                * pin.SE3(np.eye(3), off), pin.FrameType.OP_FRAME))
    d2 = m2.createData()
    for t in range(3):
        pin.computeJointJacobians(m2, d2, q[t])
        pin.updateFramePlacements(m2, d2)
        J = pin.getFrameJacobian(m2, d2, fid, LWA)
        for k, wrt in enumerate(("q", "v", "a", "jerk", "snap")):
            np.testing.assert_allclose(ps.partial(k, wrt)[t], J[:3], atol=1e-14)
        Jb = pin.getJointJacobian(m2, d2, model.getJointId("j7"), LWA)
        np.testing.assert_allclose(bs.partial(0, "q")[t], Jb, atol=1e-14)
        # J_dot: a Richardson central difference of Pinocchio's mimic Jacobian along q (+) h v
        # (Pinocchio 4.1's getFrameJacobianTimeVariation disagrees with that difference on
        # this mimic model: its column of j4, which does not move the tool, is not zero)
        def J_at(h, qt=q[t], vt=d[0][t]):
            pin.computeJointJacobians(m2, d2, pin.integrate(m2, qt, h * vt))
            pin.updateFramePlacements(m2, d2)
            return pin.getFrameJacobian(m2, d2, fid, LWA)[:3].copy()

        h = 1e-3
        dJ = (8 * (J_at(h) - J_at(-h)) - (J_at(2 * h) - J_at(-2 * h))) / (12 * h)
        np.testing.assert_allclose(ps.jacobian_derivatives[t, 1], dJ, atol=1e-9)
        # every partial: the file robot's, chained by the tags' E
        qf, Vf = file_state(model, plain.model, q[t], [x[t] for x in d])
        ref = plain.motion_derivatives(qf, *Vf).point("tool", off)
        for k in range(5):
            for wrt in ("q", "v", "a", "jerk", "snap"):
                want = ref.partial(k, wrt) @ E
                np.testing.assert_allclose(ps.partial(k, wrt)[t], want,
                                           atol=1e-12 * (1 + np.abs(want).max()))


def test_sensitivities_against_differences():
    # reference.compare_sensitivities: central differences of robot.motion along
    # pin.integrate of the mimic model, and Pinocchio's Jacobian
    r, _ = robots()
    rows = reference.compare_sensitivities(r, samples=3, seed=8)
    assert len(rows) == 6
    for lbl, _, rel, tol, ok in rows:
        assert rel <= tol and ok, (lbl, rel, tol)


# --- mechanism, verify, pickling, hand-built models ------------------------------------------

def test_mechanism_agrees_with_the_motion(kernel):
    r, plain = robots()
    m = r.mechanism()
    assert list(m.body_names) == r.bodies
    # initial poses: the mimic model's neutral pose (the offsets applied)
    np.testing.assert_allclose(m.q0(), r.motion(pin.neutral(r.model)).cartesian()[0], atol=1e-14)
    rng = np.random.default_rng(9)
    q, d = random_states(r.model, rng, 3)
    q_abs, x = r.motion(q, *d).cartesian()
    for t in range(3):
        np.testing.assert_allclose(m.residual(q_abs[t]), 0.0, atol=1e-13)
        J = m.jacobian(q_abs[t], "pi")
        for k in (1, 2, 3, 4):
            lhs = J @ x[t, :, k - 1].ravel()
            np.testing.assert_allclose(lhs, m.rhs(q_abs[t], x[t], k),
                                       atol=1e-10 * (1 + np.abs(lhs).max()))
    # the joints are the file's (mbkin's library has no coupling of two joints): nullity nv_full
    Jd = m.jacobian(q_abs[0], "pi").toarray()
    s = np.linalg.svd(Jd, compute_uv=False)
    assert Jd.shape[1] - int(np.sum(s > 1e-9 * s[0])) == plain.nv


def test_verify_command(capsys):
    assert main(["verify", URDF, "--mimic", "--samples", "2"]) == 0
    out = capsys.readouterr().out
    assert "nq=4, nv=3" in out
    assert "mimic joint 'j2' is imposed (j2 = -1.5 j1 + 0.3)" in out
    assert "mimic joint 'j3' is imposed (j3 = 0.5 j1 - 0.05)" in out
    assert "all orders within tolerance" in out
    assert main(["verify", URDF, "--samples", "2"]) == 0
    out = capsys.readouterr().out
    assert "nq=9, nv=7" in out and "kept independent" in out and "--mimic" in out


def test_pickle_and_from_model(kernel):
    r, _ = robots()
    rng = np.random.default_rng(10)
    q, d = random_states(r.model, rng, 2)
    want = r.motion(q, *d).bodies
    for other in (pickle.loads(pickle.dumps(r)), mbkin.Robot.from_model(r.model)):
        assert (other.nq, other.nv) == (4, 3) and other.mimic == r.mimic
        got = other.motion(q, *d).bodies
        np.testing.assert_allclose(got.linear, want.linear, atol=1e-13)
        np.testing.assert_allclose(got.rotation, want.rotation, atol=1e-15)


def test_transform_joint_into_mimic_by_hand():
    # a hand-built model: a helix of revolute joints, the third mimicking the first
    model = pin.Model()
    j = 0
    for k, ax in enumerate(([0, 0, 1.0], [0, 1.0, 0], [1.0, 0, 0])):
        j = model.addJoint(j, pin.JointModelRevoluteUnaligned(np.array(ax)),
                           pin.SE3(pin.exp3(np.array([0.1, 0.2, 0.3]) * k), np.array([0.1, 0, 0])),
                           f"r{k}")
    plain = mbkin.Robot.from_model(model)
    mm = mbkin.Robot.from_model(pin.transformJointIntoMimic(model, 1, 3, -0.7, 0.25))
    assert (mm.nq, mm.nv) == (2, 2) and mm.mimic == [
        {"joint": "r2", "mimicked": "r0", "multiplier": -0.7, "offset": 0.25}]
    q, v, a = np.array([0.4, -1.0]), np.array([0.3, 0.8]), np.array([-0.2, 0.5])
    qf = np.array([0.4, -1.0, -0.7 * 0.4 + 0.25])
    E = np.array([[1, 0], [0, 1], [-0.7, 0]])
    got, ref = mm.motion(q, v, a, a, v).bodies, plain.motion(qf, E @ v, E @ a, E @ a, E @ v).bodies
    np.testing.assert_allclose(got.linear, ref.linear, atol=1e-14)
    np.testing.assert_allclose(got.rotation, ref.rotation, atol=1e-15)


def test_zero_multiplier_holds_the_joint_at_its_offset(tmp_path):
    p = tmp_path / "zero.urdf"
    p.write_text(open(URDF).read().replace('multiplier="-1.5" offset="0.3"',
                                           'multiplier="0" offset="0.3"'))
    r = mbkin.load_robot(str(p), mimic=True)
    model, data = r.model, r.model.createData()
    q = pin.integrate(model, pin.neutral(model), np.array([0.9, 0.1, -0.4]))
    v = np.array([1.0, -0.5, 0.3])
    pin.forwardKinematics(model, data, q, v)
    mo = r.motion(q, v)
    j2 = model.getJointId("j2")
    np.testing.assert_allclose(mo.body("j2").rotation, data.oMi[j2].rotation, atol=1e-15)
    np.testing.assert_allclose(mo.body("j2").angular[0],
                               pin.getVelocity(model, data, j2, LWA).angular, atol=1e-14)
    full = r.mimic_map.full_model
    assert r.mimic_map.E[full.joints[full.getJointId("j2")].idx_v].tolist() == [0.0, 0.0, 0.0]


# --- example-robot-data robots --------------------------------------------------------------

@pytest.mark.parametrize("name,root", [("panda", None), ("pr2", pin.JointModelFreeFlyer())])
def test_example_robots_against_pinocchio(name, root, kernel):
    from example_robot_data.robots_loader import ROBOTS

    r = mbkin.load_robot(name, mimic=True)
    df = ROBOTS[name]().df_path
    ref = (pin.buildModelFromUrdf(df, mimic=True) if root is None
           else pin.buildModelFromUrdf(df, root, mimic=True))
    plain = mbkin.load_robot(name)
    assert (r.nq, r.nv) == (ref.nq, ref.nv)
    assert plain.nv - r.nv == len(r.mimic) > 0
    assert r.q0.shape == (r.nq,)
    # the named configurations, reduced: the file's entries of the joints that remain
    assert sorted(r.configurations) == sorted(plain.configurations)
    for key, qc in plain.configurations.items():
        want = np.concatenate([qc[plain.model.joints[plain.model.getJointId(nm)].idx_q:][
            :r.model.joints[r.model.getJointId(nm)].nq] for nm in r.bodies])
        np.testing.assert_array_equal(r.configurations[key], want)
    data = ref.createData()
    rng = np.random.default_rng(11)
    q = np.stack([pin.integrate(ref, pin.neutral(ref), rng.uniform(-1, 1, ref.nv))
                  for _ in range(2)])
    d = list(rng.normal(size=(2, 2, ref.nv)))
    mo = r.motion(q, *d)
    for t in range(2):
        pin.forwardKinematics(ref, data, q[t], d[0][t], d[1][t])
        for i in range(1, ref.njoints):
            b = mo.body(ref.names[i])
            np.testing.assert_allclose(b.position[t], data.oMi[i].translation, atol=1e-13)
            vel = pin.getVelocity(ref, data, i, LWA)
            acc = pin.getClassicalAcceleration(ref, data, i, LWA)
            np.testing.assert_allclose(b.linear[t, 0], vel.linear, atol=1e-12)
            np.testing.assert_allclose(b.angular[t, 0], vel.angular, atol=1e-12)
            np.testing.assert_allclose(b.linear[t, 1], acc.linear, atol=1e-11)


@pytest.mark.parametrize("name,words", [
    ("romeo", ["'LFinger21'", "'LHand'", "comes after"]),
    ("alex_psyonic_hands", ["'index_q1'", "not a moving joint"]),
])
def test_example_robots_pinocchio_refuses(name, words):
    with pytest.raises(UnsupportedJointError) as exc:
        mbkin.load_robot(name, mimic=True)
    for w in words:
        assert w in str(exc.value)


# --- bad inputs and refused files ------------------------------------------------------------

@pytest.mark.parametrize("bad", ["yes", 1, 0, None, 1.0, [True], np.array([True])])
def test_mimic_must_be_a_bool(bad):
    with pytest.raises(InputError, match="mimic: expected True or False"):
        mbkin.load_robot(URDF, mimic=bad)


def test_numpy_bool_is_a_bool():
    assert mbkin.load_robot(URDF, mimic=np.True_).nv == 3
    assert mbkin.load_robot(URDF, mimic=np.False_).nv == 7


def test_unit_norm_of_a_mimicked_continuous_joint_is_checked(kernel):
    r, _ = robots()
    q = pin.neutral(r.model)
    jm = r.model.joints[r.model.getJointId("j6")]
    q[jm.idx_q:jm.idx_q + 2] = 0.9, 0.1
    v = np.zeros(r.nv)
    for args in ((q, v), (q.tolist(), v.tolist()), (q[None], v[None])):
        with pytest.raises(InputError, match=r"q: the \(cos, sin\) pair of joint 'j6'"):
            r.motion(*args)
    with pytest.raises(InputError, match=r"q: expected shape \(..., nq=4\)"):
        r.motion(np.zeros(9))


LIMIT = '<limit lower="-1" upper="1" effort="1" velocity="1"/>'


def _urdf(joints):
    links = sorted({w.split('"')[1] for j in joints for w in j.split("link=")[1:]})
    return ('<robot name="t">' + "".join(f'<link name="{n}"/>' for n in links)
            + "".join(joints) + "</robot>")


def _j(name, parent, child, kind="revolute", mimic=None):
    m = "" if mimic is None else (f'<mimic joint="{mimic[0]}" multiplier="{mimic[1]}" '
                                  f'offset="{mimic[2]}"/>')
    lim = LIMIT if kind in ("revolute", "prismatic") else ""
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="0 0 0.1"/><axis xyz="0 0 1"/>{lim}{m}</joint>')


REFUSED = [
    ("continuous_mimics_revolute", [_j("j1", "base", "a"),
                                    _j("j2", "a", "b", "continuous", ("j1", 2, 0))],
     UnsupportedJointError, ["'j2'", "'j1'", "continuous", "revolute"]),
    ("revolute_mimics_continuous", [_j("j1", "base", "a", "continuous"),
                                    _j("j2", "a", "b", mimic=("j1", 2, 0))],
     UnsupportedJointError, ["'j2'", "revolute", "continuous"]),
    ("mimic_of_a_mimic", [_j("j1", "base", "a"), _j("j2", "a", "b", mimic=("j1", 2, 0)),
                          _j("j3", "b", "c", mimic=("j2", 1, 0))],
     UnsupportedJointError, ["'j3'", "'j2'", "itself a mimic"]),
    ("mimicked_later", [_j("j1", "base", "a", mimic=("j2", 1, 0)), _j("j2", "a", "b")],
     UnsupportedJointError, ["'j1'", "'j2'", "comes after"]),
    ("mimicked_missing", [_j("j1", "base", "a", mimic=("nope", 1, 0))],
     UnsupportedJointError, ["'j1'", "'nope'", "not a moving joint"]),
    ("mimicked_fixed", [_j("j1", "base", "a", "fixed"), _j("j2", "a", "b", mimic=("j1", 1, 0))],
     UnsupportedJointError, ["'j2'", "'j1'", "not a moving joint"]),
    ("planar", [_j("j1", "base", "a", "planar"), _j("j2", "a", "b", "planar", ("j1", 1, 0))],
     UnsupportedJointError, ["'j2'", "JointModelPlanar"]),
    ("floating_master", [_j("j1", "base", "a", "floating"),
                         _j("j2", "a", "b", mimic=("j1", 1, 0))],
     UnsupportedJointError, ["'j2'", "JointModelFreeFlyer"]),
]


@pytest.mark.parametrize("label,joints,exc,words", REFUSED, ids=[c[0] for c in REFUSED])
def test_refused_mimic_files(tmp_path, label, joints, exc, words):
    p = tmp_path / f"{label}.urdf"
    p.write_text(_urdf(joints))
    mbkin.load_robot(str(p))          # Pinocchio's default (independent) loads every one
    with pytest.raises(exc) as err:
        mbkin.load_robot(str(p), mimic=True)
    for w in words:
        assert w in str(err.value), (w, str(err.value))


@pytest.mark.parametrize("s,o", [(float("nan"), 0.0), (1.0, float("inf"))])
def test_non_finite_tags_are_refused(s, o):
    # urdfdom refuses them in a file already; check_tags guards the loaders' path too
    from mbkin.robot.mimic import check_tags

    _, plain = robots()
    with pytest.raises(InputError, match="'j2'.*multiplier and offset: expected finite"):
        check_tags(plain.model, [{"joint": "j2", "mimicked": "j1", "multiplier": s,
                                  "offset": o}], "robot 'x'")


def test_fixed_mimic_joint_is_dropped(tmp_path):
    # a fixed joint with a <mimic> tag has nothing to impose (as Pinocchio's parser)
    p = tmp_path / "fixed.urdf"
    p.write_text(_urdf([_j("j1", "base", "a"), _j("j2", "a", "b", "fixed", ("j1", 2, 0))]))
    r = mbkin.load_robot(str(p), mimic=True)
    assert (r.nq, r.nv, r.mimic_map) == (1, 1, None)


MJCF_COUPLED = """<mujoco><worldbody><body name="a"><joint name="h1" type="hinge" axis="0 0 1"/>
<geom size="0.1"/><body name="b" pos="0.2 0 0"><joint name="h2" type="hinge" axis="0 0 1"/>
<geom size="0.1"/></body></body></worldbody>
<equality><joint name="couple" joint1="h2" joint2="h1" polycoef="0 2 0 0 0"/></equality></mujoco>
"""


def test_mjcf(tmp_path):
    plain = mbkin.load_robot(os.path.join(DATA, "robot_joints.xml"))
    same = mbkin.load_robot(os.path.join(DATA, "robot_joints.xml"), mimic=True)
    assert (same.nq, same.nv, same.mimic_map) == (plain.nq, plain.nv, None)
    p = tmp_path / "coupled.xml"
    p.write_text(MJCF_COUPLED)
    assert mbkin.load_robot(str(p)).nv == 2
    with pytest.raises(UnsupportedJointError, match="couple.*mimic=False"):
        mbkin.load_robot(str(p), mimic=True)


def test_reduce_q_of_the_files_coordinates():
    r, plain = robots()
    rng = np.random.default_rng(12)
    q, _ = random_states(r.model, rng, 4)
    qf = np.stack([file_state(r.model, plain.model, qi, [])[0] for qi in q])
    np.testing.assert_array_equal(r.mimic_map.reduce_q(qf), q)
    # a loader's q0 (the panda's: the second finger's entry dropped)
    from example_robot_data.robots_loader import ROBOTS

    panda = mbkin.load_robot("panda", mimic=True)
    q0 = np.array(ROBOTS["panda"]().robot.q0, dtype=float)
    np.testing.assert_array_equal(panda.q0, q0[:8])


def test_large_batches_reused_block_and_threads(kernel):
    # more than 8 samples: the slice-run expansion into the per-thread block, reused by the next
    # call; the first call's results stay as they were, and threads do not share the block
    from concurrent.futures import ThreadPoolExecutor

    r, plain = robots()
    rng = np.random.default_rng(13)
    T = 40
    q, d = random_states(r.model, rng, T, angles=(3.0, -3.0))
    q2, d2 = random_states(r.model, rng, T)
    first = r.motion(q, *d)
    keep = first.bodies.linear.copy()
    second = r.motion(q2, *d2)
    np.testing.assert_array_equal(first.bodies.linear, keep)
    for t in (0, 1, 17, 39):
        qf, Vf = file_state(r.model, plain.model, q2[t], [x[t] for x in d2])
        ref = plain.motion(qf, *Vf).bodies
        np.testing.assert_allclose(second.bodies.linear[t], ref.linear,
                                   atol=1e-13 * (1 + np.abs(ref.linear).max()))
        one = r.motion(q[t], *[x[t] for x in d]).bodies
        np.testing.assert_allclose(one.linear, keep[t], atol=1e-13 * (1 + np.abs(keep[t]).max()))
    with ThreadPoolExecutor(4) as ex:
        outs = list(ex.map(lambda k: r.motion(*((q, *d) if k % 2 else (q2, *d2))).bodies.linear,
                           range(8)))
    for k, o in enumerate(outs):
        np.testing.assert_array_equal(o, keep if k % 2 else second.bodies.linear)
