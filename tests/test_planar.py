"""The seed's 2D section: planar point kinematics and the [I2, B s'] Jacobian."""

import numpy as np
import pytest

import mbkin
from mbkin import planar


def _phi(t, c):
    return sum(ck * t**k for k, ck in enumerate(c))


def _phi_d(t, c, k):
    out = 0.0
    for j in range(k, len(c)):
        out += np.prod(np.arange(j - k + 1, j + 1)) * c[j] * t ** (j - k)
    return out


def test_point_motion_against_central_differences():
    rng = np.random.default_rng(0)
    cphi = rng.normal(size=6)
    cr = rng.normal(size=(6, 2))
    s = rng.normal(size=2)
    t0, h = 0.3, 1e-3

    def state(t):
        phi = _phi(t, cphi)
        r = sum(cr[k] * t**k for k in range(6))
        lin = np.array([sum(np.prod(np.arange(j - k + 1, j + 1)) * cr[j] * t ** (j - k)
                            for j in range(k, 6)) for k in range(1, 5)])
        ang = np.array([_phi_d(t, cphi, k) for k in range(1, 5)])
        return planar.point_motion(r, phi, lin, ang, s)

    def level(t, k):
        pm = state(t)
        return pm.position if k == 0 else pm.derivatives[k - 1]

    for k in range(1, 5):
        fd = (level(t0 - 2 * h, k - 1) - 8 * level(t0 - h, k - 1) + 8 * level(t0 + h, k - 1)
              - level(t0 + 2 * h, k - 1)) / (12 * h)
        exact = state(t0).derivatives[k - 1]
        assert np.abs(fd - exact).max() < 1e-8 * max(1, np.abs(exact).max())


def test_point_jacobian_against_finite_difference():
    rng = np.random.default_rng(1)
    phi = rng.uniform(-3, 3, size=5)
    s = rng.normal(size=(5, 2))
    J = mbkin.planar.point_jacobian(phi, s)
    assert J.shape == (5, 2, 3)
    h = 1e-6
    fd = (planar.point_position(np.zeros(2), phi + h, s) - planar.point_position(np.zeros(2), phi - h, s)) / (2 * h)
    assert np.abs(J[..., 2] - fd).max() < 1e-9
    assert np.abs(J[..., :2] - np.eye(2)).max() == 0.0
    # B = dA/dphi
    fdB = (planar.rotation(phi + h) - planar.rotation(phi - h)) / (2 * h)
    assert np.abs(planar.rotation_derivative(phi) - fdB).max() < 1e-9


def test_planar_agrees_with_spatial_about_z():
    # a planar body is a spatial body rotating about z
    rng = np.random.default_rng(2)
    phi, w, wd = rng.normal(size=3)
    s = rng.normal(size=2)
    pm2 = planar.point_motion(np.zeros(2), phi, np.zeros((2, 2)), [w, wd], s)
    A = np.eye(3)
    A[:2, :2] = planar.rotation(phi)
    body = mbkin.BodyMotion(np.zeros(3), A, np.zeros((2, 3)), [[0, 0, w], [0, 0, wd]])
    pm3 = mbkin.point_motion(body, [s[0], s[1], 0.0])
    assert np.abs(pm3.derivatives[:, :2] - pm2.derivatives).max() < 1e-14


def test_bad_input():
    with pytest.raises(mbkin.MbkinError, match="s_local"):
        planar.point_jacobian(0.1, [1.0, 2.0, 3.0])
    with pytest.raises(mbkin.MbkinError, match="angular"):
        planar.point_motion([0, 0], 0.0, np.zeros((2, 2)), [1.0], [1.0, 0.0])
