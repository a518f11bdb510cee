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

    The camera looks at the box's centre along `normal` (a planar scene, seen
    square on; tilted by 0.1 degree when the normal is vertical, so meshcat's
    up axis stays defined) or obliquely from above, from the nearest distance
    at which every point is in meshcat's field of view (75 deg vertical, a
    window at least 4:3 wide), with a 25 % margin (arrows reach out of the box).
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
    # the nearest distance at which every point is inside the view (aspect >= 4:3), 25 % margin for the arrows
    up = _UP - (_UP @ direction) * direction
    if np.linalg.norm(up) < 1e-6:
        up = np.array([0.0, 1.0, 0.0]) - direction[1] * direction
    up /= np.linalg.norm(up)
    right = np.cross(up, direction)
    rel = pts - centre
    toward = rel @ direction  # how far each point is toward the camera
    tan_v = np.tan(0.5 * FOV)
    lateral = np.maximum(np.abs(rel @ up) / tan_v, np.abs(rel @ right) / (tan_v * 4.0 / 3.0))
    distance = float(np.max(toward + 1.25 * lateral))
    distance = max(distance, float(toward.max()) + 0.05, 0.1)
    return centre, centre + distance * direction, radius
