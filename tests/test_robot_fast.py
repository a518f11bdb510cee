"""Robot.motion's fast route (float64 arrays, checks inside the compiled kernel), out= buffers,
the compiled point kernel and the thread split: same numbers as the general route, same errors."""

import numpy as np
import pytest

import mbkin
from mbkin import _kernels
from mbkin._kernels import pool, threads
from mbkin.robot import reference as _pinref

_ROBOTS = {}


def robot(name):
    if name not in _ROBOTS:
        _ROBOTS[name] = mbkin.load_robot(name)
    return _ROBOTS[name]


@pytest.fixture(autouse=True)
def _restore_threads():
    saved = list(threads._requested)
    yield
    threads._requested[:] = saved


def state(r, batch, seed=3):
    return [np.asarray(x, dtype=float) for x in _pinref.random_state(r.model, np.random.default_rng(seed), batch)]


def arrays(mo):
    b = mo.bodies
    return b.position, b.rotation, b.linear, b.angular


# --- the fast route gives the numbers of the general route ------------------------------------

@pytest.mark.parametrize("name", ["talos", "double_pendulum_continuous", "panda"])
def test_fast_route_equals_general_route_bit_for_bit(name, kernel):
    r = robot(name)
    st = state(r, (7,))
    fast = r.motion(*st)                                  # (T, nq) float64 arrays: the fast route
    general = r.motion(*[x.tolist() for x in st])         # lists: checked and broadcast in Python
    for x, y in zip(arrays(fast), arrays(general)):
        np.testing.assert_array_equal(x, y)
    for i in (0, 6):                                      # one sample (T = 1) = that row of the batch
        one = r.motion(*[x[i] for x in st])
        assert one.batch_shape == ()
        for x, y in zip(arrays(one), arrays(fast)):
            if kernel == "compiled":                      # one compiled loop per sample: same bits
                np.testing.assert_array_equal(x, y[i])
            else:                                         # numpy's vector loops round by length
                np.testing.assert_allclose(x, y[i], rtol=1e-13, atol=1e-13)


@pytest.mark.parametrize("order", [0, 1, 2, 3, 4])
def test_every_order_on_the_fast_route(order, kernel):
    r = robot("talos")
    st = state(r, (5,))[:1 + order]
    fast = r.motion(*st)
    ref = r.motion(*[x.tolist() for x in st])
    assert fast.order == order
    for x, y in zip(arrays(fast), arrays(ref)):
        np.testing.assert_array_equal(x, y)


def test_non_contiguous_and_read_only_inputs_take_the_same_numbers():
    r = robot("panda")
    st = state(r, (6,))
    ref = r.motion(*st)
    strided = [np.repeat(x, 2, axis=0)[::2] for x in st]   # non-contiguous views
    ro = [x.copy() for x in st]
    for x in ro:
        x.flags.writeable = False
    for inputs in (strided, ro):
        for x, y in zip(arrays(r.motion(*inputs)), arrays(ref)):
            np.testing.assert_array_equal(x, y)


def test_compiled_and_numpy_agree_on_the_fast_route():
    r = robot("talos")
    st = state(r, (9,))
    with _kernels.use("compiled"):
        c = r.motion(*st)
        pc = c.point("gripper_left_base_link", [0.01, -0.02, 0.1])
    with _kernels.use("numpy"):
        n = r.motion(*st)
        pn = n.point("gripper_left_base_link", [0.01, -0.02, 0.1])
    for x, y in zip(arrays(c), arrays(n)):
        np.testing.assert_allclose(x, y, rtol=1e-13, atol=1e-12 * (1 + np.abs(y).max()))
    np.testing.assert_allclose(pc.position, pn.position, rtol=0, atol=1e-13)
    scale = np.abs(pn.derivatives).max(axis=(0, 2))
    np.testing.assert_allclose(pc.derivatives, pn.derivatives, rtol=0, atol=1e-13 * scale.max())


# --- the compiled point kernel ------------------------------------------------------------------

@pytest.mark.parametrize("offset", [[0.0, 0.0, 0.1], (1, -2, 3), np.array([0.3, 0.2, -0.1])])
def test_point_fast_offsets_equal_the_general_point(offset, kernel):
    r = robot("panda")
    mo = r.motion(*state(r, (4,)))
    fast = mo.point("panda_hand", offset)
    # an offset with a batch dimension takes the general (numpy) route
    general = mo.point("panda_hand", np.broadcast_to(np.asarray(offset, dtype=float), (4, 3)))
    np.testing.assert_allclose(fast.position, general.position, rtol=0, atol=1e-14)
    np.testing.assert_allclose(fast.derivatives, general.derivatives, rtol=1e-13,
                               atol=1e-13 * np.abs(general.derivatives).max())
    assert fast.position.shape == (4, 3) and fast.derivatives.shape == (4, 4, 3)


