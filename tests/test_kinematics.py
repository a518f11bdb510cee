"""Body and point kinematics to snap against an integrated rotation history and identities."""

import numpy as np
import pytest
from _history import STENCIL, Motion, central_difference, random_rotation
from hypothesis import given, settings
from hypothesis import strategies as st

import mbkin
from mbkin import kinematics as kin

T0, H = 0.35, 1e-3


@pytest.fixture(scope="module")
def motion():
    rng = np.random.default_rng(11)
    m = Motion(rng, degree=4, scale=0.8)
    times = np.concatenate([[T0], T0 + STENCIL * H])
    A = m.rotation(times)
    m.A_at = dict(zip(times.round(12), A))
    return m


def _A(m, t):
    return m.A_at[round(t, 12)]


def _rotation_level(m, t, k, local):
    """A^(k)(t): the integrated A for k = 0, else the formula under test."""
    A = _A(m, t)
    if k == 0:
        return A
    w = m.angular(t, k)
    if local:
        w = mbkin.angular_to_local(A, w)
    return mbkin.rotation_derivatives(A, w, local=local)[k - 1]


@pytest.mark.parametrize("local", [False, True])
@pytest.mark.parametrize("k", [1, 2, 3, 4])
def test_rotation_derivative_against_central_difference(motion, k, local):
    fd = central_difference(lambda t: _rotation_level(motion, t, k - 1, local), T0, H)
    exact = _rotation_level(motion, T0, k, local)
    scale = max(1.0, np.abs(exact).max())
    assert np.abs(fd - exact).max() / scale < 1e-8


def test_world_and_body_forms_agree():
    rng = np.random.default_rng(3)
    _, A = random_rotation(rng, (50,))
    w = rng.normal(size=(50, 4, 3)) * 2.0
    world = mbkin.rotation_derivatives(A, w)
    local = mbkin.rotation_derivatives(A, mbkin.angular_to_local(A, w), local=True)
    assert world.shape == (50, 4, 3, 3)
    assert np.abs(world - local).max() / np.abs(world).max() < 1e-12


@pytest.mark.parametrize("k", [1, 2, 3])
def test_angular_local_against_central_difference(motion, k):
    # w'(t) = A(t)^T w(t); its derivatives by differences vs angular_to_local
    def level(t):
        wl = mbkin.angular_to_local(_A(motion, t), motion.angular(t, 4))
        return wl[k - 1]

    fd = central_difference(level, T0, H)
    exact = mbkin.angular_to_local(_A(motion, T0), motion.angular(T0, 4))[k]
    assert np.abs(fd - exact).max() < 1e-8 * max(1.0, np.abs(exact).max())


def test_angular_conversions_round_trip():
    rng = np.random.default_rng(5)
    _, A = random_rotation(rng, (4, 6))
    w = rng.normal(size=(4, 6, 4, 3))
    back = mbkin.angular_to_world(A, mbkin.angular_to_local(A, w))
    assert np.abs(back - w).max() < 1e-13
    b = mbkin.BodyMotion.from_local(np.zeros(3), A, np.zeros((4, 6, 4, 3)), mbkin.angular_to_local(A, w))
    assert np.abs(b.angular - w).max() < 1e-13
    assert np.abs(b.angular_local() - mbkin.angular_to_local(A, w)).max() < 1e-13


@pytest.mark.parametrize("k", [1, 2, 3, 4])
def test_point_motion_against_central_difference(motion, k):
    s = np.array([0.3, -0.7, 1.1])

    def body(t):
        return mbkin.BodyMotion(motion.r(t), _A(motion, t), motion.linear(t, 4), motion.angular(t, 4))

    def level(t):
        pm = mbkin.point_motion(body(t), s)
        return pm.position if k == 1 else pm.derivatives[k - 2]

    fd = central_difference(level, T0, H)
    exact = mbkin.point_motion(body(T0), s).derivatives[k - 1]
    assert np.abs(fd - exact).max() < 1e-8 * max(1.0, np.abs(exact).max())


