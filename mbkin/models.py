r"""The model-file format of mbkin: absolute-coordinate mechanisms in TOML.

A model file (``models/*.toml``, read with the standard library's :mod:`tomllib`)
lists bodies with their initial poses, joints with points and axes in the
bodies' own frames, drivers, and named points of interest. The format is
described with examples in ``models/README.md``; in short::

    name = "fourbar"
    description = "Planar crank-rocker four-bar"

    [[body]]
    name = "crank"
    position = [0.0, 0.0, 0.0]                 # [m], world, initial pose
    rotation = { axis = [0, 0, 1], angle_deg = 30.0 }   # or  ep = [e0, e1, e2, e3]

    [[joint]]
    name = "A"
    type = "revolute"      # spherical revolute universal cylindrical prismatic weld distance
    body_i = "ground"
    point_i = [0.0, 0.0, 0.0]                  # [m], body_i frame
    axis_i = [0.0, 0.0, 1.0]                   # body_i frame
    body_j = "crank"
    point_j = [0.0, 0.0, 0.0]
    axis_j = [0.0, 0.0, 1.0]

    [[driver]]
    joint = "A"
    polynomial = [0.0, 6.283185307179586]      # [rad], [rad/s], ... (value = sum c_k t^k)
    # or  sine = { amplitude = 0.1, frequency = 0.5, phase = 0.0, offset = 0.0 }

    [[point]]
    name = "crank_pin"
    body = "crank"
    position = [0.1, 0.0, 0.0]                 # [m], body frame

    [analysis]                                 # defaults of ``mbkin analyze``
    duration = 1.0                             # [s]
    steps = 200
    point = "crank_pin"

:func:`load_mechanism` builds a :class:`mbkin.Mechanism` through its public
``add_*`` methods, and attaches the model's named points and analysis defaults.
Every mistake in a file raises :class:`~mbkin.MbkinError` naming the file, the
line and table, and the field.
"""

from __future__ import annotations

import math
import os
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal, overload

import numpy as np
from numpy.typing import NDArray

from ._validate import as_flag, as_path
from .errors import InputError, MbkinError, UnsupportedJointError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

if TYPE_CHECKING:
    from .mechanism import Mechanism

__all__ = ["load_mechanism", "Model", "NamedPoint", "model_path", "available_models",
           "MODELS_DIR", "JOINT_FIELDS"]



def _shipped_models_dir():
    # the repository's models/ in a source checkout or editable install; the wheel ships
    # the same files as the data package mbkin._models (pyproject's package-dir)
    source = Path(__file__).resolve().parent.parent / "models"
    if source.is_dir():
        return source
    return Path(__file__).resolve().parent / "_models"


#: The shipped model library (the repository's ``models/`` folder, installed as
#: ``mbkin/_models``); the environment variable ``MBKIN_MODELS`` overrides it.
MODELS_DIR = Path(os.environ.get("MBKIN_MODELS", _shipped_models_dir()))

# joint type -> (required fields, optional fields) besides name/type/body_i/body_j
JOINT_FIELDS = {
    "spherical": (("point_i", "point_j"), ()),
    "revolute": (("point_i", "axis_i", "point_j", "axis_j"), ()),
    "universal": (("point_i", "axis_i", "point_j", "axis_j"), ()),
    "cylindrical": (("point_i", "axis_i", "point_j", "axis_j"), ()),
    "prismatic": (("point_i", "axis_i", "point_j", "axis_j"), ()),
    "weld": (("point_i", "point_j"), ("frame_i", "frame_j")),
    "distance": (("point_i", "point_j"), ("length",)),
}
_TOP_KEYS = {"name", "description", "body", "joint", "driver", "point", "analysis"}
_BODY_KEYS = {"name", "position", "ep", "rotation"}
_DRIVER_KEYS = {"joint", "polynomial", "sine"}
_POINT_KEYS = {"name", "body", "position"}
_ANALYSIS_KEYS = {"duration", "steps", "point", "order"}
_ROBOT_SUFFIXES = {".xml": "an MJCF", ".mjcf": "an MJCF", ".urdf": "a URDF"}
_SINE_KEYS = {"amplitude", "frequency", "phase", "offset"}
MAX_STEPS = 10 ** 7   # the largest [analysis] steps (and `mbkin analyze --steps`)
MAX_LENGTH = 1e9      # [m] (and [deg]) bound of positions, points, lengths, angles: beyond, corrupt
DURATION_RANGE = (1e-9, 1e12)   # [s] of [analysis] duration (and `mbkin analyze --duration`)