@pytest.mark.parametrize("kernel", ["compiled"], indirect=True)
def test_point_on_one_sample_equals_that_row(kernel):
    r = robot("talos")
    st = state(r, (3,))
    batch = r.motion(*st).point("gripper_left_base_link", [0, 0, 0.1])
    one = r.motion(*[x[2] for x in st]).point("gripper_left_base_link", [0, 0, 0.1])
    assert one.position.shape == (3,) and one.snap.shape == (3,)
    np.testing.assert_array_equal(one.position, batch.position[2])
    np.testing.assert_array_equal(one.derivatives, batch.derivatives[2])


def test_point_with_a_multi_dimensional_batch(kernel):
    r = robot("panda")
    st = state(r, (2, 3))
    pm = r.motion(*st).point("panda_hand", [0, 0, 0.1])
    flat = r.motion(*[x.reshape(6, -1) for x in st]).point("panda_hand", [0, 0, 0.1])
    assert pm.position.shape == (2, 3, 3) and pm.derivatives.shape == (2, 3, 4, 3)
    np.testing.assert_array_equal(pm.derivatives.reshape(6, 4, 3), flat.derivatives)


# --- typed errors: one test per check the fast route moves into the kernel --------------------

@pytest.mark.parametrize("which", range(5))
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
@pytest.mark.parametrize("batch", [(), (3,)])
def test_non_finite_input_names_the_argument(which, bad, batch, kernel):
    r = robot("panda")
    st = state(r, batch)
    st[which][..., 2] = bad
    name = ("q", "v", "a", "jerk", "snap")[which]
    with pytest.raises(mbkin.InputError, match=rf"^{name}: expected finite values"):
        r.motion(*st)


@pytest.mark.parametrize("batch", [(), (4,)])
def test_quaternion_off_unit_norm(batch, kernel):
    r = robot("talos")
    st = state(r, batch)
    st[0][..., 3:7] *= 1.01
    with pytest.raises(mbkin.InputError, match=r"^q: the quaternion of joint 'root_joint'.*normalise"):
        r.motion(*st)


@pytest.mark.parametrize("batch", [(), (4,)])
def test_cos_sin_pair_off_unit_norm(batch, kernel):
    r = robot("double_pendulum_continuous")
    st = state(r, batch)
    st[0][..., 0:2] *= 0.9
    with pytest.raises(mbkin.InputError, match=r"^q: the \(cos, sin\) pair of joint 'joint1'"):
        r.motion(*st)


def test_norm_just_inside_the_tolerance_is_accepted(kernel):
    # between the kernel's early flag and the tolerance: the exact check decides (accept)
    r = robot("talos")
    st = state(r, (2,))
    st[0][1, 3:7] *= 1.0 + 0.99999999999e-6
    fast = r.motion(*st)
    ref = r.motion(*[x.tolist() for x in st])
    for x, y in zip(arrays(fast), arrays(ref)):
        np.testing.assert_array_equal(x, y)


def test_shapes_and_sequence_on_arrays(kernel):
    r = robot("panda")
    q, v, a, j, s = state(r, (3,))
    with pytest.raises(mbkin.InputError, match=r"^q: expected shape \(\.\.\., nq=9\)"):
        r.motion(q[:, :-1], v)
    with pytest.raises(mbkin.InputError, match=r"^a: expected shape \(\.\.\., nv=9\)"):
        r.motion(q, v, a[:, :-1])
    with pytest.raises(mbkin.InputError, match="sequence"):
        r.motion(q, v, None, j)
    with pytest.raises(mbkin.InputError, match="broadcast"):
        r.motion(q, v[:2])
    with pytest.raises(mbkin.InputError, match=r"^q: expected real numbers.*got strings"):
        r.motion(np.array(["x"] * 9), v[0])
    # float32 and a 1-d q with (T, nv) velocities leave the fast route and still work
    mo = r.motion(q.astype(np.float32), v.astype(np.float32))
    assert mo.batch_shape == (3,)
    assert r.motion(q[0], v).batch_shape == (3,)


