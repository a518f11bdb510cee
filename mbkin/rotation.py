r"""Rotation matrices, skew matrices and Euler parameters (the seed's p, G and E).

Euler parameters are scalar first, ``ep = [e0, e1, e2, e3]`` with
``e = [e1, e2, e3]``; Pinocchio quaternions are ``[x, y, z, w]`` and are
converted only by :func:`ep_from_pin` and :func:`ep_to_pin`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._validate import as_array, as_ep, as_rotation
from .errors import InputError

__all__ = [
    "skew",
    "unskew",
    "ep_to_rotation",
    "rotation_to_ep",
    "ep_G",
    "ep_E",
    "ep_normalize",
    "ep_from_pin",
    "ep_to_pin",
]


def _skew(v):
    # (..., 3) -> (..., 3, 3), trusted input
    S = np.zeros(v.shape[:-1] + (3, 3))
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    S[..., 0, 1], S[..., 0, 2] = -z, y
    S[..., 1, 0], S[..., 1, 2] = z, -x
    S[..., 2, 0], S[..., 2, 1] = -y, x
    return S


def skew(v: ArrayLike) -> NDArray[np.float64]:
    r"""Skew-symmetric (tilde) matrix of a vector: ``skew(a) @ b == cross(a, b)``.

    .. math:: \tilde a = \begin{bmatrix} 0 & -a_z & a_y \\ a_z & 0 & -a_x \\ -a_y & a_x & 0 \end{bmatrix}

    Parameters
    ----------
    v : array-like, shape (..., 3)

    Returns
    -------
    ndarray, shape (..., 3, 3)
    """
    return _skew(as_array(v, "v", (3,)))


def unskew(S: ArrayLike) -> NDArray[np.float64]:
    """Vector of a skew-symmetric matrix (the inverse of :func:`skew`), (..., 3, 3) -> (..., 3).

    Takes the skew-symmetric part, so ``unskew(M)`` of a non-skew ``M`` is the vector of
    ``(M - M^T) / 2``.
    """
    M = as_array(S, "S", (3, 3))
    return 0.5 * np.stack([M[..., 2, 1] - M[..., 1, 2],
                           M[..., 0, 2] - M[..., 2, 0],
                           M[..., 1, 0] - M[..., 0, 1]], axis=-1)


def _ep_to_rotation(p, first=False):
    r"""The one numpy Euler-parameter rotation of mbkin (unit p trusted; private).

    :math:`A = I + 2 e_0 \tilde e + 2 \tilde e^2`, which equals
    :math:`(2 e_0^2 - 1) I + 2 (e e^T + e_0 \tilde e)` for unit p; this form is
    Pinocchio's (Eigen's) for a quaternion ``[x, y, z, w] = [e1, e2, e3, e0]``, so a
    robot's quaternion gives Pinocchio's matrix. The compiled twin is
    :func:`mbkin._kernels.common.ep_rotation`.

    Parameters
    ----------
    p : ndarray, shape (..., 4), or (4, ...) when `first`
        Unit Euler parameters ``[e0, e1, e2, e3]``.
    first : bool
        Components on the first axis (component-first layout of the tree and the
        constraint primitives): p (4, ...) -> A (3, 3, ...); else p (..., 4) -> A (..., 3, 3).
    """
    e0, e1, e2, e3 = (p[0], p[1], p[2], p[3]) if first else (p[..., 0], p[..., 1], p[..., 2],
                                                              p[..., 3])
    shape = np.shape(e0)
    A = np.empty((3, 3) + shape) if first else np.empty(shape + (3, 3))
    M = A if first else np.moveaxis(A, (-2, -1), (0, 1))  # M[i, j] is entry (i, j)
    xx, yy, zz = e1 * e1, e2 * e2, e3 * e3
    xy, xz, yz = e1 * e2, e1 * e3, e2 * e3
    xw, yw, zw = e1 * e0, e2 * e0, e3 * e0
    M[0, 0] = 1.0 - 2.0 * (yy + zz)
    M[0, 1] = 2.0 * (xy - zw)
    M[0, 2] = 2.0 * (xz + yw)
    M[1, 0] = 2.0 * (xy + zw)
    M[1, 1] = 1.0 - 2.0 * (xx + zz)
    M[1, 2] = 2.0 * (yz - xw)
    M[2, 0] = 2.0 * (xz - yw)
    M[2, 1] = 2.0 * (yz + xw)
    M[2, 2] = 1.0 - 2.0 * (xx + yy)
    return A


def ep_to_rotation(ep: ArrayLike) -> NDArray[np.float64]:
    r"""Rotation matrix of unit Euler parameters.

    .. math:: A(p) = (2 e_0^2 - 1) I + 2 (e e^T + e_0 \tilde e)

    Parameters
    ----------
    ep : array-like, shape (..., 4)
        Unit Euler parameters ``[e0, e1, e2, e3]``.

    Returns
    -------
    ndarray, shape (..., 3, 3)
        Rotation from body to world frame (``s = A s'``).
    """
    return _ep_to_rotation(as_ep(ep))


def _rotation_to_ep(A):
    # Shepperd's method: pick the largest of 4 e0^2, 4 e1^2, ... for a well-conditioned division.
    a11, a22, a33 = A[..., 0, 0], A[..., 1, 1], A[..., 2, 2]
    tr = a11 + a22 + a33
    cand = np.stack([1.0 + tr, 1.0 + 2 * a11 - tr, 1.0 + 2 * a22 - tr, 1.0 + 2 * a33 - tr], axis=-1)
    k = np.argmax(cand, axis=-1)
    d32, d13, d21 = A[..., 2, 1] - A[..., 1, 2], A[..., 0, 2] - A[..., 2, 0], A[..., 1, 0] - A[..., 0, 1]
    s32, s13, s21 = A[..., 2, 1] + A[..., 1, 2], A[..., 0, 2] + A[..., 2, 0], A[..., 1, 0] + A[..., 0, 1]
    # each row: 4 e_k * [e0, e1, e2, e3] for the pivot k
    rows = np.stack([
        np.stack([cand[..., 0], d32, d13, d21], axis=-1),
        np.stack([d32, cand[..., 1], s21, s13], axis=-1),
        np.stack([d13, s21, cand[..., 2], s32], axis=-1),
        np.stack([d21, s13, s32, cand[..., 3]], axis=-1),
    ], axis=-2)
    q = np.take_along_axis(rows, k[..., None, None], axis=-2)[..., 0, :]
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., :1] < 0, -q, q)


def rotation_to_ep(A: ArrayLike) -> NDArray[np.float64]:
    r"""Unit Euler parameters of a rotation matrix, with ``e0 >= 0``.

    Parameters
    ----------
    A : array-like, shape (..., 3, 3)
        Rotation matrices (orthonormal to 1e-6, det +1).

    Returns
    -------
    ndarray, shape (..., 4)
        ``[e0, e1, e2, e3]`` with ``e0 >= 0`` (``e0 == 0``: the sign of the first
        non-zero ``e_k`` is whatever the pivot gives).
    """
    return _rotation_to_ep(as_rotation(A, "A"))


def _ep_GE(p, sign):
    # [-e, sign e~ + e0 I] (3 x 4): sign -1 gives G (omega_local = 2 G p_dot), +1 gives E (omega = 2 E p_dot)
    e0, e = p[..., 0], p[..., 1:]
    M = np.empty(p.shape[:-1] + (3, 4))
    M[..., :, 0] = -e
    M[..., :, 1:] = sign * _skew(e)
    for i in range(3):
        M[..., i, i + 1] += e0
    return M


def _ep_G(p):
    return _ep_GE(p, -1.0)


def _ep_E(p):
    return _ep_GE(p, 1.0)


def ep_G(ep: ArrayLike) -> NDArray[np.float64]:
    r"""The seed's G(p): body-frame angular velocity :math:`\omega' = 2 G(p) \dot p`.

    .. math:: G = [-e,\; -\tilde e + e_0 I]

    Parameters
    ----------
    ep : array-like, shape (..., 4)
        Unit Euler parameters.

    Returns
    -------
    ndarray, shape (..., 3, 4)
    """
    return _ep_G(as_ep(ep))


def ep_E(ep: ArrayLike) -> NDArray[np.float64]:
    r"""The seed's E(p): world angular velocity :math:`\omega = 2 E(p) \dot p`; :math:`A = E G^T`.

    .. math:: E = [-e,\; \tilde e + e_0 I]

    Parameters
    ----------
    ep : array-like, shape (..., 4)
        Unit Euler parameters.

    Returns
    -------
    ndarray, shape (..., 3, 4)
    """
    return _ep_E(as_ep(ep))


def ep_normalize(ep: ArrayLike) -> NDArray[np.float64]:
    """Euler parameters scaled to unit norm.

    Parameters
    ----------
    ep : array-like, shape (..., 4)
        Euler parameters ``[e0, e1, e2, e3]`` (scalar first), any non-zero norm.

    Returns
    -------
    ndarray, shape (..., 4)
        ``ep / |ep|`` (the same rotation).

    Raises
    ------
    InputError
        A vector of norm below 1e-12.
    """
    p = as_array(ep, "ep", (4,))
    # scale by the largest entry before squaring, so that 1e200 or 1e-200 entries neither
    # overflow nor underflow the norm
    m = np.max(np.abs(p), axis=-1, keepdims=True)
    if np.any(m == 0.0):
        raise InputError("ep: expected a non-zero 4-vector to normalise, got norm 0")
    u = p / m
    n = np.linalg.norm(u, axis=-1, keepdims=True)
    if np.any(n < 1e-12 / m):   # |p| = m n < 1e-12 (m n itself may overflow)
        raise InputError(f"ep: expected a 4-vector of norm >= 1e-12 to normalise, got norm "
                         f"{float(np.min(m * n)):.3g}")
    return u / n


def ep_from_pin(quat_xyzw: ArrayLike) -> NDArray[np.float64]:
    """Euler parameters ``[e0, e1, e2, e3]`` from a Pinocchio quaternion ``[x, y, z, w]``.

    Parameters
    ----------
    quat_xyzw : array-like, shape (..., 4)
        Unit quaternion in Pinocchio's (Eigen's coefficient) order.

    Returns
    -------
    ndarray, shape (..., 4)
        Scalar first; the sign is kept (no ``e0 >= 0`` flip).
    """
    q = as_ep(quat_xyzw, "quat_xyzw", "quaternion [x, y, z, w]")
    return np.concatenate([q[..., 3:], q[..., :3]], axis=-1)


def ep_to_pin(ep: ArrayLike) -> NDArray[np.float64]:
    """Pinocchio quaternion ``[x, y, z, w]`` from Euler parameters ``[e0, e1, e2, e3]``.

    Parameters
    ----------
    ep : array-like, shape (..., 4)
        Unit Euler parameters.

    Returns
    -------
    ndarray, shape (..., 4)
    """
    p = as_ep(ep)
    return np.concatenate([p[..., 1:], p[..., :1]], axis=-1)


# --- unchecked kernels, public within the package --------------------------------------------
# The maths of the functions above without their input checks, for callers inside mbkin whose
# arrays are already validated (user data is checked once, where it enters). Not exported from
# mbkin; these are the names other modules import (not the underscored ones).
skew_unchecked = _skew                     # (..., 3) -> (..., 3, 3)
ep_to_rotation_unchecked = _ep_to_rotation  # unit p (..., 4) -> A (..., 3, 3)
rotation_to_ep_unchecked = _rotation_to_ep  # rotation (..., 3, 3) -> ep (..., 4), e0 >= 0
ep_G_unchecked = _ep_G                     # unit p (..., 4) -> G (..., 3, 4)
