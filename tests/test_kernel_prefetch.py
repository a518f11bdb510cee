"""mbkin._kernels.prefetch: a kernel compiled in the background; small jobs run on numpy
meanwhile, large ones wait; forced choices and MBKIN_NUMBA=0 are unaffected."""

import os
import subprocess
import sys
import threading
import types

import pytest

import mbkin
from mbkin import _kernels


@pytest.fixture
def slow_kernel(monkeypatch):
    # a fake kernel "slow" whose import blocks until the test releases it
    release = threading.Event()
    mod = types.ModuleType("slow_kernel")
    mod.warmed = False

    def warm():
        mod.warmed = True

    mod.warm = warm
    real = _kernels._import

    def fake(name):
        if name == "slow":
            assert release.wait(10)
            return mod
        return real(name)

    monkeypatch.setitem(_kernels.KERNELS, "slow", "slow_kernel")
    monkeypatch.setattr(_kernels, "_import", fake)
    monkeypatch.delenv("MBKIN_NUMBA", raising=False)
    yield release, mod
    release.set()
    th = _kernels._warming.pop("slow", None)
    if th is not None:
        th.join(10)
    _kernels._cache.pop("slow", None)


def test_small_jobs_do_not_wait_large_ones_do(slow_kernel):
    release, mod = slow_kernel
    _kernels.prefetch("slow")
    assert _kernels._warming["slow"].is_alive()
    assert _kernels.compiled("slow", work=_kernels.SMALL_WORK - 1) is None  # numpy meanwhile
    assert "slow" not in _kernels._cache  # nothing remembered: the next call asks again
    threading.Timer(0.05, release.set).start()
    assert _kernels.compiled("slow", work=_kernels.SMALL_WORK) is mod  # waits
    assert mod.warmed
    assert _kernels.compiled("slow", work=1) is mod  # ready: every job gets it
    _kernels.prefetch("slow")  # once per process
    assert not _kernels._warming["slow"].is_alive()


def test_small_jobs_wait_once_the_grace_period_is_over(slow_kernel, monkeypatch):
    # a loop of small jobs must not run on numpy for as long as it starves the compiling thread
    release, mod = slow_kernel
    _kernels.prefetch("slow")
    assert _kernels.compiled("slow", work=1) is None             # within the grace period
    monkeypatch.setitem(_kernels._started, "slow", _kernels._started["slow"] - _kernels.GRACE)
    threading.Timer(0.05, release.set).start()
    assert _kernels.compiled("slow", work=1) is mod              # past it: waits for the kernel
    assert mod.warmed


def test_no_work_given_waits(slow_kernel):
    release, mod = slow_kernel
    _kernels.prefetch("slow")
    threading.Timer(0.05, release.set).start()
    assert _kernels.compiled("slow") is mod


def test_forced_choices_ignore_the_background(slow_kernel):
    release, mod = slow_kernel
    with _kernels.use("numpy"):
        _kernels.prefetch("slow")  # no-op under a forced choice
        assert "slow" not in _kernels._warming
        assert _kernels.compiled("slow", work=1) is None
    release.set()
    with _kernels.use("compiled"):
        # use("compiled") imports every registered kernel, "slow" included
        assert _kernels.compiled("slow", work=1) is mod


def test_switched_off_by_the_environment(slow_kernel, monkeypatch):
    monkeypatch.setenv("MBKIN_NUMBA", "0")
    _kernels.prefetch("slow")
    assert "slow" not in _kernels._warming
    assert _kernels.compiled("slow", work=10 ** 9) is None
    _kernels._cache.pop("slow", None)


def test_a_fresh_process_loads_a_robot_without_importing_numba_first():
    # load_robot starts the background thread; the first small motion does not wait for it
    code = ("import mbkin, numpy as np; from mbkin import _kernels; r = mbkin.load_robot('panda'); "
            "th = _kernels._warming.get('tree'); "
            "mo = r.motion(r.q0, np.zeros(r.nv)); "
            "print(th is not None, mo.bodies.position.shape)")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [os.path.dirname(os.path.dirname(mbkin.__file__)), os.environ.get("PYTHONPATH", "")]))
    env.pop("MBKIN_NUMBA", None)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                         check=True, timeout=120).stdout.split()
    assert out[0] == "True" and out[1:] == ["(9,", "3)"]
