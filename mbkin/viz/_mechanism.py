"""Mechanisms drawn whole: what the viewer reads of a Mechanism, and the shapes it builds.

Scene layout under ``<mechanism name>/``::

    bodies/<body>/origin, bodies/<body>/bar<k>   each body as the segments between its
                                                 joint (and named) points; a sleeve along
                                                 the slide axis of a body with one point
    joints/<joint>/{i,j}                         joint markers on either side
    rods/<joint>                                 a distance joint's rod between its points
    ground/<joint>                               a block under every joint point on ground
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from ._shapes import frames_along, homogeneous, segment_transform

_JOINT_COLOURS = {
    "spherical": 0xD62728,
    "revolute": 0xFF7F0E,
    "universal": 0xBCBD22,
    "cylindrical": 0x17BECF,
    "prismatic": 0x8C564B,
    "weld": 0x7F7F7F,
    "distance": 0xE377C2,
}
BODY_COLOUR = 0x4C72B0
ROD_COLOUR = 0x6B6B6B
GROUND_COLOUR = 0x333333


def _joint_point(joint, side):
    """Body-frame attachment point of a joint: its public `point_i` / `point_j` (3,) [m]."""
    point = getattr(joint, f"point_{side}", None)
    if point is None:
        raise InputError(f"mechanism: joint {getattr(joint, 'name', joint)!r} has no point_{side}")
    return point


def _outline(points):
    """Vertex chain of a body's drawing from its distinct points (list of (3,)): closed for >= 3."""
    pts = np.asarray(points, dtype=float)
    if len(pts) <= 2:
        return list(pts)
    centre = pts.mean(axis=0)
    _, sv, vt = np.linalg.svd(pts - centre)
    if sv[1] < 1e-9 * max(sv[0], 1e-300):  # collinear: along the line
        order = np.argsort((pts - centre) @ vt[0])
        return list(pts[order])
    x, y = (pts - centre) @ vt[0], (pts - centre) @ vt[1]
    order = np.argsort(np.arctan2(y, x))
    return list(pts[order]) + [pts[order[0]]]  # a closed polygon in its best-fit plane


class MechanismLayout:
    """What the viewer reads of a Mechanism: body names, joints, their points and axes."""

    def __init__(self, mechanism, points=None):
        names = getattr(mechanism, "body_names", None)
        if names is None:
            bodies = getattr(mechanism, "bodies", None)
            if bodies is None:
                raise InputError("mechanism: expected an object with .body_names and .joints")
            names = [getattr(b, "name", b) for b in bodies]
        self.body_names = [str(n) for n in names]
        index = {n: b for b, n in enumerate(self.body_names)}
        joints = getattr(mechanism, "joints", None)
        if joints is None:
            raise InputError("mechanism: expected an object with .joints")
        if isinstance(joints, dict):
            joints = joints.values()

        def body_index(b):
            if isinstance(b, str):
                if b == "ground":
                    return -1
                if b not in index:
                    raise InputError(f"points: unknown body {b!r}; bodies: {', '.join(self.body_names)}")
                return index[b]
            return int(b)

        self.joints = []  # (name, kind, bi, bj, si, sj)
        self.body_points = [[] for _ in self.body_names]
        self.slide_axes = [None for _ in self.body_names]  # body-frame unit axis of a slide joint

        def add_point(b, s):
            if b >= 0 and not any(np.allclose(s, p, atol=1e-9) for p in self.body_points[b]):
                self.body_points[b].append(s)

        for k, j in enumerate(joints):
            name = str(getattr(j, "name", None) or f"joint{k}")
            kind = str(getattr(j, "kind", type(j).__name__)).lower()
            bi, bj = body_index(j.body_i), body_index(j.body_j)
            si = np.asarray(_joint_point(j, "i"), dtype=float).reshape(3)
            sj = np.asarray(_joint_point(j, "j"), dtype=float).reshape(3)
            self.joints.append((name, kind, bi, bj, si, sj))
            for b, s in ((bi, si), (bj, sj)):
                add_point(b, s)
            if kind in ("prismatic", "cylindrical"):
                for b, side in ((bi, "i"), (bj, "j")):
                    axis = getattr(j, f"axis_{side}", None)
                    if b >= 0 and axis is not None:
                        self.slide_axes[b] = np.asarray(axis, dtype=float).reshape(3)
        for body, s_local in (points or {}).values():
            add_point(body_index(body), np.asarray(s_local, dtype=float).reshape(3))

    def check_q(self, q, batch=False):
        n = 7 * len(self.body_names)
        q = np.asarray(q, dtype=float)
        if q.ndim != (2 if batch else 1) or q.shape[-1] != n:
            expected = f"(T, {n})" if batch else f"({n},)"
            raise InputError(f"q: expected shape {expected} (7 per body), got {q.shape}")
        if not np.all(np.isfinite(q)):
            raise InputError("q: expected finite values")
        return q

    def poses(self, q):
        """Positions (..., nb, 3) and rotations (..., nb, 3, 3) from q (..., 7 nb)."""
        from ..rotation import ep_to_rotation_unchecked

        qb = q.reshape(*q.shape[:-1], len(self.body_names), 7)
        ep = qb[..., 3:] / np.linalg.norm(qb[..., 3:], axis=-1, keepdims=True)
        return qb[..., :3], ep_to_rotation_unchecked(ep)

    @staticmethod
    def _world(r, A, b, s):
        if b < 0:
            return np.broadcast_to(s, r.shape[:-2] + (3,))
        return r[..., b, :] + np.einsum("...ij,j->...i", A[..., b, :, :], s)

    def marker_positions(self, r, A):
        """(joint name, side, world position (..., 3)) of every joint marker."""
        out = []
        for name, _kind, bi, bj, si, sj in self.joints:
            for side, b, s in (("i", bi, si), ("j", bj, sj)):
                out.append((name, side, np.asarray(self._world(r, A, b, s))))
        return out

    def rods(self, r, A):
        """(joint name, tail (..., 3), rotation (..., 3, 3), length (...)) of each distance joint."""
        out = []
        for name, kind, bi, bj, si, sj in self.joints:
            if kind == "distance":
                a, b = self._world(r, A, bi, si), self._world(r, A, bj, sj)
                R, length = frames_along(b - a)
                out.append((name, np.asarray(a), R, length))
        return out

    def world_points(self, r, A, bar=0.0):
        """Every joint and body point at every pose, and the ground blocks, (N, 3) [m]: the extent."""
        pts = [r.reshape(-1, 3)]
        for _name, _kind, bi, bj, si, sj in self.joints:
            for b, s in ((bi, si), (bj, sj)):
                if b < 0:  # the block under a ground joint reaches 4.5 bar radii below it
                    pts.append((s - [0.0, 0.0, 4.5 * bar])[None])
        for b in range(len(self.body_names)):
            for s in self.body_points[b]:
                pts.append(self._world(r, A, b, s).reshape(-1, 3))
        for _name, _side, pos in self.marker_positions(r, A):
            pts.append(pos.reshape(-1, 3))
        return np.concatenate(pts)


