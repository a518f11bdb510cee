"""The compiled tree kernel (numba) against the numpy reference of mbkin.robot.tree, and the numpy fallback."""

import os

import numpy as np
import pinocchio as pin
import pytest
from _fallback import HOWS, run_without_numba
from _robots import DATA, HAND_BUILT, ROBOTS, _chain_with, robot

import mbkin
from mbkin import _kernels
from mbkin._kernels import tree as tn  # numba is a dependency: no skip if it fails
from mbkin.robot import Robot
from mbkin.robot import reference as _pinref
from mbkin.robot import tree as _tree

RTOL = 1e-14  # of each array's largest entry


def _compare(r, batch, seed):
    rng = np.random.default_rng(seed)
    q, v, a, j, s = _pinref.random_state(r.model, rng, batch)
    packed = _tree.pack(r._steps)
    nb = len(r.bodies)
    for n in range(5):
        V = [v, a, j, s][:n]
        ref = _tree.forward(r._steps, r._nslots, nb, q, V)
        got = _tree.forward_compiled(tn, packed, nb, q, V)
        for name, x, y in zip(("position", "rotation", "linear", "angular"), ref, got):
            assert y.shape == x.shape and y.dtype == np.float64
            scale = max(np.abs(x).max(initial=0.0), 1.0)
            err = np.abs(x - y).max(initial=0.0)
            assert err <= RTOL * scale, f"order {n} {name}: {err:.2e} > {RTOL * scale:.2e}"


@pytest.mark.parametrize("name", ROBOTS + ["talos"])
def test_kernel_equals_numpy_on_robots(name):
    _compare(robot(name), (37,), seed=1)


@pytest.mark.parametrize("path", ["robot_joints.xml", "robot_joints.urdf"])
def test_kernel_equals_numpy_on_every_parsed_joint_type(path):
    _compare(mbkin.load_robot(os.path.join(DATA, path)), (23,), seed=2)


@pytest.mark.parametrize("kind", sorted(HAND_BUILT))
def test_kernel_equals_numpy_on_hand_built_joints(kind):
    rng = np.random.default_rng(3)
    _compare(Robot.from_model(_chain_with(HAND_BUILT[kind](rng), rng)), (11,), seed=4)


def test_kernel_is_the_default_and_numpy_agrees():
    # numba is installed with mbkin: by default motion() takes the kernel (unless
    # MBKIN_NUMBA=0 asks for numpy); forcing numpy gives the same numbers
    default = tn if _kernels.enabled() else None
    assert _kernels.compiled("tree") is default and _tree.kernel() is default
    assert _kernels.active("tree") == ("compiled" if default else "numpy")
    with _kernels.use("compiled"):
        assert _kernels.compiled("tree") is tn and _kernels.compiled("constraints") is not None
    r = robot("anymal")
    q, v, a, j, s = _pinref.random_state(r.model, np.random.default_rng(5), (4, 3))
    fast = r.motion(q, v, a, j, s).bodies
    with _kernels.use("numpy"):
        assert _kernels.compiled("tree") is None and _kernels.active("tree") == "numpy"
        slow = r.motion(q, v, a, j, s).bodies
    assert _kernels.compiled("tree") is default  # restored on leaving the block
    for x, y in ((fast.position, slow.position), (fast.rotation, slow.rotation),
                 (fast.linear, slow.linear), (fast.angular, slow.angular)):
        np.testing.assert_allclose(x, y, rtol=0, atol=RTOL * np.abs(y).max())


def test_kernel_single_sample_and_empty_batch(kernel):
    r = robot("panda")
    q, v, a = _pinref.random_state(r.model, np.random.default_rng(6))[:3]
    one = r.motion(q, v, a).body("panda_joint7")
    d = r.model.createData()
    pin.forwardKinematics(r.model, d, q, v, a)
    np.testing.assert_allclose(one.position, d.oMi[7].translation, rtol=0, atol=1e-14)
    mo = r.motion(np.zeros((0, r.nq)), np.zeros((0, r.nv)))
    assert mo.bodies.position.shape == (0, len(r.bodies), 3)


_CHILD = """
import sys
{block}
import numpy as np
import mbkin
from mbkin.robot import reference as _pinref
from mbkin.robot import tree as _tree
r = mbkin.load_robot("double_pendulum")
q, v, a = _pinref.random_state(r.model, np.random.default_rng(0), (3,))[:3]
b = r.motion(q, v, a).bodies
print(_tree.kernel() is None, sys.modules.get("numba") is not None, float(np.abs(b.linear).max()))
"""


@pytest.mark.parametrize("how", HOWS)
def test_numpy_fallback_in_a_fresh_process(how):
    no_kernel, numba_loaded, lin = run_without_numba(_CHILD, how)
    assert no_kernel == "True" and numba_loaded == "False"
    # the same numbers as this process (kernel) computes
    r = robot("double_pendulum")
    q, v, a = _pinref.random_state(r.model, np.random.default_rng(0), (3,))[:3]
    assert abs(float(lin) - np.abs(r.motion(q, v, a).bodies.linear).max()) <= 1e-14 * float(lin)


@pytest.mark.parametrize("name", ["talos", "panda"])
def test_few_samples_equal_their_rows_of_a_long_batch(name):
    # a call on 1..4 samples computes 4 lanes, a longer one 16: the same numbers, bit for bit
    r = robot(name)
    st = _pinref.random_state(r.model, np.random.default_rng(12), (37,))
    with _kernels.use("compiled"):
        full = r.motion(*st).bodies
        for i in (0, 5, 16, 36):
            one = r.motion(*[x[i] for x in st]).bodies
            np.testing.assert_array_equal(one.linear, full.linear[i])
            np.testing.assert_array_equal(one.rotation, full.rotation[i])
        for k in (2, 4, 5):
            part = r.motion(*[x[:k] for x in st]).bodies
            np.testing.assert_array_equal(part.angular, full.angular[:k])
            np.testing.assert_array_equal(part.position, full.position[:k])
