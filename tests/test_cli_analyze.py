"""``mbkin analyze``: CSV columns and units, the PNG plot, the summary, and one-line errors."""

from __future__ import annotations

import csv
import math
import subprocess
import sys
import warnings

import numpy as np
import pytest

from mbkin.cli import main


def _read_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], np.array(rows[1:], dtype=float)


def test_csv_has_labelled_columns_with_units_and_the_right_motion(tmp_path, capsys):
    out = tmp_path / "fourbar.csv"
    assert main(["analyze", "fourbar", "--duration", "0.5", "--steps", "50", "--csv", str(out)]) == 0
    captured = capsys.readouterr()
    assert "wrote" in captured.out and "redundant" in captured.err
    head, data = _read_csv(out)
    assert data.shape == (51, len(head))
    col = {h: data[:, i] for i, h in enumerate(head)}
    assert head[0] == "t [s]"
    np.testing.assert_allclose(col["t [s]"], np.linspace(0, 0.5, 51), atol=1e-15)
    for name in ("coupler_point", "crank_pin", "rocker_pin", "crank.origin", "rocker.origin"):
        for label in ("x [m]", "vy [m/s]", "az [m/s^2]", "jerk_x [m/s^3]", "snap_z [m/s^4]"):
            assert f"{name}.{label}" in col
    for label in ("crank.e0 [-]", "coupler.wz [rad/s]", "coupler.dwz [rad/s^2]",
                  "coupler.d2wz [rad/s^3]", "rocker.d3wz [rad/s^4]"):
        assert label in col
    # the crank pin turns on a circle of 0.1 m at 2 pi rad/s: |r| = 0.1, |v| = 0.2 pi,
    # |a| = 0.1 (2 pi)^2, |jerk| = 0.1 (2 pi)^3, |snap| = 0.1 (2 pi)^4
    w = 2 * math.pi
    for tag, mag in (("", 0.1), ("v", 0.1 * w), ("a", 0.1 * w**2), ("jerk_", 0.1 * w**3),
                     ("snap_", 0.1 * w**4)):
        unit = {"": "m", "v": "m/s", "a": "m/s^2", "jerk_": "m/s^3", "snap_": "m/s^4"}[tag]
        vec = np.stack([col[f"crank_pin.{tag}{a} [{unit}]"] for a in "xyz"], axis=1)
        np.testing.assert_allclose(np.linalg.norm(vec, axis=1), mag, rtol=1e-10)
    # crank angle 30 deg + 2 pi t, from its Euler parameters (rotation about z)
    ang = 2 * np.arctan2(col["crank.e3 [-]"], col["crank.e0 [-]"])
    np.testing.assert_allclose(np.unwrap(ang), math.radians(30) + w * col["t [s]"], atol=1e-10)
    np.testing.assert_allclose(col["coupler.wx [rad/s]"], 0.0, atol=1e-10)


