"""Euler parameters, G and E, skew matrices and Pinocchio's quaternion order."""

import numpy as np
import pinocchio as pin
import pytest
from _history import STENCIL, Motion, central_difference, random_rotation
from hypothesis import given, settings
from hypothesis import strategies as st

import mbkin


def test_skew_is_cross_product():
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(2, 7, 3))
    assert np.abs(mbkin.skew(a) @ b[..., None] - np.cross(a, b)[..., None]).max() < 1e-15
    assert mbkin.skew(a).shape == (7, 3, 3)
    from mbkin.rotation import unskew

    assert np.abs(unskew(mbkin.skew(a)) - a).max() == 0.0


@pytest.mark.parametrize("shape", [(), (6,), (2, 3, 4)])
def test_ep_to_rotation_matches_scipy_and_is_orthonormal(shape):
    rng = np.random.default_rng(1)
    ep, A_ref = random_rotation(rng, shape)
    A = mbkin.ep_to_rotation(ep)
    assert A.shape == shape + (3, 3)
    assert np.abs(A - A_ref).max() < 1e-14
    assert np.abs(np.swapaxes(A, -1, -2) @ A - np.eye(3)).max() < 1e-14
    assert np.abs(np.linalg.det(A) - 1).max() < 1e-14


def test_rotation_to_ep_round_trip_and_sign():
    rng = np.random.default_rng(2)
    ep, _ = random_rotation(rng, (200,))
    ep[:10] *= -1  # -p is the same rotation
    ep[10] = [0.0, 1.0, 0.0, 0.0]  # half turns: e0 = 0
    ep[11] = [0.0, 0.0, 0.6, 0.8]
    ep[12] = [1.0, 0.0, 0.0, 0.0]
    back = mbkin.rotation_to_ep(mbkin.ep_to_rotation(ep))
    same = np.minimum(np.abs(back - ep).max(-1), np.abs(back + ep).max(-1))
    assert same.max() < 1e-14
    assert np.all(back[..., 0] >= 0)
    assert np.abs(np.linalg.norm(back, axis=-1) - 1).max() < 1e-15


def test_G_E_identities():
    rng = np.random.default_rng(3)
    ep, A = random_rotation(rng, (40,))
    G, E = mbkin.ep_G(ep), mbkin.ep_E(ep)
    assert G.shape == E.shape == (40, 3, 4)
    assert np.abs(E @ np.swapaxes(G, -1, -2) - A).max() < 1e-14           # A = E G^T
    assert np.abs(G @ np.swapaxes(G, -1, -2) - np.eye(3)).max() < 1e-14   # G G^T = I
    assert np.abs(E @ np.swapaxes(E, -1, -2) - np.eye(3)).max() < 1e-14
    assert np.abs(G @ ep[..., None]).max() < 1e-15                         # G p = 0


def test_omega_from_ep_rates_by_finite_differences():
    # w' = 2 G p_dot and w = 2 E p_dot, p_dot by differences of p(t) along an integrated history
    m = Motion(np.random.default_rng(4), degree=3, scale=0.6)
    t0, h = 0.4, 1e-3
    times = np.concatenate([[t0], t0 + STENCIL * h])
    A = dict(zip(times.round(12), m.rotation(times)))
    p0 = mbkin.rotation_to_ep(A[round(t0, 12)])

    def p(t):
        q = mbkin.rotation_to_ep(A[round(t, 12)])
        return q if q @ p0 > 0 else -q  # keep one sign along the history

    pdot = central_difference(p, t0, h)
    w = m.omega(t0)
    A0 = A[round(t0, 12)]
    assert np.abs(2 * mbkin.ep_E(p0) @ pdot - w).max() < 1e-9
    assert np.abs(2 * mbkin.ep_G(p0) @ pdot - A0.T @ w).max() < 1e-9


