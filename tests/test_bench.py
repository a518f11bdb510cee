"""``mbkin bench --quick`` runs and prints its tables (no timing assertions).

Besides the headers and rows, the numbers the tables print are checked for what
does not depend on the machine: every cost is finite and positive, and mbkin's
motion agrees with Pinocchio's routes (a), (b), (c) of the same samples, so the
benchmark compares like with like.
"""

from __future__ import annotations

import importlib.util
import math
import re
from pathlib import Path

import numpy as np
import pytest

from mbkin import bench
from mbkin.cli import main

HAS_EXUDYN = importlib.util.find_spec("exudyn") is not None


@pytest.fixture(scope="module")
def quick_output():
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = main(["bench", "--quick"])
    return code, buf.getvalue()


def _section(text, number):
    start = text.index(f"== {number}.")
    end = text.find("\n== ", start + 1)
    return text[start:] if end < 0 else text[start:end]


def _rows(section, first_words):
    lines = section.splitlines()
    return [ln.split() for ln in lines if ln.split() and ln.split()[0] in first_words]


def test_quick_exits_zero_and_prints_header(quick_output):
    code, out = quick_output
    assert code == 0
    assert re.search(r"^machine: .+ \d+ logical cores", out, re.M)
    versions = re.search(r"^versions: (.+)$", out, re.M).group(1)
    for lib in ("python", "mbkin", "numpy", "scipy", "pin", "exudyn"):
        assert f"{lib} " in versions
    bw = float(re.search(r"write bandwidth \(ndarray.fill\): ([0-9.]+) GB/s", out).group(1))
    assert bw > 0.0


def test_quick_trajectory_table(quick_output):
    _, out = quick_output
    sec = _section(out, 1)
    for col in ("robot", "nb", "mbkin o4", "pin (a)", "pin (b)", "pin (c)", "mbkin/(a)",
                "mbkin/(b)", "mbkin/(c)", "|d| v,a", "|d| jerk", "rel snap"):
        assert col in sec
    rows = {r[0]: r for r in _rows(sec, ("panda", "talos"))}
    assert set(rows) == {"panda", "talos"}
    assert int(rows["panda"][1]) == 9 and int(rows["talos"][1]) == 33   # bodies
    for r in rows.values():
        costs = [float(x) for x in r[3:10]]   # ns per body-sample and ratios
        assert all(math.isfinite(c) and c > 0.0 for c in costs)
        # the ratio columns are the cost columns divided
        assert float(r[7]) == pytest.approx(float(r[3]) / float(r[4]), rel=2e-2)
        err_va, err_jerk, err_snap = (float(x) for x in r[10:13])
        assert err_va < 1e-10          # velocity, acceleration vs route (a)
        assert err_jerk < 1e-9         # jerk vs route (b), analytic
        assert err_snap < 1e-4         # snap vs route (c), central difference (h = 1e-3)


def test_quick_assembly_table(quick_output):
    _, out = quick_output
    sec = _section(out, 2)
    for col in ("topology", "joint", "jacobian", "rhs o2", "rhs o4", "newton", "exu jac",
                "exu newton"):
        assert col in sec
    rows = [r for r in _rows(sec, ("chain", "tree")) if r[2].isdigit()]   # not the flatness lines
    got = {(r[0], r[1], int(r[2])) for r in rows}
    assert got == {(t, j, n) for t in ("chain", "tree") for j in ("revolute", "spherical")
                   for n in (10, 100)}
    for r in rows:
        mb = [float(x) for x in r[3:6]]
        assert all(math.isfinite(c) and c > 0.0 for c in mb)
        if r[1] == "revolute":
            # a difference of two timings (assemble max_iter=2 minus 1): it prints as 0.00
            # when the machine's load noise exceeds a step (n = 10), never below 0
            assert math.isfinite(float(r[6])) and float(r[6]) >= 0.0
        else:
            assert r[6] == "—"
        if HAS_EXUDYN:
            assert float(r[7]) > 0.0 and float(r[8]) > 0.0
        else:
            assert r[7] == "—"
    assert ("exudyn: not installed" in sec) == (not HAS_EXUDYN)
    assert "flatness" in sec


def test_quick_memory_table(quick_output):
    _, out = quick_output
    sec = _section(out, 3)
    assert "talos (33 bodies), 2000 samples" in sec
    for col in ("peak RSS above start", "traced peak / call", "results / chunk", "ns/body-sample"):
        assert col in sec
    total = float(re.search(r"\s([0-9.]+) GiB\s+[0-9.]+ s", sec).group(1))
    assert total == pytest.approx(2000 * 33 * bench.BYTES_PER_BODY_SAMPLE / 2**30, abs=0.006)


def test_quick_compare_section(quick_output):
    # section 4: the C++ anchor (or the one line saying why not), latency, threads, four-bar
    _, out = quick_output
    sec = out[out.index("== 4.1 "):out.index("== 5. ")]   # four tables
    for title in ("4.1 mbkin vs C++ Pinocchio", "4.2 latency", "4.3 threads", "4.4 closed loop"):
        assert f"== {title}" in sec
    from mbkin.bench import cpp

    if cpp.unavailable() is None:
        table = sec[:sec.index("== 4.2 ")]
        rows = _rows(table, ("panda", "talos"))
        va = [float(r[5]) for r in rows]   # robot nb T o2 o4 | C++ v+a, C++ jerk | 3 ratios
        assert len(va) == 2 and all(x > 0 and math.isfinite(x) for x in va)
    else:
        assert f"C++ anchor (linked) skipped: {cpp.unavailable()}" in sec