def test_plot_is_a_png_of_five_panels(tmp_path, capsys):
    import matplotlib.image as mpimg

    out = tmp_path / "p.png"
    assert main(["analyze", "slider_crank", "--steps", "40", "--plot", str(out),
                 "--point", "rod_middle"]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    img = mpimg.imread(out)
    assert img.shape[0] > img.shape[1] > 500   # 5 stacked panels: taller than wide
    assert "rod_middle" in capsys.readouterr().out


def test_summary_without_outputs(capsys):
    assert main(["analyze", "rssr", "--steps", "20", "--order", "2"]) == 0
    text = capsys.readouterr().out
    assert "rssr" in text and "|a| [m/s^2]" in text and "|jerk|" not in text
    assert "rocker_pin" in text and "max |Phi|" in text
    # rocker pin: at 0.25 m from the rocker axis through (0.35, 0.05, 0.12)
    line = next(s for s in text.splitlines() if s.strip().startswith("rocker_pin"))
    r = float(line.split()[1])
    assert 0.25 - 1e-9 <= r <= np.linalg.norm([0.35, 0.05, 0.12]) + 0.25 + 1e-9


@pytest.mark.parametrize("argv, match", [
    (["analyze", "no_such_model"], "no such file"),
    (["analyze", "fourbar", "--steps", "0"], "--steps"),
    (["analyze", "fourbar", "--duration", "-1"], "--duration"),
    (["analyze", "fourbar", "--point", "nowhere"], "--point: unknown point 'nowhere'"),
    (["analyze", "fourbar", "--csv", "/no/such/dir/x.csv"], "--csv: directory"),
])
def test_user_mistakes_print_one_line_and_exit_2(argv, match, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and match in err[0] and err[0].startswith("mbkin analyze: error:")


def test_bad_toml_names_the_file(tmp_path, capsys):
    p = tmp_path / "broken.toml"
    p.write_text("[[body]\nname = 'x'\n")
    assert main(["analyze", str(p)]) == 2
    err = capsys.readouterr().err
    assert "broken.toml" in err and "invalid TOML" in err and "line 1" in err


def test_python_dash_m_runs_the_same_program(tmp_path):
    out = tmp_path / "b.csv"
    r = subprocess.run([sys.executable, "-m", "mbkin", "analyze", "bennett", "--steps", "8",
                        "--order", "1", "--csv", str(out)], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stderr
    head, data = _read_csv(out)
    assert data.shape == (9, len(head)) and "link2_mid.vx [m/s]" in head
    assert "link2_mid.ax [m/s^2]" not in head


@pytest.mark.parametrize("args, match", [
    (["--csv", "{dir}"], "--csv: '{dir}' is a directory"),
    (["--plot", "{dir}"], "--plot: '{dir}' is a directory"),
    (["--plot", "{dir}/x.pdfx"], "--plot: expected a file name ending in one of"),
    (["--plot", "{dir}/out"], "(no extension)"),
    (["--duration", "inf"], "--duration: expected a time 1e-09 .. 1e+12 s, got inf"),
    (["--duration", "nan"], "--duration: expected a time 1e-09 .. 1e+12 s"),
    (["--steps", "-3"], "--steps: expected an integer 1 .. 10000000, got -3"),
    (["--steps", "1e11"], "--steps: expected an integer 1 .. 10000000, got 1e11 (too large"),
])
def test_bad_options_are_refused_before_the_analysis(args, match, tmp_path, capsys):
    # before: tracebacks (IsADirectoryError, matplotlib's unsupported format), a numpy
    # RuntimeWarning for inf, or "wrote out" while matplotlib wrote out.png
    argv = ["analyze", "fourbar", "--steps", "4"] + [a.format(dir=tmp_path) for a in args]
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("mbkin analyze: error:")
    assert match.format(dir=tmp_path) in err[0]
    assert [w for w in rec if not issubclass(w.category, DeprecationWarning)] == []
    assert list(tmp_path.iterdir()) == []          # nothing written (no out.png either)


@pytest.mark.parametrize("ext, magic", [("svg", b"<?xml"), ("pdf", b"%PDF"), ("PNG", b"\x89PNG")])
def test_plot_format_follows_the_extension_and_the_exact_file_is_reported(ext, magic, tmp_path,
                                                                          capsys):
    out = tmp_path / f"plot.{ext}"
    assert main(["analyze", "rssr", "--steps", "6", "--order", "1", "--plot", str(out)]) == 0
    assert out.read_bytes()[:len(magic)] == magic
    assert [p.name for p in tmp_path.iterdir()] == [out.name]
    assert f"wrote {out}:" in capsys.readouterr().out


def test_model_file_mistakes_are_one_line_errors(tmp_path, capsys):
    from mbkin.models import model_path

    empty = tmp_path / "empty.toml"
    empty.write_text("")
    for target, match in ((str(model_path("fourbar").with_suffix(".xml")), "load_robot(path)"),
                          (str(empty), "empty.toml: no bodies")):
        assert main(["analyze", target]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and match in err[0], err


def test_progress_bar_when_asked(capsys):
    # the CLI's tqdm bar: shown when forced, hidden when stderr is not a terminal
    from mbkin import analyze, load_mechanism
    from mbkin.commands.analyze import ProgressBar

    m = load_mechanism("rssr")
    bar = ProgressBar(show=True)
    analyze(m, np.linspace(0.0, 0.1, 5), order=1, progress=bar)
    bar.close()
    assert "mbkin analyze" in capsys.readouterr().err
    bar = ProgressBar()                                # not a terminal: no bar
    analyze(m, np.linspace(0.0, 0.1, 5), order=1, progress=bar)
    bar.close()
    assert "mbkin analyze" not in capsys.readouterr().err