def test_pinocchio_quaternion_order():
    rng = np.random.default_rng(5)
    ep, _ = random_rotation(rng, (20,))
    xyzw = mbkin.ep_to_pin(ep)
    for e, q in zip(ep, xyzw):
        quat = pin.Quaternion(q[3], q[0], q[1], q[2])  # pin.Quaternion(w, x, y, z)
        assert np.abs(quat.coeffs() - q).max() < 1e-15  # coeffs() is [x, y, z, w]
        assert np.abs(quat.toRotationMatrix() - mbkin.ep_to_rotation(e)).max() < 1e-14
    assert np.abs(mbkin.ep_from_pin(xyzw) - ep).max() == 0.0
    # a Pinocchio free-flyer configuration stores [x, y, z, qx, qy, qz, qw]
    M = pin.SE3.Random()
    q7 = pin.SE3ToXYZQUAT(M)
    assert np.abs(mbkin.ep_to_rotation(mbkin.ep_from_pin(q7[3:])) - M.rotation).max() < 1e-14


def test_normalize():
    p = mbkin.ep_normalize([2.0, 0.0, 0.0, 0.0])
    assert np.abs(p - [1, 0, 0, 0]).max() == 0
    with pytest.raises(mbkin.MbkinError, match="ep"):
        mbkin.ep_normalize([0.0, 0, 0, 0])


@pytest.mark.parametrize("fn", [mbkin.ep_to_rotation, mbkin.ep_G, mbkin.ep_E, mbkin.ep_to_pin])
def test_ep_inputs_are_checked(fn):
    with pytest.raises(mbkin.MbkinError, match="normalise") as info:
        fn([1.0, 0.1, 0.0, 0.0])
    assert isinstance(info.value, ValueError)
    with pytest.raises(mbkin.MbkinError, match="finite"):
        fn([np.nan, 0.0, 0.0, 0.0])
    with pytest.raises(mbkin.MbkinError, match=r"\(\.\.\., 4\)"):
        fn([1.0, 0.0, 0.0])
    # within 1e-6 of unit norm is accepted
    assert np.all(np.isfinite(fn([1.0 + 5e-7, 0.0, 0.0, 0.0])))


def test_rotation_to_ep_rejects_non_rotation():
    with pytest.raises(mbkin.MbkinError, match="A"):
        mbkin.rotation_to_ep(np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(mbkin.MbkinError, match="A"):
        mbkin.rotation_to_ep(np.ones((3, 3)))


@settings(max_examples=100, deadline=None)
@given(q=st.lists(st.floats(-1, 1, allow_nan=False), min_size=4, max_size=4).filter(
    lambda v: np.linalg.norm(v) > 1e-3))
def test_property_round_trip(q):
    p = np.asarray(q) / np.linalg.norm(q)
    back = mbkin.rotation_to_ep(mbkin.ep_to_rotation(p))
    assert min(np.abs(back - p).max(), np.abs(back + p).max()) < 1e-13


def test_near_unit_ep_is_normalised():
    # accepted within 1e-6 of unit norm, and then a rotation that the package's own checks accept
    p = np.array([1.0 + 9e-7, 2e-7, 0.0, 0.0])
    A = mbkin.ep_to_rotation(p)
    assert np.abs(A.T @ A - np.eye(3)).max() < 1e-15
    G = mbkin.ep_G(p)
    assert np.abs(G @ G.T - np.eye(3)).max() < 1e-15
    assert np.abs(mbkin.rotation_to_ep(A) - p / np.linalg.norm(p)).max() < 1e-15
    mbkin.BodyMotion(np.zeros(3), A, np.zeros((1, 3)), np.zeros((1, 3)))  # must not raise


def test_pin_quaternion_message_names_its_layout():
    with pytest.raises(mbkin.MbkinError, match=r"quat_xyzw: expected unit quaternion \[x, y, z, w\]"):
        mbkin.ep_from_pin([0.0, 0.0, 0.5, 0.5])
