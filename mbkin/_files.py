"""Files that appear complete or not at all (private).

Every file mbkin writes for a user (CSV, plots, HTML, bench output) goes through
:func:`atomic_write`: the content is written to a temporary file in the target's
own folder and moved into place with :func:`os.replace` only when it is complete,
so an interrupted or failed run leaves the old file untouched and no partial file.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from typing import IO, Any

from .errors import InputError

__all__ = ["atomic_write", "check_output"]


def check_output(path: Any, name: str) -> str:
    """`path` (str or os.PathLike) as a str naming a file that can be written, checked before
    any work is done: InputError naming `name` for bytes, a directory, a missing or
    read-only folder."""
    from ._validate import as_path

    p = as_path(path, name)
    if os.path.isdir(p):
        raise InputError(f"{name}: {p!r} is a directory; expected a file name")
    if _stream(p):   # /dev/stdout, a named pipe: written in place
        if not os.access(p, os.W_OK):
            raise InputError(f"{name}: {p!r} is not writable")
        return p
    folder = os.path.dirname(os.path.realpath(p))
    if not os.path.isdir(folder):
        raise InputError(f"{name}: directory {folder!r} does not exist")
    if not os.access(folder, os.W_OK):
        raise InputError(f"{name}: directory {folder!r} is not writable")
    return p


def _stream(path: str) -> bool:
    """True when `path` is not a regular file to replace: it exists (through its links) and is
    a device, pipe or socket, or its links lead into /dev or /proc (/dev/stdout: the file
    descriptor, whatever it is open on)."""
    import stat

    p = os.path.abspath(path)
    for _ in range(40):
        if p.startswith(("/dev/", "/proc/")):
            return True
        if not os.path.islink(p):
            break
        p = os.path.normpath(os.path.join(os.path.dirname(p), os.readlink(p)))
    try:
        return not stat.S_ISREG(os.stat(path).st_mode)
    except OSError:   # nothing there (yet): a file to create
        return False


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike[str], mode: str = "w",
                 encoding: str | None = "utf-8") -> Iterator[IO[Any]]:
    """Open a temporary file beside `path`; on a clean exit it replaces `path`.

    Parameters
    ----------
    path : str or os.PathLike
        The file to create or replace.
    mode : {"w", "wb"}
        Text or binary.
    encoding : str or None
        Text encoding (ignored for ``"wb"``).

    Yields
    ------
    file object
        Write the whole content to it. If the block raises (including
        ``KeyboardInterrupt``), the temporary file is removed and `path` is
        left as it was.
    """
    if mode not in ("w", "wb"):
        raise ValueError(f"atomic_write: mode must be 'w' or 'wb', got {mode!r}")
    kw: dict[str, Any] = {} if "b" in mode else {"encoding": encoding, "newline": ""}
    if _stream(os.fspath(path)):
        # a terminal, pipe or device (/dev/stdout): no file to replace (replacing would put a
        # regular file in place of the link or device node); written as it comes
        with open(path, mode, **kw) as f:
            yield f
        return
    # through symbolic links: the file they name is replaced, the links stay
    target = os.path.realpath(os.fspath(path))
    folder = os.path.dirname(os.path.abspath(target))
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{os.path.basename(target)}.",
                               suffix=".part")
    try:
        with os.fdopen(fd, mode, **kw) as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        # mkstemp creates the file 0600; give it the permissions a plain open() would
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
