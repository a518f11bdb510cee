"""Bad robot files and models (issue 14): refused at load, naming the file and the joint;
mimic joints reported; 0-dof robots work in the API and in every command.

URDFs are written per case into a temporary folder; the generic model check
(:func:`mbkin.robot.checks.check_model`, run for URDF and MJCF) is exercised on
hand-built Pinocchio models as well.
"""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import mbkin
from mbkin import InputError, MbkinError
from mbkin.cli import main
from mbkin.robot import checks

ROOT = Path(__file__).resolve().parent.parent
LIMIT = '<limit lower="-1" upper="1" effort="1" velocity="1"/>'


def _joint(name, parent, child, kind="revolute", xyz="0 0 0.1", rpy="0 0 0", axis="0 0 1",
           limit=LIMIT, extra=""):
    ax = "" if axis is None else f'<axis xyz="{axis}"/>'
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="{xyz}" rpy="{rpy}"/>{ax}{limit}{extra}</joint>')


def _urdf(joints, links=("base", "a", "b")):
    return ('<robot name="t">' + "".join(f'<link name="{n}"/>' for n in links)
            + "".join(joints) + "</robot>")


GOOD = [_joint("j1", "base", "a"), _joint("j2", "a", "b")]

# (label, URDF text, words the message must contain)
BAD_URDFS = [
    ("self_parent", _urdf([_joint("j1", "a", "a")]), ["'j1'", "own parent"]),
    ("cycle", _urdf([_joint("j1", "a", "b"), _joint("j2", "b", "a")]), ["cycle"]),
    ("cycle3", _urdf([_joint("j1", "base", "a"), _joint("j2", "a", "b"), _joint("j3", "b", "base")]),
     ["cycle"]),
    ("two_parents", _urdf([_joint("j1", "base", "a"), _joint("j2", "b", "a")]), ["'j2'", "parent"]),
    ("unknown_link", _urdf([_joint("j1", "base", "zz")], ("base",)), ["'j1'", "'zz'"]),
    ("two_roots", _urdf([_joint("j1", "base", "a")], ("base", "a", "b")), ["root"]),
    ("zero_axis", _urdf([_joint("j1", "base", "a", axis="0 0 0"), GOOD[1]]), ["'j1'", "axis"]),
    ("zero_axis_prismatic", _urdf([_joint("j1", "base", "a", kind="prismatic", axis="0 0 0"),
                                   GOOD[1]]), ["'j1'", "axis"]),
    ("zero_axis_continuous", _urdf([_joint("j1", "base", "a", kind="continuous", axis="0 0 0",
                                           limit=""), GOOD[1]]), ["'j1'", "axis"]),
    ("tiny_axis", _urdf([_joint("j1", "base", "a", axis="1e-300 0 0"), GOOD[1]]), ["axis"]),
    ("nan_axis", _urdf([_joint("j1", "base", "a", axis="nan 0 1"), GOOD[1]]), ["axis"]),
    ("inverted_limit", _urdf([_joint("j1", "base", "a",
                                     limit='<limit lower="1" upper="-1" effort="1" velocity="1"/>'),
                              GOOD[1]]), ["'j1'", "limit"]),
    ("nan_origin", _urdf([_joint("j1", "base", "a", xyz="nan 0 0"), GOOD[1]]), ["nan"]),
    ("inf_origin", _urdf([_joint("j1", "base", "a", xyz="inf 0 0"), GOOD[1]]), ["inf"]),
    ("nan_rpy", _urdf([_joint("j1", "base", "a", rpy="0 nan 0"), GOOD[1]]), ["nan"]),
    ("nan_limit", _urdf([_joint("j1", "base", "a",
                                limit='<limit lower="nan" upper="1" effort="1" velocity="1"/>'),
                         GOOD[1]]), ["nan"]),
    ("words_origin", _urdf([_joint("j1", "base", "a", xyz="a b c"), GOOD[1]]), ["urdfdom"]),
    ("short_origin", _urdf([_joint("j1", "base", "a", xyz="0 0"), GOOD[1]]), ["URDF"]),
    ("huge_origin", _urdf([_joint("j1", "base", "a", xyz="1e200 0 0"), GOOD[1]]),
     ["'j1'", "1e+200"]),
    ("unknown_type", _urdf([_joint("j1", "base", "a", kind="hinge"), GOOD[1]]), ["URDF"]),
    ("not_xml", "<robot name='t'><link name='a'>", ["XML"]),
    ("empty", "", ["XML"]),
    ("not_a_robot", "<html></html>", ["URDF"]),
    # second fuzz (issue 14): non-finite numbers name the joint (urdfdom's message did not)
    ("nan_origin_named", _urdf([_joint("j1", "base", "a", xyz="nan 0 0"), GOOD[1]]),
     ["'j1'", "origin xyz"]),
    ("inf_rpy_named", _urdf([_joint("j1", "base", "a", rpy="0 0 -inf"), GOOD[1]]),
     ["'j1'", "origin rpy"]),
    ("beyond_float_origin", _urdf([_joint("j1", "base", "a", xyz="1e400 0 0"), GOOD[1]]),
     ["'j1'", "origin xyz"]),
    ("nan_mimic", _urdf([GOOD[0], _joint("j2", "a", "b", extra='<mimic joint="j1" '
                                                                'multiplier="nan"/>')]),
     ["'j2'", "mimic"]),
]


