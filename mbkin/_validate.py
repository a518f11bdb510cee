"""Checks applied once, where user data enters mbkin.

Inner kernels trust their inputs; the public functions call these first.
"""

from __future__ import annotations

import numbers
import os
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import InputError

EP_TOLERANCE = 1e-6  # allowed | |p| - 1 | before an Euler-parameter input is refused
#: the largest |q|, |v|, |a|, |jerk|, |snap| entry a robot motion takes: with link lengths
#: <= 1e9 m (checked at load), products of four such values stay below the float range
MOTION_INPUT_MAX = 1e60


def _shape_text(tail: Sequence[int | None]) -> str:
    return "(..., " + ", ".join("n" if t is None else str(t) for t in tail) + ")" if tail else "(...)"


def _describe(x: Any) -> str:
    """A short description of a received value for an error message."""
    if isinstance(x, np.ndarray):
        return f"an array of dtype {x.dtype} and shape {x.shape}"
    text = repr(x)
    text = text if len(text) <= 40 else text[:37] + "..."
    return text if isinstance(x, (float, int, str)) else f"{type(x).__name__} {text}"


def _real_dtype_problem(a: NDArray[Any]) -> str | None:
    """Why the array `a` (as numpy made it) is not real numbers, or None."""
    kind = a.dtype.kind
    if kind in "fiu":
        return None
    if kind == "c":
        return "complex values (the imaginary part would be dropped)"
    if kind == "b":
        return "booleans"
    if kind in "USa":
        return "strings"
    if kind == "O":
        for e in a.flat:
            if isinstance(e, (bool, np.bool_)):
                return "booleans"
            if isinstance(e, (complex, np.complexfloating)):
                return "complex values (the imaginary part would be dropped)"
            if not isinstance(e, numbers.Real):
                return f"an element of type {type(e).__name__}"
        return None
    return f"dtype {a.dtype}"


def as_array(x: Any, name: str, tail: Sequence[int | None] = (),
             finite: bool = True) -> NDArray[np.float64]:
    """`x` as a float64 array whose trailing shape is `tail` (None = any size).

    The one dtype rule of mbkin: real floating or integer numbers only. Complex,
    boolean, string and object entries are refused (never silently cast), integers
    beyond the float range are refused instead of raising OverflowError, and (with
    `finite`) NaN and inf are refused. Raises :class:`InputError` naming `name`,
    what was expected and what was received.
    """
    expected = f"real numbers of shape {_shape_text(tail)}"
    if isinstance(x, (str, bytes, bytearray, memoryview)):
        raise InputError(f"{name}: expected {expected}, got {_describe(x)}")
    if isinstance(x, np.ma.MaskedArray) and np.ma.getmaskarray(x).any():
        # numpy would hand over the hidden values under the mask: refuse instead
        raise InputError(f"{name}: expected {expected}, got a masked array with "
                         f"{int(np.ma.getmaskarray(x).sum())} masked entries (fill them first, "
                         "e.g. x.filled(value))")
    try:
        raw = x if isinstance(x, np.ndarray) else np.asarray(x)
    except (TypeError, ValueError, OverflowError) as exc:
        raise InputError(f"{name}: expected {expected}, got {type(x).__name__} "
                         f"({exc})") from None
    problem = _real_dtype_problem(raw)
    if problem is not None:
        raise InputError(f"{name}: expected {expected}, got {problem} "
                         f"(dtype {raw.dtype}, shape {raw.shape})")
    try:
        a = np.asarray(raw, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name}: expected {expected}, got {type(x).__name__} "
                         f"({exc})") from None
    except OverflowError:
        raise InputError(f"{name}: expected {expected} within the float range "
                         f"(|x| <= {np.finfo(float).max:.3g}), got an integer beyond it") from None
    nt = len(tail)
    if a.ndim < nt or any(t is not None and s != t for s, t in zip(a.shape[a.ndim - nt:], tail)):
        raise InputError(f"{name}: expected shape {_shape_text(tail)}, got {a.shape}")
    if finite and not np.all(np.isfinite(a)):
        where = tuple(int(i) for i in np.argwhere(~np.isfinite(a))[0])
        raise InputError(f"{name}: expected finite values, got NaN or inf "
                         f"(first at index {where})")
    return a


