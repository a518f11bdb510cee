"""What the viewer reads of a robot's visual geometry: surface points, ground contact, a point to track.

Each visual geometry is reduced once to a cloud of points on its surface in its
own frame (the mesh vertices, scaled; for primitives, points on their surface);
placed by Pinocchio at a configuration these give the robot's bounding box (to
frame the camera), its lowest point (to stand a floating base on z = 0) and the
extent of an end link's meshes (to put a default tracked point just outside).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

_MAX_POINTS = 4000  # per geometry: enough for the lowest point to a fraction of a mm


def _circle(radius, z, n=64):
    a = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    return np.column_stack([radius * np.cos(a), radius * np.sin(a), np.full(n, z)])


def _sphere(radii, n=400):
    # Fibonacci points on an ellipsoid with semi-axes `radii`
    k = np.arange(n) + 0.5
    z = 1.0 - 2.0 * k / n
    a = np.pi * (1.0 + 5.0**0.5) * k
    r = np.sqrt(1.0 - z**2)
    unit = np.column_stack([r * np.cos(a), r * np.sin(a), z])
    return np.vstack([unit, np.eye(3), -np.eye(3)]) * np.asarray(radii, dtype=float)


def surface_points(geometry) -> NDArray[np.float64]:
    """Points on a coal/hpp-fcl geometry's surface in its own frame, (N, 3) [m], unscaled."""
    kind = type(geometry).__name__
    if kind in ("Halfspace", "Plane"):
        return np.zeros((0, 3))  # unbounded (an MJCF floor): nothing to frame or stand on
    if hasattr(geometry, "vertices") and hasattr(geometry, "num_vertices"):
        pts = np.asarray(geometry.vertices(), dtype=float).reshape(-1, 3)
        if len(pts) > _MAX_POINTS:
            pts = pts[np.linspace(0, len(pts) - 1, _MAX_POINTS).astype(int)]
        if len(pts):
            return pts
    if kind == "Box":
        h = np.asarray(geometry.halfSide, dtype=float)
        return np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * h
    if kind == "Sphere":
        return _sphere([geometry.radius] * 3)
    if kind == "Ellipsoid":
        return _sphere(geometry.radii)
    if kind in ("Cylinder", "Cone", "Capsule"):
        radius, half = float(geometry.radius), float(geometry.halfLength)
        rings = [_circle(radius, -half)]
        if kind == "Cone":
            rings.append(np.array([[0.0, 0.0, half]]))
        else:
            rings.append(_circle(radius, half))
        if kind == "Capsule":
            cap = _sphere([radius] * 3)
            rings += [cap + [0.0, 0.0, half], cap - [0.0, 0.0, half]]
        return np.vstack(rings)
    geometry.computeLocalAABB()
    lo, hi = np.asarray(geometry.aabb_local.min_), np.asarray(geometry.aabb_local.max_)
    return np.array([[a, b, c] for a in (lo[0], hi[0]) for b in (lo[1], hi[1]) for c in (lo[2], hi[2])])


class VisualCloud:
    """Surface points of every visual geometry, placed at a configuration by Pinocchio."""

    def __init__(self, model, visual_model):
        import pinocchio as pin

        self._pin = pin
        self.model, self.visual_model = model, visual_model
        self.data, self.gdata = model.createData(), visual_model.createData()
        self.local = []  # per geometry: (N, 3) in the geometry's frame, scaled [m]
        for geom in visual_model.geometryObjects:
            pts = surface_points(geom.geometry)
            scale = np.asarray(getattr(geom, "meshScale", np.ones(3)), dtype=float)
            self.local.append(pts * scale)
        self.parents = [int(g.parentJoint) for g in visual_model.geometryObjects]

    def world(self, q: ArrayLike, geometries=None) -> NDArray[np.float64]:
        """World points (N, 3) [m] of the geometries (default: all) at q (nq,)."""
        pin = self._pin
        pin.forwardKinematics(self.model, self.data, np.asarray(q, dtype=float))
        pin.updateGeometryPlacements(self.model, self.data, self.visual_model, self.gdata)
        out = []
        for g in range(len(self.local)) if geometries is None else geometries:
            M = self.gdata.oMg[g]
            out.append(self.local[g] @ M.rotation.T + M.translation)
        return np.concatenate(out) if out else np.zeros((0, 3))


def has_floating_base(model) -> bool:
    """The root joint is a free-flyer (the loaders' floating base)."""
    return model.njoints > 1 and model.joints[1].shortname() == "JointModelFreeFlyer"


