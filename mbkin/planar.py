r"""The seed's two-dimensional section: a point fixed on a body in the plane.

Body i has position r (2) and angle φ; :math:`A(\varphi)` rotates body to world and
:math:`B = dA/d\varphi`. A point at ``s_local`` is :math:`r^P = r + A s'`, with

.. math:: \partial r^P/\partial r = I_2, \qquad \partial r^P/\partial\varphi = B s'
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._validate import as_array, broadcast_batch
from .errors import InputError
from .kinematics import MAX_ORDER, PointMotion

__all__ = ["rotation", "rotation_derivative", "point_jacobian", "point_position", "point_motion"]


def rotation(phi: ArrayLike) -> NDArray[np.float64]:
    r"""Planar rotation matrix :math:`A(\varphi)`, body frame to world.

    .. math:: A = \begin{bmatrix} \cos\varphi & -\sin\varphi \\ \sin\varphi & \cos\varphi \end{bmatrix}

    Parameters
    ----------
    phi : array-like, shape (...)
        Body angle, [rad].

    Returns
    -------
    ndarray, shape (..., 2, 2)
    """
    f = as_array(phi, "phi")
    c, s = np.cos(f), np.sin(f)
    return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)


def rotation_derivative(phi: ArrayLike) -> NDArray[np.float64]:
    r"""Derivative of the planar rotation in the angle, :math:`B(\varphi) = dA/d\varphi = A J`.

    .. math:: B = \begin{bmatrix} -\sin\varphi & -\cos\varphi \\ \cos\varphi & -\sin\varphi \end{bmatrix}

    Parameters
    ----------
    phi : array-like, shape (...)
        Body angle, [rad].

    Returns
    -------
    ndarray, shape (..., 2, 2)
        [1/rad].
    """
    f = as_array(phi, "phi")
    c, s = np.cos(f), np.sin(f)
    return np.stack([np.stack([-s, -c], -1), np.stack([c, -s], -1)], -2)


def point_position(position: ArrayLike, phi: ArrayLike, s_local: ArrayLike) -> NDArray[np.float64]:
    r"""World position of a body-fixed point in the plane, :math:`r^P = r + A(\varphi) s'`.

    Parameters
    ----------
    position : array-like, shape (..., 2)
        Body position r, world frame, [m].
    phi : array-like, shape (...)
        Body angle, [rad].
    s_local : array-like, shape (..., 2)
        The point in the body frame, [m].

    Returns
    -------
    ndarray, shape (..., 2)
        :math:`r^P`, world frame, [m] (the batch shapes broadcast).
    """
    r = as_array(position, "position", (2,))
    s = as_array(s_local, "s_local", (2,))
    return r + np.einsum("...ij,...j->...i", rotation(phi), s)


def point_jacobian(phi: ArrayLike, s_local: ArrayLike) -> NDArray[np.float64]:
    r"""Jacobian of a planar body-fixed point: :math:`[I_2,\ B s']`, coefficient of :math:`[\dot r;\ \dot\varphi]`.

    Parameters
    ----------
    phi : array-like, shape (...)
        Body angle, [rad].
    s_local : array-like, shape (..., 2)
        Point in the body frame, [m].

    Returns
    -------
    ndarray, shape (..., 2, 3)
    """
    f = as_array(phi, "phi")
    s = as_array(s_local, "s_local", (2,))
    (f, s), batch = broadcast_batch([("phi", f, 0), ("s_local", s, 1)])
    J = np.zeros(batch + (2, 3))
    J[..., 0, 0] = J[..., 1, 1] = 1.0
    J[..., 2] = np.einsum("...ij,...j->...i", rotation_derivative(f), s)
    return J


def point_motion(position: ArrayLike, phi: ArrayLike, linear: ArrayLike, angular: ArrayLike,
                 s_local: ArrayLike) -> PointMotion:
    r"""Planar point position and time derivatives to snap.

    With :math:`A^{(k)} = A (a_k I + b_k J)`, J the quarter turn, and
    :math:`c_k = a_k + i b_k` from :math:`c_0 = 1,\ c_{k+1} = \dot c_k + i\dot\varphi c_k`:

    .. math:: c_1 = i\dot\varphi,\; c_2 = i\ddot\varphi - \dot\varphi^2,\;
              c_3 = i\dddot\varphi - 3\dot\varphi\ddot\varphi - i\dot\varphi^3,\;
              c_4 = i\varphi'''' - 3\ddot\varphi^2 - 4\dot\varphi\dddot\varphi
                    - 6i\dot\varphi^2\ddot\varphi + \dot\varphi^4

    Parameters
    ----------
    position : array-like, shape (..., 2)
        r, [m].
    phi : array-like, shape (...)
        φ, [rad].
    linear : array-like, shape (..., n, 2)
        ``[r', r'', r''', r''''][:n]``.
    angular : array-like, shape (..., n)
        ``[φ', φ'', φ''', φ''''][:n]``.
    s_local : array-like, shape (..., 2)

    Returns
    -------
    PointMotion
        position (..., 2), derivatives (..., n, 2).
    """
    r = as_array(position, "position", (2,))
    f = as_array(phi, "phi")
    lin = as_array(linear, "linear", (None, 2))
    ang = as_array(angular, "angular", (None,))
    s = as_array(s_local, "s_local", (2,))
    n = lin.shape[-2]
    if ang.shape[-1] != n or n > MAX_ORDER:
        raise InputError(f"linear and angular: expected (..., n, 2) and (..., n) with the same "
                         f"n <= {MAX_ORDER}, got {lin.shape} and {ang.shape}")
    (r, f, lin, ang, s), _ = broadcast_batch([("position", r, 1), ("phi", f, 0), ("linear", lin, 2),
                                              ("angular", ang, 1), ("s_local", s, 1)])
    d = [ang[..., k] for k in range(n)] + [np.zeros(f.shape)] * (MAX_ORDER - n)
    c = [1j * d[0],
         1j * d[1] - d[0] ** 2,
         1j * d[2] - 3 * d[0] * d[1] - 1j * d[0] ** 3,
         1j * d[3] - 3 * d[1] ** 2 - 4 * d[0] * d[2] - 6j * d[0] ** 2 * d[1] + d[0] ** 4][:n]
    A = rotation(f)
    u = np.einsum("...ij,...j->...i", A, s)      # A s'
    Ju = np.stack([-u[..., 1], u[..., 0]], -1)   # A J s' = B s'
    der = [lin[..., k, :] + ck.real[..., None] * u + ck.imag[..., None] * Ju for k, ck in enumerate(c)]
    derivs = np.stack(der, axis=-2) if der else np.zeros(r.shape[:-1] + (0, 2))
    return PointMotion(r + u, derivs)