def as_scalar(x: Any, name: str, expected: str = "a finite real scalar") -> float:
    """`x` as a finite real scalar (a Python float); a 0-d array or numpy scalar is fine."""
    if isinstance(x, (bool, np.bool_)):
        raise InputError(f"{name}: expected {expected}, got {_describe(x)}")
    try:
        a = as_array(x, name)
    except InputError as exc:
        raise InputError(f"{name}: expected {expected}, got {_describe(x)} "
                         f"({str(exc).split(': ', 1)[-1]})") from None
    if a.ndim != 0:
        raise InputError(f"{name}: expected {expected}, got shape {a.shape}")
    return float(a)


def as_positive(x: Any, name: str, allow_zero: bool = False,
                maximum: float | None = None) -> float:
    """A finite real scalar > 0 (or >= 0 with `allow_zero`), below `maximum` when given:
    tolerances, step sizes."""
    v = as_scalar(x, name)
    low = ">= 0" if allow_zero else "> 0"
    if v < 0 or (v == 0 and not allow_zero):
        raise InputError(f"{name}: expected a finite real number {low}, got {v!r}")
    if maximum is not None and v > maximum:
        raise InputError(f"{name}: expected a finite real number {low} and <= {maximum:g}, "
                         f"got {v!r}")
    return v


def as_flag(x: Any, name: str) -> bool:
    """A bool (Python or numpy); 0/1, strings and arrays are refused (``"no"`` is truthy)."""
    if not isinstance(x, (bool, np.bool_)):
        raise InputError(f"{name}: expected True or False, got {_describe(x)}")
    return bool(x)


def finite_result(out: NDArray[Any], names: str) -> NDArray[Any]:
    """`out` unchanged when every entry is finite; else the inputs `names` were too large.

    For results computed from finite inputs: a product of values near the float range
    overflows to inf (or inf - inf = NaN), which would otherwise be returned silently.
    """
    if not np.all(np.isfinite(out)):
        raise InputError(f"{names}: values too large: the result overflows the float range "
                         f"(|x| <= {np.finfo(float).max:.3g}); scale the inputs down")
    return out


def as_count(x: Any, name: str, minimum: int = 1, maximum: int | None = None) -> int:
    """An integer (Python or numpy, not bool, not float) in [minimum, maximum]."""
    if isinstance(x, (bool, np.bool_)) or not isinstance(x, (numbers.Integral, np.integer)):
        raise InputError(f"{name}: expected an integer >= {minimum}, got {_describe(x)}")
    v = int(x)
    if v < minimum or (maximum is not None and v > maximum):
        bound = f">= {minimum}" if maximum is None else f"in [{minimum}, {maximum}]"
        raise InputError(f"{name}: expected an integer {bound}, got {v}")
    return v


def as_name(x: Any, name: str) -> str:
    """A non-empty str (a body, joint or frame name)."""
    if not isinstance(x, str):
        raise InputError(f"{name}: expected a name (str), got {_describe(x)}")
    if not x:
        raise InputError(f"{name}: expected a non-empty name, got ''")
    return x


def as_path(x: Any, name: str) -> str:
    """A file name or path: str or os.PathLike[str]; bytes are refused with a message."""
    if isinstance(x, (bytes, bytearray)):
        raise InputError(f"{name}: expected a str or os.PathLike path, got bytes {x!r:.40}; "
                         "decode it first (e.g. b.decode())")
    if isinstance(x, str):
        if not x:
            raise InputError(f"{name}: expected a non-empty path or name, got ''")
        if "\x00" in x:
            raise InputError(f"{name}: expected a path, got a string with a NUL character")
        return x
    if isinstance(x, os.PathLike):
        p = os.fspath(x)
        if isinstance(p, bytes):
            raise InputError(f"{name}: expected a str path, got a bytes os.PathLike")
        return as_path(p, name)
    raise InputError(f"{name}: expected a str or os.PathLike path, got {_describe(x)}")


