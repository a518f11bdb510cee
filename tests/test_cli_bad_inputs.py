"""Table-driven bad command lines (issue 14), run in-process through ``mbkin.cli.main``.

Each case asserts exit 2, exactly one line on stderr that starts with ``mbkin`` and names
the option or argument at fault, and no traceback; nothing is written. (The real process
is checked by tests/test_cli_signals.py.)
"""

import pytest

from mbkin.cli import main

HUGE = "1" + "0" * 400

COUNT_BAD = ["0", "-1", "1e11", "100000000000", "2.5", "many", "nan", "inf", "", HUGE, "0x10",
             "1e400"]

CASES = []
for v in COUNT_BAD:
    CASES.append((["analyze", "fourbar", "--steps", v], "--steps"))
    CASES.append((["verify", "double_pendulum", "--samples", v], "--samples"))
    CASES.append((["bench", "--samples", v], "--samples"))
    CASES.append((["bench", "--sizes", "10", v], "--sizes"))
    CASES.append((["bench", "--repeat", v], "--repeat"))
    CASES.append((["bench", "--memory-samples", v], "--memory-samples"))
for v in ["-1", "x", "1.5", HUGE, "nan"]:
    CASES.append((["verify", "double_pendulum", "--seed", v], "--seed"))
    CASES.append((["point", "double_pendulum", "link1", "--seed", v], "--seed"))
for v in ["nan", "inf", "-inf", "x", HUGE + ".0e400"]:
    CASES.append((["point", "double_pendulum", "link1", "--offset", "0", v, "0"], "--offset"))
for v in ["nan", "inf", "0", "-1", "x"]:
    CASES.append((["analyze", "fourbar", "--duration", v], "--duration"))
for v in ["5", "-1", "x", "4.0"]:
    CASES.append((["analyze", "fourbar", "--order", v], "--order"))
CASES += [
    (["analyze", "no_such_model"], "no_such_model"),
    (["analyze", "fourbar", "--point", "nowhere"], "--point"),
    (["analyze", "fourbar", "--plot", "out.unknownext"], "--plot"),
    (["analyze", "fourbar", "--csv", "/"], "--csv"),
    (["analyze", "fourbar", "--csv", "/no/such/dir/out.csv"], "--csv"),
    (["analyze", "stewart", "--steps", "9000000"], "--steps"),
    (["analyze", "models/fourbar.xml"], "fourbar.xml"),
    (["verify", "no_such_robot"], "no_such_robot"),
    (["verify", "/no/such/file.urdf"], "file.urdf"),
    (["point", "no_such_robot", "x"], "no_such_robot"),
    (["point", "double_pendulum", "no_such_frame"], "no_such_frame"),
    (["point", "double_pendulum"], "frame"),
    (["verify", "double_pendulum", "--frobnicate"], "--frobnicate"),
    (["frobnicate"], "frobnicate"),
    (["bench", "no_such_robot"], "no_such_robot"),
    (["bench", "--only", "nothing"], "--only"),
    # second fuzz (issue 14)
    (["analyze", "fourbar", "--csv", ""], "--csv"),          # was: exit 0, nothing written
    (["analyze", "fourbar", "--plot", ""], "--plot"),
    (["analyze", "fourbar", "--point", ""], "--point"),      # was: the default point, exit 0
    (["analyze", "fourbar", "--duration", "1e300"], "--duration"),   # was: OverflowError
    (["analyze", "fourbar", "--duration", "1e-320"], "--duration"),
    (["view", "double_pendulum", "--html", ""], "--html"),   # was: "No such file: '..x.part'"
    (["view", "double_pendulum", "--html", "x.html", "--duration", "1e300"], "--duration"),
    (["view", "double_pendulum", "--html", "x.html", "--duration", "5e-324"], "--duration"),
    (["view", "double_pendulum", "--html", "x.html", "--scale", "-1", "1", "1", "1"], "--scale"),
    (["view", "double_pendulum", "--html", "x.html", "--point", "link1", "nan", "0", "0"],
     "--point"),
    (["view", "double_pendulum", "--host", "", "--port", "0"], "--host"),
    (["view", "double_pendulum", "--host", "no.such.host.invalid", "--port", "0"], "--host"),
    (["check", "fourbar", "--time", "1e400"], "--time"),
    ([], "command"),                                          # was: the help on stdout
]


