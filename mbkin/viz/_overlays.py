"""Point overlays: arrow scales, and the meshcat objects of arrows, paths, markers and triads.

Scene layout under ``overlays/<point>/``::

    velocity, acceleration, jerk, snap   arrows: local +y from 0 to 1 (shaft + head), scaled
    marker                               a ball at the point
    stem                                 a thin bar from the body's origin to the point
    path                                 a tube along the trajectory (WebGL ignores line widths)
    samples                              sample markers along the path
    triad                                x, y, z axes of the point's frame (red, green, blue)
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import InputError

ORDER_NAMES = ("velocity", "acceleration", "jerk", "snap")
#: colour of each order's arrows: (0xRRGGBB, name)
ORDER_COLOURS = {
    "velocity": (0x2CA02C, "green"),
    "acceleration": (0x1F77B4, "blue"),
    "jerk": (0xFF7F0E, "orange"),
    "snap": (0xD62728, "red"),
}
AUTO_LENGTH = 0.2  # [m] typical arrow length of an order whose scale is not given (see used_scales)
PATH_COLOUR = 0x9467BD
STEM_COLOUR = 0x555555
_AXIS_COLOURS = (0xE41A1C, 0x4DAF4A, 0x377EB8)  # x, y, z
_HEAD = 0.2  # fraction of an arrow's length taken by its head


def nice_scale(scale: float) -> float:
    """The largest 1-2-5 x 10^n value <= `scale` (> 0): legends read in round numbers."""
    n = math.floor(math.log10(scale))
    for mantissa in (5.0, 2.0, 1.0):
        value = mantissa * 10.0**n
        if value <= scale * (1 + 1e-12):
            return value
    return 10.0**n


def as_scales(scales, n: int) -> dict:
    """{order index k (0-based): scale} from a dict (names or 1-based orders), a sequence or None."""
    if scales is None:
        return {}
    if isinstance(scales, dict):
        out = {}
        for key, value in scales.items():
            if isinstance(key, str):
                if key not in ORDER_NAMES:
                    raise InputError(f"scales: expected keys among {ORDER_NAMES}, got {key!r}")
                k = ORDER_NAMES.index(key)
            else:
                k = int(key) - 1
                if not 0 <= k < 4:
                    raise InputError(f"scales: expected orders 1..4, got {key!r}")
            out[k] = value
    else:
        values = list(np.atleast_1d(np.asarray(scales, dtype=float)))
        if len(values) > 4:
            raise InputError(f"scales: expected at most 4 values, got {len(values)}")
        out = dict(enumerate(values))
    for k, value in out.items():
        value = float(value)
        if not np.isfinite(value) or value < 0:
            raise InputError(
                f"scales: expected finite values >= 0, got {value!r} for order {k + 1}"
            )
        out[k] = value
    return {k: v for k, v in out.items() if k < n}


def used_scales(derivs, scales, length: float = AUTO_LENGTH) -> dict:
    """{order name: scale [s^k]}: the given ones, the others so a typical arrow is about `length`.

    An automatic scale is :func:`nice_scale` of ``length / typical``, where
    ``typical`` is the larger of the 75th percentile of the magnitudes over the
    samples and a third of their peak: a typical arrow is 0.4 to 1 times
    `length` [m], none is longer than 3 times `length`.
    """
    n = derivs.shape[-2]
    given = as_scales(scales, n)
    norms = np.linalg.norm(derivs, axis=-1).reshape(-1, n)  # (T, n)
    # the typical size, not the one-off peak: the 75th percentile, at least a third of the peak
    typical = np.maximum(np.percentile(norms, 75, axis=0), norms.max(axis=0) / 3.0)  # (n,)
    used = {}
    for k in range(n):
        if k in given:
            used[ORDER_NAMES[k]] = given[k]
        else:
            used[ORDER_NAMES[k]] = nice_scale(length / typical[k]) if typical[k] > 0 else 1.0
    return used


def point_arrays(motion):
    """(position (3,) or (T, 3), derivatives (n, 3) or (T, n, 3)) of a PointMotion, checked."""
    position = np.asarray(getattr(motion, "position", None), dtype=float)
    derivs = np.asarray(getattr(motion, "derivatives", None), dtype=float)
    if position.ndim not in (1, 2) or position.shape[-1] != 3:
        raise InputError(f"motion.position: expected shape (3,) or (T, 3), got {position.shape}")
    if (
        derivs.shape[:-2] != position.shape[:-1]
        or derivs.shape[-1] != 3
        or not 1 <= derivs.shape[-2] <= 4
    ):
        raise InputError(
            f"motion.derivatives: expected shape {position.shape[:-1] + ('n', 3)} with n in 1..4, "
            f"got {derivs.shape}"
        )
    if not (np.all(np.isfinite(position)) and np.all(np.isfinite(derivs))):
        raise InputError("motion: expected finite positions and derivatives")
    return position, derivs


def _material(colour, opacity=1.0):
    import meshcat.geometry as mg

    if opacity < 1.0:
        return mg.MeshLambertMaterial(color=colour, opacity=opacity, transparent=True)
    return mg.MeshLambertMaterial(color=colour)


def draw_arrows(node, n: int, radius: float) -> None:
    """Arrows of orders 1..n under `node` (local +y, 0 to 1); higher orders deleted."""
    import meshcat.geometry as mg

    for k in range(n):
        order = ORDER_NAMES[k]
        material = _material(ORDER_COLOURS[order][0])
        T = np.eye(4)
        T[1, 3] = 0.5 * (1.0 - _HEAD)
        node[order]["shaft"].set_object(mg.Cylinder(1.0 - _HEAD, radius), material)
        node[order]["shaft"].set_transform(T)
        T = np.eye(4)
        T[1, 3] = 1.0 - 0.5 * _HEAD
        node[order]["head"].set_object(
            mg.Cylinder(_HEAD, radiusTop=0.0, radiusBottom=2.5 * radius), material
        )
        node[order]["head"].set_transform(T)
    for k in range(n, 4):
        node[ORDER_NAMES[k]].delete()


def draw_marker(node, radius: float, with_stem: bool) -> None:
    """A ball at the point and, if asked, a unit bar along local +y for the stem."""
    import meshcat.geometry as mg

    node["marker"].set_object(mg.Sphere(radius), _material(PATH_COLOUR))
    if with_stem:
        T = np.eye(4)
        T[1, 3] = 0.5
        node["stem"]["bar"].set_object(mg.Cylinder(1.0, 0.3 * radius), _material(STEM_COLOUR))
        node["stem"]["bar"].set_transform(T)
    else:
        node["stem"].delete()


def _tube(points, radius, sides=8):
    """Vertices (N sides, 3) and faces of a tube of `radius` along a polyline (N, 3)."""
    p = np.asarray(points, dtype=float)
    tangent = np.gradient(p, axis=0)
    norm = np.linalg.norm(tangent, axis=-1, keepdims=True)
    tangent = np.where(norm > 1e-12, tangent / np.maximum(norm, 1e-300), [0.0, 0.0, 1.0])
    # parallel transport of a normal along the curve (no twist)
    normal = np.cross(tangent[0], [1.0, 0.0, 0.0] if abs(tangent[0, 0]) < 0.9 else [0.0, 1.0, 0.0])
    normal /= np.linalg.norm(normal)
    rings = []
    angles = np.linspace(0.0, 2.0 * np.pi, sides, endpoint=False)
    for i in range(len(p)):
        normal = normal - tangent[i] * (normal @ tangent[i])
        length = np.linalg.norm(normal)
        if length < 1e-9:
            normal = np.cross(tangent[i], [0.0, 0.0, 1.0])
            length = np.linalg.norm(normal) or 1.0
        normal = normal / length
        binormal = np.cross(tangent[i], normal)
        rings.append(p[i] + radius * (np.cos(angles)[:, None] * normal + np.sin(angles)[:, None] * binormal))
    vertices = np.concatenate(rings)  # (N sides, 3)
    faces = []
    for i in range(len(p) - 1):
        for s in range(sides):
            a, b = i * sides + s, i * sides + (s + 1) % sides
            c, d = a + sides, b + sides
            faces += [[a, b, d], [a, d, c]]
    return vertices, np.asarray(faces, dtype=np.uint32).reshape(-1, 3)


def draw_path(node, positions, samples: int, radius: float) -> None:
    """The trajectory as a tube of `radius` [m] and `samples` markers along it."""
    import meshcat.geometry as mg

    pts = np.asarray(positions, dtype=float)  # (T, 3)
    vertices, faces = _tube(pts, radius)
    node["path"].set_object(
        mg.TriangularMeshGeometry(vertices.astype(np.float32), faces), _material(PATH_COLOUR, 0.75)
    )
    node["samples"].delete()
    if samples:
        pick = np.unique(np.linspace(0, len(pts) - 1, int(samples)).round().astype(int))
        rgb = np.array([(PATH_COLOUR >> 16) & 255, (PATH_COLOUR >> 8) & 255, PATH_COLOUR & 255])
        colours = np.repeat(rgb[:, None] / 255.0, pick.size, axis=1).astype(np.float32)
        node["samples"].set_object(
            mg.Points(
                mg.PointsGeometry(pts[pick].T.astype(np.float32), color=colours),
                mg.PointsMaterial(size=6.0 * radius),
            )
        )


def draw_triad(node, length: float) -> None:
    """Three bars along the local x, y, z axes, `length` [m] long."""
    import meshcat.geometry as mg

    from ._shapes import segment_transform

    for axis, colour in zip("xyz", _AXIS_COLOURS, strict=True):
        tip = np.zeros(3)
        tip["xyz".index(axis)] = length
        T, _ = segment_transform(np.zeros(3), tip)
        node["triad"][axis].set_object(mg.Cylinder(length, 0.04 * length), _material(colour))
        node["triad"][axis].set_transform(T)
