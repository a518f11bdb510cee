r"""Mirror-branch checks of the dot-1 rows (behind :meth:`mbkin.Mechanism.flipped_joints`).

The dot-1 rows :math:`a_i^T a_j = 0` fix body-fixed vectors only up to a sign: a
revolute joint's residual also vanishes with its axes anti-parallel, a prismatic
joint's with the slider turned half a turn about its axis, a weld's with its frames
half a turn apart. For each joint, :class:`BranchChecks` records the world dot
products :math:`u_i^T u_j` those rows keep at ±1 and their values at the bodies'
initial poses; :meth:`BranchChecks.flipped` compares them at a configuration and
explains each flip in words.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..rotation import rotation_to_ep
from .joints import perpendicular_pair

__all__ = ["BranchChecks", "rotation_text"]


def rotation_text(R: NDArray[np.float64]) -> str:
    """``'frames <angle>° apart about <axis> (of frame_i)'`` for a relative rotation R (3, 3)."""
    e = rotation_to_ep(R)
    sn = float(np.linalg.norm(e[1:]))
    ang = np.degrees(2.0 * np.arctan2(sn, abs(e[0])))
    if sn < 1e-12:
        return "frames 0° apart"
    u = e[1:] * (np.sign(e[0]) or 1.0) / sn
    k = int(np.argmax(np.abs(u)))
    if ang > 179.5 and u[k] < 0:                                   # about u = about -u
        u = -u
    if abs(u[k]) > 1 - 1e-6:
        axis = ("-" if u[k] < 0 else "") + "xyz"[k]
    else:
        axis = "[" + ", ".join(f"{c:.3g}" for c in u) + "]"
    return f"frames {ang:.0f}° apart about {axis} (of frame_i)"


class BranchChecks:
    """The sign-ambiguous quantities of a mechanism's joints, with their initial values.

    Each check is ``(joint, what, bi, bj, u_i (3,), u_j (3,), v0)``: body-fixed vectors
    of body i and j (body frames; bodies -1 for the ground) whose world dot product is
    ``v0`` at the initial poses; ``what`` is ``"axes"``, ``"lock"`` or ``"frame"``.
    """

    def __init__(self) -> None:
        self._checks: list[tuple[str, str, int, int, NDArray[np.float64],
                                 NDArray[np.float64], float]] = []
        self._frames: dict[str, tuple[int, int, NDArray[np.float64], NDArray[np.float64]]] = {}
        self._arrays: tuple[NDArray[np.intp], NDArray[np.float64], NDArray[np.float64]] | None \
            = None

    def __len__(self) -> int:
        return len(self._checks)

    def add_joint(self, name: str, kind: str, p: dict[str, Any],
                  prims: list[tuple[str, dict[str, Any]]], bi: int, bj: int,
                  Ai0: NDArray[np.float64], Aj0: NDArray[np.float64]) -> None:
        """Record the checks of a joint (its validated inputs `p` and primitive specs).

        ``Ai0``, ``Aj0`` (3, 3) are the bodies' initial rotations.
        """
        # the quantities u_i . u_j (world) that the dot-1 rows keep at +-1 without fixing the sign
        checks = []
        if kind in ("revolute", "cylindrical", "prismatic"):
            checks.append(("axes", p["hi"], p["hj"]))
        if kind == "prismatic":                        # last primitive: dot1(f_i, m_j)
            checks.append(("lock", perpendicular_pair(p["hi"])[1], prims[-1][1]["aj"]))
        if kind == "weld":
            checks += [("frame", p["Ri"][:, k], p["Rj"][:, k]) for k in range(3)]
            self._frames[name] = (bi, bj, p["Ri"], p["Rj"])
        for what, ui, uj in checks:
            v0 = float((Ai0 @ ui) @ (Aj0 @ uj))
            self._checks.append((name, what, bi, bj, np.array(ui, float), np.array(uj, float),
                                 v0))
        self._arrays = None

    def flipped(self, A: NDArray[np.float64]) -> list[tuple[str, str]]:
        r"""``(joint, reason)`` of the joints on a mirror branch, in the order they were added.

        Parameters
        ----------
        A : ndarray, shape (3, 3, nb + 1)
            Rotation (body to world) of every body, the ground (identity) last.

        A quantity v with initial value :math:`v_0` is flipped when
        :math:`\operatorname{sign}(v_0)\, v < \min(1, |v_0|) / 2`; :math:`v_0 = 0` is not
        checked (see :meth:`mbkin.Mechanism.flipped_joints`).
        """
        if not self._checks:
            return []
        nb = A.shape[2] - 1
        if self._arrays is None:
            B = np.array([[nb if b < 0 else b for b in (e[2], e[3])] for e in self._checks]).T
            U = np.stack([np.stack([e[4] for e in self._checks], axis=1),
                          np.stack([e[5] for e in self._checks], axis=1)], axis=1)   # (3, 2, N)
            self._arrays = (B, U, np.array([e[6] for e in self._checks]))
        B, U, v0 = self._arrays
        Ab = A[:, :, B]                                             # (3, 3, 2, N)
        w = np.einsum("clsn,lsn->csn", Ab, U)                       # world vectors (3, 2, N)
        v = np.einsum("cn,cn->n", w[:, 0], w[:, 1])
        s0 = np.sign(v0)
        bad = (s0 != 0) & (s0 * v < 0.5 * np.minimum(1.0, np.abs(v0)))
        found: dict[str, list[str]] = {}
        for n in np.flatnonzero(bad):
            name, what = self._checks[n][:2]
            reasons = found.setdefault(name, [])
            if what == "axes":
                word = "anti-parallel" if v[n] <= -0.5 else "parallel" if v[n] >= 0.5 else "not parallel"
                reasons.append(f"axis_j {word} to "
                               f"axis_i (axis_i·axis_j = {v[n]:+.2f}, {v0[n]:+.2f} at the "
                               "initial poses)")
            elif what == "lock":
                ang = np.degrees(np.arccos(np.clip(s0[n] * v[n], -1.0, 1.0)))
                reasons.append(f"turned {ang:.0f}° about the axis from the initial poses")
            elif not any(r.startswith("frames") for r in reasons):
                bi, bj, Ri, Rj = self._frames[name]
                Fi = A[:, :, nb if bi < 0 else bi] @ Ri
                Fj = A[:, :, nb if bj < 0 else bj] @ Rj
                reasons.append(rotation_text(Fi.T @ Fj))
        return [(name, "; ".join(r)) for name, r in found.items()]
