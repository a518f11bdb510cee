"""The C++ Pinocchio anchor of mbkin bench: it builds against the pin wheel, runs, and computes
the same motion as mbkin (velocity, acceleration and jerk of every joint, to 1e-12)."""

import os
import shutil

import numpy as np
import pytest

import mbkin
from mbkin.bench import cpp
from mbkin.robot import reference as _pinref

NO_COMPILER = cpp._compiler() is None


@pytest.fixture(scope="session")
def anchor_exe():
    """The linked build, compiled once per test session (~20 s of CPU) into the session's
    temporary cache (conftest sets ``MBKIN_CACHE_DIR``; ``mbkin bench --quick`` reuses it)."""
    if NO_COMPILER:
        pytest.skip("no C++ compiler ($CXX, g++, clang++, c++): the anchor cannot be built here")
    assert cpp.cache_dir().parent != cpp.Path.home() / ".cache" / "mbkin"   # never the user's
    return cpp.build("linked")   # any other missing piece fails, with its reason


def _scaled_err(got, want):
    return np.abs(got - want).max() / max(1.0, np.abs(want).max())


@pytest.mark.parametrize("name", ["panda", "talos"])
def test_anchor_agrees_with_mbkin(anchor_exe, name):
    robot = mbkin.load_robot(name)
    rng = np.random.default_rng(7)
    q, v, a, j, _ = _pinref.random_state(robot.model, rng, batch=(12,))
    res = cpp.run(anchor_exe, robot.model, q, v, a, j, repeat=1, dump=5)
    nb = len(robot.bodies)
    assert (res["samples"], res["nb"], res["nq"], res["nv"]) == (12, nb, robot.nq, robot.nv)
    for key in ("va_ns", "jerk_ns", "va_seconds", "jerk_seconds"):
        assert np.isfinite(res[key]) and res[key] > 0
    b = robot.motion(q[:5], v[:5], a[:5], j[:5]).bodies
    vel, w = b.linear[..., 0, :], b.angular[..., 0, :]          # (5, nb, 3) world
    acc, wd = b.linear[..., 1, :], b.angular[..., 1, :]
    jerk, wdd = b.linear[..., 2, :], b.angular[..., 2, :]
    assert res["velocity"].shape == (5, nb, 6)
    assert _scaled_err(res["velocity"][..., :3], vel) < 1e-12
    assert _scaled_err(res["velocity"][..., 3:], w) < 1e-12
    assert _scaled_err(res["acceleration"][..., :3], acc) < 1e-12
    assert _scaled_err(res["acceleration"][..., 3:], wd) < 1e-12
    # jerk route: Pinocchio's LWA acceleration derivatives give b = a_s' - w_dot x v (the origin
    # held fixed), so the classical jerk is b + 2 w_dot x v + w x c (mbkin.bench's conversion)
    jb = res["jerk"]
    assert _scaled_err(jb[..., :3] + 2 * np.cross(wd, vel) + np.cross(w, acc), jerk) < 1e-12
    assert _scaled_err(jb[..., 3:], wdd) < 1e-12


def test_build_is_cached_and_atomic(anchor_exe):
    folder = anchor_exe.parent
    before = anchor_exe.stat().st_mtime_ns
    again = cpp.build("linked", cache=folder)
    assert again == anchor_exe and again.stat().st_mtime_ns == before
    assert [p.name for p in folder.iterdir() if p.name.startswith(".")] == []   # no temporary left


