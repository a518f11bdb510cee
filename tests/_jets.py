"""Taylor jets for the closed-form joint tests: arrays of exact time derivatives [f, f', ..., f^(K)].

Independent of mbkin's kinematics (product and chain rules by hand); shared by
tests/test_constraints.py and tests/test_mechanism.py.
"""

from __future__ import annotations

from math import comb

import numpy as np

from mbkin.rotation import _ep_to_rotation, _rotation_to_ep, _skew

K = 4  # derivative levels carried by the jets (snap)


# --- jets: arrays of derivatives [f, f', ..., f^(K)] on axis 0 -------------------------------

def jmul(f, g, op=np.multiply):
    return np.stack([sum(comb(k, m) * op(f[m], g[k - m]) for m in range(k + 1))
                     for k in range(len(f))])


def jmat(F, G):
    return jmul(F, G, np.matmul)


def jmatvec(F, v):
    # F jet (K+1, 3, 3) times v: a jet (K+1, 3) or a constant (3,)
    v = np.asarray(v, dtype=float)
    return jmul(F, jconst(v) if v.ndim == 1 else v, lambda a, b: a @ b)


def jconst(c):
    c = np.asarray(c, dtype=float)
    out = np.zeros((K + 1,) + c.shape)
    out[0] = c
    return out


def jpoly(coef, t):
    """Derivatives 0..K of sum c_j t^j (coef (P, ...))."""
    coef = np.asarray(coef, dtype=float)
    out = np.zeros((K + 1,) + coef.shape[1:])
    for k in range(K + 1):
        for j in range(k, len(coef)):
            fac = np.prod(np.arange(j - k + 1, j + 1)) if k else 1.0
            out[k] = out[k] + coef[j] * fac * t ** (j - k)
    return out


def jsincos(th):
    s, c = np.zeros(K + 1), np.zeros(K + 1)
    s[0], c[0] = np.sin(th[0]), np.cos(th[0])
    for k in range(K):
        s[k + 1] = sum(comb(k, m) * c[m] * th[k - m + 1] for m in range(k + 1))
        c[k + 1] = -sum(comb(k, m) * s[m] * th[k - m + 1] for m in range(k + 1))
    return s, c


def jrot(u, th):
    """Rodrigues rotation about the unit axis u by the angle jet th: (K+1, 3, 3)."""
    U = _skew(np.asarray(u, float) / np.linalg.norm(u))
    s, c = jsincos(th)
    R = s[:, None, None] * U + (-c)[:, None, None] * (U @ U)
    R[0] += np.eye(3) + U @ U
    return R


def to_qx(r, A):
    """q (7,) and x (K, 6) of a body from its position and rotation jets."""
    q = np.concatenate([r[0], _rotation_to_ep(A[0])])
    L = jmat(np.swapaxes(A[:K], 1, 2), A[1:])          # A^T A_dot, derivatives 0..K-1
    w = np.stack([L[:, 2, 1], L[:, 0, 2], L[:, 1, 0]], axis=-1)
    return q, np.concatenate([r[1:], w], axis=1)


def random_rotation(rng):
    p = rng.normal(size=4)
    return _ep_to_rotation(p / np.linalg.norm(p))


def free_motion(rng, t):
    """A general rigid motion: r polynomial, A = Rot(u1, th1) A0 Rot(u2, th2)."""
    r = jpoly(rng.normal(size=(5, 3)) * [[1], [1], [0.5], [0.3], [0.2]], t)
    th1 = jpoly(rng.normal(size=4), t)
    th2 = jpoly(rng.normal(size=4), t)
    A = jmat(jmat(jrot(rng.normal(size=3), th1), jconst(random_rotation(rng))),
             jrot(rng.normal(size=3), th2))
    return r, A


def frame_taking(h_from, h_to):
    """A rotation R with R h_from = h_to (unit vectors)."""
    a, b = h_from / np.linalg.norm(h_from), h_to / np.linalg.norm(h_to)
    v, c = np.cross(a, b), a @ b
    V = _skew(v)
    return np.eye(3) + V + V @ V / (1 + c)
