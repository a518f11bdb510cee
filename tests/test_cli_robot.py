"""``mbkin verify`` and ``mbkin point``: tables, exit codes, one-line errors."""

import numpy as np
import pytest

import mbkin
from mbkin.cli import main
from mbkin.robot import reference


def _rows(out):
    return {ln.split()[0]: ln.split() for ln in out.splitlines()
            if ln.split() and ln.split()[0] in reference.LEVELS}


def test_verify_passes_and_prints_the_table(capsys):
    assert main(["verify", "double_pendulum", "--samples", "3", "--seed", "4"]) == 0
    out = capsys.readouterr().out
    rows = _rows(out)
    assert list(rows) == list(reference.LEVELS)
    for lvl, cols in rows.items():
        worst_abs, worst_rel, tol = (float(x) for x in cols[1:4])
        assert worst_rel <= tol == reference.TOLERANCES[lvl]
        assert worst_abs >= 0.0 and cols[4] == "pass"
    assert "all orders within tolerance" in out


def test_verify_default_robot_is_panda(capsys):
    assert main(["verify", "--samples", "2"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("# mbkin verify panda: 9 bodies")


def test_verify_exits_1_when_a_tolerance_is_exceeded(capsys, monkeypatch):
    monkeypatch.setitem(reference.TOLERANCES, "snap", 1e-30)
    assert main(["verify", "double_pendulum", "--samples", "2"]) == 1
    out = capsys.readouterr().out
    assert _rows(out)["snap"][4] == "FAIL" and "FAILED" in out


def test_verify_usage_errors_are_one_line(capsys):
    assert main(["verify", "no_such_robot"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "unknown robot 'no_such_robot'" in err
    assert "Traceback" not in err
    assert main(["verify", "double_pendulum", "--samples", "0"]) == 2
    assert "--samples" in capsys.readouterr().err


def test_point_prints_the_levels_with_units(capsys):
    assert main(["point", "ur5", "tool0", "--offset", "0", "0", "0.1", "--seed", "3"]) == 0
    out = capsys.readouterr().out
    lines = [ln.split() for ln in out.splitlines()[1:]]
    assert [ln[0] for ln in lines] == list(reference.LEVELS)
    assert [ln[-1] for ln in lines] == ["[m]", "[m/s]", "[m/s^2]", "[m/s^3]", "[m/s^4]"]
    # the same numbers from the API at the same random state
    r = mbkin.load_robot("ur5")
    st = reference.random_state(r.model, np.random.default_rng(3))
    pm = r.motion(*st).point("tool0", [0, 0, 0.1])
    printed = np.array([[float(x) for x in ln[1:4]] for ln in lines])
    expect = np.vstack([pm.position, pm.derivatives])
    np.testing.assert_allclose(printed, expect, rtol=1e-9, atol=1e-12)


def test_point_unknown_frame_lists_close_names(capsys):
    assert main(["point", "ur5", "tool1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "tool0" in err


@pytest.mark.parametrize("argv", [["point", "ur5"], ["verify", "--samples", "x"]])
def test_argparse_errors_exit_2(argv, capsys):
    assert main(argv) == 2
