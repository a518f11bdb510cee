"""Where the camera looks from: the scene's bounding box, and a plane's normal for planar scenes."""

from __future__ import annotations

import numpy as np

FOV = np.radians(75.0)  # meshcat's default camera: vertical field of view
_OBLIQUE = np.array([1.0, 0.75, 0.45])  # default direction from the scene to the camera
_UP = np.array([0.0, 0.0, 1.0])


def plane_normal(points, tolerance=1e-6):
    """Unit normal of the plane holding every point (N, 3), or None if they span 3-D.

    Points within `tolerance` times the scene's size of their best-fit plane count
    as planar; collinear or coincident points give None too (no single plane).
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    if len(pts) < 3:
        return None
    centred = pts - pts.mean(axis=0)
    _, sv, vt = np.linalg.svd(centred, full_matrices=False)
    if sv[0] == 0 or sv[1] < 1e-6 * sv[0] or sv[2] > tolerance * sv[0]:
        return None
    return vt[2] / np.linalg.norm(vt[2])


def view(points, normal=None):
    """(target, camera position, radius) framing the bounding box of `points` (N, 3) [m].

    The camera sits on the bounding sphere's axis at the distance where the
    sphere fills the vertical field of view, along `normal` (a planar scene,
    seen square on; tilted by 0.1 degree when the normal is vertical, so
    meshcat's up axis stays defined) or obliquely from above.
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre = 0.5 * (lo + hi)
    radius = max(0.05, 0.5 * float(np.linalg.norm(hi - lo)))  # [m]
    if normal is None:
        direction = _OBLIQUE / np.linalg.norm(_OBLIQUE)
    else:
        direction = np.asarray(normal, dtype=float) / np.linalg.norm(normal)
        if direction @ (_OBLIQUE + _UP) < 0:
            direction = -direction  # look from the side the default view looks from
        if abs(direction @ _UP) > 0.9999:
            direction = direction + np.array([0.0, -1.7e-3, 0.0])  # about 0.1 deg
            direction /= np.linalg.norm(direction)
    distance = 0.95 * radius / np.sin(0.5 * FOV)  # the box inside its sphere leaves a margin
    if normal is not None:
        # a flat scene seen square on: its in-plane extent fits the view (aspect >= 4:3)
        n = np.asarray(normal, dtype=float) / np.linalg.norm(normal)
        v = _UP - (_UP @ n) * n
        if np.linalg.norm(v) < 1e-6:
            v = np.array([0.0, 1.0, 0.0]) - n[1] * n
        v /= np.linalg.norm(v)  # screen up
        u = np.cross(v, n)  # screen right
        half_u = 0.5 * float(np.ptp(pts @ u))
        half_v = 0.5 * float(np.ptp(pts @ v))
        half_n = 0.5 * float(np.ptp(pts @ n))
        distance = half_n + 1.25 * max(half_v, half_u / 1.33, 0.05) / np.tan(0.5 * FOV)
    return centre, centre + distance * direction, radius