def as_choice(x: Any, name: str, choices: Sequence[str]) -> str:
    """One of the strings `choices` (compared without numpy's elementwise ==)."""
    if not isinstance(x, str) or x not in choices:
        raise InputError(f"{name}: expected one of {', '.join(map(repr, choices))}, "
                         f"got {_describe(x)}")
    return x


def as_ep(ep: ArrayLike, name: str = "ep",
          layout: str = "Euler parameters [e0, e1, e2, e3]") -> NDArray[np.float64]:
    """Unit Euler parameters (..., 4); refuses a norm off 1 by more than 1e-6.

    Parameters within the tolerance are returned normalised, so that the rotation
    matrices built from them pass :func:`as_rotation` and ``G G^T = I`` holds to rounding.
    """
    p = as_array(ep, name, (4,))
    n = np.linalg.norm(p, axis=-1)
    bad = np.abs(n - 1.0) > EP_TOLERANCE
    if np.any(bad):
        worst = float(n.flat[np.argmax(np.abs(n - 1.0))])
        raise InputError(f"{name}: expected unit {layout} "
                         f"(| |p| - 1 | <= {EP_TOLERANCE:g}), got norm {worst:.9g}; "
                         "normalise them first (mbkin.ep_normalize)")
    # renormalise what is off by more than rounding; exact unit input stays bit for bit
    return np.where(np.abs(n - 1.0)[..., None] > 4e-16, p / n[..., None], p)


def as_rotation(A: ArrayLike, name: str = "rotation", tol: float = 1e-6) -> NDArray[np.float64]:
    """Rotation matrices (..., 3, 3); refuses matrices that are not orthonormal."""
    R = as_array(A, name, (3, 3))
    err = np.abs(np.swapaxes(R, -1, -2) @ R - np.eye(3)).max(axis=(-2, -1)) if R.size else 0.0
    if np.any(err > tol):
        raise InputError(f"{name}: expected rotation matrices (orthonormal 3x3, det +1), "
                         f"got |A^T A - I| = {float(np.max(err)):.3g}")
    if R.size and np.any(np.linalg.det(R) < 0):
        raise InputError(f"{name}: expected rotation matrices with det +1, got a reflection")
    return R


def broadcast_batch(name_arrays: Sequence[tuple[str, NDArray[Any], int]]
                    ) -> tuple[list[NDArray[Any]], tuple[int, ...]]:
    """Broadcast the batch (leading) dimensions of named arrays.

    `name_arrays` is a list of (name, array, number of trailing core dimensions).
    Returns the arrays broadcast to a common batch shape, and that shape.
    """
    shapes = [a.shape[: a.ndim - k] for _, a, k in name_arrays]
    try:
        batch = np.broadcast_shapes(*shapes)
    except ValueError:
        desc = ", ".join(f"{n} {s}" for (n, _, _), s in zip(name_arrays, shapes))
        raise InputError(f"batch dimensions do not broadcast: {desc}") from None
    out = [np.broadcast_to(a, batch + a.shape[a.ndim - k:]) for _, a, k in name_arrays]
    return out, batch


def scaled_norm(a: NDArray[np.float64]) -> NDArray[np.float64]:
    """Euclidean norm over the last axis, scaled first so that 1e200 entries do not overflow
    (nor 1e-200 entries underflow) in the squares."""
    big = np.max(np.abs(a), axis=-1) if a.shape[-1] else np.zeros(a.shape[:-1])
    safe = np.where(big > 0, big, 1.0)
    return big * np.linalg.norm(a / safe[..., None], axis=-1)


def bounded(name_arrays: Sequence[tuple[str, NDArray[Any]]],
            limit: float = MOTION_INPUT_MAX) -> None:
    """Refuse an entry beyond `limit` in magnitude (finite inputs whose products overflow)."""
    for name, a in name_arrays:
        big = float(np.max(np.abs(a))) if a.size else 0.0
        if big > limit:
            raise InputError(f"{name}: expected |x| <= {limit:g} (larger values overflow the "
                             f"derivatives), got {big:.3g}")
