r"""Jacobian blocks of a body-fixed point and a body-fixed vector (the seed's last section).

For a point :math:`r^P = r + A s'`:

- virtual rotations π' (coefficient of :math:`[\dot r;\ \omega']`): :math:`[I,\ -A\tilde s']`;
- Euler parameters (coefficient of :math:`[\dot r;\ \dot p]`): :math:`[I,\ -2A\tilde s' G]`;

and :math:`[\cdot_p] = 2 [\cdot_\pi] G` for unit p.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._validate import as_array, as_ep, broadcast_batch, finite_result
from .errors import InputError
from .rotation import ep_G_unchecked as _ep_G
from .rotation import ep_to_rotation_unchecked as _ep_to_rotation
from .rotation import skew_unchecked as _skew

__all__ = ["point_jacobian", "vector_jacobian"]

_WRT = ("pi", "p")


def _check_wrt(wrt):
    if not isinstance(wrt, str) or wrt not in _WRT:
        raise InputError(f"wrt: expected 'pi' (virtual rotations) or 'p' (Euler parameters), got {wrt!r}")


def _vector_block(p, v, wrt):
    # d(A v')/d pi' = -A v'~ ; d(A v')/dp = -2 A v'~ G
    B = -(_ep_to_rotation(p) @ _skew(v))  # (..., 3, 3)
    return B if wrt == "pi" else 2.0 * B @ _ep_G(p)


def vector_jacobian(ep: ArrayLike, v_local: ArrayLike, wrt: str = "pi") -> NDArray[np.float64]:
    r"""Rotation block of a body-fixed vector :math:`v = A v'`.

    .. math:: v_{\pi'} = -A\tilde v', \qquad v_p = -2 A \tilde v' G

    Parameters
    ----------
    ep : array-like, shape (..., 4)
        Unit Euler parameters of the body.
    v_local : array-like, shape (..., 3)
        The vector in the body frame.
    wrt : {"pi", "p"}
        Coefficient of ω' (3 columns) or of ṗ (4 columns).

    Returns
    -------
    ndarray, shape (..., 3, 3) or (..., 3, 4)
    """
    _check_wrt(wrt)
    p = as_ep(ep)
    v = as_array(v_local, "v_local", (3,))
    (p, v), _ = broadcast_batch([("ep", p, 1), ("v_local", v, 1)])
    with np.errstate(over="ignore", invalid="ignore"):
        return finite_result(_vector_block(p, v, wrt), "v_local")


def point_jacobian(ep: ArrayLike, s_local: ArrayLike, wrt: str = "pi") -> NDArray[np.float64]:
    r"""Jacobian of a body-fixed point with respect to the body's coordinates.

    .. math:: \dot r^P = [I,\ -A\tilde s'] \begin{bmatrix}\dot r\\ \omega'\end{bmatrix}
              = [I,\ -2A\tilde s' G] \begin{bmatrix}\dot r\\ \dot p\end{bmatrix}

    Parameters
    ----------
    ep : array-like, shape (..., 4)
        Unit Euler parameters ``[e0, e1, e2, e3]`` of the body.
    s_local : array-like, shape (..., 3)
        Point in the body frame, [m].
    wrt : {"pi", "p"}
        ``"pi"``: coefficient of ``[r_dot; omega_local]`` (3 x 6);
        ``"p"``: coefficient of ``[r_dot; p_dot]`` (3 x 7).

    Returns
    -------
    ndarray, shape (..., 3, 6) or (..., 3, 7)
    """
    _check_wrt(wrt)
    p = as_ep(ep)
    s = as_array(s_local, "s_local", (3,))
    (p, s), batch = broadcast_batch([("ep", p, 1), ("s_local", s, 1)])
    with np.errstate(over="ignore", invalid="ignore"):
        B = finite_result(_vector_block(p, s, wrt), "s_local")
    J = np.zeros(batch + (3, 3 + B.shape[-1]))
    J[..., 0, 0] = J[..., 1, 1] = J[..., 2, 2] = 1.0
    J[..., 3:] = B
    return J