def test_mechanisms_match_exudyn_systems():
    # the two sides of the assembly table hold the same bodies and joints:
    # Exudyn's algebraic equations = mbkin's constraint rows + one EP norm row per body
    m = bench.build_mechanism(7, "revolute", tree=True)
    q = m.q0()
    assert np.abs(m.residual(q)).max() < 1e-14    # the initial poses close every joint
    assert m.n_constraints == 5 * 7
    if HAS_EXUDYN:
        import exudyn as exu

        _, mbs = bench.build_exudyn(7, "revolute", tree=True)
        solver = exu.MainSolverStatic()
        solver.InitializeSolver(mbs, bench.exudyn_settings())
        assert solver.GetAEsize() == m.n_constraints + 7
        assert solver.GetODE2size() == 7 * 7


def test_best_time_and_table_format():
    t = bench.best_time(lambda: sum(range(100)), repeat=2)
    assert 0.0 < t < 1.0
    text = bench.format_table(["a", "bb"], [["x", 1.5], ["yy", 10]])
    lines = text.splitlines()
    assert lines[0] == "a    bb" and lines[2] == "x   1.5" and lines[3] == "yy   10"


def test_bad_sizes_exit_two(capsys):
    assert main(["bench", "--quick", "--sizes", "0"]) == 2


def test_unknown_robot_exits_two_before_measuring(capsys):
    assert main(["bench", "no_such_robot_xyz", "--quick"]) == 2
    captured = capsys.readouterr()
    assert "no_such_robot_xyz" in captured.err
    assert "machine:" not in captured.out


@pytest.mark.skipif(not HAS_EXUDYN, reason="exudyn not installed (pip install 'mbkin[bench]')")
def test_exudyn_part_writes_nothing_into_the_working_directory(tmp_path, monkeypatch):
    # Exudyn's default is to write solution/coordinatesSolution.txt relative to the cwd
    monkeypatch.chdir(tmp_path)
    rows = bench.assembly_bench((5,), repeat=1, exudyn=True, trees=False)
    assert [r["n"] for r in rows] == [5, 5]
    assert all(r["exu_jacobian"] > 0.0 and r["exu_newton"] > 0.0 for r in rows)
    ss = bench.exudyn_settings()
    assert not ss.solution.file.write and not ss.solution.sensors.active
    assert not ss.solution.restart.write
    for name in (ss.solution.file.name, ss.solution.restart.name,
                 ss.solution.solverInformationFileName):
        assert Path(name).is_absolute() and not Path(name).is_relative_to(tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def test_jerk_and_snap_routes_are_the_reference():
    # the bench's Pinocchio jerk/snap routes are mbkin.robot.reference: same numbers as
    # reference.reference() on frames at the joint origins
    import pinocchio as pin

    from mbkin.robot import load_robot, reference

    robot = load_robot("double_pendulum")
    model, data = robot.model, robot.model.createData()
    q, v, a, j, s = bench.random_trajectory(model, 2, np.random.default_rng(4))
    jb = bench.pin_route_b(model, data, q, v, a, j)
    sc = bench.pin_route_c(model, data, q, v, a, j, s)
    pts = reference.Points(model, [(k, pin.SE3.Identity()) for k in range(1, model.njoints)])
    for i in range(2):
        ref = reference.reference(pts, q[i], v[i], a[i], j[i], s[i])
        assert np.abs(jb[i] - ref["jerk"]).max() < 1e-12
        assert np.abs(sc[i] - ref["snap"]).max() < 1e-12
    # and mbkin agrees with them (analytic jerk; Richardson snap, h = 2e-3)
    err = bench.agreement(robot.motion(q, v, a, j, s).bodies, *bench.pin_route_a(model, data, q, v, a),
                          jb, sc)
    assert err["v,a"] < 1e-12 and err["jerk"] < 1e-11 and err["snap"] < 1e-6


def test_quick_closure_section(quick_output):
    # section 7: Closure.complete to snap on the shipped leg, microseconds per sample
    _, out = quick_output
    sec = _section(out, 7)
    assert "Closure.complete" in sec
    row = next(ln.split() for ln in sec.splitlines() if ln.startswith("cassie_leg"))
    rows, passive, order, samples, us = (int(row[4]), int(row[5]), int(row[6]), int(row[7]),
                                         float(row[8]))
    assert (rows, passive, order, samples) == (14, 7, 4, 200)
    assert math.isfinite(us) and us > 0.0


def test_quick_mobility_section(quick_output):
    # section 6: mbkin.mobility on chains of 10 and 83 four-bars, first / warm / numpy, Exudyn
    _, out = quick_output
    sec = _section(out, 6)
    rows = {r[0]: r for r in _rows(sec, {"10", "83"})}
    assert set(rows) == {"10", "83"}
    for loops, r in rows.items():
        n = int(loops)
        assert (int(r[1]), int(r[2])) == (6 * (2 * n + 1), 3 * n + 1)   # coordinates, joints
        assert r[9] == f"1/0/{3 * n}"                                     # dof/undriven/redundant
        times = [float(v) for v in r[3:9]]                                # s and µs/joint, 3 runs
        assert all(math.isfinite(v) and v > 0.0 for v in times)
        for k in (0, 2, 4):
            assert math.isclose(times[k + 1], times[k] / (3 * n + 1) * 1e6, rel_tol=0.01, abs_tol=0.1)
    if HAS_EXUDYN:
        assert rows["10"][11] == "1/-/30" and float(rows["10"][10]) > 0.0
    assert rows["83"][10:] == ["-", "-"]