def _write(tmp_path, text, name="bad.urdf"):
    f = tmp_path / name
    f.write_text(text)
    return str(f)


@pytest.mark.parametrize("label, text, words", BAD_URDFS, ids=[b[0] for b in BAD_URDFS])
def test_bad_urdf_refused(tmp_path, capfd, label, text, words):
    path = _write(tmp_path, text)
    with pytest.raises(MbkinError) as info:
        mbkin.load_robot(path)
    msg = str(info.value)
    assert path in msg, msg
    for w in words:
        assert w in msg, msg
    # urdfdom's own lines never reach the terminal: they are in the message instead
    assert capfd.readouterr().err == ""


@pytest.mark.parametrize("label, text, words", BAD_URDFS[:8] + BAD_URDFS[12:14],
                         ids=[b[0] for b in BAD_URDFS[:8] + BAD_URDFS[12:14]])
def test_bad_urdf_cli_one_line(tmp_path, capfd, label, text, words):
    path = _write(tmp_path, text)
    for argv in (["verify", path, "--samples", "1"], ["point", path, "a"]):
        assert main(argv) == 2
        err = capfd.readouterr().err
        assert err.count("\n") == 1 and err.startswith(f"mbkin {argv[0]}: error:"), err


def test_urdfdom_lines_stay_off_the_real_terminal(tmp_path):
    path = _write(tmp_path, BAD_URDFS[16][1])   # words: left to urdfdom, whose lines are caught
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    r = subprocess.run([sys.executable, "-m", "mbkin", "verify", path], capture_output=True,
                       text=True, env=env, timeout=300)
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and "Unable to parse component [a]" in r.stderr, r.stderr


def test_good_urdf_loads(tmp_path):
    r = mbkin.load_robot(_write(tmp_path, _urdf(GOOD)))
    assert (r.nq, r.nv, r.bodies, r.mimic) == (2, 2, ["j1", "j2"], [])


# --- the generic model check (URDF and MJCF) -------------------------------------------------

def _model_with(placement=None, joint=None):
    m = pin.Model()
    m.addJoint(0, joint if joint is not None else pin.JointModelRZ(),
               placement if placement is not None else pin.SE3.Identity(), "j")
    return m


def _se3(p):
    M = pin.SE3.Identity()
    M.translation = np.asarray(p, dtype=float)
    return M


@pytest.mark.parametrize("label, model, word", [
    ("nan_placement", lambda: _model_with(_se3([np.nan, 0, 0])), "non-finite"),
    ("inf_placement", lambda: _model_with(_se3([0, np.inf, 0])), "non-finite"),
    ("huge_placement", lambda: _model_with(_se3([2e243, 0, 0])), "corrupt"),
    ("zero_axis", lambda: _model_with(joint=pin.JointModelRevoluteUnaligned(np.zeros(3))), "axis"),
    ("zero_axis_prismatic", lambda: _model_with(joint=pin.JointModelPrismaticUnaligned(np.zeros(3))),
     "axis"),
])
def test_check_model_refuses(label, model, word):
    with pytest.raises(InputError, match=word) as info:
        checks.check_model(model(), "src.xml")
    assert "'j'" in str(info.value) and "src.xml" in str(info.value)


def test_check_model_limits():
    m = _model_with()
    m.lowerPositionLimit = np.array([1.0])
    m.upperPositionLimit = np.array([-1.0])
    with pytest.raises(InputError, match="lower <= upper"):
        checks.check_model(m, "x")
    m.lowerPositionLimit = np.array([np.nan])
    with pytest.raises(InputError, match="NaN"):
        checks.check_model(m, "x")


def test_check_model_frame_placement():
    m = _model_with()
    m.addFrame(pin.Frame("f", 1, 0, _se3([np.nan, 0, 0]), pin.FrameType.OP_FRAME))
    with pytest.raises(InputError, match="frame 'f'"):
        checks.check_model(m, "x")


