"""MJCF files through Pinocchio, against MuJoCo: body poses, qpos0, keyframes, names, loops.

Pinocchio 4.1's MJCF parser misreads some files (a free-joint body with pos and quat, a
jointless root body, several root bodies, the connect anchor's frame); mbkin corrects
or refuses them at load (mbkin.robot.mjcf). Every expected number here is MuJoCo's.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from _mujoco import FLOATING, body_poses, equality_rows, forward, load, random_qpos, to_pin

import mbkin
from mbkin.robot.mjcf import MissingMeshWarning

MODELS_DIR = Path(__file__).resolve().parent.parent / "models"
LEG = str(MODELS_DIR / "cassie_leg.xml")



def _write(tmp_path, text, name="m.xml"):
    p = tmp_path / name
    p.write_text(text)
    return str(p)


def _pin_poses(robot, q):
    model, data = robot.model, robot.model.createData()
    pin.forwardKinematics(model, data, q)
    pin.updateFramePlacements(model, data)
    out = {}
    for f in model.frames:
        if f.type == pin.FrameType.BODY:
            M = data.oMf[model.getFrameId(f.name, pin.FrameType.BODY)]
            out[f.name] = (np.array(M.translation), np.array(M.rotation))
    return out


def _assert_poses_match(robot, m, d, qpos, tol=1e-12):
    forward(m, d, qpos)
    ref = body_poses(m, d)
    got = _pin_poses(robot, to_pin(m, qpos))
    assert set(ref) <= set(got)
    for name, (r, R) in ref.items():
        np.testing.assert_allclose(got[name][0], r, atol=tol, err_msg=name)
        np.testing.assert_allclose(got[name][1], R, atol=tol, err_msg=name)


@pytest.mark.parametrize("which", ["floating", "leg"])
def test_body_poses_match_mujoco_at_qpos0_keyframes_and_random_states(tmp_path, which):
    path = _write(tmp_path, FLOATING) if which == "floating" else LEG
    robot = mbkin.load_robot(path)
    m, d = load(path)
    rng = np.random.default_rng(3)
    states = [m.qpos0] + [m.key_qpos[k] for k in range(m.nkey)]
    states += [random_qpos(m, rng) for _ in range(5)]
    for qpos in states:
        _assert_poses_match(robot, m, d, qpos)


def test_q0_is_qpos0_with_refs_and_keyframes_by_name(tmp_path):
    path = _write(tmp_path, FLOATING)
    robot = mbkin.load_robot(path)
    m, _ = load(path)
    np.testing.assert_allclose(robot.q0, to_pin(m, m.qpos0), atol=1e-15)
    assert robot.q0[7] == pytest.approx(np.radians(17), abs=1e-15)        # the hip's ref
    assert sorted(robot.configurations) == ["home", "qpos0"]
    np.testing.assert_allclose(robot.configurations["home"], to_pin(m, m.key_qpos[0]), atol=1e-15)


def test_unnamed_joints_take_the_body_names(tmp_path):
    robot = mbkin.load_robot(_write(tmp_path, FLOATING))
    assert robot.bodies == ["pelvis", "hip", "rod", "knee"]
    m = robot.mechanism()
    assert m.body_index("pelvis") == 0 and m.body_index("rod") == 2
    mo = robot.motion(robot.q0, np.zeros(robot.nv))
    np.testing.assert_allclose(mo.body("pelvis").position, [0.1, 0.2, 1.0], atol=1e-15)


ORIENTATIONS = {
    "quat": ('quat="0.9 0.1 0.3 0.2"', ""),
    "euler": ('euler="10 20 30"', ""),
    "euler_fixed_axes": ('euler="10 -20 30"', '<compiler eulerseq="ZYX"/>'),
    "euler_radian": ('euler="0.3 -0.2 1.1"', '<compiler angle="radian" eulerseq="zxz"/>'),
    "axisangle": ('axisangle="1 2 3 40"', ""),
    "xyaxes": ('xyaxes="0 1 0 -1 0 0.2"', ""),
    "zaxis": ('zaxis="0.2 -0.3 1"', ""),
    "zaxis_down": ('zaxis="0 0 -1"', ""),
    "none": ("", ""),
}


@pytest.mark.parametrize("spec", sorted(ORIENTATIONS))
def test_a_jointless_root_body_keeps_its_pos_and_orientation(tmp_path, spec):
    # Pinocchio 4.1 puts the first body under <worldbody> at the origin when it has no joint
    attr, compiler = ORIENTATIONS[spec]
    text = f"""<mujoco>{compiler}
  <worldbody>
    <body name="base" pos="0.1 0.2 0.5" {attr}>
      <geom type="sphere" size="0.05"/>
      <body name="fixed" pos="0 0.3 0" quat="0.7 0.7 0 0">
        <geom type="sphere" size="0.02"/>
        <body name="a" pos="0.05 0 -0.1">
          <joint name="ja" type="hinge" axis="0 1 0" pos="0 0 0.02"/>
          <geom type="sphere" size="0.03"/>
        </body>
      </body>
      <body name="b" pos="0 0 -0.2">
        <joint name="jb" type="slide" axis="1 0 0"/>
        <geom type="sphere" size="0.03"/>
      </body>
    </body>
  </worldbody>
  <equality><connect body1="a" body2="base" anchor="0.1 0 0"/></equality>