def test_point_motion_equals_seed_matrix_forms():
    # the point kernel (cross-product recursion) against A^(k) s' with the seed's beta, H, W
    rng = np.random.default_rng(8)
    _, A = random_rotation(rng, (20,))
    w = rng.normal(size=(20, 4, 3))
    r = rng.normal(size=(20, 3))
    lin = rng.normal(size=(20, 4, 3))
    s = rng.normal(size=(20, 3))
    pm = mbkin.point_motion(mbkin.BodyMotion(r, A, lin, w), s)
    Wt, Wd, Wdd, Wddd = (mbkin.skew(w[:, j]) for j in range(4))
    seed = [Wt @ A, kin.beta(w[:, 0], w[:, 1]) @ A, (Wdd + kin.H(w[:, 0], w[:, 1])) @ A,
            (Wddd + kin.W(w[:, 0], w[:, 1], w[:, 2])) @ A]
    for j in range(4):
        expect = lin[:, j] + np.einsum("bij,bj->bi", seed[j], s)
        assert np.abs(pm.derivatives[:, j] - expect).max() < 1e-12 * max(1, np.abs(expect).max())
    assert np.abs(pm.position - (r + np.einsum("bij,bj->bi", A, s))).max() < 1e-14
    del Wd


def test_seed_local_matrices_relate_to_world():
    # NOTES.md: H = A (H' + Ld L - L Ld) A^T and the corrected W relation
    rng = np.random.default_rng(9)
    _, A = random_rotation(rng, (10,))
    w = rng.normal(size=(10, 3, 3))
    wl = mbkin.angular_to_local(A, w)
    L, Ld, Ldd = (mbkin.skew(wl[:, j]) for j in range(3))
    At = np.swapaxes(A, -1, -2)
    Hw = kin.H(w[:, 0], w[:, 1])
    Hl = kin.H_local(wl[:, 0], wl[:, 1])
    assert np.abs(Hw - A @ (Hl + Ld @ L - L @ Ld) @ At).max() < 1e-12 * np.abs(Hw).max()
    Ww = kin.W(w[:, 0], w[:, 1], w[:, 2])
    Wl = kin.W_local(wl[:, 0], wl[:, 1], wl[:, 2])
    corr = 2 * Ldd @ L - 2 * L @ Ldd + 2 * L @ Ld @ L - Ld @ L @ L - L @ L @ Ld
    assert np.abs(Ww - A @ (Wl + corr) @ At).max() < 1e-12 * np.abs(Ww).max()
    Bw = kin.beta(w[:, 0], w[:, 1])
    assert np.abs(Bw - A @ kin.beta_local(wl[:, 0], wl[:, 1]) @ At).max() < 1e-13 * np.abs(Bw).max()


def _loop_equals_batch(shape, rng):
    _, A = random_rotation(rng, shape)
    w = rng.normal(size=shape + (4, 3))
    lin = rng.normal(size=shape + (4, 3))
    r = rng.normal(size=shape + (3,))
    s = rng.normal(size=shape + (3,))
    body = mbkin.BodyMotion(r, A, lin, w)
    pm = mbkin.point_motion(body, s)
    Rd = mbkin.rotation_derivatives(A, w)
    wl = body.angular_local()
    for idx in np.ndindex(*shape):
        one = mbkin.point_motion(mbkin.BodyMotion(r[idx], A[idx], lin[idx], w[idx]), s[idx])
        assert np.abs(one.derivatives - pm.derivatives[idx]).max() == pytest.approx(0, abs=1e-14)
        assert np.abs(one.position - pm.position[idx]).max() == pytest.approx(0, abs=1e-15)
        assert np.abs(mbkin.rotation_derivatives(A[idx], w[idx]) - Rd[idx]).max() < 1e-14
        assert np.abs(mbkin.angular_to_local(A[idx], w[idx]) - wl[idx]).max() < 1e-14
    return pm


@pytest.mark.parametrize("shape", [(), (5,), (2, 3, 2)])
def test_batch_equals_loop(shape):
    pm = _loop_equals_batch(shape, np.random.default_rng(21))
    assert pm.derivatives.shape == shape + (4, 3)


def test_broadcasting_offsets_against_one_body():
    rng = np.random.default_rng(2)
    _, A = random_rotation(rng)
    body = mbkin.BodyMotion(np.zeros(3), A, rng.normal(size=(2, 3)), rng.normal(size=(2, 3)))
    s = rng.normal(size=(7, 3))
    pm = mbkin.point_motion(body, s)
    assert pm.derivatives.shape == (7, 2, 3)
    assert np.abs(pm.derivatives[4] - mbkin.point_motion(body, s[4]).derivatives).max() < 1e-15