@pytest.mark.parametrize("name", ["panda", "ur5", "double_pendulum"])
def test_shipped_robots_pass_the_checks(name):
    r = mbkin.load_robot(name)
    checks.check_model(r.model, name)   # no exception


# --- mimic joints ----------------------------------------------------------------------------

MIMIC = _urdf([_joint("j1", "base", "a"),
               _joint("j2", "a", "b", extra='<mimic joint="j1" multiplier="2" offset="0.1"/>')])


def test_mimic_listed_and_independent(tmp_path):
    r = mbkin.load_robot(_write(tmp_path, MIMIC))
    assert r.mimic == [{"joint": "j2", "mimicked": "j1", "multiplier": 2.0, "offset": 0.1}]
    assert r.nq == 2   # kept independent, as Pinocchio's default makes them


def test_panda_fingers_are_reported():
    r = mbkin.load_robot("panda")
    assert [m["joint"] for m in r.mimic] == ["panda_finger_joint2"]
    assert r.mimic[0]["mimicked"] == "panda_finger_joint1"


def test_mimic_not_a_bool_is_refused(tmp_path):
    # mimic=True itself is tested in tests/test_mimic.py
    with pytest.raises(InputError, match="mimic"):
        mbkin.load_robot(_write(tmp_path, MIMIC), mimic="yes")


def test_verify_notes_the_mimic_joint(tmp_path, capsys):
    assert main(["verify", _write(tmp_path, MIMIC), "--samples", "2"]) == 0
    out = capsys.readouterr().out
    assert "mimic joint 'j2'" in out and "j2 = 2 j1 + 0.1" in out


# --- 0-dof robots ----------------------------------------------------------------------------

FIXED = _urdf([_joint("j1", "base", "a", kind="fixed", xyz="0.1 0.2 0.3", rpy="0.3 0 0"),
               _joint("j2", "a", "b", kind="fixed", xyz="0 0 0.5")])


@pytest.fixture
def fixed_robot(tmp_path):
    return mbkin.load_robot(_write(tmp_path, FIXED, "fixed.urdf"))


@pytest.mark.parametrize("batch", [(), (5,), (2, 3)])
@pytest.mark.parametrize("order", [0, 1, 4])
def test_zero_dof_motion_shapes(fixed_robot, batch, order):
    z = np.zeros(batch + (0,))
    mo = fixed_robot.motion(z, *([z] * order))
    assert mo.order == order
    assert mo.bodies.position.shape == batch + (0, 3)
    assert mo.bodies.linear.shape == batch + (0, order, 3)
    pm = mo.point("b", [0.0, 0.0, 0.1])
    assert pm.position.shape == batch + (3,) and pm.derivatives.shape == batch + (order, 3)
    # b is 0.5 above a, a at (0.1, 0.2, 0.3) rolled 0.3 rad about x: the point is fixed
    R = pin.rpy.rpyToMatrix(0.3, 0, 0)
    want = np.array([0.1, 0.2, 0.3]) + R @ np.array([0, 0, 0.6])
    assert np.allclose(pm.position, want, atol=1e-14)
    assert np.all(pm.derivatives == 0)
    qa, x = mo.cartesian()
    assert qa.shape == batch + (0,) and x.shape == batch + (0, order, 6)


def test_zero_dof_wrong_shape_still_refused(fixed_robot):
    with pytest.raises(InputError, match="q"):
        fixed_robot.motion(np.zeros(1))


def test_zero_dof_commands(fixed_robot, capsys):
    path = fixed_robot.source
    assert main(["verify", path, "--samples", "2"]) == 0
    out = capsys.readouterr().out
    assert "0 dof" in out and "all orders within tolerance" in out
    assert main(["point", path, "b", "--offset", "0", "0", "0.1"]) == 0
    out = capsys.readouterr().out
    assert out.splitlines()[2].split()[1:4] == ["0.000000000e+00"] * 3   # velocity 0
    assert main(["bench", path, "--quick", "--only", "trajectory", "--no-exudyn",
                 "--samples", "5", "--repeat", "1"]) == 0
    assert "no moving body" in capsys.readouterr().err


def test_zero_dof_mechanism(fixed_robot):
    m = fixed_robot.mechanism()
    assert m.n_bodies == 0


# --- second fuzz (issue 14): mimic targets, MJCF numbers Pinocchio reads wrongly or drops --------