def test_point_errors_on_the_fast_route(kernel):
    r = robot("panda")
    mo = r.motion(*state(r, ()))
    with pytest.raises(mbkin.InputError, match=r"^offset: expected finite values"):
        mo.point("panda_hand", [0.0, float("nan"), 0.0])
    with pytest.raises(mbkin.InputError, match=r"^offset: expected finite values"):
        mo.point("panda_hand", np.array([np.inf, 0.0, 0.0]))
    with pytest.raises(mbkin.InputError, match=r"^offset: expected shape \(\.\.\., 3\)"):
        mo.point("panda_hand", [0.0, 0.0])
    with pytest.raises(mbkin.InputError, match=r"^frame: unknown name"):
        mo.point("no_such_frame", [0.0, 0.0, 0.0])
    with pytest.raises(mbkin.InputError, match=r"^frame: unknown name"):
        mo.point(3, [0.0, 0.0, 0.0])
    with pytest.raises(mbkin.InputError, match=r"^offset"):
        mo.point("panda_hand", [10 ** 400, 0, 0])


# --- out= ---------------------------------------------------------------------------------------

def test_out_buffers_give_the_same_numbers(kernel):
    r = robot("talos")
    st1, st2 = state(r, (5,), seed=1), state(r, (5,), seed=2)
    mo = r.motion(*st1)
    ref = [x.copy() for x in arrays(r.motion(*st2))]
    pos = mo.bodies.position                     # a view taken before: sees the new numbers
    got = r.motion(*st2, out=mo)
    assert got is mo
    for x, y in zip(arrays(got), ref):
        np.testing.assert_array_equal(x, y)
    np.testing.assert_array_equal(pos, ref[0])
    # one sample into a one-sample buffer; lists (the general route) into a buffer
    one = r.motion(*[x[0] for x in st1])
    r.motion(*[x[3].tolist() for x in st2], out=one)
    assert one.batch_shape == ()
    if kernel == "compiled":
        np.testing.assert_array_equal(one.bodies.linear, ref[2][3])
    else:  # numpy rounds by batch length (vector loops)
        np.testing.assert_allclose(one.bodies.linear, ref[2][3], rtol=1e-13, atol=1e-13)


def test_out_buffers_from_chunks_and_bad_buffers(kernel):
    r = robot("panda")
    st = state(r, (4,))
    with pytest.raises(mbkin.InputError, match=r"^out: expected a RobotMotion of this robot.*4 samples and order 4"):
        r.motion(*st, out=np.empty((4, 9, 3)))
    with pytest.raises(mbkin.InputError, match=r"^out: .*got RobotMotion of 'panda' with 3 samples"):
        r.motion(*st, out=r.motion(*[x[:3] for x in st]))
    with pytest.raises(mbkin.InputError, match=r"^out: .*order 4"):
        r.motion(*st, out=r.motion(*st[:3]))
    with pytest.raises(mbkin.InputError, match=r"^out: .*'talos'"):
        r.motion(*st, out=robot("talos").motion(*state(robot("talos"), (4,))))


# --- threads --------------------------------------------------------------------------------------

