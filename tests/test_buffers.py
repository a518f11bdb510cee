"""Result blocks kept for the next call (mbkin._kernels.buffers): a block is handed out again only
when no result uses it, so earlier results never change; and the lane kernel's vectorised sin/cos."""

import gc
import math

import numpy as np
import pytest

import mbkin
from mbkin._kernels import buffers
from mbkin._kernels import tree as tn  # numba is a dependency: no skip if it fails
from mbkin.robot import reference as _pinref


@pytest.fixture(autouse=True)
def _fresh():
    buffers.release()
    yield
    buffers.release()


SIZE = buffers.MIN_BYTES // 8 + 5


def test_a_held_block_is_never_handed_out_again():
    a = buffers.block(SIZE)
    b = buffers.block(SIZE)
    view = b[10:20]     # a view keeps its block busy
    del b
    c = buffers.block(SIZE)
    assert c is not a and c.base is None and not np.shares_memory(c, a)
    assert not np.shares_memory(c, view)


def test_a_dropped_block_is_handed_out_again():
    a = buffers.block(SIZE)
    addr = a.ctypes.data
    del a
    gc.collect()
    b = buffers.block(SIZE)
    assert b.ctypes.data == addr


def test_small_large_and_other_sizes_are_fresh():
    small = buffers.block(16)
    assert small.shape == (16,)
    large = buffers.block(buffers.MAX_BYTES // 8 + 1)   # not kept: its memory goes back
    assert not any(x is large for x in buffers._slots) and large.shape == (buffers.MAX_BYTES // 8 + 1,)
    a = buffers.block(SIZE)
    addr = a.ctypes.data
    del a
    other = buffers.block(SIZE + 1)
    assert other.ctypes.data != addr and other.shape == (SIZE + 1,)


def test_results_held_by_the_caller_keep_their_numbers(kernel):
    # T large enough for a kept block: each result keeps its numbers while later calls run
    r = mbkin.load_robot("panda")
    T = buffers.MIN_BYTES // (8 * 36 * len(r.bodies)) + 10
    st1 = _pinref.random_state(r.model, np.random.default_rng(1), (T,))
    st2 = _pinref.random_state(r.model, np.random.default_rng(2), (T,))
    first = r.motion(*st1)
    keep = first.bodies.linear.copy()
    second = r.motion(*st2)
    third = r.motion(*st1)     # the first's block is busy: a new one (or a free one)
    np.testing.assert_array_equal(first.bodies.linear, keep)
    np.testing.assert_array_equal(third.bodies.linear, keep)
    assert not np.shares_memory(first.bodies.linear, third.bodies.linear)
    assert not np.shares_memory(second.bodies.linear, third.bodies.linear)
    want = second.bodies.angular.copy()
    del first, third
    gc.collect()
    again = r.motion(*st2)     # reuses a dropped block: same numbers as a fresh one
    np.testing.assert_array_equal(again.bodies.angular, want)
    np.testing.assert_array_equal(second.bodies.angular, want)


@pytest.mark.parametrize("scale", [1.0, 10.0, 1e3, 1e5, 1e7])
def test_lane_sin_cos_within_two_ulp_of_libm(scale):
    rng = np.random.default_rng(7)
    W = np.zeros((tn.NSCR, tn.LANES))
    worst = 0.0
    for _ in range(200):
        Q = rng.uniform(-scale, scale, (1, tn.LANES))
        tn._sincos(W, Q, 0, tn.LANES)
        for s in range(tn.LANES):
            x = float(Q[0, s])
            for got, want in ((W[tn.SI, s], math.sin(x)), (W[tn.CO, s], math.cos(x))):
                worst = max(worst, abs(got - want) / math.ulp(max(abs(want), 1e-300)))
            assert W[tn.TH, s] == x
    assert worst <= 2.0


def test_lane_sin_cos_special_values():
    x = np.array([[0.0, -0.0, math.pi / 4, -math.pi / 2, math.pi, 1e-300, 2e5, -3e9,
                   np.nan, np.inf, -np.inf, 1.0, 2.0, 3.0, 4.0, 5.0][:tn.LANES]])
    W = np.zeros((tn.NSCR, tn.LANES))
    with np.errstate(invalid="ignore"):
        tn._sincos(W, x, 0, tn.LANES)
        want_s, want_c = np.sin(x[0]), np.cos(x[0])
    np.testing.assert_allclose(W[tn.SI], want_s, rtol=0, atol=2.3e-16)
    np.testing.assert_allclose(W[tn.CO], want_c, rtol=0, atol=2.3e-16)
    assert np.isnan(W[tn.SI, 8:11]).all() and np.isnan(W[tn.CO, 8:11]).all()