def draw(vis, layout, bar):
    """Build the mechanism's shapes under `vis` (meshcat node); `bar` is the bar radius [m]."""
    import meshcat.geometry as mg

    body_material = mg.MeshLambertMaterial(color=BODY_COLOUR)
    for b, bname in enumerate(layout.body_names):
        node = vis["bodies"][bname]
        node["origin"].set_object(mg.Sphere(1.5 * bar), body_material)
        pts = layout.body_points[b]
        if len(pts) == 1 and np.linalg.norm(pts[0]) < 1e-9 and layout.slide_axes[b] is not None:
            # a cylinder of a slide joint: a sleeve along the axis, from its one point
            reach = _partner_reach(layout, b)
            chain = [pts[0], pts[0] + 0.45 * reach * layout.slide_axes[b]]
            radius = 2.0 * bar
        else:
            chain = [np.zeros(3), pts[0]] if len(pts) == 1 else _outline(pts)
            radius = bar
        for k in range(len(chain) - 1):
            T, length = segment_transform(chain[k], chain[k + 1])
            if length < 1e-9:
                continue
            seg = node[f"bar{k}"]
            seg.set_object(mg.Cylinder(length, radius), body_material)
            seg.set_transform(T)
    rod_material = mg.MeshLambertMaterial(color=ROD_COLOUR)
    ground_material = mg.MeshLambertMaterial(color=GROUND_COLOUR)
    for jname, kind, bi, bj, si, sj in layout.joints:
        material = mg.MeshLambertMaterial(color=_JOINT_COLOURS.get(kind, 0x7F7F7F))
        size = 1.6 if kind == "distance" else 2.5
        for side in ("i", "j"):
            vis["joints"][jname][side].set_object(mg.Sphere(size * bar), material)
        if kind == "distance":
            T = np.eye(4)
            T[1, 3] = 0.5
            vis["rods"][jname]["bar"].set_object(mg.Cylinder(1.0, 0.7 * bar), rod_material)
            vis["rods"][jname]["bar"].set_transform(T)
        for b, s in ((bi, si), (bj, sj)):
            if b < 0:  # a block on the ground, just below the joint point
                block = vis["ground"][jname]
                block.set_object(mg.Box([5.0 * bar, 5.0 * bar, 2.0 * bar]), ground_material)
                block.set_transform(homogeneous(np.eye(3), s - [0.0, 0.0, 3.5 * bar]))


def _partner_reach(layout, b):
    """Largest point distance on the bodies a slide joint joins to body b, [m]."""
    reach = 0.0
    for _name, kind, bi, bj, _si, _sj in layout.joints:
        if kind in ("prismatic", "cylindrical") and b in (bi, bj):
            other = bj if bi == b else bi
            if other >= 0:
                reach = max([reach] + [float(np.linalg.norm(p)) for p in layout.body_points[other]])
    return reach or 0.1


def place(vis, layout, q):
    """Set the transforms of the bodies, joint markers and rods at q (7 nb,)."""
    r, A = layout.poses(q)
    for b, bname in enumerate(layout.body_names):
        vis["bodies"][bname].set_transform(homogeneous(A[b], r[b]))
    for jname, side, position in layout.marker_positions(r, A):
        vis["joints"][jname][side].set_transform(homogeneous(np.eye(3), position))
    for jname, tail, R, length in layout.rods(r, A):
        vis["rods"][jname].set_transform(homogeneous(R, tail, max(float(length), 1e-9)))


def tracks(vis, layout, q):
    """(node, rotation (T, 3, 3) or None, position (T, 3), y scale (T,) or None) to animate."""
    r, A = layout.poses(q)  # (T, nb, 3), (T, nb, 3, 3)
    out = []
    for b, bname in enumerate(layout.body_names):
        out.append((vis["bodies"][bname], A[:, b], r[:, b], None))
    for jname, side, position in layout.marker_positions(r, A):
        out.append((vis["joints"][jname][side], None, position, None))
    for jname, tail, R, length in layout.rods(r, A):
        out.append((vis["rods"][jname], R, tail, np.maximum(length, 1e-9)))
    return out