def test_ranges_cover_the_samples_once():
    seen = []

    def call(lo, hi):
        seen.append((lo, hi))
        return hi - lo

    mbkin.set_num_threads(threads.max_threads())
    assert pool.run_ranges(call, 1001, work=10 ** 9) == 1001
    seen.sort()
    assert seen[0][0] == 0 and seen[-1][1] == 1001
    assert all(a[1] == b[0] for a, b in zip(seen, seen[1:]))
    assert len(seen) == threads.max_threads()
    seen.clear()
    assert pool.run_ranges(call, 1001, work=pool.MIN_WORK // 4) == 1001 and seen == [(0, 1001)]


@pytest.mark.skipif(threads.max_threads() < 2, reason="needs 2 usable cores to split samples")
def test_two_threads_split_and_give_the_same_bits(monkeypatch):
    r = robot("talos")
    st = state(r, (2000,))
    calls = []
    real = pool.run_ranges

    def spy(call, N, work=None):
        calls.append(threads.get_num_threads())
        return real(call, N, work)

    monkeypatch.setattr(pool, "run_ranges", spy)
    with _kernels.use("compiled"):
        mbkin.set_num_threads(1)
        one = [x.copy() for x in arrays(r.motion(*st))]
        mbkin.set_num_threads(2)
        two = arrays(r.motion(*st))
        st[1][1500, 0] = np.nan  # a bad sample in the second thread's range is still caught
        with pytest.raises(mbkin.InputError, match="^v: expected finite"):
            r.motion(*st)
    assert calls[:2] == [1, 2]
    for x, y in zip(one, two):
        np.testing.assert_array_equal(x, y)


# --- one sample (T = 1): the compiled one-sample entry (mbkin.robot._fastpath.one) -------------

def one_of(st, i=0):
    return [np.ascontiguousarray(x[i]) for x in st]


@pytest.mark.parametrize("order", [0, 1, 2, 3, 4])
@pytest.mark.parametrize("name", ["talos", "double_pendulum_continuous", "panda"])
def test_one_sample_every_order_equals_the_batch_row(name, order):
    r = robot(name)
    st = state(r, (3,))[:1 + order]
    with _kernels.use("compiled"):
        batch = r.motion(*st)
        one = r.motion(*one_of(st, 1))
        assert type(one).__name__ == "OneMotion" and one.batch_shape == () and one.order == order
        for x, y in zip(arrays(one), arrays(batch)):
            np.testing.assert_array_equal(x, y[1])
        if order:
            frame = r.model.frames[-1].name
            pb = batch.point(frame, [0.01, -0.02, 0.03])
            po = one.point(frame, [0.01, -0.02, 0.03])
            np.testing.assert_array_equal(po.position, pb.position[1])
            np.testing.assert_array_equal(po.derivatives, pb.derivatives[1])


def test_one_sample_on_numpy_is_the_plain_route():
    r = robot("panda")
    st = one_of(state(r, (1,)))
    with _kernels.use("numpy"):
        mo = r.motion(*st)
    assert type(mo) is mbkin.robot.RobotMotion
    with _kernels.use("compiled"):
        fast = r.motion(*st)
    for x, y in zip(arrays(fast), arrays(mo)):
        np.testing.assert_allclose(x, y, rtol=1e-13, atol=1e-13 * (1 + np.abs(y).max()))


def test_a_held_one_sample_result_is_never_overwritten(kernel):
    r = robot("panda")
    st1, st2 = one_of(state(r, (1,), seed=1)), one_of(state(r, (1,), seed=2))
    mo1 = r.motion(*st1)
    p1 = mo1.point("panda_hand", [0.0, 0.0, 0.1])
    keep = [x.copy() for x in arrays(mo1)], p1.position.copy(), p1.derivatives.copy()
    for _ in range(3):                      # later calls (the same sizes) leave it alone
        mo2 = r.motion(*st2)
        mo2.point("panda_hand", [0.0, 0.0, 0.1])
    for x, y in zip(arrays(mo1), keep[0]):
        np.testing.assert_array_equal(x, y)
    np.testing.assert_array_equal(p1.position, keep[1])
    np.testing.assert_array_equal(p1.derivatives, keep[2])
    assert not np.array_equal(arrays(mo2)[0], keep[0][0])


def test_one_sample_inputs_off_the_compiled_entry_give_the_same_numbers():
    # float32, int, read-only, strided and 0-d-broadcast inputs are refused by the compiled
    # entry's one signature and take the general route
    r = robot("talos")
    st = one_of(state(r, (1,)))
    with _kernels.use("compiled"):
        ref = r.motion(*st)
        ro = [x.copy() for x in st]
        for x in ro:
            x.flags.writeable = False
        strided = [np.repeat(x, 2)[::2] for x in st]
        for inputs in (ro, strided, [x.tolist() for x in st]):
            got = r.motion(*inputs)
            assert got.batch_shape == ()
            for x, y in zip(arrays(got), arrays(ref)):
                np.testing.assert_array_equal(x, y)
        lo = r.motion(*[x.astype(np.float32) for x in st])
        np.testing.assert_allclose(lo.bodies.position, ref.bodies.position, atol=1e-5)
        rp = robot("panda")
        z = np.zeros(rp.nq, dtype=np.int64)
        np.testing.assert_array_equal(rp.motion(z, z).bodies.position,
                                      rp.motion(z.astype(float), z.astype(float)).bodies.position)


@pytest.mark.parametrize("kernel", ["compiled"], indirect=True)
def test_one_sample_typed_errors(kernel):
    r = robot("panda")
    q, v, a, j, s = one_of(state(r, (1,)))
    with pytest.raises(mbkin.InputError, match=r"^q: expected shape \(\.\.\., nq=9\)"):
        r.motion(q[:-1].copy(), v)
    with pytest.raises(mbkin.InputError, match=r"^jerk: expected shape \(\.\.\., nv=9\)"):
        r.motion(q, v, a, np.zeros(10), s)
    with pytest.raises(mbkin.InputError, match="sequence"):
        r.motion(q, v, None, j)
    with pytest.raises(mbkin.InputError, match="sequence"):
        r.motion(q, None, a)
    with pytest.raises(mbkin.InputError, match="sequence"):
        r.motion(q, v, a, None, s)
    for which, name in enumerate(("q", "v", "a", "jerk", "snap")):
        bad = [x.copy() for x in (q, v, a, j, s)]
        bad[which][4] = np.nan
        with pytest.raises(mbkin.InputError, match=rf"^{name}: expected finite values"):
            r.motion(*bad)
    t = robot("talos")
    qt = one_of(state(t, (1,)))
    qt[0][3:7] *= 1.01
    with pytest.raises(mbkin.InputError, match=r"^q: the quaternion of joint 'root_joint'"):
        t.motion(*qt)
    # q (nq,) with v (T, nv): broadcast by the general route
    assert r.motion(q, np.stack([v, v])).batch_shape == (2,)


@pytest.mark.parametrize("kernel", ["compiled"], indirect=True)
def test_one_motion_methods_equal_the_plain_ones(kernel):
    r = robot("talos")
    st = state(r, (2,))
    batch = r.motion(*st)
    one = r.motion(*one_of(st, 1))
    b1, b2 = one.body("arm_left_4_joint"), batch.body("arm_left_4_joint")
    np.testing.assert_array_equal(b1.linear, b2.linear[1])
    f1, f2 = one.frame("gripper_left_base_link"), batch.frame("gripper_left_base_link")
    np.testing.assert_array_equal(f1.rotation, f2.rotation[1])
    c1, c2 = one.cartesian(), batch.cartesian()
    np.testing.assert_array_equal(c1[0], c2[0][1])
    np.testing.assert_array_equal(c1[1], c2[1][1])
    # a batch of offsets and the world frame take the general point
    offs = np.array([[0.0, 0.0, 0.1], [0.1, 0.0, 0.0]])
    pg = one.point("gripper_left_base_link", offs)
    for k in range(2):
        pk = one.point("gripper_left_base_link", offs[k])
        np.testing.assert_allclose(pg.derivatives[k], pk.derivatives, rtol=1e-13,
                                   atol=1e-13 * np.abs(pk.derivatives).max())
    pw = one.point("universe", [1.0, 2.0, 3.0])
    np.testing.assert_array_equal(pw.position, [1.0, 2.0, 3.0])
    np.testing.assert_array_equal(pw.derivatives, np.zeros((4, 3)))
    with pytest.raises(mbkin.InputError, match=r"^frame: unknown name"):
        one.point("no_such_frame")
    with pytest.raises(mbkin.InputError, match=r"^offset: expected finite values"):
        one.point("gripper_left_base_link", [0.0, np.nan, 0.0])
    # a one-sample result as out= of a later call
    st2 = one_of(state(r, (1,), seed=9))
    ref = [x.copy() for x in arrays(r.motion(*st2))]
    assert r.motion(*st2, out=one) is one
    for x, y in zip(arrays(one), ref):
        np.testing.assert_array_equal(x, y)


def test_two_threads_on_one_robot_use_their_own_scratch():
    import threading

    r = robot("talos")
    st = state(r, (40,))
    with _kernels.use("compiled"):
        ref = [r.motion(*one_of(st, i)).bodies.linear.copy() for i in range(40)]
        got: dict = {}
        start = threading.Barrier(2)

        def run(k):
            start.wait()
            mine = []
            for rep in range(50):
                i = (7 * rep + k) % 40
                mine.append((i, r.motion(*one_of(st, i))))
            got[k] = mine

        ths = [threading.Thread(target=run, args=(k,)) for k in range(2)]
        for t in ths:
            t.start()
        for t in ths:
            t.join()
    for k in range(2):
        assert len(got[k]) == 50
        for i, mo in got[k]:
            np.testing.assert_array_equal(mo.bodies.linear, ref[i])
    scratch = {id(mo._flat) for k in range(2) for _, mo in got[k]}
    assert len(scratch) == 100                     # every result its own array


def test_mimic_robot_on_one_sample(kernel):
    from pathlib import Path

    r = mbkin.load_robot(str(Path(__file__).parent / "data" / "robot_mimic.urdf"), mimic=True)
    assert r.mimic_map is not None
    st = state(r, (3,))
    batch = r.motion(*st)
    one = r.motion(*one_of(st, 2))
    assert one.batch_shape == ()
    np.testing.assert_allclose(one.bodies.linear, batch.bodies.linear[2], rtol=1e-13, atol=1e-13)