@pytest.mark.parametrize("target", ["j2", "zz"], ids=["itself", "unknown"])
def test_mimic_of_itself_or_unknown(tmp_path, target):
    # Pinocchio's default keeps every mimic joint independent (listed); mimic=True refuses
    text = _urdf([_joint("j1", "base", "a"),
                  _joint("j2", "a", "b", extra=f'<mimic joint="{target}"/>')])
    path = _write(tmp_path, text)
    r = mbkin.load_robot(path)
    assert r.nq == 2 and [(m["joint"], m["mimicked"]) for m in r.mimic] == [("j2", target)]
    with pytest.raises(mbkin.UnsupportedJointError) as info:
        mbkin.load_robot(path, mimic=True)
    assert "'j2'" in str(info.value)


def _mjcf(body_attrs='pos="0 0 0.1"', joint_attrs='type="hinge" axis="0 0 1"', extra="",
          top=""):
    return (f'<mujoco model="t">{top}<worldbody><body name="b1" {body_attrs}>'
            f'<joint name="h1" {joint_attrs}/><geom type="sphere" size="0.1"/>{extra}'
            "</body></worldbody></mujoco>")


BAD_MJCF = [
    ("quat_zero", _mjcf('pos="0 0 0.1" quat="0 0 0 0"'), "quat"),
    ("euler_nan", _mjcf('pos="0 0 0.1" euler="nan 0 0"'), "euler"),
    ("axisangle_inf", _mjcf('pos="0 0 0.1" axisangle="0 0 1 inf"'), "axisangle"),
    ("ref_nan", _mjcf(joint_attrs='type="hinge" axis="0 0 1" ref="nan"'), "ref"),
    ("range_nan", _mjcf(joint_attrs='type="hinge" axis="0 0 1" range="nan 1"'), "range"),
    ("joint_pos_words", _mjcf(joint_attrs='type="hinge" axis="0 0 1" pos="a b c"'), "pos"),
    ("duplicate_joint", _mjcf(extra='<body name="b2"><joint name="h1" type="hinge"/>'
                                    '<geom type="sphere" size="0.1"/></body>'), "'h1'"),
    ("duplicate_body", _mjcf(extra='<body name="b1"><joint name="h2" type="hinge"/>'
                                   '<geom type="sphere" size="0.1"/></body>'), "'b1'"),
    ("include", _mjcf(top='<include file="other.xml"/>'), "include"),
    ("unknown_joint_type", _mjcf(joint_attrs='type="screw"'), "'h1'"),   # Pinocchio: C++ text
]


@pytest.mark.parametrize("label, text, word", BAD_MJCF, ids=[b[0] for b in BAD_MJCF])
def test_bad_mjcf_refused(tmp_path, label, text, word):
    path = _write(tmp_path, text, "bad.xml")
    with pytest.raises(MbkinError) as info:
        mbkin.load_robot(path)
    assert word in str(info.value) and path in str(info.value), str(info.value)


def test_good_mjcf_still_loads(tmp_path):
    r = mbkin.load_robot(_write(tmp_path, _mjcf(), "good.xml"))
    assert r.nq == 1


@pytest.mark.parametrize("value, word", [("p" * 5000, "p" * 20), ("/", "directory")],
                         ids=["name_too_long", "directory"])
def test_robot_name_os_errors(value, word):
    with pytest.raises(MbkinError, match=word):
        mbkin.load_robot(value)


def test_pinocchio_mjcf_errors_on_one_line(tmp_path):
    # Pinocchio's C++ exceptions carry "From file: ... in function: ... at line:" lines
    path = _write(tmp_path, '<mujoco model="t"></mujoco>', "m.xml")   # no worldbody
    with pytest.raises(MbkinError) as info:
        mbkin.load_robot(path)
    msg = str(info.value)
    assert "\n" not in msg and "in function" not in msg and path in msg, msg


def test_zero_dof_robot_with_meshes_viewed(tmp_path, capsys):
    # the viewer's default tracked point searched the deepest moving joint: max() of nothing
    text = ('<robot name="fv"><link name="base"><visual><geometry><box size="0.1 0.1 0.1"/>'
            '</geometry></visual></link><link name="a"><visual><geometry><sphere radius="0.05"/>'
            '</geometry></visual></link>' + _joint("j1", "base", "a", kind="fixed", xyz="0 0 0.2")
            + "</robot>")
    path = _write(tmp_path, text, "fv.urdf")
    out = tmp_path / "fv.html"
    assert main(["view", path, "--animate", "--frames", "3", "--html", str(out)]) == 0
    assert out.stat().st_size > 1000 and "wrote" in capsys.readouterr().out
