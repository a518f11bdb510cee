"""The real ``python -m mbkin`` process: exit statuses, and interrupts leaving no partial file.

Subprocesses (a handful): the exit status of ``python -m mbkin`` itself (a
``main()`` without ``sys.exit`` would return 0 for every failure), and SIGINT /
SIGTERM sent to ``mbkin analyze --csv F`` while F's temporary file is being written:
the process exits 130, the F that was there is unchanged and no temporary file is left.
"""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    return env


def _mbkin(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "mbkin", *args], capture_output=True, text=True,
                          env=_env(), timeout=timeout)


def test_process_exit_statuses(tmp_path):
    # 2: a user mistake, one line on stderr, nothing on stdout
    r = _mbkin("verify", "no_such_robot")
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr.count("\n") == 1 and "no_such_robot" in r.stderr
    r = _mbkin("analyze", "fourbar", "--steps", "1e11")
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "--steps" in r.stderr
    r = _mbkin("analyze", "fourbar", "--frobnicate")
    assert r.returncode == 2 and r.stderr.count("\n") == 1
    # 0: success
    r = _mbkin("analyze", "fourbar", "--steps", "2")
    assert r.returncode == 0, r.stderr
    # 1: a failed verification (a tolerance nobody meets, through the environment hook)
    code = ("import sys; from mbkin.robot import reference; "
            "reference.TOLERANCES['snap'] = 1e-300; from mbkin.cli import main; "
            "sys.exit(main(['verify', 'double_pendulum', '--samples', '2']))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=_env(),
                       timeout=300)
    assert r.returncode == 1 and "FAIL" in r.stdout, r.stderr


def _wide_model(path, n_points=400):
    """A one-body model with many named points: a short analysis, a long CSV write."""
    pts = "".join(f'[[point]]\nname = "p{k}"\nbody = "link"\nposition = [{0.001 * k}, 0.1, 0.0]\n'
                  for k in range(n_points))
    path.write_text('''name = "wide"
[[body]]
name = "link"
[[joint]]
name = "A"
type = "revolute"
body_i = "ground"
point_i = [0.0, 0.0, 0.0]
axis_i = [0.0, 0.0, 1.0]
body_j = "link"
point_j = [0.0, 0.0, 0.0]
axis_j = [0.0, 0.0, 1.0]
[[driver]]
joint = "A"
polynomial = [0.0, 1.0, 0.1, 0.01, 0.001]
''' + pts)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_interrupt_mid_write_keeps_the_old_file(tmp_path, sig):
    model = tmp_path / "wide.toml"
    _wide_model(model)
    out = tmp_path / "out.csv"
    old = b"the file that was there\n" * 1000
    out.write_bytes(old)
    proc = subprocess.Popen([sys.executable, "-m", "mbkin", "analyze", str(model), "--steps",
                             "400", "--csv", str(out)], env=_env(), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 600
        part = []
        while time.monotonic() < deadline and proc.poll() is None:
            part = [p for p in tmp_path.iterdir() if p.name.endswith(".part")]
            if part and part[0].stat().st_size > 0:   # the write has begun
                break
            time.sleep(0.002)
        assert part and proc.poll() is None, "the run ended before its CSV was being written"
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130, err
    assert "interrupted" in err and "Traceback" not in err, err
    assert out.read_bytes() == old
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.csv", "wide.toml"]


def test_interrupt_before_the_write_keeps_the_old_file(tmp_path):
    model = tmp_path / "wide.toml"
    _wide_model(model, 2)
    out = tmp_path / "out.csv"
    out.write_text("old\n")
    proc = subprocess.Popen([sys.executable, "-m", "mbkin", "analyze", str(model), "--steps",
                             "1000000", "--csv", str(out)], env=_env(), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        time.sleep(3.0)   # importing, assembling, analysing: a million steps take minutes
        assert proc.poll() is None
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130 and "Traceback" not in err, err
    assert out.read_text() == "old\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.csv", "wide.toml"]


def test_closed_stdout_is_quiet_exit_141():
    # `mbkin verify | head`: the reader has gone; no traceback, no "Broken pipe" line
    import subprocess as sp

    proc = sp.Popen([sys.executable, "-m", "mbkin", "verify", "double_pendulum", "--samples", "2"],
                    stdout=sp.PIPE, stderr=sp.PIPE)
    proc.stdout.close()             # the reader is gone before the first line
    err = proc.stderr.read().decode()
    code = proc.wait(timeout=120)
    assert code == 141, err
    assert "Traceback" not in err and "Broken pipe" not in err and "error" not in err
    assert "Exception ignored" not in err


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_signal_surfacing_as_another_error_exits_130(monkeypatch, capsys, sig):
    # a KeyboardInterrupt landing inside an import turns into another error (numba half
    # imported: "module 'numba' has no attribute 'core'", exit 1 with a traceback before)
    from mbkin import cli
    from mbkin.commands import verify

    def run(args):
        try:
            os.kill(os.getpid(), sig)
            time.sleep(5)
        except KeyboardInterrupt:
            raise AttributeError("module 'numba' has no attribute 'core'") from None

    monkeypatch.setattr(verify, "run", run)
    monkeypatch.setattr(cli, "_signalled", [])
    assert cli.main(["verify"]) == 130
    err = capsys.readouterr().err
    assert err == "mbkin verify: interrupted\n"


def test_error_without_a_signal_still_raises(monkeypatch):
    from mbkin import cli
    from mbkin.commands import verify

    def run(args):
        raise AttributeError("a bug")

    monkeypatch.setattr(verify, "run", run)
    monkeypatch.setattr(cli, "_signalled", [])
    with pytest.raises(AttributeError, match="a bug"):
        cli.main(["verify"])


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_signal_while_mbkin_loads_is_quiet(sig):
    # Ctrl-C in the first fraction of a second of `python -m mbkin` (numpy loading) printed
    # Python's KeyboardInterrupt traceback; the command line's startup handler exits 130
    code = ("import sys; sys.orig_argv = [sys.executable, '-m', 'mbkin', 'verify']\n"
            "import os, signal, time, mbkin\n"
            f"os.kill(os.getpid(), {int(sig)}); time.sleep(30)\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=_env(),
                       timeout=120)
    assert r.returncode == 130 and r.stderr == "mbkin: interrupted\n", r.stderr


def test_library_import_leaves_signals_alone():
    code = "import signal, mbkin; print(signal.getsignal(signal.SIGINT) is signal.default_int_handler)"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=_env(),
                       timeout=120)
    assert r.stdout.strip() == "True", r.stderr
