r"""Compiled motion of a point fixed in a body, from the tree kernel's outputs (private; needs numba).

Split from :mod:`.tree` (which re-exports :func:`point_kernel`); the numpy twin is
:meth:`mbkin.robot.RobotMotion.point`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .common import BINOM

__all__ = ["point_kernel"]


@njit(cache=True, nogil=True, fastmath={"contract"})
def point_kernel(pos, rot, lin, ang, b, Rp, s0, s1, s2, res):  # pragma: no cover
    r"""The motion of a point fixed in body `b` (frame slot b + 1), every sample.

    The point is ``p + R s`` in the body's joint frame (``Rp = [R | p]`` (3, 4): the
    placement of a Pinocchio frame on the joint; ``s = (s0, s1, s2)``: the offset in
    that frame). Twin of the numpy code of :meth:`mbkin.robot.RobotMotion.point`:
    :math:`u = A s_b`, :math:`r_P = r + u`, :math:`r_P^{(k+1)} = r^{(k+1)} + u^{(k+1)}`
    with :math:`u^{(k+1)} = \sum_j \binom{k}{j}\,\omega^{(j)}\times u^{(k-j)}`
    (:func:`mbkin.kinematics._vector_derivatives`). res (N, n + 1, 3): position, then the
    n derivatives.
    """
    N = pos.shape[0]
    n = lin.shape[2]
    U = np.empty((n + 1, 3))
    sb0 = Rp[0, 3] + ((Rp[0, 0] * s0 + Rp[0, 1] * s1) + Rp[0, 2] * s2)
    sb1 = Rp[1, 3] + ((Rp[1, 0] * s0 + Rp[1, 1] * s1) + Rp[1, 2] * s2)
    sb2 = Rp[2, 3] + ((Rp[2, 0] * s0 + Rp[2, 1] * s1) + Rp[2, 2] * s2)
    for i in range(N):
        for r in range(3):
            U[0, r] = (rot[i, b, r, 0] * sb0 + rot[i, b, r, 1] * sb1) + rot[i, b, r, 2] * sb2
            res[i, 0, r] = pos[i, b, r] + U[0, r]
        for k in range(n):
            x = 0.0
            y = 0.0
            z = 0.0
            for j in range(k + 1):
                f = BINOM[k, j]
                w0, w1, w2 = ang[i, b, j, 0], ang[i, b, j, 1], ang[i, b, j, 2]
                u0, u1, u2 = U[k - j, 0], U[k - j, 1], U[k - j, 2]
                x += f * (w1 * u2 - w2 * u1)
                y += f * (w2 * u0 - w0 * u2)
                z += f * (w0 * u1 - w1 * u0)
            U[k + 1, 0], U[k + 1, 1], U[k + 1, 2] = x, y, z
            res[i, k + 1, 0] = lin[i, b, k, 0] + x
            res[i, k + 1, 1] = lin[i, b, k, 1] + y
            res[i, k + 1, 2] = lin[i, b, k, 2] + z
