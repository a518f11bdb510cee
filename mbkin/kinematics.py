r"""Body and point kinematics to snap: the seed's Ȧ … A⁗ (β, H, W), BodyMotion, PointMotion.

A body carries its position r, rotation A and the time derivatives
``linear = [r', r'', r''', r'''']`` and ``angular = [w, w', w'', w''']`` (world
components). A point fixed in it at ``s_local`` moves as

.. math:: r^{P(k)} = r^{(k)} + A^{(k)} s'^P

Names: W = ω̃ (world), L = ω̃' (body frame); d, dd, ddd mark time derivatives.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._validate import as_array, as_rotation, broadcast_batch, finite_result
from .errors import InputError
from .rotation import skew_unchecked as _skew

__all__ = [
    "BodyMotion",
    "PointMotion",
    "rotation_derivatives",
    "point_motion",
    "vector_derivatives",
    "angular_to_local",
    "angular_to_world",
    "beta",
    "H",
    "W",
    "beta_local",
    "H_local",
    "W_local",
    "MAX_ORDER",
]

MAX_ORDER = 4  # snap
_LEVELS = ("velocity", "acceleration", "jerk", "snap")


def _cross(a, b):
    # a x b on the last axis, broadcasting; cheaper than np.cross on tiny trailing axes
    ax, ay, az = a[..., 0], a[..., 1], a[..., 2]
    bx, by, bz = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx], axis=-1)


def _matvec(A, v):
    # A @ v for (..., 3, 3) and (..., 3)
    return np.einsum("...ij,...j->...i", A, v)


def _tmatvec(A, v):
    # A^T @ v
    return np.einsum("...ji,...j->...i", A, v)


# --- the seed's matrices -------------------------------------------------------------------

def beta(omega: ArrayLike, omega_dot: ArrayLike) -> NDArray[np.float64]:
    r"""The seed's world β: :math:`\ddot A = \beta A`.

    .. math:: \beta = \dot{\tilde\omega} + \tilde\omega\tilde\omega

    Parameters
    ----------
    omega, omega_dot : array-like, shape (..., 3)
        Angular velocity and acceleration, world frame, [rad/s], [rad/s²].

    Returns
    -------
    ndarray, shape (..., 3, 3)
    """
    Wm, Wd = _skew(as_array(omega, "omega", (3,))), _skew(as_array(omega_dot, "omega_dot", (3,)))
    return Wd + Wm @ Wm


def H(omega: ArrayLike, omega_dot: ArrayLike) -> NDArray[np.float64]:
    r"""The seed's world H (not angular momentum): :math:`\dddot A = (\ddot{\tilde\omega} + H) A`.

    .. math:: H = 2\dot{\tilde\omega}\tilde\omega + \tilde\omega\dot{\tilde\omega} + \tilde\omega^3

    Parameters
    ----------
    omega, omega_dot : array-like, shape (..., 3)
        World frame.

    Returns
    -------
    ndarray, shape (..., 3, 3)
    """
    Wm, Wd = _skew(as_array(omega, "omega", (3,))), _skew(as_array(omega_dot, "omega_dot", (3,)))
    return _H(Wm, Wd)


def W(omega: ArrayLike, omega_dot: ArrayLike, omega_ddot: ArrayLike) -> NDArray[np.float64]:
    r"""The seed's world W of the snap: :math:`A'''' = (\dddot{\tilde\omega} + W) A`.

    .. math:: W = 3\ddot{\tilde\omega}\tilde\omega + 3\dot{\tilde\omega}^2 + \tilde\omega\ddot{\tilde\omega}
              + 3\dot{\tilde\omega}\tilde\omega^2 + 2\tilde\omega\dot{\tilde\omega}\tilde\omega
              + \tilde\omega^2\dot{\tilde\omega} + \tilde\omega^4

    Parameters
    ----------
    omega, omega_dot, omega_ddot : array-like, shape (..., 3)
        World frame.

    Returns
    -------
    ndarray, shape (..., 3, 3)
    """
    Wm = _skew(as_array(omega, "omega", (3,)))
    Wd = _skew(as_array(omega_dot, "omega_dot", (3,)))
    Wdd = _skew(as_array(omega_ddot, "omega_ddot", (3,)))
    return _Wsnap(Wm, Wd, Wdd)


def beta_local(omega_local: ArrayLike, omega_dot_local: ArrayLike) -> NDArray[np.float64]:
    r"""The seed's body-frame β': :math:`\ddot A = A \beta'`, :math:`\beta' = \dot L + L L`.

    Parameters
    ----------
    omega_local, omega_dot_local : array-like, shape (..., 3)
        Body-frame angular velocity and its derivative.

    Returns
    -------
    ndarray, shape (..., 3, 3)
    """
    L = _skew(as_array(omega_local, "omega_local", (3,)))
    Ld = _skew(as_array(omega_dot_local, "omega_dot_local", (3,)))
    return Ld + L @ L


def H_local(omega_local: ArrayLike, omega_dot_local: ArrayLike) -> NDArray[np.float64]:
    r"""The seed's body-frame H': :math:`\dddot A = A(\ddot L + H')`.

    .. math:: H' = 2 L \dot L + \dot L L + L^3

    Returns
    -------
    ndarray, shape (..., 3, 3)
    """
    L = _skew(as_array(omega_local, "omega_local", (3,)))
    Ld = _skew(as_array(omega_dot_local, "omega_dot_local", (3,)))
    return _H_local(L, Ld)


def W_local(omega_local: ArrayLike, omega_dot_local: ArrayLike,
            omega_ddot_local: ArrayLike) -> NDArray[np.float64]:
    r"""The seed's body-frame W' of the snap: :math:`A'''' = A(\dddot L + W')`.

    .. math:: W' = \ddot L L + 3 \dot L^2 + 3 L \ddot L + \dot L L^2 + 2 L \dot L L + 3 L^2 \dot L + L^4

    Returns
    -------
    ndarray, shape (..., 3, 3)
    """
    L = _skew(as_array(omega_local, "omega_local", (3,)))
    Ld = _skew(as_array(omega_dot_local, "omega_dot_local", (3,)))
    Ldd = _skew(as_array(omega_ddot_local, "omega_ddot_local", (3,)))
    return _Wsnap_local(L, Ld, Ldd)


def _H(Wm, Wd):
    WW = Wm @ Wm
    return 2 * Wd @ Wm + Wm @ Wd + WW @ Wm


def _Wsnap(Wm, Wd, Wdd):
    WW = Wm @ Wm
    return (3 * Wdd @ Wm + 3 * Wd @ Wd + Wm @ Wdd + 3 * Wd @ WW + 2 * Wm @ Wd @ Wm
            + WW @ Wd + WW @ WW)


def _H_local(L, Ld):
    LL = L @ L
    return 2 * L @ Ld + Ld @ L + LL @ L


def _Wsnap_local(L, Ld, Ldd):
    LL = L @ L
    return (Ldd @ L + 3 * Ld @ Ld + 3 * L @ Ldd + Ld @ LL + 2 * L @ Ld @ L
            + 3 * LL @ Ld + LL @ LL)


def _rotation_derivatives_world(A, w):
    # [A_dot, A_ddot, A_dddot, A_ddddot][:n] by the seed's world forms W A, beta A, (Wdd + H) A, ...
    n = w.shape[-2]
    S = [_skew(w[..., k, :]) for k in range(n)]  # W, Wd, Wdd, Wddd
    out = []
    if n >= 1:
        out.append(S[0] @ A)
    if n >= 2:
        out.append((S[1] + S[0] @ S[0]) @ A)
    if n >= 3:
        out.append((S[2] + _H(S[0], S[1])) @ A)
    if n >= 4:
        out.append((S[3] + _Wsnap(S[0], S[1], S[2])) @ A)
    return np.stack(out, axis=-3) if out else np.zeros(A.shape[:-2] + (0, 3, 3))


def _rotation_derivatives_local(A, wl):
    # the seed's body-frame forms A L, A beta', A (Ldd + H'), A (Lddd + W')
    n = wl.shape[-2]
    S = [_skew(wl[..., k, :]) for k in range(n)]  # L, Ld, Ldd, Lddd
    out = []
    if n >= 1:
        out.append(A @ S[0])
    if n >= 2:
        out.append(A @ (S[1] + S[0] @ S[0]))
    if n >= 3:
        out.append(A @ (S[2] + _H_local(S[0], S[1])))
    if n >= 4:
        out.append(A @ (S[3] + _Wsnap_local(S[0], S[1], S[2])))
    return np.stack(out, axis=-3) if out else np.zeros(A.shape[:-2] + (0, 3, 3))


def _check_order(arr, name):
    n = arr.shape[-2]
    if n > MAX_ORDER:
        raise InputError(f"{name}: expected shape (..., n, 3) with n <= {MAX_ORDER} "
                         f"(velocity .. snap), got {arr.shape}")
    return n


def rotation_derivatives(rotation: ArrayLike, angular: ArrayLike, local: bool = False) -> NDArray[np.float64]:
    r"""Time derivatives of a rotation matrix by the seed's formulas.

    World forms (``local=False``; ``angular = [w, w', w'', w''']``):

    .. math:: \dot A = \tilde\omega A,\; \ddot A = \beta A,\; \dddot A = (\ddot{\tilde\omega} + H) A,\;
              A'''' = (\dddot{\tilde\omega} + W) A

    Body-frame forms (``local=True``; ``angular`` holds body-frame derivatives
    ``[w', w'_dot, ...]``):

    .. math:: \dot A = A L,\; \ddot A = A\beta',\; \dddot A = A(\ddot L + H'),\; A'''' = A(\dddot L + W')

    Parameters
    ----------
    rotation : array-like, shape (..., 3, 3)
        A, body to world.
    angular : array-like, shape (..., n, 3)
        Angular velocity and its n - 1 derivatives, n <= 4, [rad/s^k].
    local : bool
        Read `angular` as body-frame components and use the body-frame forms.

    Returns
    -------
    ndarray, shape (..., n, 3, 3)
        ``[A_dot, A_ddot, A_dddot, A_ddddot][:n]`` in [1/s^k].
    """
    if not isinstance(local, (bool, np.bool_)):
        raise InputError(f"local: expected True or False, got {local!r}")
    A = as_rotation(rotation, "rotation")
    w = as_array(angular, "angular", (None, 3))
    _check_order(w, "angular")
    (A, w), _ = broadcast_batch([("rotation", A, 2), ("angular", w, 2)])
    with np.errstate(over="ignore", invalid="ignore"):
        out = _rotation_derivatives_local(A, w) if local else _rotation_derivatives_world(A, w)
    return finite_result(out, "angular")


def _angular_to_local(A, w):
    # w' = A^T w, w'_dot = A^T w_dot, w'_ddot = A^T (w_ddot - w x w_dot),
    # w'_dddot = A^T (w_dddot - 2 w x w_ddot + w x (w x w_dot))
    n = w.shape[-2]
    out = [w[..., k, :] for k in range(n)]
    if n >= 3:
        out[2] = out[2] - _cross(w[..., 0, :], w[..., 1, :])
    if n >= 4:
        w0 = w[..., 0, :]
        out[3] = out[3] - 2 * _cross(w0, w[..., 2, :]) + _cross(w0, _cross(w0, w[..., 1, :]))
    return np.stack(out, axis=-2) @ A if n else w.copy()     # rows (A^T x)^T = x^T A


def _angular_to_world(A, wl):
    # w = A w', w_dot = A w'_dot, w_ddot = A (w'_ddot + w' x w'_dot),
    # w_dddot = A (w'_dddot + 2 w' x w'_ddot + w' x (w' x w'_dot))
    n = wl.shape[-2]
    out = [wl[..., k, :] for k in range(n)]
    if n >= 3:
        out[2] = out[2] + _cross(wl[..., 0, :], wl[..., 1, :])
    if n >= 4:
        w0 = wl[..., 0, :]
        out[3] = out[3] + 2 * _cross(w0, wl[..., 2, :]) + _cross(w0, _cross(w0, wl[..., 1, :]))
    return np.einsum("...ij,...kj->...ki", A, np.stack(out, axis=-2)) if n else wl.copy()


def angular_to_local(rotation: ArrayLike, angular: ArrayLike) -> NDArray[np.float64]:
    r"""World angular derivatives ``[w, w', w'', w''']`` to body-frame ``[w', ẇ', ẅ', w⃛']``.

    .. math:: \omega' = A^T\omega,\; \dot\omega' = A^T\dot\omega,\;
              \ddot\omega' = A^T(\ddot\omega - \tilde\omega\dot\omega),\;
              \dddot\omega' = A^T(\dddot\omega - 2\tilde\omega\ddot\omega + \tilde\omega\tilde\omega\dot\omega)

    Parameters
    ----------
    rotation : array-like, shape (..., 3, 3)
    angular : array-like, shape (..., n, 3), n <= 4, world frame

    Returns
    -------
    ndarray, shape (..., n, 3), body frame
    """
    A = as_rotation(rotation, "rotation")
    w = as_array(angular, "angular", (None, 3))
    _check_order(w, "angular")
    (A, w), _ = broadcast_batch([("rotation", A, 2), ("angular", w, 2)])
    with np.errstate(over="ignore", invalid="ignore"):
        return finite_result(_angular_to_local(A, w), "angular")


def angular_to_world(rotation: ArrayLike, angular_local: ArrayLike) -> NDArray[np.float64]:
    r"""Body-frame angular derivatives to world ones (inverse of :func:`angular_to_local`).

    .. math:: \ddot\omega = A(\ddot\omega' + L\dot\omega'),\;
              \dddot\omega = A(\dddot\omega' + 2L\ddot\omega' + LL\dot\omega')

    Parameters
    ----------
    rotation : array-like, shape (..., 3, 3)
    angular_local : array-like, shape (..., n, 3), n <= 4, body frame

    Returns
    -------
    ndarray, shape (..., n, 3), world frame
    """
    A = as_rotation(rotation, "rotation")
    w = as_array(angular_local, "angular_local", (None, 3))
    _check_order(w, "angular_local")
    (A, w), _ = broadcast_batch([("rotation", A, 2), ("angular_local", w, 2)])
    with np.errstate(over="ignore", invalid="ignore"):
        return finite_result(_angular_to_world(A, w), "angular_local")


# the one binomial table of mbkin: _BINOMIAL[k][j] = C(k, j), k = 0..4 (the derivative orders
# to snap); the tree recursion, the constraint primitives and the compiled kernels
# (mbkin._kernels.common.BINOM) all read it
_BINOMIAL = ((1.0,), (1.0, 1.0), (1.0, 2.0, 1.0), (1.0, 3.0, 3.0, 1.0), (1.0, 4.0, 6.0, 4.0, 1.0))


_BLOCK = 2048  # instances per block of _leibniz: its work arrays stay in the L2 cache


def _leibniz(u, w, n, out=None):
    r"""Levels :math:`[u, \dot u, \dots, u^{(n)}]` of a body-fixed vector, component first.

    The Leibniz recursion :math:`u^{(k+1)} = \sum_j \binom{k}{j}
    \omega^{(j)} \times u^{(k-j)}` (the time derivatives of :math:`\dot u = \omega \times u`),
    level by level through :func:`_leibniz_step` (the one numpy Leibniz step); used by
    :func:`_vector_derivatives` and the constraint primitives.

    Parameters
    ----------
    u : ndarray, shape (3, ...)
        u = A v' (world), components on axis 0.
    w : ndarray, shape (nw, 3, ...)
        World angular derivatives :math:`\omega^{(0..nw-1)}`; the levels from nw on
        are zero (nw < n skips their terms). Batch axes broadcast with u's.
    n : int
        Number of derivative levels, 0..4.
    out : ndarray, shape (n + 1, 5, ...), optional
        Where to write the levels (allocated if None).

    Returns
    -------
    ndarray, shape (n + 1, 3, ...)
        ``out[:, :3]``: each vector is stored cyclically extended ``[x, y, z, x, y]``,
        so that a cross product is two products of shifted slices. One-dimensional
        batches are worked through in blocks of ``_BLOCK`` (cache-sized work arrays).
    """
    batch = np.broadcast_shapes(u.shape[1:], w.shape[2:])
    if out is None:
        out = np.empty((n + 1, 5) + batch)
    if len(batch) == 1 and batch[0] > _BLOCK:
        u, w = np.broadcast_to(u, (3,) + batch), np.broadcast_to(w, w.shape[:2] + batch)
        for b0 in range(0, batch[0], _BLOCK):
            b = slice(b0, b0 + _BLOCK)
            _leibniz_block(u[:, b], w[..., b], n, out[..., b])
    else:
        _leibniz_block(u, w, n, out)
    return out[:, :3]


def _leibniz_block(u, w, n, L):
    nw = min(w.shape[0], n)
    L[0, :3] = u
    if n == 0:
        return
    _cyclic(L[0])
    W = np.empty((nw, 5) + L.shape[2:])
    W[:, :3] = w[:nw]
    _cyclic(W, 1)
    work = (np.empty((3,) + L.shape[2:]), np.empty((3,) + L.shape[2:]))
    for k in range(n):
        terms = min(k + 1, nw)                     # w^(j), j < terms, are nonzero
        if terms == 0:
            L[k + 1] = 0.0
            continue
        _leibniz_step(W, L, k, terms, work)
        _cyclic(L[k + 1])


def _cyclic(x, axis=0):
    # complete the cyclic extension [x, y, z] -> [x, y, z, x, y] of the vectors on `axis` of x
    if axis == 0:
        x[3:] = x[:2]
    else:
        x[:, 3:] = x[:, :2]
    return x


def _leibniz_step(W, L, k, terms=None, work=None):
    r"""Level k+1 of body-fixed vectors, :math:`\sum_{j<terms} \binom{k}{j}\, \omega^{(j)} \times u^{(k-j)}`.

    The one numpy Leibniz step of mbkin: :func:`_leibniz` and the robot tree
    recursion (:mod:`mbkin.robot.tree`) build every level with it; the compiled twin
    is :func:`mbkin._kernels.common.leibniz_step`. Vectors are stored cyclically
    extended, ``[x, y, z, x, y]`` on axis 1 (complete them with :func:`_cyclic`), so
    that a cross product is two products of shifted slices.

    Parameters
    ----------
    W : ndarray, shape (>= terms, 5, ...)
        :math:`\omega^{(j)}`, extended; batch axes broadcast with L's (e.g.
        (n, 5, 1, N) against rows (n + 1, 5, R, N)).
    L : ndarray, shape (>= k + 2, 5, ...)
        Levels :math:`u^{(0..k)}`, extended (read); level k+1 is written to
        ``L[k + 1, :3]`` (its extension is left to the caller, who may first add a
        source term).
    k : int
        The level differentiated, 0..4.
    terms : int, optional
        Number of terms (default k + 1); fewer when the higher levels of ω are zero.
    work : (ndarray, ndarray), optional
        Two scratch arrays of the shape of ``L[k + 1, :3]`` (allocated if None).
    """
    terms = k + 1 if terms is None else terms
    out = L[k + 1, :3]
    shape = out.shape
    if work is None:
        t, s = np.empty(shape), np.empty(shape)
    else:
        t, s = work
    row = _BINOMIAL[k]
    for j in range(terms):                         # C(k, j) w^(j) x u^(k - j), in j order
        Wj, Uj = W[j], L[k - j]
        np.multiply(Wj[1:4], Uj[2:5], out=t if j else out)
        np.multiply(Wj[2:5], Uj[1:4], out=s)
        if j == 0:
            out -= s
            continue
        t -= s
        if row[j] != 1.0:
            t *= row[j]
        out += t


def _vector_derivatives(u, w):
    # u = A v' (world) (..., 3), w (..., n, 3) -> [u', ..., u^(n)] (..., n, 3), by _leibniz
    n = w.shape[-2]
    if n == 0:
        return np.zeros(u.shape[:-1] + (0, 3))
    L = _leibniz(np.moveaxis(u, -1, 0), np.moveaxis(w, (-2, -1), (0, 1)), n)
    return np.ascontiguousarray(np.moveaxis(L[1:], (0, 1), (-2, -1)))


def vector_derivatives(rotation: ArrayLike, angular: ArrayLike, v_local: ArrayLike) -> NDArray[np.float64]:
    r"""Time derivatives of a vector fixed in a body, :math:`(A v')^{(k)} = A^{(k)} v'`.

    Computed by the recursion :math:`u^{(k+1)} = \sum_j \binom{k}{j} \omega^{(j)} \times u^{(k-j)}`
    (the time derivatives of :math:`\dot u = \omega\times u`), which equals the seed's
    matrix forms.

    Parameters
    ----------
    rotation : array-like, shape (..., 3, 3)
    angular : array-like, shape (..., n, 3), world frame
    v_local : array-like, shape (..., 3), body frame

    Returns
    -------
    ndarray, shape (..., n, 3), world frame
    """
    A = as_rotation(rotation, "rotation")
    w = as_array(angular, "angular", (None, 3))
    _check_order(w, "angular")
    v = as_array(v_local, "v_local", (3,))
    (A, w, v), _ = broadcast_batch([("rotation", A, 2), ("angular", w, 2), ("v_local", v, 1)])
    with np.errstate(over="ignore", invalid="ignore"):
        return finite_result(_vector_derivatives(_matvec(A, v), w), "angular or v_local")


def _batch_index(index, batch_shape):
    # an index of the batch dimensions only: never the trailing (n, 3) or (3, 3) axes
    if not isinstance(index, tuple):
        index = (index,)
    if len(index) > len(batch_shape) or any(i is Ellipsis or i is None for i in index):
        raise InputError(f"index: expected at most {len(batch_shape)} batch indices "
                         f"(batch shape {batch_shape}; no Ellipsis or None), got {index!r}")
    return index


class BodyMotion:
    """Pose of a body and `order` time derivatives, world components.

    Parameters
    ----------
    position : array-like, shape (..., 3)
        r, origin of the body frame in the world frame, [m].
    rotation : array-like, shape (..., 3, 3)
        A, body to world.
    linear : array-like, shape (..., n, 3)
        ``[r', r'', r''', r''''][:n]``, world frame, [m/s^k].
    angular : array-like, shape (..., n, 3)
        ``[w, w', w'', w'''][:n]``, world frame, [rad/s^k].

    The batch (leading) dimensions of the four arrays broadcast together.
    """

    __slots__ = ("position", "rotation", "linear", "angular")

    def __init__(self, position: ArrayLike, rotation: ArrayLike, linear: ArrayLike, angular: ArrayLike) -> None:
        r = as_array(position, "position", (3,))
        A = as_rotation(rotation, "rotation")
        lin = as_array(linear, "linear", (None, 3))
        ang = as_array(angular, "angular", (None, 3))
        if lin.shape[-2] != ang.shape[-2]:
            raise InputError(f"linear and angular: expected the same order n in (..., n, 3), "
                             f"got linear {lin.shape} and angular {ang.shape}")
        _check_order(lin, "linear")
        (r, A, lin, ang), _ = broadcast_batch([("position", r, 1), ("rotation", A, 2),
                                               ("linear", lin, 2), ("angular", ang, 2)])
        self.position, self.rotation, self.linear, self.angular = r, A, lin, ang

    @classmethod
    def _trusted(cls, position, rotation, linear, angular):
        # internal constructor: arrays already checked and of one batch shape
        self = cls.__new__(cls)
        self.position, self.rotation, self.linear, self.angular = position, rotation, linear, angular
        return self

    @classmethod
    def from_local(cls, position: ArrayLike, rotation: ArrayLike, linear: ArrayLike,
                   angular_local: ArrayLike) -> BodyMotion:
        """Build from body-frame angular derivatives ``[w', ẇ', ẅ', w⃛']`` (see :func:`angular_to_world`).

        `position`, `rotation` and `linear` are as in the constructor (world frame).
        """
        A = as_rotation(rotation, "rotation")
        wl = as_array(angular_local, "angular_local", (None, 3))
        _check_order(wl, "angular_local")
        (A2, wl), _ = broadcast_batch([("rotation", A, 2), ("angular_local", wl, 2)])
        with np.errstate(over="ignore", invalid="ignore"):
            w = finite_result(_angular_to_world(A2, wl), "angular_local")
        return cls(position, rotation, linear, w)

    @property
    def order(self) -> int:
        """Number of time derivatives carried: 1 velocity … 4 snap."""
        return self.linear.shape[-2]

    @property
    def batch_shape(self) -> tuple[int, ...]:
        """The leading (sample) dimensions."""
        return self.position.shape[:-1]

    def angular_local(self) -> NDArray[np.float64]:
        """Body-frame angular derivatives ``[w', ẇ', ẅ', w⃛'][:n]``, shape (..., n, 3)."""
        return _angular_to_local(self.rotation, self.angular)

    def rotation_derivatives(self, local: bool = False) -> NDArray[np.float64]:
        """``[A_dot, A_ddot, ...][:n]``, (..., n, 3, 3), by the seed's world or body-frame forms."""
        if local:
            return _rotation_derivatives_local(self.rotation, self.angular_local())
        return _rotation_derivatives_world(self.rotation, self.angular)

    def ep(self) -> NDArray[np.float64]:
        """Euler parameters of the rotation, (..., 4), ``e0 >= 0``."""
        from .rotation import rotation_to_ep_unchecked

        return rotation_to_ep_unchecked(self.rotation)

    def __getitem__(self, index: Any) -> BodyMotion:
        """Index the batch dimensions: ``body[3]`` is the motion at sample 3."""
        index = _batch_index(index, self.batch_shape)
        return BodyMotion._trusted(self.position[index], self.rotation[index],
                                   self.linear[index], self.angular[index])

    def __repr__(self) -> str:
        return f"BodyMotion(batch_shape={self.batch_shape}, order={self.order})"


class PointMotion:
    """Position and time derivatives of a point, world frame.

    Attributes
    ----------
    position : ndarray, shape (..., 3)
        [m].
    derivatives : ndarray, shape (..., n, 3)
        ``[velocity, acceleration, jerk, snap][:n]`` in [m/s^k].
    """

    __slots__ = ("position", "derivatives")

    def __init__(self, position: NDArray[np.float64], derivatives: NDArray[np.float64]) -> None:
        self.position = position
        self.derivatives = derivatives

    @property
    def order(self) -> int:
        """Number of time derivatives carried: 1 velocity … 4 snap."""
        return self.derivatives.shape[-2]

    def _level(self, k):
        if self.order < k:
            raise InputError(f"order: this PointMotion carries {self.order} derivative(s), "
                             f"so it has no {_LEVELS[k - 1]} (order {k} needed); "
                             "evaluate the body motion to a higher order")
        return self.derivatives[..., k - 1, :]

    @property
    def velocity(self) -> NDArray[np.float64]:
        """(..., 3) [m/s]."""
        return self._level(1)

    @property
    def acceleration(self) -> NDArray[np.float64]:
        """(..., 3) [m/s²]."""
        return self._level(2)

    @property
    def jerk(self) -> NDArray[np.float64]:
        """(..., 3) [m/s³]."""
        return self._level(3)

    @property
    def snap(self) -> NDArray[np.float64]:
        """(..., 3) [m/s⁴]."""
        return self._level(4)

    def __getitem__(self, index: Any) -> PointMotion:
        """Index the batch dimensions: ``pm[3]`` is the point's motion at sample 3."""
        index = _batch_index(index, self.position.shape[:-1])
        return PointMotion(self.position[index], self.derivatives[index])

    def __repr__(self) -> str:
        return f"PointMotion(batch_shape={self.position.shape[:-1]}, order={self.order})"


def point_motion(body: BodyMotion, s_local: ArrayLike) -> PointMotion:
    r"""Position and time derivatives of a point fixed in a body.

    .. math:: r^{P(k)} = r^{(k)} + A^{(k)} s'^P

    Parameters
    ----------
    body : BodyMotion, batch shape (...)
        Motion of the body, world frame, order n.
    s_local : array-like, shape (..., 3)
        Point in the body frame, in [m]; its batch dimensions broadcast with the body's.

    Returns
    -------
    PointMotion
        position (..., 3) in [m]; derivatives (..., n, 3), world frame, in [m]/[s]^k.
    """
    if not isinstance(body, BodyMotion):
        raise InputError(f"body: expected a BodyMotion, got {type(body).__name__}")
    s = as_array(s_local, "s_local", (3,))
    (r, A, lin, ang, s), _ = broadcast_batch([("body", body.position, 1), ("body", body.rotation, 2),
                                              ("body", body.linear, 2), ("body", body.angular, 2),
                                              ("s_local", s, 1)])
    with np.errstate(over="ignore", invalid="ignore"):
        u = _matvec(A, s)  # s^P = A s', world
        pos, der = r + u, lin + _vector_derivatives(u, ang)
    finite_result(pos, "s_local")
    return PointMotion(pos, finite_result(der, "s_local or the body's motion"))


# --- unchecked kernels, public within the package --------------------------------------------
# The maths above without input checks, for callers inside mbkin whose arrays are already
# validated (robot motion, constraint primitives, kernels' twins). Not exported from mbkin;
# these are the names other modules import (not the underscored ones).
BINOMIAL = _BINOMIAL                                # rows k = 0.. of the binomial coefficients
leibniz_levels = _leibniz                           # levels of a body-fixed vector, component first
leibniz_step = _leibniz_step                        # one level, cyclic layout (robot tree recursion)
cyclic_extend = _cyclic                             # [x, y, z] -> [x, y, z, x, y] for leibniz_step
matvec_unchecked = _matvec                          # A (..., 3, 3) @ v (..., 3)
angular_to_local_unchecked = _angular_to_local      # see angular_to_local
angular_to_world_unchecked = _angular_to_world      # see angular_to_world
vector_derivatives_unchecked = _vector_derivatives  # see vector_derivatives