@dataclass(frozen=True)
class NamedPoint:
    """A point of interest: `body` name and its offset `s_local` (3,) in the body frame, [m]."""

    name: str
    body: str
    s_local: NDArray[np.float64]


@dataclass
class Model:
    """What a model file holds besides the mechanism itself.

    Attributes
    ----------
    name : str
    description : str
    path : Path
    points : dict of str -> NamedPoint
        Named points of interest, in file order.
    analysis : dict
        Defaults for ``mbkin analyze``: ``duration`` [s], ``steps``, ``point``, ``order``.
    """

    name: str
    description: str
    path: Path
    points: dict[str, NamedPoint] = field(default_factory=dict)
    analysis: dict[str, Any] = field(default_factory=dict)


class _Where:
    """Locates tables and fields of a TOML text for error messages (file:line: table: field)."""

    def __init__(self, path, text):
        self.path = path
        self.lines = text.splitlines()

    def _header_line(self, table, index):
        # 1-based line of the index-th "[[table]]" header (or "[table]" when index is None)
        pat = re.compile(r"^\s*\[\[\s*" + table + r"\s*\]\]" if index is not None
                         else r"^\s*\[\s*" + table + r"\s*\]")
        count = -1
        for n, line in enumerate(self.lines, 1):
            if pat.match(line):
                count += 1
                if index is None or count == index:
                    return n
        return None

    def line(self, table, index=None, key=None):
        start = self._header_line(table, index)
        if start is None:
            return None
        if key is None:
            return start
        pat = re.compile(r"^\s*" + re.escape(key) + r"\s*=")
        for n in range(start, len(self.lines)):  # the lines after the header (0-based n)
            if re.match(r"^\s*\[", self.lines[n]):
                break
            if pat.match(self.lines[n]):
                return n + 1
        return start

    def error(self, table, index, label, key, message, cls=InputError, **kw):
        line = self.line(table, index, key)
        where = f"{self.path}:{line}" if line else f"{self.path}"
        tab = f"[[{table}]] #{index + 1}" if index is not None else f"[{table}]"
        if label:
            tab += f" {label!r}"
        fld = f": field '{key}'" if key else ""
        return cls(f"{where}: {tab}{fld}: {message}", **kw)


def model_path(name_or_path: str | os.PathLike[str]) -> Path:
    """Resolve a model file: an existing path, or the name of a shipped model (``"fourbar"``).

    Raises
    ------
    MbkinError
        When neither exists; lists the shipped models.
    """
    p = Path(as_path(name_or_path, "path"))
    try:
        if p.is_file():
            return p
        for cand in (MODELS_DIR / f"{name_or_path}", MODELS_DIR / f"{name_or_path}.toml"):
            if cand.is_file() and cand.suffix == ".toml":
                return cand   # a shipped model by name (before a folder of that name)
        if p.is_dir():
            raise MbkinError(f"path: {str(p)!r} is a directory; expected a model file (.toml) "
                             "or the name of a shipped model")
    except OSError as exc:   # a name too long for the file system, a loop of links ...
        raise MbkinError(f"path: model {_short(str(p))} cannot be looked up ({exc.strerror})") from None
    raise MbkinError(f"model {str(name_or_path)!r}: no such file, and not a shipped model "
                     f"(shipped in {MODELS_DIR}: {', '.join(available_models()) or 'none'})")


def available_models() -> list[str]:
    """Names of the shipped models (``models/*.toml``), sorted."""
    if not MODELS_DIR.is_dir():
        return []
    return sorted(p.stem for p in MODELS_DIR.glob("*.toml"))