</mujoco>"""
    path = _write(tmp_path, text)
    robot = mbkin.load_robot(path)
    m, d = load(path)
    rng = np.random.default_rng(5)
    for qpos in [m.qpos0, random_qpos(m, rng), random_qpos(m, rng)]:
        _assert_poses_match(robot, m, d, qpos)
    # the connect to the root body closes at qpos0 (its anchor is placed through the root)
    q_abs, _ = robot.motion(robot.q0, np.zeros(robot.nv)).cartesian()
    assert np.abs(robot.mechanism().residual(q_abs)).max() < 1e-14


def test_a_free_root_with_pos_and_quat_is_not_shifted(tmp_path):
    # Pinocchio 4.1: joint placement translation p - R p, every position shifted by it
    path = _write(tmp_path, FLOATING)
    robot = mbkin.load_robot(path)
    P = robot.model.jointPlacements[1]
    np.testing.assert_array_equal(P.homogeneous, np.eye(4))
    mo = robot.motion(robot.q0, np.zeros(robot.nv))
    m, d = load(path)
    forward(m, d, m.qpos0)
    np.testing.assert_allclose(mo.body("pelvis").position, d.xpos[1], atol=1e-15)


def test_several_root_bodies_are_refused_naming_them(tmp_path):
    # Pinocchio 4.1 reads only the first body under <worldbody> and drops the others
    text = """<mujoco><worldbody>
  <body name="one"><joint type="hinge"/><geom type="sphere" size="0.1"/></body>
  <body name="two" pos="1 0 0"><joint type="hinge"/><geom type="sphere" size="0.1"/></body>
