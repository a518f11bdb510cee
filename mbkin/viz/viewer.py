r"""meshcat viewer: robots, mechanisms and point kinematics in 3D, animations, offline HTML.

A :class:`Viewer` holds one meshcat scene. It either serves it live (a meshcat
server on loopback that mbkin starts and stops, :attr:`Viewer.url`) or only
records it (``serve=False``) for a self-contained HTML file
(:meth:`Viewer.save_html`) that opens from ``file://`` with no network.

.. code-block:: python

    import mbkin
    from mbkin.viz import Viewer

    robot = mbkin.load_robot("panda")
    with Viewer(serve=False) as viewer:
        viewer.show_robot(robot, q)                       # q (nq,)
        pm = robot.motion(q, v, a, jerk, snap).point("panda_hand", [0, 0, 0.1])  # [m]
        viewer.show_point(pm, "tcp", scales={"velocity": 0.5})  # 0.5 m per m/s
        viewer.save_html("panda.html")

Scene layout (meshcat paths under ``/meshcat``)::

    <robot name>/visuals/...          Pinocchio's MeshcatVisualizer nodes
    <mechanism name>/bodies/<body>/   simple shapes between the body's joint points
    <mechanism name>/joints/<joint>/{i,j}   joint markers on either side
    overlays/<point>/{velocity,acceleration,jerk,snap}   arrows, unit length along +y, scaled
    overlays/<point>/path, overlays/<point>/samples      polyline and sample markers
    overlays/<point>/legend/<order> (<colour>, <scale> s^k)   the legend, in the object tree

An arrow of order k drawn for a point has length ``scale_k * |r^(k)|`` [m]
(``scale_k`` in [s]^k); by default each order is scaled so its longest arrow
is :data:`AUTO_LENGTH` long.
"""

from __future__ import annotations

import os

import numpy as np

from ..errors import InputError, MbkinError
from ._mechanism import _MechanismLayout
from ._server import MeshcatServer
from ._shapes import _frames_along, _homogeneous, _js_quaternion, _segment_transform

__all__ = [
    "Viewer",
    "MeshcatServer",
    "ORDER_NAMES",
    "ORDER_COLOURS",
    "AUTO_LENGTH",
    "rest_configuration",
]

ORDER_NAMES = ("velocity", "acceleration", "jerk", "snap")
#: colour of each order's arrows: (0xRRGGBB, name)
ORDER_COLOURS = {
    "velocity": (0x2CA02C, "green"),
    "acceleration": (0x1F77B4, "blue"),
    "jerk": (0xFF7F0E, "orange"),
    "snap": (0xD62728, "red"),
}
AUTO_LENGTH = 0.2  # [m] longest arrow of an order when its scale is not given
_PATH_COLOUR = 0x9467BD
_JOINT_COLOURS = {
    "spherical": 0xD62728,
    "revolute": 0xFF7F0E,
    "universal": 0xBCBD22,
    "cylindrical": 0x17BECF,
    "prismatic": 0x8C564B,
    "weld": 0x7F7F7F,
    "distance": 0xE377C2,
}
_BODY_COLOUR = 0x4C72B0


def rest_configuration(model):
    """A presentable configuration of a Pinocchio model.

    Pinocchio's neutral configuration, with every one-dof joint whose limits
    are finite put at the middle of its range.

    Parameters
    ----------
    model : pinocchio.Model

    Returns
    -------
    numpy.ndarray, shape (nq,)
    """
    import pinocchio as pin

    q = np.array(pin.neutral(model), dtype=float)
    lo = np.asarray(model.lowerPositionLimit, dtype=float)
    hi = np.asarray(model.upperPositionLimit, dtype=float)
    for joint in model.joints[1:]:
        if joint.nq == 1 and joint.nv == 1:
            i = joint.idx_q
            if np.isfinite(lo[i]) and np.isfinite(hi[i]) and hi[i] - lo[i] < 1e6:
                q[i] = 0.5 * (lo[i] + hi[i])
    return q


def _as_scales(scales, n):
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


def _clip(tracks, fps):
    from meshcat.animation import AnimationClip, AnimationTrack

    return AnimationClip(
        tracks={
            name: AnimationTrack(name, jstype, frames=list(frames), values=values)
            for name, (jstype, frames, values) in tracks.items()
        },
        fps=fps,
    )