def _short(value):
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _is_number(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _finite(v):
    # a TOML integer may be beyond the float range (math.isfinite would raise OverflowError)
    try:
        return math.isfinite(float(v))
    except OverflowError:
        return False


def _vector(where, table, index, label, key, value, n, bound=None):
    if (not isinstance(value, list) or len(value) != n
            or not all(_is_number(v) for v in value)):
        if isinstance(value, list) and len(value) == n:
            bad = next(v for v in value if not _is_number(v))
            got = f"a {type(bad).__name__} entry {_short(bad)}"
        else:
            got = (f"{len(value)} value(s)" if isinstance(value, list)
                   else f"{type(value).__name__} {_short(value)}")
        raise where.error(table, index, label, key, f"expected a list of {n} numbers, got {got}"
                          + (f" {_short(value)}" if isinstance(value, list) and len(value) < 10
                             else ""))
    if not all(_finite(v) for v in value):
        raise where.error(table, index, label, key, "expected finite numbers within the float "
                          f"range (|x| <= {np.finfo(float).max:.3g}), got {_short(value)}")
    a = np.array(value, dtype=float)
    if bound is not None and np.any(np.abs(a) > bound):
        raise where.error(table, index, label, key, f"expected |x| <= {bound:g} (larger numbers "
                          f"are corrupt or in the wrong unit), got {_short(value)}")
    return a


def _number(where, table, index, label, key, value, positive=False, bound=None, what=None):
    what = f"{what}: " if what else ""
    if not _is_number(value) or not _finite(value):
        raise where.error(table, index, label, key, f"{what}expected a finite number, got "
                          f"{type(value).__name__} {_short(value)}")
    if positive and value <= 0:
        raise where.error(table, index, label, key,
                          f"{what}expected a positive number, got {value!r}")
    if bound is not None and not bound[0] <= abs(value) <= bound[1]:
        raise where.error(table, index, label, key, f"{what}expected {bound[0]:g} <= |x| <= "
                          f"{bound[1]:g}, got {value!r}")
    return float(value)


def _string(where, table, index, label, key, value):
    if not isinstance(value, str) or not value:
        raise where.error(table, index, label, key, "expected a non-empty string, got "
                          f"{type(value).__name__} {_short(value)}")
    if key == "name" and any(ord(c) < 32 or ord(c) == 127 for c in value):
        raise where.error(table, index, label, key, "expected a name without control characters "
                          f"(newline, tab, ...), got {_short(value)}")
    return value


def _read(p):
    """The decoded TOML document of the file `p` and its text; MbkinError on any failure."""
    try:
        text = p.read_bytes().decode("utf-8")
    except UnicodeDecodeError as exc:
        line = p.read_bytes()[:exc.start].count(b"\n") + 1
        raise MbkinError(f"{p}:{line}: not a UTF-8 text file (byte {exc.object[exc.start]:#04x} "
                         f"at offset {exc.start}); TOML model files are UTF-8") from None
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise MbkinError(f"{p}: invalid TOML: {exc}") from None
    except RecursionError:
        raise MbkinError(f"{p}: invalid model file: arrays or tables nested too deeply "
                         "(the format nests at most 3 levels)") from None
    return doc, text


def _tables(where, doc, key):
    v = doc.get(key, [])
    if not isinstance(v, list) or not all(isinstance(t, dict) for t in v):
        raise where.error(key, None, None, None,
                          f"expected an array of tables [[{key}]], got {type(v).__name__}")
    return v


def _check_keys(where, table, index, label, t, allowed):
    for k in t:
        if k not in allowed:
            raise where.error(table, index, label, k,
                              f"unknown field (expected one of {', '.join(sorted(allowed))})")


def _body_ep(where, i, label, t):
    if "ep" in t and "rotation" in t:
        raise where.error("body", i, label, "rotation", "give either 'ep' or 'rotation', not both")
    if "ep" in t:
        p = _vector(where, "body", i, label, "ep", t["ep"], 4)
        n = np.linalg.norm(p)
        if abs(n - 1.0) > 1e-6:
            raise where.error("body", i, label, "ep",
                              f"expected unit Euler parameters [e0, e1, e2, e3], got norm {n:.9g}")
        return p / n
    if "rotation" in t:
        r = t["rotation"]
        if not isinstance(r, dict) or set(r) != {"axis", "angle_deg"}:
            raise where.error("body", i, label, "rotation",
                              "expected an inline table { axis = [x, y, z], angle_deg = a }, "
                              f"got {r!r}")
        axis = _vector(where, "body", i, label, "rotation", r["axis"], 3)
        n = np.linalg.norm(axis)
        if n < 1e-12:
            raise where.error("body", i, label, "rotation", "axis has zero length")
        half = 0.5 * math.radians(_number(where, "body", i, label, "rotation", r["angle_deg"],
                                          bound=(0.0, MAX_LENGTH), what="angle_deg"))
        return np.concatenate([[math.cos(half)], math.sin(half) * axis / n])
    return np.array([1.0, 0.0, 0.0, 0.0])


class SineMotion:
    """A driver motion ``offset + amplitude sin(omega t + phase)``, called as ``f(t, k)``
    (its k-th time derivative): a callable the compiled analysis recognises by type."""

    __slots__ = ("amplitude", "omega", "phase", "offset")

    def __init__(self, amplitude: float, omega: float, phase: float, offset: float) -> None:
        self.amplitude, self.omega = float(amplitude), float(omega)
        self.phase, self.offset = float(phase), float(offset)

    def __call__(self, t: float, k: int) -> float:
        v = self.amplitude * self.omega**k * math.sin(self.omega * t + self.phase + 0.5 * k * math.pi)
        return v + self.offset if k == 0 else v


def _sine(amplitude, frequency, phase, offset):
    # the k-th derivative of offset + amplitude sin(w t + phase), w = 2 pi frequency
    return SineMotion(amplitude, 2.0 * math.pi * frequency, phase, offset)


def _driver_motion(where, i, label, t):
    if ("polynomial" in t) == ("sine" in t):
        raise where.error("driver", i, label, "polynomial",
                          "expected exactly one of 'polynomial = [c0, c1, ...]' or "
                          "'sine = { amplitude, frequency, phase, offset }'")
    if "polynomial" in t:
        c = t["polynomial"]
        if not isinstance(c, list) or not c:
            raise where.error("driver", i, label, "polynomial",
                              f"expected a non-empty list of coefficients, got {c!r}")
        return _vector(where, "driver", i, label, "polynomial", c, len(c)).tolist()
    s = t["sine"]
    if not isinstance(s, dict) or not {"amplitude", "frequency"} <= set(s) or set(s) - _SINE_KEYS:
        raise where.error("driver", i, label, "sine",
                          "expected { amplitude = A, frequency = f [Hz], phase = rad, offset = c } "
                          f"(phase and offset optional), got {s!r}")
    vals = {k: _number(where, "driver", i, label, "sine", s.get(k, 0.0), what=f"sine.{k}")
            for k in _SINE_KEYS}
    try:   # its snap, amplitude (2 pi f)^4, must be a float
        ok = math.isfinite(vals["amplitude"] * (2.0 * math.pi * vals["frequency"]) ** 4)
    except OverflowError:
        ok = False
    if not ok:
        raise where.error("driver", i, label, "sine", "sine.frequency: amplitude (2 pi frequency)^4"
                          f" (the snap) overflows the float range, got frequency {vals['frequency']!r}")
    return _sine(vals["amplitude"], vals["frequency"], vals["phase"], vals["offset"])


@overload
def load_mechanism(path: str | os.PathLike[str],
                   return_model: Literal[False] = ...) -> Mechanism: ...


@overload
def load_mechanism(path: str | os.PathLike[str],
                   return_model: Literal[True]) -> tuple[Mechanism, Model]: ...


def load_mechanism(path: str | os.PathLike[str],
                   return_model: bool = False) -> Mechanism | tuple[Mechanism, Model]:
    """Build a :class:`mbkin.Mechanism` from a model file.

    Parameters
    ----------
    path : str or Path
        A ``.toml`` model file, or the name of a shipped model (``"fourbar"``,
        see :func:`available_models`).
    return_model : bool
        Also return the :class:`Model` (named points, analysis defaults).

    Returns
    -------
    Mechanism, or (Mechanism, Model) when `return_model`
        The mechanism also carries the model as its attribute ``mechanism.model``
        (:class:`~mbkin.Mechanism`), where :meth:`mbkin.analysis.Solution.point` finds
        the named points.

    Raises
    ------
    MbkinError
        Missing file, bad TOML, a model without bodies, a missing or unknown body, an
        unknown joint type, a vector of the wrong length, ...: the message names the
        file, the line and table, and the field. An MJCF ``.xml`` or ``.urdf`` file is
        refused with a hint (``mbkin.load_robot(path).mechanism()``, drivers in Python).
    """
    from .mechanism import Mechanism

    return_model = as_flag(return_model, "return_model")
    p = model_path(path)
    if p.suffix.lower() in _ROBOT_SUFFIXES:
        raise MbkinError(
            f"{p}: {_ROBOT_SUFFIXES[p.suffix.lower()]} robot file, not a model file (.toml): load "
            "it with mbkin.load_robot(path).mechanism(), add drivers in Python "
            "(Mechanism.add_driver) until it cannot move, then mbkin.analyze it")
    doc, text = _read(p)
    where = _Where(p, text)
    for k in doc:
        if k not in _TOP_KEYS:
            raise MbkinError(f"{p}: unknown top-level field {k!r} "
                             f"(expected {', '.join(sorted(_TOP_KEYS))})")

    m = Mechanism()
    bodies = ["ground"]
    for i, t in enumerate(_tables(where, doc, "body")):
        name = _string(where, "body", i, None, "name", t.get("name"))
        _check_keys(where, "body", i, name, t, _BODY_KEYS)
        if name in bodies:
            raise where.error("body", i, name, "name", f"body {name!r} is defined twice"
                              + (" ('ground' is the fixed frame)" if name == "ground" else ""))
        r = _vector(where, "body", i, name, "position", t.get("position", [0.0, 0.0, 0.0]), 3,
                    MAX_LENGTH)
        ep = _body_ep(where, i, name, t)
        _call(where, "body", i, name, None, m.add_body, name, position=r, ep=ep)
        bodies.append(name)

    if m.n_bodies == 0:
        raise MbkinError(f"{p}: no bodies: a model needs at least one [[body]] table "
                         "(see models/README.md)")

    joints = {}
    for i, t in enumerate(_tables(where, doc, "joint")):
        label = t.get("name")
        kind = t.get("type")
        if not isinstance(kind, str):
            raise where.error("joint", i, label, "type",
                              f"expected a joint type string (one of {', '.join(JOINT_FIELDS)}), "
                              f"got {type(kind).__name__} {_short(kind)}")
        if label is not None:
            label = _string(where, "joint", i, None, "name", label)
        if kind not in JOINT_FIELDS:
            raise where.error("joint", i, label, "type",
                              f"unknown joint type {kind!r} (expected one of "
                              f"{', '.join(JOINT_FIELDS)})", cls=UnsupportedJointError,
                              joint=label, joint_type=kind)
        required, optional = JOINT_FIELDS[kind]
        _check_keys(where, "joint", i, label, t,
                    {"name", "type", "body_i", "body_j", *required, *optional})
        if label is not None:
            label = _string(where, "joint", i, None, "name", label)
            if label in joints:
                raise where.error("joint", i, label, "name", f"joint {label!r} is defined twice")
        args = {}
        for side in ("i", "j"):
            key = f"body_{side}"
            b = t.get(key)
            if b is None:
                raise where.error("joint", i, label, key, "missing (the name of a body or 'ground')")
            b = _string(where, "joint", i, label, key, b)
            if b not in bodies:
                raise where.error("joint", i, label, key,
                                  f"unknown body {b!r} (bodies: {', '.join(bodies)})")
            args[key] = b
        for key in required:
            if key not in t:
                raise where.error("joint", i, label, key, f"missing (a {kind} joint needs "
                                  f"{', '.join(required)})")
            args[key] = _vector(where, "joint", i, label, key, t[key], 3,
                                MAX_LENGTH if key.startswith("point") else None)
        kw = {"name": label}
        if kind == "weld":
            for key in ("frame_i", "frame_j"):
                if key in t:
                    rows = t[key]
                    if not isinstance(rows, list) or len(rows) != 3:
                        raise where.error("joint", i, label, key,
                                          f"expected 3 rows of 3 numbers, got {rows!r}")
                    kw[key] = np.array([_vector(where, "joint", i, label, key, row, 3)
                                        for row in rows])
        bi, bj = args["body_i"], args["body_j"]
        pos: tuple[Any, ...]
        if kind == "spherical" or kind == "weld":
            pos = (bi, args["point_i"], bj, args["point_j"])
        elif kind == "distance":
            length = t.get("length")
            if length is None:
                length = _initial_distance(m, bi, args["point_i"], bj, args["point_j"])
            else:
                length = _number(where, "joint", i, label, "length", length, positive=True,
                                 bound=(0.0, MAX_LENGTH))
            pos = (bi, args["point_i"], bj, args["point_j"], length)
        else:
            pos = (bi, args["point_i"], args["axis_i"], bj, args["point_j"], args["axis_j"])
        name = _call(where, "joint", i, label, None, getattr(m, f"add_{kind}"), *pos, **kw)
        joints[name] = kind

    for i, t in enumerate(_tables(where, doc, "driver")):
        jn = _string(where, "driver", i, None, "joint", t.get("joint"))
        _check_keys(where, "driver", i, jn, t, _DRIVER_KEYS)
        if jn not in joints:
            raise where.error("driver", i, jn, "joint",
                              f"unknown joint {jn!r} (joints: {', '.join(joints) or 'none'})")
        if joints[jn] not in ("revolute", "prismatic"):
            raise where.error("driver", i, jn, "joint",
                              f"joint {jn!r} is {joints[jn]}; only revolute and prismatic "
                              "joints can be driven")
        motion = _driver_motion(where, i, jn, t)
        _call(where, "driver", i, jn, None, m.add_driver, jn, motion)

    points = {}
    for i, t in enumerate(_tables(where, doc, "point")):
        name = _string(where, "point", i, None, "name", t.get("name"))
        _check_keys(where, "point", i, name, t, _POINT_KEYS)
        if name in points:
            raise where.error("point", i, name, "name", f"point {name!r} is defined twice")
        b = _string(where, "point", i, name, "body", t.get("body"))
        if b not in bodies:
            raise where.error("point", i, name, "body",
                              f"unknown body {b!r} (bodies: {', '.join(bodies)})")
        s = _vector(where, "point", i, name, "position", t.get("position"), 3, MAX_LENGTH)
        points[name] = NamedPoint(name, b, s)

    analysis = {"duration": 1.0, "steps": 200, "order": 4,
                "point": next(iter(points), None)}
    a = doc.get("analysis", {})
    if not isinstance(a, dict):
        raise where.error("analysis", None, None, None, f"expected a table, got {a!r}")
    _check_keys(where, "analysis", None, None, a, _ANALYSIS_KEYS)
    if "duration" in a:
        analysis["duration"] = _number(where, "analysis", None, None, "duration", a["duration"],
                                       positive=True, bound=DURATION_RANGE)
    for key, lo in (("steps", 1), ("order", 0)):
        if key in a:
            v = a[key]
            hi = 4 if key == "order" else MAX_STEPS
            if not isinstance(v, int) or isinstance(v, bool) or not lo <= v <= hi:
                raise where.error("analysis", None, None, key,
                                  f"expected an integer {lo} .. {hi}, got "
                                  f"{type(v).__name__} {_short(v)}")
            analysis[key] = v
    if "point" in a:
        _string(where, "analysis", None, None, "point", a["point"])
        if a["point"] not in points:
            raise where.error("analysis", None, None, "point",
                              f"unknown point {a['point']!r} (points: {', '.join(points)})")
        analysis["point"] = a["point"]

    name = doc.get("name", p.stem)
    for key, value in (("name", name), ("description", doc.get("description", "x"))):
        if not isinstance(value, str) or (key == "name" and not value):
            line = next((n for n, ln in enumerate(where.lines, 1)
                         if re.match(r"^\s*" + key + r"\s*=", ln)), None)
            raise MbkinError(f"{p}:{line}: field '{key}': expected a string, got "
                             f"{type(value).__name__} {_short(value)}")
    model = Model(name=str(name), description=str(doc.get("description", "")), path=p,
                  points=points, analysis=analysis)
    m.model = model
    return (m, model) if return_model else m


def _call(where, table, index, label, key, fn, *args, **kw):
    # run a Mechanism method; its MbkinError gets the file and table in front
    try:
        return fn(*args, **kw)
    except MbkinError as exc:
        raise where.error(table, index, label, key, str(exc)) from None


def _initial_distance(m, bi, si, bj, sj):
    # distance of two body-fixed points at the initial poses (for a distance joint without length)
    from .rotation import ep_to_rotation

    q0 = m.q0()

    def world(b, s):
        if b == "ground":
            return s
        k = m.body_index(b)
        r, ep = q0[7 * k:7 * k + 3], q0[7 * k + 3:7 * k + 7]
        return r + ep_to_rotation(ep) @ s

    return float(np.linalg.norm(world(bj, sj) - world(bi, si)))
