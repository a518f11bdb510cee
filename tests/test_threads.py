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
