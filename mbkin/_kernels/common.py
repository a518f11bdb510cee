r"""Compiled building blocks shared by every kernel (private; needs numba).

One compiled version of each formula that more than one kernel needs; the
numpy twins are the reference:

=====================  ==================================================  ============================
here                   formula                                             numpy twin
=====================  ==================================================  ============================
:data:`BINOM`          :math:`\binom{k}{j}`, k, j = 0..4 (zero above j>k)  :data:`mbkin.kinematics._BINOMIAL`
:func:`leibniz_step`   :math:`\sum_{j<n_j}\binom{k}{j}\,\omega^{(j)}       one level of
                       \times u^{(k-j)}` (level k+1 of a body-fixed u)     :func:`mbkin.kinematics._leibniz`
:func:`ep_rotation`    unit Euler parameters -> rotation matrix            :func:`mbkin.rotation._ep_to_rotation`
:func:`quat_rotation`  Pinocchio's unit quaternion [x, y, z, w] -> same    the same, with e = [w, x, y, z]
=====================  ==================================================  ============================

All are ``njit(inline="always")``: they are expanded into the calling kernel,
which keeps their values in registers (measured as fast as the hand-written
copies they replaced). They return tuples of floats rather than arrays, so a
kernel can call them per sample without allocating.

Note on numba's cache: a kernel compiled with ``cache=True`` is keyed on its own
file only; after editing this module, delete the ``__pycache__`` of
``mbkin/_kernels`` (or touch the kernel modules) so that they recompile.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..kinematics import BINOMIAL as _BINOMIAL

__all__ = ["BINOM", "leibniz_step", "ep_rotation", "quat_rotation"]

BINOM = np.array([row + (0.0,) * (5 - len(row)) for row in _BINOMIAL])  # (5, 5): BINOM[k, j] = C(k, j), a compile-time constant


@njit(inline="always")
def leibniz_step(w, wi, u, ui, k, nj):  # pragma: no cover - compiled
    r"""Level k+1 of a body-fixed vector: :math:`\sum_{j<n_j} \binom{k}{j}\, \omega^{(j)} \times u^{(k-j)}`.

    Parameters
    ----------
    w : 3-d float array, indexed ``w[wi, j, c]``
        World angular derivatives :math:`\omega^{(j)}` of frame `wi` (e.g. the tree's
        ``wang[slot, k, c]``; the constraint kernel passes a transposed view of its
        ``W[j, c, body]``, made once per call).
    wi : int
        Which frame of `w`.
    u : 3-d float array, indexed ``u[l, ui, c]``
        Levels :math:`u^{(0..k)}` of vector `ui` (e.g. the tree's ``F[level, row, c]``).
    ui : int
        Which vector of `u`.
    k : int
        The level being differentiated, 0..4.
    nj : int
        Number of terms, ``k + 1`` when all levels of ω are present, fewer when
        the higher levels of ω are zero (they are then not read).

    Returns
    -------
    (float, float, float)
        :math:`u^{(k+1)}` (world frame). Each term is the cross product times
        :math:`\binom{k}{j}`, summed in j order, as the numpy twin does.

    Whole arrays and indexes rather than slices: a slice made inside a per-sample loop
    costs a reference-count update each time (measured: 20 % of the tree kernel).
    """
    x = 0.0
    y = 0.0
    z = 0.0
    for j in range(nj):
        f = BINOM[k, j]
        w0, w1, w2 = w[wi, j, 0], w[wi, j, 1], w[wi, j, 2]
        u0, u1, u2 = u[k - j, ui, 0], u[k - j, ui, 1], u[k - j, ui, 2]
        x += f * (w1 * u2 - w2 * u1)
        y += f * (w2 * u0 - w0 * u2)
        z += f * (w0 * u1 - w1 * u0)
    return x, y, z


@njit(inline="always")
def ep_rotation(e0, e1, e2, e3):  # pragma: no cover - compiled
    r"""Rotation of unit Euler parameters, row-major ``(A00, A01, ..., A22)``.

    :math:`A = I + 2 e_0 \tilde e + 2 \tilde e^2` (equal to
    :math:`(2e_0^2 - 1) I + 2 (e e^T + e_0 \tilde e)` for unit p), entry for entry
    as :func:`mbkin.rotation._ep_to_rotation` computes it. The unit norm is
    trusted (normalise first).
    """
    xx, yy, zz = e1 * e1, e2 * e2, e3 * e3
    xy, xz, yz = e1 * e2, e1 * e3, e2 * e3
    xw, yw, zw = e1 * e0, e2 * e0, e3 * e0
    return (1.0 - 2.0 * (yy + zz), 2.0 * (xy - zw), 2.0 * (xz + yw),
            2.0 * (xy + zw), 1.0 - 2.0 * (xx + zz), 2.0 * (yz - xw),
            2.0 * (xz - yw), 2.0 * (yz + xw), 1.0 - 2.0 * (xx + yy))


@njit(inline="always")
def quat_rotation(x, y, z, w):  # pragma: no cover - compiled
    """Rotation of Pinocchio's unit quaternion ``[x, y, z, w]`` (= :func:`ep_rotation` of [w, x, y, z])."""
    return ep_rotation(w, x, y, z)
