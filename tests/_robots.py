"""Shared robots for the tests: example-robot-data models (cached) and hand-built joint chains."""

import os

import numpy as np
import pinocchio as pin

import mbkin

DATA = os.path.join(os.path.dirname(__file__), "data")
ROBOTS = ["panda", "ur5", "double_pendulum", "anymal", "a1", "allegro_right_hand"]
_CACHE: dict = {}


def robot(name):
    if name not in _CACHE:
        _CACHE[name] = mbkin.load_robot(name)
    return _CACHE[name]


def _rand_se3(rng):
    return pin.SE3(pin.exp3(rng.normal(size=3)), rng.normal(scale=0.3, size=3))


def _composite(rng):
    c = pin.JointModelComposite()
    c.addJoint(pin.JointModelRX())
    c.addJoint(pin.JointModelPY(), _rand_se3(rng))
    c.addJoint(pin.JointModelSpherical(), _rand_se3(rng))
    return c


AX = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
HAND_BUILT = {
    "planar": lambda rng: pin.JointModelPlanar(),
    "translation": lambda rng: pin.JointModelTranslation(),
    "universal": lambda rng: pin.JointModelUniversal(np.array([1.0, 0, 0]), np.array([0, 0.6, 0.8])),
    "helical_x": lambda rng: pin.JointModelHX(0.3),
    "helical_unaligned": lambda rng: pin.JointModelHelicalUnaligned(AX, -0.2),
    "spherical_zyx": lambda rng: pin.JointModelSphericalZYX(),
    "continuous_unaligned": lambda rng: pin.JointModelRevoluteUnboundedUnaligned(),
    "continuous_y": lambda rng: pin.JointModelRUBY(),
    "composite": _composite,
    "free_mid": lambda rng: pin.JointModelFreeFlyer(),
    "spherical": lambda rng: pin.JointModelSpherical(),
}


def _chain_with(jm, rng):
    m = pin.Model()
    a = m.addJoint(0, pin.JointModelRX(), _rand_se3(rng), "a")
    b = m.addJoint(a, jm, _rand_se3(rng), "b")
    m.addJoint(b, pin.JointModelRY(), _rand_se3(rng), "c")
    m.addJoint(a, pin.JointModelPZ(), _rand_se3(rng), "side")
    return m


