"""Jacobian blocks of body-fixed points and vectors against finite differences on the manifold."""

import numpy as np
import pinocchio as pin
import pytest
from _history import random_rotation
from hypothesis import given, settings
from hypothesis import strategies as st

import mbkin


def _point(r, A, s):
    return r + A @ s


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_pi_block_by_right_multiplied_exponential(seed):
    # r^P(eps) = r + eps dr + A exp(eps dpi~) s' ; d/deps at 0 = J_pi [dr; dpi]
    rng = np.random.default_rng(seed)
    ep, A = random_rotation(rng)
    r, s, dr, dpi = rng.normal(size=(4, 3))
    J = mbkin.point_jacobian(ep, s, wrt="pi")
    h = 1e-5

    def f(eps):
        return _point(r + eps * dr, A @ pin.exp3(eps * dpi), s)

    fd = (8 * (f(h) - f(-h)) - (f(2 * h) - f(-2 * h))) / (12 * h)
    assert J.shape == (3, 6)
    assert np.abs(J @ np.concatenate([dr, dpi]) - fd).max() < 1e-9


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_p_block_along_tangent_directions(seed):
    rng = np.random.default_rng(seed)
    ep, _ = random_rotation(rng)
    s, dr = rng.normal(size=(2, 3))
    d = rng.normal(size=4)
    d -= (d @ ep) * ep  # tangent to the unit sphere at p
    J = mbkin.point_jacobian(ep, s, wrt="p")
    h = 1e-5

    def f(eps):
        p = ep + eps * d
        return _point(eps * dr, mbkin.ep_to_rotation(p / np.linalg.norm(p)), s)

    fd = (8 * (f(h) - f(-h)) - (f(2 * h) - f(-2 * h))) / (12 * h)
    assert J.shape == (3, 7)
    assert np.abs(J @ np.concatenate([dr, d]) - fd).max() < 1e-9


def test_p_block_is_2_pi_block_G():
    rng = np.random.default_rng(7)
    ep, _ = random_rotation(rng, (3, 5))
    s = rng.normal(size=(3, 5, 3))
    Jpi = mbkin.point_jacobian(ep, s, "pi")
    Jp = mbkin.point_jacobian(ep, s, "p")
    G = mbkin.ep_G(ep)
    assert np.abs(Jp[..., 3:] - 2 * Jpi[..., 3:] @ G).max() < 1e-14
    assert np.abs(Jpi[..., 3:] - 0.5 * Jp[..., 3:] @ np.swapaxes(G, -1, -2)).max() < 1e-14
    assert np.abs(Jpi[..., :3] - np.eye(3)).max() == 0.0


def test_jacobian_maps_body_velocity_to_point_velocity():
    # [I, -A s~] [r_dot; w'] equals point_motion's velocity
    rng = np.random.default_rng(8)
    ep, A = random_rotation(rng, (10,))
    s, rdot, wl = rng.normal(size=(3, 10, 3))
    body = mbkin.BodyMotion.from_local(np.zeros((10, 3)), A, rdot[:, None], wl[:, None])
    v = mbkin.point_motion(body, s).velocity
    J = mbkin.point_jacobian(ep, s)
    assert np.abs(np.einsum("bij,bj->bi", J, np.concatenate([rdot, wl], -1)) - v).max() < 1e-14


def test_vector_block():
    rng = np.random.default_rng(9)
    ep, A = random_rotation(rng)
    a, dpi = rng.normal(size=(2, 3))
    h = 1e-5
    fd = (A @ pin.exp3(h * dpi) @ a - A @ pin.exp3(-h * dpi) @ a) / (2 * h)
    assert np.abs(mbkin.vector_jacobian(ep, a) @ dpi - fd).max() < 1e-9
    assert mbkin.vector_jacobian(ep, a, "p").shape == (3, 4)


def test_batch_equals_loop():
    rng = np.random.default_rng(10)
    ep, _ = random_rotation(rng, (2, 3, 2))
    s = rng.normal(size=(2, 3, 2, 3))
    for wrt in ("pi", "p"):
        J = mbkin.point_jacobian(ep, s, wrt)
        for idx in np.ndindex(2, 3, 2):
            assert np.abs(mbkin.point_jacobian(ep[idx], s[idx], wrt) - J[idx]).max() == 0.0


def test_bad_input():
    with pytest.raises(mbkin.MbkinError, match="wrt"):
        mbkin.point_jacobian([1, 0, 0, 0], [0, 0, 0], wrt="q")
    with pytest.raises(mbkin.MbkinError, match="s_local"):
        mbkin.point_jacobian([1, 0, 0, 0], [0, 0])
    with pytest.raises(mbkin.MbkinError, match="normalise"):
        mbkin.point_jacobian([1, 1, 0, 0], [0, 0, 0])


@settings(max_examples=50, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_property_p_and_pi_forms(seed):
    rng = np.random.default_rng(seed)
    ep, _ = random_rotation(rng)
    s = rng.normal(size=3) * 3
    Jp = mbkin.point_jacobian(ep, s, "p")
    Jpi = mbkin.point_jacobian(ep, s, "pi")
    assert np.abs(Jp[:, 3:] - 2 * Jpi[:, 3:] @ mbkin.ep_G(ep)).max() < 1e-13
