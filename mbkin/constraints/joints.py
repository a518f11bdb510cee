r"""The joint library, each joint a list of primitives (see :mod:`.primitives`).

For an axis :math:`h_i` fixed in body i, :math:`f_i, g_i = h_i \times f_i` complete
an orthonormal triad (fixed in body i). With :math:`d_{ij} = P_j - P_i`:

===========  ====  ===================================================================
joint        rows  primitives
===========  ====  ===================================================================
spherical    3     point(s_i, s_j)
revolute     5     point, dot1(f_i, h_j), dot1(g_i, h_j)
universal    4     point, dot1(h_i, h_j)                       (h_i ⊥ h_j)
cylindrical  4     dot1(f_i, h_j), dot1(g_i, h_j), dot2(f_i, d), dot2(g_i, d)
prismatic    5     cylindrical + dot1(f_i, m_j), m_j = g_i at the initial poses
weld         6     point, dot1 of the frame columns (1,2), (2,3), (3,1)
distance     1     distance(s_i, s_j, l)
===========  ====  ===================================================================

Drivers: revolute → angle(f_i, g_i, f_j) with f_j = f_i at the initial poses;
prismatic → dot2(h_i, d) - (h_i · d)(q0) - σ(t).

The builders take validated numpy inputs (unit axes, initial rotations of the
two bodies) and return the primitive specifications without rows; the
:class:`~mbkin.mechanism.Mechanism` assigns rows and bodies.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["JOINT_ROWS", "DRIVABLE", "perpendicular_pair", "joint_primitives", "driver_primitive"]

#: A primitive specification: (primitive kind, fields), as :mod:`.assembly` reads it.
Spec = tuple[str, dict[str, Any]]

JOINT_ROWS = {"spherical": 3, "revolute": 5, "universal": 4, "cylindrical": 4,
              "prismatic": 5, "weld": 6, "distance": 1}
DRIVABLE = ("revolute", "prismatic")


def perpendicular_pair(h: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Unit f, g with (f, g, h) right-handed orthonormal, for a unit h (3,)."""
    # f = h x e / |h x e| with e the coordinate axis least aligned with h
    x, y, z = (float(c) for c in h)
    k = int(np.argmin(np.abs(h)))
    f: NDArray[np.float64] = (np.array([0.0, z, -y]), np.array([-z, 0.0, x]),
                              np.array([y, -x, 0.0]))[k]
    f /= np.linalg.norm(f)
    g = np.array([y * f[2] - z * f[1], z * f[0] - x * f[2], x * f[1] - y * f[0]])
    return f, g


def _carried(Ai0: NDArray[np.float64], Aj0: NDArray[np.float64], v_i: NDArray[np.float64],
             h_j: NDArray[np.float64]) -> NDArray[np.float64] | None:
    # body-j vector equal to body-i vector v_i at the initial poses, made perpendicular to h_j
    m = Aj0.T @ Ai0 @ v_i
    m = m - (m @ h_j) * h_j
    n = np.linalg.norm(m)
    return m / n if n > 1e-9 else None


def joint_primitives(kind: str, p: dict[str, Any], Ai0: NDArray[np.float64],
                     Aj0: NDArray[np.float64]) -> list[Spec]:
    """Primitive specs of a joint.

    Parameters
    ----------
    kind : str
        One of :data:`JOINT_ROWS`.
    p : dict
        Validated inputs: ``si``, ``sj`` (3,), and as the kind needs ``hi``, ``hj``
        (unit, body frames), ``Ri``, ``Rj`` (3, 3) for weld, ``length``.
    Ai0, Aj0 : ndarray, shape (3, 3)
        Initial rotations of body i and j.

    Returns
    -------
    list of (primitive_kind, dict)
        In row order; the assembly adds ``row``, ``bi`` and ``bj``.
    """
    si, sj = p["si"], p["sj"]
    pt: Spec = ("point", {"si": si, "sj": sj})
    if kind == "spherical":
        return [pt]
    if kind == "distance":
        return [("distance", {"si": si, "sj": sj, "length": p["length"]})]
    if kind == "weld":
        Ri, Rj = p["Ri"], p["Rj"]
        return [pt] + [("dot1", {"ai": Ri[:, a], "aj": Rj[:, b]}) for a, b in ((0, 1), (1, 2), (2, 0))]
    hi, hj = p["hi"], p["hj"]
    if kind == "universal":
        return [pt, ("dot1", {"ai": hi, "aj": hj})]
    fi, gi = perpendicular_pair(hi)
    parallel: list[Spec] = [("dot1", {"ai": fi, "aj": hj}), ("dot1", {"ai": gi, "aj": hj})]
    if kind == "revolute":
        return [pt] + parallel
    along: list[Spec] = [("dot2", {"ai": fi, "si": si, "sj": sj}), ("dot2", {"ai": gi, "si": si, "sj": sj})]
    if kind == "cylindrical":
        return parallel + along
    if kind == "prismatic":
        mj = _carried(Ai0, Aj0, gi, hj)
        if mj is None:  # initial poses with h_j along g_i: any vector perpendicular to h_j
            mj = perpendicular_pair(hj)[1]
        return parallel + along + [("dot1", {"ai": fi, "aj": mj})]
    raise KeyError(kind)


def driver_primitive(kind: str, p: dict[str, Any], Ai0: NDArray[np.float64],
                     Aj0: NDArray[np.float64], ri0: NDArray[np.float64],
                     rj0: NDArray[np.float64]) -> Spec | None:
    """Primitive spec of a driver on a revolute or prismatic joint (without its motion).

    Returns ``(primitive_kind, dict)`` or None when the initial poses leave the
    reference vectors undefined (axis_j along f_i).
    """
    hi, hj, si, sj = p["hi"], p["hj"], p["si"], p["sj"]
    if kind == "revolute":
        fi, gi = perpendicular_pair(hi)
        fj = _carried(Ai0, Aj0, fi, hj)
        if fj is None:
            return None
        return ("angle", {"fi": fi, "gi": gi, "fj": fj})
    # prismatic: slide along h_i, zero at the initial poses
    d0 = rj0 + Aj0 @ sj - ri0 - Ai0 @ si
    return ("dot2", {"ai": hi, "si": si, "sj": sj, "offset": float((Ai0 @ hi) @ d0)})
