"""mbkin.set_num_threads and MBKIN_NUM_THREADS: validation, laziness, and thread-count-free results."""

import os
import subprocess
import sys

import numpy as np
import pytest

import mbkin
from mbkin._kernels import threads
from mbkin.robot import reference as _pinref


@pytest.fixture(autouse=True)
def _restore():
    saved = list(threads._requested)
    yield
    threads._requested[:] = saved


@pytest.mark.parametrize("bad", [0, -1, 1.0, 2.5, "2", None, True, [2]])
def test_bad_counts_name_n(bad):
    with pytest.raises(mbkin.InputError, match=r"^n: expected"):
        mbkin.set_num_threads(bad)


def test_more_than_usable_cores_is_refused():
    hi = threads.max_threads()
    with pytest.raises(mbkin.InputError, match=rf"n: expected a number of threads in 1\.\.{hi}.*got {hi + 1}"):
        mbkin.set_num_threads(hi + 1)


def test_set_and_get(monkeypatch):
    monkeypatch.setenv("MBKIN_NUM_THREADS", "1")
    mbkin.set_num_threads(np.int64(threads.max_threads()))   # numpy integers are integers
    assert threads.get_num_threads() == threads.max_threads()   # the call beats the environment


def test_default_is_every_usable_core(monkeypatch):
    monkeypatch.delenv("MBKIN_NUM_THREADS", raising=False)
    threads._requested.clear()
    assert threads.get_num_threads() == threads.max_threads() == (
        int(os.environ["NUMBA_NUM_THREADS"]) if os.environ.get("NUMBA_NUM_THREADS")
        else len(os.sched_getaffinity(0)))


@pytest.mark.parametrize("raw, match", [("zero", "got 'zero'"), ("0", "got 0"), ("1.5", "got '1.5'")])
def test_bad_environment_names_the_variable(monkeypatch, raw, match):
    monkeypatch.setenv("MBKIN_NUM_THREADS", raw)
    threads._requested.clear()
    with pytest.raises(mbkin.InputError, match=rf"^MBKIN_NUM_THREADS: expected.*{match}"):
        threads.get_num_threads()


def test_environment_is_read(monkeypatch):
    monkeypatch.setenv("MBKIN_NUM_THREADS", "1")
    threads._requested.clear()
    assert threads.get_num_threads() == 1


def test_lazy_no_numba_at_import_nor_at_set():
    code = ("import sys, mbkin; mbkin.set_num_threads(1); "
            "print('numba' in sys.modules, mbkin._kernels.threads.get_num_threads())")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [os.path.dirname(os.path.dirname(mbkin.__file__)), os.environ.get("PYTHONPATH", "")]))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                         check=True).stdout.split()
    assert out == ["False", "1"]


def test_apply_sets_numbas_count():
    numba = pytest.importorskip("numba")
    mbkin.set_num_threads(1)
    assert threads.apply() == 1 and numba.get_num_threads() == 1
    mbkin.set_num_threads(threads.max_threads())
    assert numba.get_num_threads() == min(threads.max_threads(), numba.config.NUMBA_NUM_THREADS)


def test_results_identical_for_one_and_two_threads(kernel):
    robot = mbkin.load_robot("talos")
    rng = np.random.default_rng(5)
    st = _pinref.random_state(robot.model, rng, batch=(300,))
    runs = []
    for n in (1, min(2, threads.max_threads())):
        mbkin.set_num_threads(n)
        b = robot.motion(*st).bodies
        runs.append((b.position, b.rotation, b.linear, b.angular))
    for x, y in zip(*runs):
        np.testing.assert_array_equal(x, y)


# --- the sensitivity kernel (robot.motion_derivatives(...).point / .body) ---------------------

def _all_partials(robot, st, frame, j):
    sens = robot.motion_derivatives(*st)
    out = []
    for s in (sens.point(frame, (0.02, -0.05, 0.1)), sens.body(j)):
        out += [s.partial(k, wrt) for k in range(5) for wrt in ("q", "v", "a", "jerk", "snap")]
    return out


def _recorded_ranges(monkeypatch):
    # the (lo, hi) of every call of the compiled sensitivity kernel, on whichever thread
    from mbkin._kernels import sensitivity as ks

    seen = []
    kern = ks.partials_kernel

    def record(*args):
        seen.append(args[-2:])
        return kern(*args)

    monkeypatch.setattr(ks, "partials_kernel", record)
    return seen


def test_sensitivities_identical_for_one_and_two_threads(kernel, monkeypatch):
    robot = mbkin.load_robot("talos")   # a free flyer (the Lie-group terms) and 38 columns
    st = _pinref.random_state(robot.model, np.random.default_rng(6), batch=(301,))
    frame, j = robot.bodies[-1], len(robot.bodies)
    seen = _recorded_ranges(monkeypatch)
    runs = {}
    for n in (1, min(2, threads.max_threads())):
        mbkin.set_num_threads(n)
        seen.clear()
        runs[n] = _all_partials(robot, st, frame, j)
        if kernel == "compiled":   # the batch was cut into n ranges covering 0..301 (twice: point, body)
            assert sorted(seen) == sorted(2 * [(301 * k // n, 301 * (k + 1) // n) for k in range(n)])
    ref, got = runs[1], runs[min(2, threads.max_threads())]
    assert len(ref) == len(got) == 50
    for k, (x, y) in enumerate(zip(ref, got)):
        assert x.shape == y.shape and np.array_equal(x, y), f"partial {k}"


@pytest.mark.parametrize("T", [1, 2, 7])
def test_sensitivities_identical_for_fewer_samples_than_threads(T, monkeypatch):
    # three threads (more than the samples for T = 1, 2; uneven ranges for 7) and no minimum of
    # work per thread, so that even these batches are split; against one thread
    from mbkin import _kernels
    from mbkin._kernels import pool

    robot = mbkin.load_robot("talos")
    st = _pinref.random_state(robot.model, np.random.default_rng(7 + T), batch=(T,))
    frame, j = robot.bodies[-1], len(robot.bodies)
    with _kernels.use("compiled"):
        mbkin.set_num_threads(1)
        ref = _all_partials(robot, st, frame, j)
        monkeypatch.setattr(pool, "MIN_WORK", 1)
        seen = _recorded_ranges(monkeypatch)
        threads._requested[:] = [3]   # past set_num_threads' check: run_ranges caps it at T
        got = _all_partials(robot, st, frame, j)
    nt = min(3, T)
    assert sorted(seen) == sorted(2 * [(T * k // nt, T * (k + 1) // nt) for k in range(nt)])
    for k, (x, y) in enumerate(zip(ref, got)):
        assert x.shape == y.shape and np.array_equal(x, y), f"partial {k}"
