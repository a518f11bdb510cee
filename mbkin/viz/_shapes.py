"""Placements of the viewer's simple shapes: arrows and bars along a vector, three.js quaternions."""

from __future__ import annotations

import numpy as np


def frames_along(direction):
    """Rotations whose y axis is the unit of `direction` (..., 3) -> (..., 3, 3), lengths (...)."""
    d = np.asarray(direction, dtype=float)
    length = np.linalg.norm(d, axis=-1)  # (...)
    safe = np.where(length > 1e-12, length, 1.0)[..., None]
    y = np.where(length[..., None] > 1e-12, d / safe, np.array([0.0, 0.0, 1.0]))  # (..., 3)
    helper = np.where(
        (np.abs(y[..., :1]) < 0.9), np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
    )
    x = np.cross(helper, y)
    x /= np.linalg.norm(x, axis=-1, keepdims=True)
    z = np.cross(x, y)
    return np.stack([x, y, z], axis=-1), length  # columns x, y, z


def homogeneous(rotation, translation, scale_y=None):
    """(..., 4, 4) from rotation (..., 3, 3), translation (..., 3) and an optional y scale (...)."""
    rotation = np.asarray(rotation, dtype=float)
    batch = rotation.shape[:-2]
    T = np.zeros((*batch, 4, 4))
    T[..., :3, :3] = rotation
    if scale_y is not None:
        T[..., :3, 1] *= np.asarray(scale_y, dtype=float)[..., None]
    T[..., :3, 3] = translation
    T[..., 3, 3] = 1.0
    return T


def js_quaternion(rotation):
    """three.js quaternions [x, y, z, w] (..., 4) of rotations (..., 3, 3)."""
    from ..rotation import rotation_to_ep_unchecked

    ep = rotation_to_ep_unchecked(np.asarray(rotation, dtype=float))  # [e0, e1, e2, e3], e0 scalar
    return np.concatenate([ep[..., 1:], ep[..., :1]], axis=-1)


def segment_transform(a, b):
    """Transform placing a y-axis cylinder of height |b - a| centred between a and b."""
    R, length = frames_along(np.asarray(b, float) - np.asarray(a, float))
    return homogeneous(R, 0.5 * (np.asarray(a, float) + np.asarray(b, float))), float(length)