def test_cache_dir_is_per_user_never_cwd(monkeypatch, tmp_path):
    monkeypatch.delenv("MBKIN_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cpp.cache_dir() == tmp_path / "xdg" / "mbkin" / "anchor"
    monkeypatch.delenv("XDG_CACHE_HOME")
    assert cpp.cache_dir() == cpp.Path.home() / ".cache" / "mbkin" / "anchor"
    monkeypatch.setenv("MBKIN_CACHE_DIR", str(tmp_path / "c"))
    assert cpp.cache_dir() == tmp_path / "c" / "anchor"


def test_no_compiler_gives_one_line_reason(monkeypatch):
    monkeypatch.setenv("CXX", "")
    monkeypatch.setattr(shutil, "which", lambda name: None)
    reason = cpp.unavailable()
    assert reason.startswith("no C++ compiler") and "\n" not in reason
    with pytest.raises(RuntimeError, match="no C\\+\\+ compiler"):
        cpp.build("linked", cache=os.devnull)


def test_missing_eigen_gives_one_line_reason(monkeypatch):
    monkeypatch.setattr(cpp, "_eigen_include", lambda prefix: None)
    if NO_COMPILER:
        pytest.skip("no C++ compiler: the compiler's reason comes first")
    reason = cpp.unavailable()
    assert "Eigen headers not found" in reason and "cmeel-eigen" in reason and "\n" not in reason


def test_bad_variant():
    with pytest.raises(ValueError, match="variant"):
        cpp.build("debug")


def test_failing_run_raises(anchor_exe, tmp_path):
    robot = mbkin.load_robot("panda")
    q = np.zeros((3, robot.nq))
    with pytest.raises(RuntimeError, match="anchor exited with 1: anchor: cannot read"):
        # one sample too few in the file: the program refuses to read past its end
        cpp.run(anchor_exe, robot.model, q, np.zeros((3, robot.nv)), np.zeros((3, robot.nv)),
                np.zeros((2, robot.nv)))


# --- the side-by-side tables (mbkin.bench.compare): their numbers are checked, never timed ---

def test_numpy_floor_jacobian_matches_finite_differences():
    from mbkin.bench import closed_loop

    rng = np.random.default_rng(2)
    q = mbkin.load_mechanism("fourbar").q0() + 1e-2 * rng.standard_normal(21)
    _, J = closed_loop._fourbar_system(q, 0.3)
    h, Jn = 1e-6, np.empty_like(J)
    for k in range(21):
        e = np.zeros(21)
        e[k] = h
        Jn[:, k] = (closed_loop._fourbar_system(q + e, 0.3)[0] - closed_loop._fourbar_system(q - e, 0.3)[0]) / (2 * h)
    assert np.abs(Jn - J).max() < 1e-8


def test_numpy_floor_and_mbkin_follow_freudenstein():
    import warnings

    from mbkin.bench import closed_loop

    m = mbkin.load_mechanism("fourbar")
    times = np.linspace(0.0, 1.0, 21)[1:]
    q, its = closed_loop.numpy_fourbar(m.q0(), times)
    assert its >= len(times)   # every step moved (the crank turns)
    assert closed_loop._angle_err(closed_loop._rocker_angle_from_q(q), times) < 1e-12
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sol = mbkin.analyze(m, times, order=0)
    assert closed_loop._angle_err(closed_loop._rocker_angle_from_q(sol.q), times) < 1e-9
    # the closed form at t = 0 is the model file's initial rocker angle
    assert abs(np.degrees(closed_loop.freudenstein([0.0])[0]) - 70.54692194916343) < 1e-12


def test_exudyn_fourbar_follows_freudenstein_and_writes_nothing(tmp_path, monkeypatch):
    exu = pytest.importorskip("exudyn", reason="Exudyn is in the bench/dev extras")
    from mbkin.bench import closed_loop

    monkeypatch.chdir(tmp_path)
    was = exu.config.printToConsole
    exu.config.printToConsole = False
    try:
        solve, history = closed_loop.exudyn_fourbar(steps=20, duration=1.0, record=True)
        assert solve()
        t, theta = history()
        rows = closed_loop.fourbar_rows(steps=10, repeat=1)
    finally:
        exu.config.printToConsole = was
    sel = t > 0
    assert sel.sum() >= 20 and abs(t.max() - 1.0) < 1e-12
    assert closed_loop._angle_err(theta[sel], t[sel]) < 1e-10
    assert list(tmp_path.iterdir()) == []   # no solution/ folder, no sensor file
    by = {r["solver"]: r for r in rows}
    assert set(by) == {"mbkin analyze, order 0", "mbkin analyze, order 4",
                       "plain numpy dense Newton (floor)", "Exudyn SolveStatic (planar)"}
    assert all(r["us"] > 0 for r in rows)
    assert by["Exudyn SolveStatic (planar)"]["dtheta"] < 1e-10
    assert by["plain numpy dense Newton (floor)"]["dtheta"] < 1e-12


def test_side_by_side_rows_and_text(anchor_exe):
    from mbkin.bench import closed_loop, compare

    exes = {"linked": anchor_exe}
    res = {"builds": {"linked": str(anchor_exe)}, "skipped": {"native": "not built in tests"},
           "cpp": compare.cpp_rows("panda", samples=(30,), exes=exes, repeat=1),
           "latency": compare.latency_rows("panda", sizes=(1, 3), exe=anchor_exe, repeat=1),
           "threads": [compare.thread_rows("panda", 30, repeat=1)],
           "fourbar": closed_loop.fourbar_rows(steps=5, repeat=1, exudyn=False)}
    (row,) = res["cpp"]
    assert (row["robot"], row["nb"], row["T"], row["va_build"]) == ("panda", 9, 30, "linked")
    assert min(row["o2"], row["o4"], row["va_best"], row["jerk_best"]) > 0
    assert [r["T"] for r in res["latency"]] == [1, 3]
    assert all(r["mbkin"] > 0 and r["pin_py"] > 0 and r["cpp"] > 0 for r in res["latency"])
    th = res["threads"][0]
    assert th["threads"] >= 1 and th["one"] > 0 and th["all"] > 0
    assert abs(th["speedup"] - th["one"] / th["all"]) < 1e-12
    text = compare.side_by_side_text(res)
    assert "== mbkin vs C++ Pinocchio" in text and "== latency" in text
    assert "== threads" in text and "== closed loop" in text
    assert "C++ anchor (native) skipped: not built in tests" in text
    line = next(ln for ln in text.splitlines() if ln.startswith("panda") and " 30 " in ln)
    assert f"{row['o4'] / row['va_best']:.2f}" in line.split()


def test_the_source_ships_in_the_wheel():
    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10
        import tomli as tomllib

    root = cpp.Path(__file__).resolve().parent.parent
    cfg = tomllib.loads((root / "pyproject.toml").read_text())
    assert "anchor.cpp" in cfg["tool"]["setuptools"]["package-data"]["mbkin.bench"]
    assert cpp.SOURCE.is_file() and cpp.SOURCE.parent == root / "mbkin" / "bench"
    extras = cfg["project"]["optional-dependencies"]
    assert any(d.startswith("cmeel-eigen") for d in extras["bench"])   # the Eigen headers
    assert any(d.startswith("dask[array]") for d in extras["dask"])