</worldbody></mujoco>"""
    with pytest.raises(mbkin.MbkinError, match=r"2 bodies under <worldbody> \('one', 'two'\)"):
        mbkin.load_robot(_write(tmp_path, text))


def test_a_missing_mesh_is_a_warning_naming_the_file(tmp_path):
    text = """<mujoco><compiler meshdir="meshes"/>
  <asset><mesh name="m" file="link.stl"/></asset>
  <worldbody><body name="one"><joint type="hinge"/><geom type="mesh" mesh="m"/>
  <geom type="sphere" size="0.1"/></body></worldbody></mujoco>"""
    path = _write(tmp_path, text)
    with pytest.warns(MissingMeshWarning, match=r"meshes/link\.stl"):
        robot = mbkin.load_robot(path)
    assert robot.nv == 1 and len(robot.visual_model.geometryObjects) == 0


def test_loops_close_at_qpos0_with_the_anchor_in_the_body_frame(tmp_path):
    # the anchors on body2 are placed at qpos0 (refs included), read in body1's BODY frame
    path = _write(tmp_path, FLOATING)
    robot = mbkin.load_robot(path)
    assert robot.loops == ["c1", "c2", "w1"]
    q_abs, _ = robot.motion(robot.q0, np.zeros(robot.nv)).cartesian()
    mech = robot.mechanism()
    assert np.abs(mech.residual(q_abs)).max() < 1e-14
    m, d = load(path)
    forward(m, d, m.qpos0)
    for name, (pos, _) in equality_rows(m, d).items():
        assert np.abs(pos).max() < 1e-14, name


RELPOSE = FLOATING.replace('<weld name="w1" body1="rod" body2="thigh"/>',
                           '<weld name="w1" body1="rod" body2="thigh" anchor="0.02 -0.01 0.05" '
                           'relpose="0.1 0.02 -0.3 0.9 0.1 -0.2 0.3"/>')


@pytest.mark.parametrize("which", ["floating", "relpose", "leg"])
def test_connect_and_weld_position_rows_equal_mujoco_efc_pos(tmp_path, which):
    # away from qpos0 the loops are open: the spherical rows are anchor1 - anchor2 (world),
    # MuJoCo's connect efc_pos and the first three rows of a weld (with a relpose: the
    # anchor of body2 against its image through the relative pose on body1)
    path = {"floating": lambda: _write(tmp_path, FLOATING), "leg": lambda: LEG,
            "relpose": lambda: _write(tmp_path, RELPOSE)}[which]()
    robot = mbkin.load_robot(path)
    mech = robot.mechanism()
    names = mech.constraint_names()
    m, d = load(path)
    rng = np.random.default_rng(11)
    for _ in range(4):
        qpos = random_qpos(m, rng)
        forward(m, d, qpos)
        q_abs, _ = robot.motion(to_pin(m, qpos), np.zeros(robot.nv)).cartesian()
        res = mech.residual(q_abs)
        for name, (pos, _) in equality_rows(m, d).items():
            kind = robot.loop(name).kind
            rows = [i for i, n in enumerate(names) if n.startswith(f"{name}.{kind}[")][:3]
            assert np.abs(pos[:3]).max() > 1e-3                     # open: a real test
            np.testing.assert_allclose(res[rows], pos[:3], atol=1e-12, err_msg=name)


def test_equality_kinds_without_a_loop_are_refused_by_mechanism(tmp_path):
    text = FLOATING.replace('<weld name="w1" body1="rod" body2="thigh"/>',
                            '<joint name="j1" joint1="hip" joint2="knee"/>')
    robot = mbkin.load_robot(_write(tmp_path, text))
    assert robot.loops == ["c1", "c2"]
    with warnings.catch_warnings(), pytest.raises(mbkin.UnsupportedJointError, match="'j1'"):
        robot.mechanism()


def test_a_missing_urdf_mesh_is_a_warning_naming_the_file(tmp_path):
    text = """<robot name="r"><link name="base"/><link name="l1"><visual><geometry>
  <mesh filename="meshes/link1.stl"/></geometry></visual></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>
  <limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>"""
    path = _write(tmp_path, text, "r.urdf")
    with pytest.warns(MissingMeshWarning, match=r"meshes/link1\.stl"):
        robot = mbkin.load_robot(path)
    assert robot.nv == 1


def test_constraint_models_are_named_after_their_equalities():
    robot = mbkin.load_robot(str(MODELS_DIR / "delta_joint.xml"))
    assert [c.name for c in robot.constraint_models] == robot.loops


def test_weld_relpose_orientation_is_mujoco_s(tmp_path):
    # body2 (thigh) = body1 (rod) turned by the relpose quaternion: with the rod's ball joint
    # at its inverse (the rod's body frame is the thigh's but for the ball), MuJoCo's
    # rotational weld rows vanish, and so do mbkin's three dot-1 rows; elsewhere neither does
    path = _write(tmp_path, RELPOSE)
    robot = mbkin.load_robot(path)
    mech = robot.mechanism()
    names = mech.constraint_names()
    rows = [i for i, n in enumerate(names) if n.startswith("w1.weld[")][3:]
    m, d = load(path)
    rng = np.random.default_rng(12)
    rel = np.array([0.9, -0.1, 0.2, -0.3]) / np.linalg.norm([0.9, 0.1, -0.2, 0.3])  # inverse
    ball = m.jnt_qposadr[2]                                   # the rod's ball joint
    for turned in (True, False):
        qpos = random_qpos(m, rng)
        qpos[ball:ball + 4] = rel if turned else np.array([0.8, 0.3, 0.5, -0.1]) / np.linalg.norm(
            [0.8, 0.3, 0.5, -0.1])
        forward(m, d, qpos)
        mj_rot = equality_rows(m, d)["w1"][0][3:]
        q_abs, _ = robot.motion(to_pin(m, qpos), np.zeros(robot.nv)).cartesian()
        ours = mech.residual(q_abs)[rows]
        if turned:
            assert np.abs(mj_rot).max() < 1e-12 and np.abs(ours).max() < 1e-12
        else:
            assert np.abs(mj_rot).max() > 1e-2 and np.abs(ours).max() > 1e-2


def test_a_connect_between_sites_is_refused_naming_it(tmp_path):
    text = FLOATING.replace('<connect name="c2" body1="shin" body2="pelvis" anchor="0.01 0.02 0.03"/>',
                            '<connect name="c2" site1="s1" site2="s2"/>').replace(
        '<body name="shin" pos="0 0 -0.4">', '<body name="shin" pos="0 0 -0.4"><site name="s1"/>'
    ).replace('<freejoint/>', '<freejoint/><site name="s2"/>')
    robot = mbkin.load_robot(_write(tmp_path, text))
    assert robot.loops == ["c1", "w1"]
    with pytest.raises(mbkin.UnsupportedJointError, match=r"equality 'c2'.*between sites"):
        robot.mechanism()
    with pytest.raises(mbkin.UnsupportedJointError, match=r"equality 'c2'.*between sites"):
        robot.closure(["hip"])


@pytest.mark.parametrize("name", ["cassie_leg", "delta_joint", "fourbar", "bennett", "slider_crank"])
def test_shipped_geometry_placed_as_mujoco_places_it(name):
    # every geom, the world's own (a floor) and those of a jointless root body included, where
    # MuJoCo puts it at qpos0 (a root placement applied twice put the cassie pelvis 1.15 m high)
    import mujoco

    path = str(MODELS_DIR / f"{name}.xml")
    m = mujoco.MjModel.from_xml_path(path)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    robot = mbkin.load_robot(path)
    data, gdata = robot.model.createData(), robot.visual_model.createData()
    pin.forwardKinematics(robot.model, data, robot.q0)
    pin.updateGeometryPlacements(robot.model, data, robot.visual_model, gdata)
    ours = np.array([M.translation for M in gdata.oMg])
    assert ours.shape == (m.ngeom, 3)
    np.testing.assert_allclose(ours, d.geom_xpos, rtol=0, atol=1e-12)