def standing(robot, q: ArrayLike) -> NDArray[np.float64]:
    """`q` (nq,) or (T, nq) with a floating base lifted so the lowest visual point of q[0] is at z = 0.

    The same lift (a translation along world z of the free-flyer, q[..., 2])
    is applied to every row; a robot without a floating base is returned as is.
    """
    q = np.array(q, dtype=float)
    if not has_floating_base(robot.model) or robot.visual_model.ngeoms == 0:
        return q
    first = q if q.ndim == 1 else q[0]
    lowest = float(VisualCloud(robot.model, robot.visual_model).world(first)[:, 2].min())
    q[..., 2] -= lowest  # the free-flyer's translation is world-frame: z moves straight up
    return q


def _depths(model):
    depth = [0] * model.njoints
    for j in range(1, model.njoints):
        depth[j] = depth[model.parents[j]] + 1
    return depth


def default_point(robot, q: ArrayLike) -> tuple[str, NDArray[np.float64]]:
    """A point worth tracking: just outside the meshes at the end of the longest chain.

    The deepest joint that is not prismatic (grippers' fingers slide), its body
    frame, and a point on the ray from that frame's origin through the centre
    of the meshes carried by it and its descendants, 2 cm (or 10 % of their
    size) beyond the farthest of them.

    Returns
    -------
    frame : str
        A frame of ``robot.model`` (the joint's body).
    s_local : numpy.ndarray, shape (3,)
        The point in that frame [m].
    """
    model = robot.model
    if model.njoints == 1:   # no moving joint (a 0-dof robot): its last link, fixed in the world
        links = [f for f in model.frames if str(f.type).endswith("BODY")] or list(model.frames)
        return links[-1].name, np.array([0.0, 0.0, 0.05])
    depth = _depths(model)
    candidates = [
        j for j in range(1, model.njoints)
        if "Prismatic" not in model.joints[j].shortname() and "JointModelP" not in model.joints[j].shortname()
    ] or list(range(1, model.njoints))  # fmt: skip
    joint = max(candidates, key=lambda j: (depth[j], -j))
    bodies = [f for f in model.frames if f.parentJoint == joint]
    body_frames = [f for f in bodies if str(f.type).endswith("BODY")] or bodies
    frame = body_frames[0]
    subtree = {joint}
    for j in range(joint + 1, model.njoints):
        if model.parents[j] in subtree:
            subtree.add(j)
    cloud = VisualCloud(model, robot.visual_model)
    geoms = [g for g, p in enumerate(cloud.parents) if p in subtree]
    pin = cloud._pin
    if not geoms:
        return frame.name, np.array([0.0, 0.0, 0.05])
    world = cloud.world(q, geoms)
    pin.updateFramePlacements(model, cloud.data)
    M = cloud.data.oMf[model.getFrameId(frame.name)]
    local = (world - M.translation) @ M.rotation  # (N, 3) in the frame
    centre = 0.5 * (local.min(axis=0) + local.max(axis=0))
    d = centre / np.linalg.norm(centre) if np.linalg.norm(centre) > 1e-6 else np.array([0.0, 0.0, 1.0])
    size = float(np.linalg.norm(local.max(axis=0) - local.min(axis=0)))
    reach = float((local @ d).max())
    return frame.name, (max(reach, 0.0) + max(0.02, 0.1 * size)) * d


def motion_plane_normal(model, q: ArrayLike):
    """Normal of the plane a robot moves in, or None: every joint turns about one direction.

    From the world-frame joint Jacobian at `q`: a planar linkage has all its
    revolute axes parallel (that direction is the normal) and its sliding
    axes perpendicular to them; any other joint (free-flyer, ball) is spatial.
    """
    import pinocchio as pin

    if model.nv == 0 or any(j.nq != j.nv or j.nv != 1 for j in model.joints[1:]):
        return None
    data = model.createData()
    J = pin.computeJointJacobians(model, data, np.asarray(q, dtype=float))  # (6, nv), WORLD
    axes = [J[3:, k] / np.linalg.norm(J[3:, k]) for k in range(model.nv) if np.linalg.norm(J[3:, k]) > 1e-9]
    if not axes:
        return None
    n = axes[0]
    if any(np.linalg.norm(np.cross(n, a)) > 1e-6 for a in axes):
        return None
    for k in range(model.nv):
        if np.linalg.norm(J[3:, k]) <= 1e-9 and abs(J[:3, k] @ n) > 1e-6 * np.linalg.norm(J[:3, k]):
            return None  # a slide out of the plane
    return n
