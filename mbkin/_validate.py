"""Checks applied once, where user data enters mbkin.

Inner kernels trust their inputs; the public functions call these first.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import InputError

EP_TOLERANCE = 1e-6  # allowed | |p| - 1 | before an Euler-parameter input is refused


def _shape_text(tail: Sequence[int | None]) -> str:
    return "(..., " + ", ".join("n" if t is None else str(t) for t in tail) + ")" if tail else "(...)"


def as_array(x: Any, name: str, tail: Sequence[int | None] = (),
             finite: bool = True) -> NDArray[np.float64]:
    """`x` as a float64 array whose trailing shape is `tail` (None = any size).

    Raises :class:`InputError` naming `name`, the expected and the received shape,
    or the first non-finite entry.
    """
    try:
        a = np.asarray(x, dtype=float)
    except (TypeError, ValueError, OverflowError) as exc:  # OverflowError: an int beyond float
        raise InputError(f"{name}: expected a float array of shape {_shape_text(tail)}, "
                         f"got {type(x).__name__} ({exc})") from None
    nt = len(tail)
    if a.ndim < nt or any(t is not None and s != t for s, t in zip(a.shape[a.ndim - nt:], tail)):
        raise InputError(f"{name}: expected shape {_shape_text(tail)}, got {a.shape}")
    if finite and not np.all(np.isfinite(a)):
        raise InputError(f"{name}: expected finite values, got NaN or inf "
                         f"(first at index {tuple(int(i) for i in np.argwhere(~np.isfinite(a))[0])})")
    return a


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
