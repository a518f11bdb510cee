r"""The C++ Pinocchio anchor: build ``anchor.cpp`` against the installed ``pin`` wheel and run it.

``mbkin bench`` compares mbkin with Pinocchio called from C++ (no Python in the loop),
the honest reference for "faster than Pinocchio per sample". The program
(:file:`mbkin/bench/anchor.cpp`, shipped in the package) times two routes per
sample over T samples, with every output stored:

- **v+a route**: ``forwardKinematics(q, v, a)`` + ``getVelocity`` and
  ``getClassicalAcceleration`` of every joint, LOCAL_WORLD_ALIGNED;
- **jerk route**: ``computeForwardKinematicsDerivatives(q, v, a)`` +
  ``getJointAccelerationDerivatives`` of every joint, LOCAL_WORLD_ALIGNED, and
  :math:`a_q \dot q + a_v \ddot q + a_a \dddot q`.

Toolchain: a C++17 compiler (``$CXX``, else ``g++``, ``clang++`` or ``c++`` on the
PATH); Pinocchio's headers and ``libpinocchio_default`` from the wheel's
``cmeel.prefix``; Eigen's headers, which the wheel does not ship: from
``cmeel-eigen`` (in the ``bench`` extra: ``pip install "mbkin[bench]"``) in the same
prefix, or ``$MBKIN_EIGEN_INCLUDE``, or ``/usr/include/eigen3``. Nothing is installed
behind the user's back: when a piece is missing, :func:`unavailable` says which in
one line and the bench skips the anchor. urdfdom's headers are not needed: the
model reaches the program as ``Model.saveToText`` (so the program never calls the
wheel's parsers).

Two builds (both cached, see :func:`cache_dir`):

- ``"linked"`` (the default anchor): ``-O3`` with
  ``PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION``, so ``forwardKinematics`` and the
  derivatives run the wheel's own compiled code in ``libpinocchio_default``;
- ``"native"``: header-only at ``-O3 -march=native`` (everything compiled here for
  this CPU). Eigen objects built with other alignment/vector flags must not cross
  into the wheel's libraries, which is why the model is loaded from text and the
  wheel's libraries are not linked at all in this build (only Boost.Serialization).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["SOURCE", "VARIANTS", "cache_dir", "toolchain", "unavailable", "build", "run"]

SOURCE = Path(__file__).with_name("anchor.cpp")
VARIANTS = ("linked", "native")

# Pinocchio's own interface definitions (its CMake target pinocchio_headers)
_DEFINES = ["-DBOOST_MPL_LIMIT_LIST_SIZE=30", "-DBOOST_MPL_LIMIT_VECTOR_SIZE=30",
            "-DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", "-DBOOST_FUSION_INVOKE_MAX_ARITY=12",
            "-DNDEBUG"]
_FLAGS = {
    "linked": ["-O3", "-DPINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION"],
    "native": ["-O3", "-march=native"],
}
_LIBS = {"linked": ["-lpinocchio_default", "-lboost_serialization"],
         "native": ["-lboost_serialization"]}


def cache_dir() -> Path:
    """Folder of the cached builds: ``$MBKIN_CACHE_DIR``, else ``$XDG_CACHE_HOME/mbkin``, else
    ``~/.cache/mbkin`` (never the working directory), plus ``anchor/``."""
    root = os.environ.get("MBKIN_CACHE_DIR")
    if not root:
        xdg = os.environ.get("XDG_CACHE_HOME")
        root = os.path.join(xdg, "mbkin") if xdg else os.path.join(Path.home(), ".cache", "mbkin")
    return Path(root) / "anchor"


def _pin_prefix():
    # the cmeel prefix holding include/pinocchio and lib/libpinocchio_default.* (the wheel's)
    import pinocchio

    for parent in Path(pinocchio.__file__).resolve().parents:
        if (parent / "include" / "pinocchio").is_dir() and any(
                (parent / "lib").glob("libpinocchio_default.*")):
            return parent
    return None


def _eigen_include(prefix):
    cands = [os.environ.get("MBKIN_EIGEN_INCLUDE"), prefix / "include" / "eigen3",
             "/usr/include/eigen3", "/usr/local/include/eigen3"]
    for c in cands:
        if c and (Path(c) / "Eigen" / "Core").is_file():
            return Path(c)
    return None


def _compiler():
    for c in (os.environ.get("CXX"), "g++", "clang++", "c++"):
        if c and shutil.which(c):
            return shutil.which(c)
    return None


def toolchain() -> tuple[str, Path, Path] | str:
    """(compiler, pinocchio prefix, eigen include) or a one-line reason (str) why not."""
    cxx = _compiler()
    if cxx is None:
        return "no C++ compiler found ($CXX, g++, clang++, c++)"
    try:
        prefix = _pin_prefix()
    except ImportError as exc:
        return f"pinocchio not importable ({exc})"
    if prefix is None:
        return "the installed pin wheel has no headers and libpinocchio_default (not a cmeel wheel?)"
    eigen = _eigen_include(prefix)
    if eigen is None:
        return ("Eigen headers not found (the pin wheel ships none): pip install 'mbkin[bench]' "
                "(cmeel-eigen) or set MBKIN_EIGEN_INCLUDE")
    return cxx, prefix, eigen


def unavailable() -> str | None:
    """None when the anchor can be built here, else the one-line reason."""
    tc = toolchain()
    return tc if isinstance(tc, str) else None


def _command(variant, cxx, prefix, eigen, out):
    lib = prefix / "lib"
    return ([cxx, "-std=c++17", "-w", *_DEFINES, *_FLAGS[variant],
             f"-I{prefix / 'include'}", f"-I{eigen}", str(SOURCE), "-o", str(out),
             f"-L{lib}", *_LIBS[variant], f"-Wl,-rpath,{lib}"])


def _key(variant, cxx, prefix, eigen):
    from importlib import metadata

    try:
        pin_version = metadata.version("pin")
    except metadata.PackageNotFoundError:  # pragma: no cover - pinocchio from elsewhere
        pin_version = "?"
    ver = subprocess.run([cxx, "--version"], capture_output=True, text=True).stdout
    h = hashlib.sha256()
    for part in (SOURCE.read_bytes(), " ".join(_command(variant, cxx, prefix, eigen, "x")).encode(),
                 ver.encode(), pin_version.encode(), str(prefix).encode()):
        h.update(part)
        h.update(b"\0")
    return h.hexdigest()[:16]


def build(variant: str = "linked", cache: str | os.PathLike[str] | None = None,
          timeout: float = 600) -> Path:
    """The anchor program of `variant`, built once and cached; returns its path.

    Parameters
    ----------
    variant : {"linked", "native"}
    cache : path-like, optional
        Folder of the builds (default :func:`cache_dir`). A build appears there
        complete or not at all (compiled to a temporary name, then renamed); its
        name carries a hash of the source, the flags, the compiler and pin version.

    Raises
    ------
    RuntimeError
        No toolchain (the reason of :func:`unavailable`) or the compiler failed
        (its last error line).
    """
    if variant not in VARIANTS:
        raise ValueError(f"variant: expected one of {VARIANTS}, got {variant!r}")
    tc = toolchain()
    if isinstance(tc, str):
        raise RuntimeError(tc)
    cxx, prefix, eigen = tc
    folder = Path(cache) if cache is not None else cache_dir()
    exe = folder / f"anchor-{variant}-{_key(variant, cxx, prefix, eigen)}"
    if exe.is_file() and os.access(exe, os.X_OK):
        return exe
    folder.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{exe.name}.", dir=folder)
    os.close(fd)
    try:
        proc = subprocess.run(_command(variant, cxx, prefix, eigen, tmp), capture_output=True,
                              text=True, timeout=timeout)
        if proc.returncode != 0:
            lines = [ln for ln in proc.stderr.splitlines() if "error" in ln] or \
                proc.stderr.strip().splitlines() or ["(no output)"]
            raise RuntimeError(f"the C++ anchor ({variant}) did not compile: {lines[0]}")
        os.chmod(tmp, 0o755)
        os.replace(tmp, exe)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)
    return exe


def run(exe: str | os.PathLike[str], model: Any, q: ArrayLike, v: ArrayLike, a: ArrayLike,
        jerk: ArrayLike, repeat: int = 5, dump: int = 0, timeout: float = 900) -> dict[str, Any]:
    """Run the anchor program on samples; returns its JSON figures (and the dumped outputs).

    Parameters
    ----------
    exe : path-like
        From :func:`build`.
    model : pinocchio.Model
        Saved with ``saveToText`` into a temporary folder for the program.
    q : array-like, shape (T, nq)
    v, a, jerk : array-like, shape (T, nv)
        The samples (written to a binary file in the same temporary folder).
    repeat : int
        Best of `repeat` passes over the T samples (after a warm-up pass).
    dump : int
        When > 0, the outputs of the first `dump` samples are read back:
        ``"velocity"``, ``"acceleration"`` (v+a route) and ``"jerk"`` (jerk route),
        each (dump, njoints-1, 6) [linear, angular], LOCAL_WORLD_ALIGNED.

    Returns
    -------
    dict
        ``va_ns``, ``jerk_ns`` (ns per body-sample), ``va_seconds``,
        ``jerk_seconds`` (per pass), ``samples``, ``nb``, ``nq``, ``nv``, plus the
        dumped arrays.
    """
    q = np.ascontiguousarray(q, dtype=np.float64)
    V = [np.ascontiguousarray(x, dtype=np.float64) for x in (v, a, jerk)]
    T = q.shape[0]
    with tempfile.TemporaryDirectory(prefix="mbkin-anchor-") as tmp:
        mpath, spath, dpath = (os.path.join(tmp, n) for n in ("model.txt", "samples.bin", "dump.bin"))
        model.saveToText(mpath)
        with open(spath, "wb") as f:
            for x in [q, *V]:
                f.write(x.tobytes())
        args = [str(exe), mpath, spath, str(T), str(int(repeat))]
        if dump:
            args += [dpath, str(int(dump))]
        proc = subprocess.run(args, capture_output=True, text=True, timeout=timeout)
        if proc.returncode != 0:
            tail = (proc.stderr.strip().splitlines() or ["(no output)"])[-1]
            raise RuntimeError(f"the C++ anchor exited with {proc.returncode}: {tail}")
        res = json.loads(proc.stdout.strip().splitlines()[-1])
        if dump:
            k, nb = min(int(dump), T), res["nb"]
            raw = np.fromfile(dpath, dtype=np.float64).reshape(3, k, nb, 6)
            res["velocity"], res["acceleration"], res["jerk"] = raw[0], raw[1], raw[2]
    return res

