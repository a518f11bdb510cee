"""mbkin._files.atomic_write: the old file survives a failed write, and no partial file is left."""

import os
import stat

import pytest

from mbkin._files import atomic_write


def _leftovers(folder, name):
    return [f for f in os.listdir(folder) if f != name]


def test_complete_write_replaces_the_file(tmp_path):
    target = tmp_path / "out.csv"
    target.write_text("old\n")
    with atomic_write(target) as f:
        f.write("new\n")
    assert target.read_text() == "new\n"
    assert _leftovers(tmp_path, "out.csv") == []
    # permissions as a plain open() gives them (not mkstemp's 0600)
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(target.stat().st_mode) == 0o666 & ~umask


@pytest.mark.parametrize("exc", [RuntimeError, KeyboardInterrupt])
def test_interrupted_write_keeps_the_old_file(tmp_path, exc):
    target = tmp_path / "out.html"
    target.write_text("old content")
    with pytest.raises(exc), atomic_write(target) as f:
        f.write("half of the new")
        raise exc()
    assert target.read_text() == "old content"
    assert _leftovers(tmp_path, "out.html") == []


def test_failed_first_write_leaves_nothing(tmp_path):
    target = tmp_path / "plot.png"
    with pytest.raises(ValueError), atomic_write(target, "wb") as f:
        f.write(b"\x89PNG")
        raise ValueError("renderer failed")
    assert os.listdir(tmp_path) == []


def test_binary_mode_and_bad_mode(tmp_path):
    target = tmp_path / "b.bin"
    with atomic_write(target, "wb") as f:
        f.write(bytes(range(256)))
    assert target.read_bytes() == bytes(range(256))
    with pytest.raises(ValueError, match="mode"), atomic_write(target, "a"):
        pass
