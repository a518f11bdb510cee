"""Checks of robot files and models at load time (issue 14): nothing wrong gets through.

Lives here: the structural check of a URDF's XML before Pinocchio reads it
(:func:`check_urdf`: unknown links, a link its own parent, two parents, cycles,
zero or non-finite axes, inverted limits; its ``<mimic>`` tags), the generic check of a
built :class:`pinocchio.Model` that applies to URDF and MJCF alike (:func:`check_model`:
placements, axes, limits), and :func:`native_stderr`, which captures what C++ parsers
(urdfdom) print on file descriptor 2 so that mbkin's one-line message comes alone.
May import: numpy, the standard library, mbkin.errors; Pinocchio only inside functions.
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from typing import Any

import numpy as np

from ..errors import InputError

__all__ = ["check_urdf", "check_model", "native_stderr", "CapturedText", "MAX_PLACEMENT"]

#: The largest joint or frame translation accepted, [m]: beyond it the file's numbers are
#: corrupt (an unparsed "nan" has been seen to come out as 2e243).
MAX_PLACEMENT = 1e9
_AXIS_TYPES = ("revolute", "continuous", "prismatic")


class CapturedText:
    """What a :func:`native_stderr` block printed on file descriptor 2 (``text``)."""

    def __init__(self) -> None:
        self.text = ""

    def first_error(self) -> str:
        """The first line that says "Error" (urdfdom's message), with its detail, or ''."""
        lines = [ln.strip() for ln in self.text.splitlines() if ln.strip()]
        for ln in lines:
            if "error" in ln.lower():
                return ln.split(":", 1)[1].strip() if ln.lower().startswith("error:") else ln
        return lines[0] if lines else ""


@contextlib.contextmanager
def native_stderr() -> Iterator[CapturedText]:
    """Redirect file descriptor 2 to a temporary file for the block; yields the text.

    C++ libraries write to the descriptor, not to ``sys.stderr``, so the redirection is
    done with :func:`os.dup2`; the original descriptor is restored afterwards, also on
    an exception or KeyboardInterrupt.
    """
    out = CapturedText()
    fd = 2   # the C library's stderr, whatever sys.stderr is (a capture, an IDE's console)
    with tempfile.TemporaryFile(mode="w+b") as tmp:
        with contextlib.suppress(AttributeError, ValueError, OSError):
            sys.stderr.flush()
        saved = os.dup(fd)
        try:
            os.dup2(tmp.fileno(), fd)
            try:
                yield out
            finally:
                os.dup2(saved, fd)
        finally:
            os.close(saved)
            tmp.seek(0)
            out.text = tmp.read().decode("utf-8", "replace")


def _floats(text: str | None, n: int) -> list[float] | None:
    if text is None:
        return None
    parts = text.split()
    if len(parts) != n:
        return None
    try:
        return [float(x) for x in parts]
    except ValueError:
        return None


def check_pin_model(model: Any) -> None:
    """Refuse anything but a ``pinocchio.Model`` (naming the argument ``model``)."""
    import pinocchio as pin

    if not isinstance(model, pin.Model):
        raise InputError(f"model: expected a pinocchio.Model, got {type(model).__name__}")


def check_file(path: str) -> None:
    """Refuse a robot file path naming a directory or nothing."""
    if not os.path.isfile(path):
        what = "is a directory, not a file" if os.path.isdir(path) else "does not exist"
        raise InputError(f"robot file {path!r} {what}")


def check_not_directory(text: str) -> None:
    """Refuse a robot path naming a directory (a bare name such as a folder "panda" in the
    working directory is an example-robot-data name, not refused)."""
    if (os.sep in text or "/" in text) and os.path.isdir(text):
        raise InputError(f"name_or_path: {text!r} is a directory; expected a .urdf / .xml file "
                         "or an example-robot-data name")


def check_urdf(path: str) -> list[dict[str, Any]]:
    """Check the kinematic structure of a URDF file; return its mimic joints.

    Refused (InputError naming the file and the joint or link): XML that does not parse,
    a joint whose parent or child is not a link, a link that is its own parent, a link
    with two parent joints, a cycle, a robot with no root link (every link a child),
    a zero or non-finite axis of a revolute, continuous or prismatic joint, and a limit
    with ``lower > upper``. (Non-numeric values are left to urdfdom, whose message is
    reported by :func:`native_stderr`'s caller.)

    Returns
    -------
    list of dict
        One per ``<mimic>`` tag: ``{"joint", "mimicked", "multiplier", "offset"}``.
    """
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise InputError(f"URDF {path!r}: not well-formed XML ({exc})") from None
    except OSError as exc:
        raise InputError(f"URDF {path!r}: cannot be read ({exc.strerror or exc})") from None
    links = {ln.get("name") for ln in root.iter("link")}
    parent_of: dict[str, tuple[str, str]] = {}   # child link -> (parent link, joint)
    mimic = []
    for j in root.iter("joint"):
        pe, ce = j.find("parent"), j.find("child")
        if pe is None or ce is None:
            continue   # a transmission's joint reference, not a kinematic joint
        name = j.get("name", "?")
        parent, child = pe.get("link"), ce.get("link")
        where = f"URDF {path!r}: joint {name!r}"
        for role, link in (("parent", parent), ("child", child)):
            if link is None or link not in links:
                raise InputError(f"{where}: {role} link {link!r} is not a <link> of the file")
        assert parent is not None and child is not None   # for mypy: checked just above
        if parent == child:
            raise InputError(f"{where}: link {child!r} is its own parent")
        if child in parent_of:
            raise InputError(f"{where}: link {child!r} already has the parent joint "
                             f"{parent_of[child][1]!r} (a URDF is a tree: one parent per link)")
        parent_of[child] = (parent, name)
        org = j.find("origin")
        for key in ("xyz", "rpy"):
            text = None if org is None else org.get(key)
            val = _floats(text, 3)
            if val is not None and not all(map(math.isfinite, val)):   # words: urdfdom's message
                raise InputError(f"{where}: origin {key}: expected finite numbers, got {text!r}")
        kind = j.get("type", "")
        ax = j.find("axis")
        if kind in _AXIS_TYPES and ax is not None:
            axis = _floats(ax.get("xyz"), 3)
            if axis is not None and (not all(map(math.isfinite, axis))
                                     or math.sqrt(sum(a * a for a in axis)) < 1e-12):
                raise InputError(f"{where}: axis: expected a non-zero finite axis, got "
                                 f"{ax.get('xyz')!r}")
        lim = j.find("limit")
        if kind in ("revolute", "prismatic") and lim is not None:
            lo, hi = _floats(lim.get("lower", "0"), 1), _floats(lim.get("upper", "0"), 1)
            if lo is not None and hi is not None and lo[0] > hi[0]:
                raise InputError(f"{where}: limit: expected lower <= upper, got lower "
                                 f"{lo[0]:g} > upper {hi[0]:g}")
        m = j.find("mimic")
        if m is not None:
            mult = _floats(m.get("multiplier", "1"), 1)
            off = _floats(m.get("offset", "0"), 1)
            if not all(math.isfinite(x[0]) for x in (mult, off) if x is not None):
                raise InputError(f"{where}: mimic: expected a finite multiplier and offset, got "
                                 f"{m.get('multiplier')!r}, {m.get('offset')!r}")
            mimic.append({"joint": name, "mimicked": m.get("joint"),
                          "multiplier": 1.0 if mult is None else mult[0],
                          "offset": 0.0 if off is None else off[0]})
    roots = links - set(parent_of)
    if links and not roots:
        raise InputError(f"URDF {path!r}: no root link: every link has a parent joint, so "
                         "the joints form a cycle")
    for start in parent_of:   # walk up from each link: a cycle never reaches a root
        seen = {start}
        link = start
        while link in parent_of:
            link = parent_of[link][0]
            if link in seen:
                raise InputError(f"URDF {path!r}: the joints form a cycle through link "
                                 f"{link!r} (joint {parent_of[link][1]!r})")
            seen.add(link)
    if len(roots) > 1:
        raise InputError(f"URDF {path!r}: {len(roots)} root links "
                         f"({', '.join(sorted(r for r in roots if r))}): a URDF has one root; "
                         "connect the others with joints")
    return mimic


def _placement_problem(M: Any) -> str | None:
    p = np.asarray(M.translation, dtype=float)
    R = np.asarray(M.rotation, dtype=float)
    if not (np.all(np.isfinite(p)) and np.all(np.isfinite(R))):
        return f"a non-finite placement (translation {p.tolist()})"
    if np.abs(p).max(initial=0.0) > MAX_PLACEMENT:
        return (f"a translation of {np.abs(p).max():.3g} m (beyond {MAX_PLACEMENT:g} m: the "
                "file's numbers are corrupt)")
    if np.abs(R.T @ R - np.eye(3)).max() > 1e-6 or np.linalg.det(R) < 0:
        return "a placement rotation that is not a rotation matrix"
    return None


def check_model(model: Any, source: str) -> None:
    """Generic checks of a built Pinocchio model (URDF and MJCF alike), InputError naming
    `source` and the joint or frame: finite placements within :data:`MAX_PLACEMENT`,
    rotation matrices, non-zero finite axes of the unaligned joints, limits without NaN
    and with ``lower <= upper``."""
    for i in range(1, model.njoints):
        name = model.names[i]
        bad = _placement_problem(model.jointPlacements[i])
        if bad:
            raise InputError(f"robot {source!r}: joint {name!r} has {bad}")
        jm = model.joints[i]
        try:
            axis = jm.extract().axis
        except (AttributeError, TypeError, RuntimeError):
            axis = None
        if axis is not None:
            a = np.asarray(axis, dtype=float)
            if not np.all(np.isfinite(a)) or np.linalg.norm(a) < 1e-12:
                raise InputError(f"robot {source!r}: joint {name!r}: axis: expected a non-zero "
                                 f"finite axis, got {a.tolist()} (the joint would never move)")
        lo = np.asarray(model.lowerPositionLimit[jm.idx_q:jm.idx_q + jm.nq], dtype=float)
        hi = np.asarray(model.upperPositionLimit[jm.idx_q:jm.idx_q + jm.nq], dtype=float)
        if np.any(np.isnan(lo)) or np.any(np.isnan(hi)):
            raise InputError(f"robot {source!r}: joint {name!r}: limit: NaN position limits")
        if np.any(lo > hi):
            raise InputError(f"robot {source!r}: joint {name!r}: limit: expected lower <= upper, "
                             f"got lower {lo.tolist()} > upper {hi.tolist()}")
    for f in model.frames:
        bad = _placement_problem(f.placement)
        if bad:
            raise InputError(f"robot {source!r}: frame {f.name!r} has {bad}")