class Viewer:
    """A meshcat scene of robots, mechanisms and point kinematics.

    Parameters
    ----------
    serve : bool
        True: start a meshcat server (owned by this viewer, stopped by
        :meth:`close`) and send the scene to it live; :attr:`url` is where to
        look. False: record the scene only, for :meth:`static_html` /
        :meth:`save_html`; no port is opened.
    host : str
        Interface the server listens on; ``"127.0.0.1"`` (loopback only) by
        default. Widening it (``"0.0.0.0"``) exposes the viewer to the network.
    port : int
        Web port asked for; when it is in use the next free one is taken and
        :attr:`note` says so.
    zmq_port : int
        First ZMQ port tried (on `host` as well).

    Notes
    -----
    Use as a context manager, or call :meth:`close`, to stop the server.
    """

    def __init__(self, *, serve=True, host="127.0.0.1", port=7000, zmq_port=6000):
        from ._window import RecordingWindow, connect, import_meshcat

        meshcat = import_meshcat()

        self.server = None
        if serve:
            self.server = MeshcatServer(host=host, port=port, zmq_port=zmq_port)
            try:
                window = connect(self.server.zmq_url)
            except BaseException:
                self.server.close()
                raise
        else:
            window = RecordingWindow()
        self.window = window
        self.vis = meshcat.Visualizer(window=window)
        self.robot_name = None
        self.mechanism_name = None
        self._pin_viz = None
        self._mechanism = None  # (layout, name)
        self.scales = {}  # point name -> {order name: scale [s^k]}
        self.animation_frames = 0

    # ------------------------------------------------------------------ server
    @property
    def url(self):
        """Web address of the live viewer (None when not serving)."""
        return None if self.server is None else self.server.web_url

    @property
    def note(self):
        """A line to report (the port was taken and another was used), or None."""
        return None if self.server is None else self.server.note

    def close(self):
        """Disconnect and stop the server this viewer started (idempotent)."""
        sock = getattr(self.window, "zmq_socket", None)
        if sock is not None and not sock.closed:
            sock.close(linger=0)
        if self.server is not None:
            self.server.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __repr__(self):
        where = self.url or "offline"
        return f"<mbkin Viewer {where}>"

    # ------------------------------------------------------------------ camera
    def set_camera(self, target, position):
        """Point the viewer's camera at `target` from `position`.

        Written as properties of ``/Cameras/default`` (Pinocchio's
        ``setCameraTarget`` does not work with meshcat 0.3.2).

        Parameters
        ----------
        target : array-like, shape (3,)
            The point looked at, world frame, [m].
        position : array-like, shape (3,)
            The camera's position, world frame, [m].

        Returns
        -------
        None
        """
        target = np.asarray(target, dtype=float).reshape(3)
        offset = np.asarray(position, dtype=float).reshape(3) - target
        T = np.eye(4)
        T[:3, 3] = target
        self.vis["/Cameras/default"].set_transform(T)
        # the camera lives in a y-up frame: world (x, y, z) -> (x, z, -y)
        self.vis["/Cameras/default/rotated/<object>"].set_property(
            "position", [float(offset[0]), float(offset[2]), float(-offset[1])]
        )

    def _frame_scene(self, points):
        """Camera and grid sized to the world points (..., 3) [m]."""
        pts = np.asarray(points, dtype=float).reshape(-1, 3)
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        centre = 0.5 * (lo + hi)
        radius = max(0.25, 0.5 * float(np.linalg.norm(hi - lo)))
        direction = np.array([1.0, 0.75, 0.45])
        self.set_camera(centre, centre + 3.0 * radius * direction / np.linalg.norm(direction))
        # a grid well inside the camera distance (SwiftShader drops lines crossing behind it)
        self.vis["/Grid"].set_transform(np.diag([0.2 * radius, 0.2 * radius, 1.0, 1.0]))

    # ------------------------------------------------------------------ robots
    def show_robot(self, robot, q=None, *, name="robot", collision=False, frame_camera=True):
        """Load a robot's meshes and place them at `q`.

        Parameters
        ----------
        robot : mbkin.Robot or pinocchio.RobotWrapper
            Anything with ``model``, ``visual_model`` and ``collision_model``.
        q : array-like, shape (nq,), optional
            Configuration; default :func:`rest_configuration` (or ``robot.q0``).
        name : str
            Scene node of the robot.
        collision : bool
            Also load the collision meshes (hidden); off by default, they
            roughly double an exported HTML.
        frame_camera : bool
            Point the camera at the robot.
        """
        from pinocchio.visualize import MeshcatVisualizer

        for attr in ("model", "visual_model", "collision_model"):
            if not hasattr(robot, attr):
                raise InputError(
                    f"robot: expected an object with .{attr}, got {type(robot).__name__}"
                )
        if robot.visual_model is None or robot.visual_model.ngeoms == 0:
            raise InputError(
                "robot: expected a visual model with geometry to show, got none "
                "(draw it with show_mechanism(robot.mechanism(), q_abs) instead)"
            )
        pv = MeshcatVisualizer(
            robot.model, robot.collision_model if collision else None, robot.visual_model
        )
        pv.initViewer(viewer=self.vis)
        pv.loadViewerModel(rootNodeName=str(name))
        self._pin_viz = pv
        self.robot_name = str(name)
        if q is None:
            q0 = getattr(robot, "q0", None)
            q = rest_configuration(robot.model) if q0 is None else q0
        q = self._robot_q(q)
        self.display(q)
        if frame_camera:
            import pinocchio as pin

            pin.framesForwardKinematics(pv.model, pv.data, q)
            self._frame_scene(np.array([f.translation for f in pv.data.oMf]))
        return self

    def _robot_q(self, q, batch=False):
        nq = self._pin_viz.model.nq
        q = np.asarray(q, dtype=float)
        expected = "(T, nq)" if batch else "(nq,)"
        if q.ndim != (2 if batch else 1) or q.shape[-1] != nq:
            raise InputError(f"q: expected shape {expected} with nq={nq}, got {q.shape}")
        if not np.all(np.isfinite(q)):
            raise InputError("q: expected finite values")
        return q

    def display(self, q):
        """Move the robot (or the mechanism, if no robot is shown) to `q`.

        Parameters
        ----------
        q : array-like
            (nq,) robot configuration, or (7 nb,) mechanism coordinates
            ``[r_b, ep_b]`` per body.
        """
        if self._pin_viz is not None:
            self._pin_viz.display(self._robot_q(q))
        elif self._mechanism is not None:
            self._display_mechanism(q)
        else:
            raise MbkinError("display: show a robot or a mechanism first")

    def _robot_placements(self, q):
        """Visual geometry placements over a trajectory q (T, nq): {path: (R (T,3,3), p (T,3))}."""
        import pinocchio as pin

        pv = self._pin_viz
        geoms = list(pv.visual_model.geometryObjects)
        T = q.shape[0]
        R = np.empty((len(geoms), T, 3, 3))
        p = np.empty((len(geoms), T, 3))
        for t in range(T):  # Pinocchio evaluates one configuration per call
            pin.forwardKinematics(pv.model, pv.data, q[t])
            pin.updateGeometryPlacements(pv.model, pv.data, pv.visual_model, pv.visual_data)
            for g, M in enumerate(pv.visual_data.oMg):
                R[g, t] = M.rotation
                p[g, t] = M.translation
        return {
            pv.getViewerNodeName(geom, pin.GeometryType.VISUAL): (R[g], p[g])
            for g, geom in enumerate(geoms)
        }

    # ------------------------------------------------------------------ mechanisms
    def show_mechanism(self, mechanism, q=None, *, name="mechanism", frame_camera=True):
        """Draw a mechanism at `q`: bodies as bars between their joint points, joints as markers.

        Parameters
        ----------
        mechanism : mbkin.Mechanism
            Read through ``body_names`` and ``joints`` (items with ``name``,
            ``kind``, ``body_i``, ``body_j`` (index, -1 = ground), ``point_i``,
            ``point_j`` (body-frame (3,) [m])).
        q : array-like, shape (7 nb,), optional
            ``[r_b, ep_b]`` per body (Euler parameters scalar first); default
            ``mechanism.q0()``.
        """
        import meshcat.geometry as mg

        layout = _MechanismLayout(mechanism)
        if q is None:
            q = mechanism.q0()
        q = layout.check_q(q)
        self._mechanism = layout
        self.mechanism_name = str(name)
        # size of the drawing from the points at q
        r, A = layout.poses(q)
        world = [r.reshape(-1, 3)]
        for _jname, _kind, bi, bj, si, sj in layout.joints:
            for b, s in ((bi, si), (bj, sj)):
                world.append((s if b < 0 else r[b] + A[b] @ s)[None])
        world = np.concatenate(world)
        extent = max(0.1, float(np.ptp(world, axis=0).max()))
        bar = 0.015 * extent  # [m] bar radius
        base = self.vis[self.mechanism_name]
        body_material = mg.MeshLambertMaterial(color=_BODY_COLOUR)
        for b, bname in enumerate(layout.body_names):
            node = base["bodies"][bname]
            node["origin"].set_object(mg.Sphere(1.5 * bar), body_material)
            pts = layout.body_points[b]
            chain = [np.zeros(3), pts[0]] if len(pts) == 1 else pts
            for k in range(len(chain) - 1):
                T, length = _segment_transform(chain[k], chain[k + 1])
                if length < 1e-9:
                    continue
                seg = node[f"bar{k}"]
                seg.set_object(mg.Cylinder(length, bar), body_material)
                seg.set_transform(T)
        for jname, kind, _bi, _bj, _si, _sj in layout.joints:
            material = mg.MeshLambertMaterial(color=_JOINT_COLOURS.get(kind, 0x7F7F7F))
            for side in ("i", "j"):
                base["joints"][jname][side].set_object(mg.Sphere(2.5 * bar), material)
        self._display_mechanism(q)
        if frame_camera:
            self._frame_scene(world)
        return self

    def _display_mechanism(self, q):
        layout = self._mechanism
        q = layout.check_q(q)
        r, A = layout.poses(q)
        base = self.vis[self.mechanism_name]
        for b, bname in enumerate(layout.body_names):
            base["bodies"][bname].set_transform(_homogeneous(A[b], r[b]))
        for jname, side, position in layout.marker_positions(r, A):
            base["joints"][jname][side].set_transform(_homogeneous(np.eye(3), position))

    # ------------------------------------------------------------------ point overlays
    def show_point(
        self,
        motion,
        name="point",
        *,
        scales=None,
        index=0,
        samples=10,
        radius=0.006,
    ):
        """Arrows of a point's velocity..snap, and over a trajectory its path and sample markers.

        Parameters
        ----------
        motion : PointMotion
            ``position`` (3,) or (T, 3) [m] and ``derivatives`` (n, 3) or
            (T, n, 3), world frame (``robot.motion(...).point(...)``,
            ``solution.point(...)`` or ``mbkin.point_motion``).
        name : str
            Overlay name (scene node ``overlays/<name>``).
        scales : dict or sequence, optional
            [s]^k per order: ``{"velocity": 0.5, "jerk": 1e-3}`` or ``{1: 0.5}``
            or ``(s1, s2, s3, s4)``; an arrow is ``scale_k * |r^(k)|`` [m] long.
            Orders not given are scaled so the longest arrow is
            :data:`AUTO_LENGTH`.
        index : int
            Sample whose arrows are drawn, for a trajectory.
        samples : int
            Number of sample markers along the path (0: none).
        radius : float
            Arrow shaft radius [m].

        Returns
        -------
        dict
            ``{order name: scale}`` used (also in ``viewer.scales[name]``).
        """
        position, derivs = self._point_arrays(motion)
        n = derivs.shape[-2]
        used = self._overlay_scales(name, derivs, scales)
        if position.ndim == 2:
            self._draw_path(name, position, samples)
            T = position.shape[0]
            if not -T <= int(index) < T:
                raise InputError(f"index: expected an integer in [-{T}, {T}), got {index}")
            position, derivs = position[index], derivs[index]
        self._draw_arrows(name, n, radius)
        for k in range(n):
            order = ORDER_NAMES[k]
            R, length = _frames_along(used[order] * derivs[k])
            self.vis["overlays"][name][order].set_transform(
                _homogeneous(R, position, np.maximum(length, 1e-9))
            )
        return used

    @staticmethod
    def _point_arrays(motion):
        position = np.asarray(getattr(motion, "position", None), dtype=float)
        derivs = np.asarray(getattr(motion, "derivatives", None), dtype=float)
        if position.ndim not in (1, 2) or position.shape[-1] != 3:
            raise InputError(
                f"motion.position: expected shape (3,) or (T, 3), got {position.shape}"
            )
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

    def _overlay_scales(self, name, derivs, scales):
        """Scales per order (given or automatic) and the legend nodes."""
        n = derivs.shape[-2]
        given = _as_scales(scales, n)
        peak = np.linalg.norm(derivs, axis=-1).reshape(-1, n).max(axis=0)  # (n,)
        used = {}
        legend = self.vis["overlays"][name]["legend"]
        legend.delete()
        for k in range(n):
            order = ORDER_NAMES[k]
            if k in given:
                used[order] = given[k]
            else:
                used[order] = float(AUTO_LENGTH / peak[k]) if peak[k] > 0 else 1.0
            colour = ORDER_COLOURS[order][1]
            unit = "s" if k == 0 else f"s^{k + 1}"
            legend[f"{order} ({colour}, {used[order]:.3g} {unit})"].set_property("visible", True)
        self.scales[name] = used
        return used

    def _draw_arrows(self, name, n, radius):
        import meshcat.geometry as mg

        head = 0.2  # fraction of the arrow's length taken by its head
        for k in range(n):
            order = ORDER_NAMES[k]
            node = self.vis["overlays"][name][order]
            material = mg.MeshLambertMaterial(color=ORDER_COLOURS[order][0])
            T = np.eye(4)
            T[1, 3] = 0.5 * (1.0 - head)
            node["shaft"].set_object(mg.Cylinder(1.0 - head, radius), material)
            node["shaft"].set_transform(T)
            T = np.eye(4)
            T[1, 3] = 1.0 - 0.5 * head
            node["head"].set_object(
                mg.Cylinder(head, radiusTop=0.0, radiusBottom=2.5 * radius), material
            )
            node["head"].set_transform(T)
        for k in range(n, 4):
            self.vis["overlays"][name][ORDER_NAMES[k]].delete()

    def _draw_path(self, name, positions, samples):
        import meshcat.geometry as mg

        node = self.vis["overlays"][name]
        pts = np.asarray(positions, dtype=np.float32).T  # (3, T)
        node["path"].set_object(
            mg.Line(mg.PointsGeometry(pts), mg.LineBasicMaterial(color=_PATH_COLOUR, linewidth=2))
        )
        node["samples"].delete()
        if samples:
            pick = np.unique(np.linspace(0, pts.shape[1] - 1, int(samples)).round().astype(int))
            rgb = np.array(
                [(_PATH_COLOUR >> 16) & 255, (_PATH_COLOUR >> 8) & 255, _PATH_COLOUR & 255]
            )
            colours = np.repeat(rgb[:, None] / 255.0, pick.size, axis=1).astype(np.float32)
            node["samples"].set_object(
                mg.Points(
                    mg.PointsGeometry(pts[:, pick], color=colours),
                    mg.PointsMaterial(size=0.02),
                )
            )

    # ------------------------------------------------------------------ animation
    def animate(
        self,
        q,
        times=None,
        *,
        fps=30,
        points=None,
        scales=None,
        play=True,
        repetitions=1,
        samples=10,
    ):
        """Animate the robot (or the mechanism) along `q`, with point overlays moving along.

        Parameters
        ----------
        q : array-like, shape (T, nq) or (T, 7 nb)
            Trajectory of the robot shown (or of the mechanism shown).
        times : array-like, shape (T,), optional
            Sample times [s], increasing; default ``arange(T) / fps``.
        fps : float
            Frame rate of meshcat's clip (key times are ``times * fps``).
        points : dict, optional
            ``{name: PointMotion}`` with batch shape (T,): path drawn, arrows
            animated (scales as :meth:`show_point`; one `scales` for all).
        play, repetitions
            meshcat's playback options.

        Returns
        -------
        int
            Number of frames T.
        """
        from meshcat.animation import Animation

        q = np.asarray(q, dtype=float)
        if self._pin_viz is not None:
            q = self._robot_q(q, batch=True)
        elif self._mechanism is not None:
            q = self._mechanism.check_q(q, batch=True)
        else:
            raise MbkinError("animate: show a robot or a mechanism first")
        T = q.shape[0]
        times = np.arange(T) / float(fps) if times is None else np.asarray(times, dtype=float)
        if times.shape != (T,) or not np.all(np.isfinite(times)) or np.any(np.diff(times) <= 0):
            raise InputError(
                f"times: expected increasing finite values, shape ({T},), got {times.shape}"
            )
        frames = (times - times[0]) * float(fps)  # meshcat key times are in frames
        anim = Animation(default_framerate=fps)

        def add(path_vis, R=None, p=None, scale=None):
            tracks = {}
            if p is not None:
                tracks["position"] = ("vector3", frames, p.tolist())
            if R is not None:
                tracks["quaternion"] = ("quaternion", frames, _js_quaternion(R).tolist())
            if scale is not None:
                tracks["scale"] = ("vector3", frames, scale.tolist())
            anim.clips[path_vis.path] = _clip(tracks, fps)

        if self._pin_viz is not None:
            self.display(q[0])  # sets the meshes' constant scale
            for path, (R, p) in self._robot_placements(q).items():
                add(self.vis[path], R, p)
        else:
            layout = self._mechanism
            self._display_mechanism(q[0])
            r, A = layout.poses(q)  # (T, nb, 3), (T, nb, 3, 3)
            base = self.vis[self.mechanism_name]
            for b, bname in enumerate(layout.body_names):
                add(base["bodies"][bname], A[:, b], r[:, b])
            for jname, side, position in layout.marker_positions(r, A):
                add(base["joints"][jname][side], None, position)

        for pname, motion in (points or {}).items():
            position, derivs = self._point_arrays(motion)
            if position.shape != (T, 3):
                raise InputError(
                    f"points[{pname!r}].position: expected shape ({T}, 3), got {position.shape}"
                )
            used = self.show_point(motion, pname, scales=scales, samples=samples)
            for k in range(derivs.shape[-2]):
                order = ORDER_NAMES[k]
                R, length = _frames_along(used[order] * derivs[:, k])
                scale = np.ones((T, 3))
                scale[:, 1] = np.maximum(length, 1e-9)
                add(self.vis["overlays"][pname][order], R, position, scale)
        self.vis.set_animation(anim, play=play, repetitions=repetitions)
        self.animation_frames = T
        return T

    def animate_solution(self, solution, times=None, *, points=None, **kwargs):
        """Animate a mechanism analysis :class:`mbkin.Solution` (the mechanism must be shown).

        Parameters
        ----------
        solution : mbkin.Solution
            ``solution.q`` (T, 7 nb); its times are read from ``solution.times``
            (or ``solution.t``) unless `times` is given.
        points : dict, optional
            ``{name: (body, s_local)}``: overlays from ``solution.point(body, s_local)``.
        **kwargs
            As :meth:`animate`.
        """
        if times is None:
            times = getattr(solution, "times", getattr(solution, "t", None))
        motions = {
            pname: solution.point(body, s_local)
            for pname, (body, s_local) in (points or {}).items()
        }
        return self.animate(solution.q, times, points=motions, **kwargs)

    # ------------------------------------------------------------------ export
    def static_html(self):
        """The scene as one self-contained HTML document (meshcat's ``static_html()``).

        Returns
        -------
        str
            The document: the viewer's JavaScript, the meshes, the current poses
            and any animation set, inlined (opens from ``file://`` with no network).
        """
        return self.vis.static_html()

    def save_html(self, path):
        """Write :meth:`static_html` to `path` (UTF-8, overwritten if it exists).

        The file inlines the viewer's JavaScript, the meshes and the animation,
        and opens from ``file://`` with no network.

        Parameters
        ----------
        path : str or os.PathLike
            The file to write, in an existing directory.

        Returns
        -------
        int
            The file's size, [bytes].

        Raises
        ------
        InputError
            The directory of `path` does not exist.
        """
        path = os.fspath(path)
        folder = os.path.dirname(os.path.abspath(path))
        if not os.path.isdir(folder):
            raise InputError(f"html: directory {folder!r} does not exist")
        html = self.static_html()
        with open(path, "w", encoding="utf-8") as f:
            f.write(html)
        return len(html.encode("utf-8"))