@pytest.mark.parametrize("argv, word", CASES, ids=[" ".join(a)[:60] for a, _ in CASES])
def test_bad_command_line(argv, word, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    if argv[:2] == ["analyze", "models/fourbar.xml"]:
        from mbkin.models import MODELS_DIR
        argv = ["analyze", str(MODELS_DIR / "fourbar.xml")]
    assert main(argv) == 2
    cap = capsys.readouterr()
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1, cap.err
    assert lines[0].startswith("mbkin") and "error" in lines[0], lines[0]
    assert word in lines[0], lines[0]
    assert "Traceback" not in cap.err
    assert list(tmp_path.iterdir()) == []


def test_cli_steps_bound_equals_the_model_bound():
    from mbkin.commands import analyze
    from mbkin.models import MAX_STEPS
    assert analyze.MAX_STEPS == MAX_STEPS


@pytest.mark.parametrize("text, value", [("3", 3), ("1e3", 1000), ("2.0", 2), ("100000000", 10 ** 8)])
def test_counts_written_as_floats_accepted(text, value):
    from mbkin.commands import positive_int
    assert positive_int(text) == value


def test_csv_header_quotes_names(tmp_path, capsys, monkeypatch):
    # a point named "a,b" gave a header with one column more than the rows (the TOML model
    # format refuses control characters in names; a comma or a quote is a name's right)
    import csv

    from mbkin.models import model_path

    monkeypatch.chdir(tmp_path)
    text = model_path("fourbar").read_text().replace('name = "crank_pin"', 'name = "crank,\\"pin"', 1)
    (tmp_path / "m.toml").write_text(text)
    assert main(["analyze", "m.toml", "--steps", "3", "--csv", "out.csv"]) == 0
    rows = list(csv.reader(open(tmp_path / "out.csv", newline="")))
    assert len(rows) == 5 and {len(r) for r in rows} == {len(rows[0])}
    assert any(c.startswith('crank,"pin.') for c in rows[0]), rows[0]


# --- outputs that are not regular files (issue 14's second fuzz: as root, `--csv /dev/stdout`
# replaced the /dev/stdout link by a regular file) ----------------------------------------------

def test_output_through_a_link_to_a_device_writes_to_it(tmp_path):
    from mbkin._files import atomic_write

    link = tmp_path / "out.csv"
    link.symlink_to("/dev/null")
    with atomic_write(link) as f:
        f.write("x")
    assert link.is_symlink() and str(link.readlink()) == "/dev/null"
    assert [p.name for p in tmp_path.iterdir()] == ["out.csv"]


def test_output_through_a_link_to_a_file_replaces_the_file(tmp_path):
    from mbkin._files import atomic_write

    real = tmp_path / "real.csv"
    real.write_text("old")
    link = tmp_path / "link.csv"
    link.symlink_to(real)
    with atomic_write(link) as f:
        f.write("new")
    assert link.is_symlink() and real.read_text() == "new"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link.csv", "real.csv"]


def test_cli_csv_to_a_stream(tmp_path):
    # a link to /proc/self/fd/1 (never /dev/stdout itself: the code before this fix replaced it
    # by a regular file when run as root); stdout a pipe, as in `mbkin analyze ... | head`
    import os
    import subprocess
    import sys
    from pathlib import Path

    link = tmp_path / "stdout.csv"
    link.symlink_to("/proc/self/fd/1")
    root = str(Path(__file__).resolve().parent.parent)
    env = dict(os.environ, PYTHONPATH=root + os.pathsep + os.environ.get("PYTHONPATH", ""))
    r = subprocess.run([sys.executable, "-m", "mbkin", "analyze", "fourbar", "--steps", "2",
                        "--csv", str(link)], capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("t [s],") and len(r.stdout.splitlines()) == 5, r.stdout[:200]
    assert link.is_symlink() and [p.name for p in tmp_path.iterdir()] == ["stdout.csv"]
