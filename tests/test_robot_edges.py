"""Edge cases of the robot bridge: one degree of freedom, frames sharing a name, empty batches."""

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import mbkin
from mbkin.cli import main
from mbkin.robot import reference as _pinref

ROOT = Path(__file__).resolve().parent.parent

PENDULUM = """<robot name="pend">
  <link name="base"/>
  <link name="arm"><inertial><mass value="1"/>
    <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="hinge" type="revolute"><parent link="base"/><child link="arm"/>
    <origin xyz="0 0 0.5"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
</robot>
"""


@pytest.fixture
def pendulum(tmp_path):
    path = tmp_path / "pend.urdf"
    path.write_text(PENDULUM)
    return path


def test_one_degree_of_freedom_against_pinocchio(pendulum, capsys):
    # Pinocchio's binding returns (rows, 1) derivative matrices as 1-D arrays when nv = 1
    robot = mbkin.load_robot(pendulum)
    rows = _pinref.compare(robot, samples=3, seed=1)
    assert len(rows) == 5 and all(ok for *_, ok in rows)  # (level, abs, rel, tolerance, ok)
    assert main(["verify", str(pendulum), "--samples", "2"]) == 0
    assert "all orders within tolerance" in capsys.readouterr().out


def test_a_point_on_a_spinning_pendulum_in_closed_form(pendulum):
    # hinge about z at 0.5 m height, theta = 0.3 rad, rates w, w_dot, w_ddot, w_dddot
    robot = mbkin.load_robot(pendulum)
    th, w, wd, wdd, wddd = 0.3, 1.5, -0.7, 2.0, 0.4
    mo = robot.motion([th], [w], [wd], [wdd], [wddd])
    p = mo.point("arm", [0.2, 0.0, 0.0])
    # x + i y = 0.2 e^{i theta(t)}: derivatives by the chain rule
    z = 0.2 * np.exp(1j * th)
    c = [1j * w, 1j * wd - w**2, 1j * wdd - 3 * w * wd - 1j * w**3,
         1j * wddd - 3 * wd**2 - 4 * w * wdd - 6j * w**2 * wd + w**4]
    assert np.abs(p.position - [z.real, z.imag, 0.5]).max() < 1e-15
    for k in range(4):
        d = z * c[k]
        assert np.abs(p.derivatives[k] - [d.real, d.imag, 0.0]).max() < 1e-13


def test_frames_sharing_a_name_pick_the_body_frame():
    # in the shipped MJCF four-bar, 'crank' names both a hinge (JOINT frame) and a body (BODY frame)
    robot = mbkin.load_robot(ROOT / "models" / "fourbar.xml")
    names = [f.name for f in robot.model.frames]
    assert names.count("crank") >= 2
    rng = np.random.default_rng(4)
    q = pin.neutral(robot.model) + rng.uniform(-0.3, 0.3, robot.model.nq)  # hinges: angles [rad]
    v, a = rng.normal(size=(2, robot.model.nv))
    mo = robot.motion(q, v, a)
    body_id = next(i for i, f in enumerate(robot.model.frames)
                   if f.name == "crank" and f.type == pin.FrameType.BODY)
    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, q, v, a)
    pin.updateFramePlacements(robot.model, data)
    frame = mo.frame("crank")
    assert np.abs(frame.position - data.oMf[body_id].translation).max() < 1e-14
    assert np.abs(frame.rotation - data.oMf[body_id].rotation).max() < 1e-14
    vel = pin.getFrameVelocity(robot.model, data, body_id, pin.LOCAL_WORLD_ALIGNED)
    assert np.abs(frame.linear[0] - vel.linear).max() < 1e-13
    assert mo.point("crank", [0.1, 0, 0]).position.shape == (3,)


def test_empty_batches():
    robot = mbkin.load_robot("panda")
    for batch in [(0,), (0, 3)]:
        mo = robot.motion(np.zeros(batch + (robot.nq,)), np.zeros(batch + (robot.nv,)))
        q_abs, x = mo.cartesian()
        assert q_abs.shape == batch + (7 * len(robot.bodies),)
        assert x.shape == batch + (len(robot.bodies), 1, 6)