def test_order_access_and_errors():
    body = mbkin.BodyMotion(np.zeros(3), np.eye(3), np.ones((2, 3)), np.ones((2, 3)))
    assert body.order == 2
    pm = mbkin.point_motion(body, [1.0, 0.0, 0.0])
    # w = (1,1,1), s = (1,0,0): v = r_dot + w x s = (1,1,1) + (0,1,-1)
    assert np.abs(pm.velocity - np.array([1.0, 2.0, 0.0])).max() < 1e-15
    assert pm.acceleration.shape == (3,)
    with pytest.raises(mbkin.MbkinError, match="jerk"):
        _ = pm.jerk
    with pytest.raises(mbkin.MbkinError, match="snap"):
        _ = pm.snap


@pytest.mark.parametrize(
    "args, match",
    [
        ((np.zeros(2), np.eye(3), np.zeros((1, 3)), np.zeros((1, 3))), "position"),
        ((np.zeros(3), np.eye(2), np.zeros((1, 3)), np.zeros((1, 3))), "rotation"),
        ((np.zeros(3), 2 * np.eye(3), np.zeros((1, 3)), np.zeros((1, 3))), "rotation"),
        ((np.zeros(3), np.eye(3), np.zeros((2, 3)), np.zeros((1, 3))), "linear and angular"),
        ((np.zeros(3), np.eye(3), np.zeros((5, 3)), np.zeros((5, 3))), "linear"),
        ((np.full(3, np.nan), np.eye(3), np.zeros((1, 3)), np.zeros((1, 3))), "position"),
        ((np.zeros(3), np.eye(3), np.zeros((1, 3)), np.full((1, 3), np.inf)), "angular"),
        ((np.zeros(3), np.eye(3), np.zeros((1, 4)), np.zeros((1, 3))), "linear"),
    ],
)
def test_body_motion_bad_input(args, match):
    with pytest.raises(mbkin.MbkinError, match=match) as info:
        mbkin.BodyMotion(*args)
    assert isinstance(info.value, ValueError)


def test_point_motion_bad_input():
    body = mbkin.BodyMotion(np.zeros(3), np.eye(3), np.zeros((1, 3)), np.zeros((1, 3)))
    with pytest.raises(mbkin.MbkinError, match=r"s_local.*\(\.\.\., 3\)"):
        mbkin.point_motion(body, [1.0, 2.0])
    with pytest.raises(mbkin.MbkinError, match="body"):
        mbkin.point_motion("not a body", [1.0, 2.0, 3.0])
    with pytest.raises(mbkin.MbkinError, match="batch"):
        b2 = mbkin.BodyMotion(np.zeros((4, 3)), np.eye(3), np.zeros((1, 3)), np.zeros((1, 3)))
        mbkin.point_motion(b2, np.zeros((5, 3)))


_floats = st.floats(-3.0, 3.0, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), scale=st.floats(0.01, 5.0))
def test_property_world_body_and_point_forms(seed, scale):
    rng = np.random.default_rng(seed)
    _, A = random_rotation(rng)
    w = rng.normal(size=(4, 3)) * scale
    s = rng.normal(size=3)
    world = mbkin.rotation_derivatives(A, w)
    local = mbkin.rotation_derivatives(A, mbkin.angular_to_local(A, w), local=True)
    mag = max(1.0, np.abs(world).max())
    assert np.abs(world - local).max() < 1e-12 * mag
    pm = mbkin.point_motion(mbkin.BodyMotion(np.zeros(3), A, np.zeros((4, 3)), w), s)
    assert np.abs(pm.derivatives - world @ s).max() < 1e-12 * mag * max(1.0, np.abs(s).max())


def test_indexing_touches_batch_dimensions_only():
    rng = np.random.default_rng(30)
    _, A = random_rotation(rng, (5,))
    body = mbkin.BodyMotion(rng.normal(size=(5, 3)), A, rng.normal(size=(5, 2, 3)), rng.normal(size=(5, 2, 3)))
    pm = mbkin.point_motion(body, [0.1, 0.2, 0.3])
    one = pm[2]
    assert one.order == 2 and np.abs(one.derivatives - pm.derivatives[2]).max() == 0.0
    assert pm[1:3].derivatives.shape == (2, 2, 3)
    for bad in [(slice(None), 0), Ellipsis, None]:
        with pytest.raises(mbkin.MbkinError, match="index"):
            pm[bad]
        with pytest.raises(mbkin.MbkinError, match="index"):
            body[bad]
    with pytest.raises(mbkin.MbkinError, match="index"):
        pm[2][0]  # an unbatched motion has no batch index
