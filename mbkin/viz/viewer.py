r"""meshcat viewer: robots, mechanisms and point kinematics in 3D, animations, offline HTML.

A :class:`Viewer` holds one meshcat scene. It either serves it live (a meshcat
server on loopback that mbkin starts and stops, :attr:`Viewer.url`) or only
records it (``serve=False``) for a self-contained HTML file
(:meth:`Viewer.save_html`) that opens from ``file://`` with no network.

.. code-block:: python

    import mbkin
    from mbkin.viz import Viewer

    robot = mbkin.load_robot("panda")
    with Viewer(serve=False, title="panda") as viewer:
        viewer.show_robot(robot, q)                       # q (nq,)
        pm = robot.motion(q, v, a, jerk, snap).point("panda_hand", [0, 0, 0.1])  # [m]
        viewer.show_point(pm, "tcp", scales={"velocity": 0.5})  # 0.5 m per m/s
        viewer.save_html("panda.html")

Scene layout (meshcat paths under ``/meshcat``)::

    <robot name>/visuals/...          Pinocchio's MeshcatVisualizer nodes
    <mechanism name>/...              bodies, joints, rods, ground (see :mod:`._mechanism`)
    overlays/<point>/...              arrows, marker, stem, path, triad (see :mod:`._overlays`)

and ``/mbkin``, the page spec (title, legend, animation start; :mod:`._page`).
An arrow of order k drawn for a point has length ``scale_k * |r^(k)|`` [m]
(``scale_k`` in [s]^k); by default each order gets a round scale (1, 2 or 5
times a power of ten) with a typical arrow 0.4 to 1 times 40 % of the scene's
radius (:data:`AUTO_LENGTH` when nothing has been framed).
The page shows the scales in words in an on-screen legend.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .._files import atomic_write, check_output
from .._validate import as_array, as_count, as_flag, as_positive, as_rotation
from ..errors import InputError, MbkinError
from ..robot.demo import rest_configuration
from . import _camera, _mechanism, _overlays, _page
from ._mechanism import MechanismLayout
from ._overlays import AUTO_LENGTH, ORDER_COLOURS, ORDER_NAMES
from ._server import MeshcatServer
from ._shapes import frames_along, homogeneous, js_quaternion

__all__ = [
    "Viewer",
    "MeshcatServer",
    "ORDER_NAMES",
    "ORDER_COLOURS",
    "AUTO_LENGTH",
    "rest_configuration",
]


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
    title : str, optional
        The page's title and the legend's heading; default the name of the
        first robot or mechanism shown.

    Notes
    -----
    Use as a context manager, or call :meth:`close`, to stop the server.
    """

    def __init__(
        self,
        *,
        serve: bool = True,
        host: str = "127.0.0.1",
        port: int = 7000,
        zmq_port: int = 6000,
        title: str | None = None,
    ) -> None:
        from ._window import RecordingWindow, connect, import_meshcat

        serve = as_flag(serve, "serve")
        if title is not None and not isinstance(title, str):
            raise InputError(f"title: expected a str or None, got {type(title).__name__}")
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
        self._objects: dict[str, bool] = {}  # scene paths with an object, in order: what the page waits for
        send = window.send

        def recording_send(command):
            path = getattr(command, "path", None)
            kind = type(command).__name__
            if path is not None and kind in ("SetObject", "Delete"):
                key = str(path.lower() if hasattr(path, "lower") else path)
                if kind == "SetObject":
                    self._objects[key] = True
                else:
                    for p in [p for p in self._objects if p == key or p.startswith(key + "/")]:
                        del self._objects[p]
            return send(command)

        window.send = recording_send
        self.window = window
        self.vis = meshcat.Visualizer(window=window)
        self.title = title
        self.robot_name: str | None = None
        self.mechanism_name: str | None = None
        self._pin_viz: Any = None
        self._mechanism: MechanismLayout | None = None
        self.scales: dict[str, dict[str, float]] = {}  # point name -> {order name: scale [s^k]}
        self.animation_frames = 0
        self._animation: dict[str, Any] | None = None  # {"id", "loop", "play"} of the page spec
        self._size = 1.0  # [m] size of the scene, for default radii
        self._camera: dict[str, list[float]] | None = None  # {"target", "position"} world [m]
        self._framed: float | None = None  # [m] radius of the scene framed by frame_camera
        self._bar = 0.0  # [m] bar radius of the mechanism shown

    # ------------------------------------------------------------------ server
    @property
    def url(self) -> str | None:
        """Web address of the live viewer (None when not serving)."""
        return None if self.server is None else self.server.web_url

    @property
    def note(self) -> str | None:
        """A line to report (the port was taken and another was used), or None."""
        return None if self.server is None else self.server.note

    @property
    def meshcat_visualizer(self):
        """Pinocchio's ``MeshcatVisualizer`` of the robot shown (None before :meth:`show_robot`).

        Its ``viewer`` is this viewer's ``meshcat.Visualizer`` (:attr:`vis`).
        """
        return self._pin_viz

    def close(self) -> None:
        """Disconnect and stop the server this viewer started (idempotent)."""
        sock = getattr(self.window, "zmq_socket", None)
        if sock is not None and not sock.closed:
            sock.close(linger=0)
        if self.server is not None:
            self.server.close()

    def __enter__(self) -> Viewer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"<mbkin Viewer {self.url or 'offline'}>"

    # ------------------------------------------------------------------ page and camera
    def _write_page(self) -> None:
        """Send the page spec (title, legend, objects to wait for, animation) to the scene."""
        spec: dict[str, Any] = {"title": self.title or "mbkin", "objects": [
            [p for p in path.split("/") if p] for path in self._objects
        ]}  # fmt: skip
        entries = []
        for k, order in enumerate(ORDER_NAMES):
            owners = [(name, used[order]) for name, used in self.scales.items() if order in used]
            if not owners:
                continue
            words = {_page.scale_words(k + 1, s) for _n, s in owners}
            scale = words.pop() if len(words) == 1 else "; ".join(
                f"{n}: {_page.scale_words(k + 1, s)}" for n, s in owners
            )
            entries.append({
                "order": order, "label": order, "scale": scale,
                "colour": f"#{ORDER_COLOURS[order][0]:06x}",
                "nodes": [["meshcat", "overlays", n, order] for n, _s in owners],
            })  # fmt: skip
        if entries:
            spec["legend"] = {"heading": f"{self.title or 'mbkin'}: point {', '.join(self.scales)}",
                              "entries": entries}
        if self._animation is not None:
            spec["animation"] = self._animation
        if self._camera is not None:
            spec["camera"] = self._camera
        node = self.vis[_page.PAGE_NODE]
        node.delete()
        node.set_property(_page.PAGE_PROPERTY, _page.spec_json(spec))

    def set_camera(self, target: ArrayLike, position: ArrayLike) -> None:
        """Point the viewer's camera at `target` from `position`.

        meshcat 0.3.2 has no command for the orbit target (its controls orbit
        the world origin; Pinocchio's ``setCameraTarget`` does not work with
        it): the camera's position is a property of ``/Cameras/default/rotated/<object>``
        (``/Cameras/default`` at the origin), and the page script sets the
        orbit target from the page spec, so the camera looks at `target` and
        orbits about it.

        Parameters
        ----------
        target : array-like, shape (3,)
            The point looked at, world frame, [m].
        position : array-like, shape (3,)
            The camera's position, world frame, [m].
        """
        target = as_array(target, "target", (3,)).reshape(3)
        position = as_array(position, "position", (3,)).reshape(3)
        if np.array_equal(target, position):
            raise InputError("position: expected a camera position away from the target, got "
                             f"both at {target.tolist()}")
        self.vis["/Cameras/default"].set_transform(np.eye(4))
        # the camera lives in a y-up frame: world (x, y, z) -> (x, z, -y)
        self.vis["/Cameras/default/rotated/<object>"].set_property(
            "position", [float(position[0]), float(position[2]), float(-position[1])]
        )
        self._camera = {"target": target.tolist(), "position": position.tolist()}
        self._write_page()

    def frame_camera(self, points: ArrayLike, normal: ArrayLike | None = None,
                     floor: float | None = None) -> None:
        """Frame the camera on the bounding box of world `points` (..., 3) [m]; size the grid.

        Parameters
        ----------
        points : array-like, shape (..., 3)
            What must be in view, world frame [m].
        normal : array-like, shape (3,), optional
            Look along this direction (a planar scene's normal); default oblique.
        floor : float, optional
            Height of the grid [m]; default just below the points and z = 0.
        """
        pts = as_array(points, "points", (3,)).reshape(-1, 3)
        if not pts.shape[0]:
            raise InputError("points: expected at least one point (..., 3) to frame, got none")
        target, position, radius = _camera.view(pts, normal)
        self.set_camera(target, position)
        self._size = self._framed = radius
        # meshcat's world axes: a distraction seen end-on in a planar view
        self.vis["/Axes"].set_property("visible", normal is None)
        if floor is None:
            floor = min(0.0, float(pts[:, 2].min())) - 0.04 * radius
        # a grid well inside the camera distance (SwiftShader drops lines crossing behind it)
        T = np.diag([0.12 * radius, 0.12 * radius, 1.0, 1.0])
        T[:3, 3] = [target[0], target[1], floor]
        self.vis["/Grid"].set_transform(T)

    # ------------------------------------------------------------------ robots
    def show_robot(self, robot, q: ArrayLike | None = None, *, name: str = "robot",
                   collision: bool = False, frame_camera: bool = True) -> Viewer:
        """Load a robot's meshes and place them at `q`.

        Parameters
        ----------
        robot : mbkin.Robot or pinocchio.RobotWrapper
            Anything with ``model``, ``visual_model`` and ``collision_model``.
        q : array-like, shape (nq,), optional
            Configuration; default ``robot.q0`` (the loader's reference pose),
            else :func:`rest_configuration`. Stand a floating-base robot on the
            ground first with :func:`mbkin.viz.standing`.
        name : str
            Scene node of the robot.
        collision : bool
            Also load the collision meshes (hidden); off by default, they
            roughly double an exported HTML.
        frame_camera : bool
            Frame the camera on the robot's meshes.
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
        if self.title is None:
            self.title = str(getattr(robot, "name", None) or robot.model.name or name)
        if q is None:
            q0 = getattr(robot, "q0", None)
            q = rest_configuration(robot.model) if q0 is None else q0
        q = self._robot_q(q)
        self.display(q)
        if frame_camera:
            from ._robot import motion_plane_normal

            self._plane = motion_plane_normal(pv.model, q)
            self.frame_camera(self._cloud().world(q), self._plane,
                              floor=0.0 if self._plane is None else None)
        self._write_page()
        return self

    def _cloud(self):
        from ._robot import VisualCloud

        pv = self._pin_viz
        if getattr(self, "_visual_cloud", None) is None or self._visual_cloud.model is not pv.model:
            self._visual_cloud = VisualCloud(pv.model, pv.visual_model)
        return self._visual_cloud

    def _robot_q(self, q, batch=False):
        nq = self._pin_viz.model.nq
        q = np.asarray(q, dtype=float)
        expected = "(T, nq)" if batch else "(nq,)"
        if q.ndim != (2 if batch else 1) or q.shape[-1] != nq:
            raise InputError(f"q: expected shape {expected} with nq={nq}, got {q.shape}")
        if not np.all(np.isfinite(q)):
            raise InputError("q: expected finite values")
        return q

    def display(self, q: ArrayLike) -> None:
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
            _mechanism.place(self.vis[self.mechanism_name], self._mechanism,
                             self._mechanism.check_q(q))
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
    def show_mechanism(self, mechanism, q: ArrayLike | None = None, *, name: str = "mechanism",
                       points: dict | None = None, frame_camera: bool = True) -> Viewer:
        """Draw a mechanism at `q`, whole: bodies, joints, rods and ground blocks.

        Each body is drawn as the segments between its joint points (and the
        named `points` on it; a closed outline for three or more), a distance
        joint as a rod, a joint on ground on a dark block. A planar mechanism
        is seen along its plane's normal.

        Parameters
        ----------
        mechanism : mbkin.Mechanism
            Read through ``body_names`` and ``joints`` (items with ``name``,
            ``kind``, ``body_i``, ``body_j`` (name or index, "ground" / -1),
            ``point_i``, ``point_j`` (body-frame (3,) [m]), ``axis_i``/``axis_j``).
        q : array-like, shape (7 nb,), optional
            ``[r_b, ep_b]`` per body (Euler parameters scalar first); default
            ``mechanism.q0()``.
        name : str
            Scene node (and, unless the viewer has a title, the page title).
        points : dict, optional
            ``{name: (body, s_local (3,) [m])}``: named points drawn as part of
            their body (a model's ``[[point]]`` tables).
        frame_camera : bool
            Frame the camera on the drawing.
        """
        layout = MechanismLayout(mechanism, points)
        if q is None:
            q = mechanism.q0()
        q = layout.check_q(q)
        self._mechanism = layout
        self.mechanism_name = str(name)
        if self.title is None:
            self.title = str(name)
        r, A = layout.poses(q)
        extent = max(0.1, float(np.ptp(layout.world_points(r, A), axis=0).max()))
        self._bar = 0.012 * extent  # [m] bar radius
        world = layout.world_points(r, A, self._bar)
        base = self.vis[self.mechanism_name]
        _mechanism.draw(base, layout, bar=self._bar)
        _mechanism.place(base, layout, q)
        if frame_camera:
            self.frame_camera(world, _camera.plane_normal(layout.world_points(r, A)))
        self._write_page()
        return self

    # ------------------------------------------------------------------ point overlays
    def show_point(
        self,
        motion,
        name: str = "point",
        *,
        scales=None,
        index: int = 0,
        samples: int = 10,
        radius: float | None = None,
        origin: ArrayLike | None = None,
    ) -> dict:
        """Arrows of a point's velocity..snap, a marker, and over a trajectory its path.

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
            Orders not given get a round scale (1, 2 or 5 times a power of ten)
            with a typical arrow 0.4 to 1 times 40 % of the radius of the
            scene framed by :meth:`frame_camera` (:data:`AUTO_LENGTH` before).
        index : int
            Sample whose arrows are drawn, for a trajectory.
        samples : int
            Number of sample markers along the path (0: none).
        radius : float, optional
            Arrow shaft radius [m]; default 0.9 % of the scene's size.
        origin : array-like, shape (3,) or (T, 3), optional
            World position [m] of the origin of the body carrying the point: a
            thin stem joins it to the point.

        Returns
        -------
        dict
            ``{order name: scale}`` used (also in ``viewer.scales[name]``).
        """
        samples = as_count(samples, "samples", 0, 10 ** 5)
        if radius is not None:
            radius = as_positive(radius, "radius")
        if isinstance(index, bool) or not isinstance(index, (int, np.integer)):
            raise InputError(f"index: expected an integer sample index, got {index!r}")
        position, derivs = _overlays.point_arrays(motion)
        n = derivs.shape[-2]
        used = _overlays.used_scales(derivs, scales, self._arrow_length())
        self.scales[name] = used
        radius = self._radius(radius)
        node = self.vis["overlays"][name]
        origin = None if origin is None else np.asarray(origin, dtype=float)  # (3,) or (T, 3)
        if position.ndim == 2:
            _overlays.draw_path(node, position, samples, 0.45 * radius)
            T = position.shape[0]
            if not -T <= int(index) < T:
                raise InputError(f"index: expected an integer in [-{T}, {T}), got {index}")
            position, derivs = position[index], derivs[index]
            if origin is not None and origin.ndim == 2:
                origin = origin[index]
        _overlays.draw_arrows(node, n, radius)
        _overlays.draw_marker(node, 2.2 * radius, with_stem=origin is not None)
        for k in range(n):
            R, length = frames_along(used[ORDER_NAMES[k]] * derivs[k])
            node[ORDER_NAMES[k]].set_transform(homogeneous(R, position, np.maximum(length, 1e-9)))
        node["marker"].set_transform(homogeneous(np.eye(3), position))
        if origin is not None:
            tail = np.asarray(origin, dtype=float).reshape(3)
            R, length = frames_along(position - tail)
            node["stem"].set_transform(homogeneous(R, tail, max(float(length), 1e-9)))
        self._write_page()
        return used

    def _arrow_length(self):
        """Typical automatic arrow [m]: 40 % of the framed scene's radius, else AUTO_LENGTH."""
        return AUTO_LENGTH if self._framed is None else 0.4 * self._framed

    def _radius(self, radius):
        return 0.009 * max(self._size, 0.1) if radius is None else float(radius)

    def show_triad(self, name: str, rotation: ArrayLike, position: ArrayLike,
                   length: float | None = None) -> None:
        """Axes x, y, z (red, green, blue) of a frame at ``overlays/<name>/triad``.

        Parameters
        ----------
        rotation : array-like, shape (3, 3)
            The frame's orientation, world frame (columns: its axes).
        position : array-like, shape (3,)
            Its origin, world frame [m].
        length : float, optional
            Axis length [m]; default 8 % of the scene's size.
        """
        length = 0.08 * max(self._size, 0.1) if length is None else as_positive(length, "length")
        R = as_rotation(rotation, "rotation").reshape(3, 3)
        p = as_array(position, "position", (3,)).reshape(3)
        node = self.vis["overlays"][name]
        _overlays.draw_triad(node, length)
        node["triad"].set_transform(homogeneous(R, p))

    # ------------------------------------------------------------------ animation
    def animate(
        self,
        q: ArrayLike,
        times: ArrayLike | None = None,
        *,
        fps: float = 30,
        points: dict | None = None,
        origins: dict | None = None,
        triads: dict | None = None,
        scales=None,
        loop: bool = True,
        samples: int = 10,
        play: bool = True,
        repetitions: float | None = None,
        frame_camera: bool = True,
    ) -> int:
        """Animate the robot (or the mechanism) along `q`, with point overlays moving along.

        The page starts the animation once the whole scene has been built in
        the browser, at the trajectory's real speed, and loops it unless
        ``loop=False``; meshcat's controls (Open Controls › Animations) can
        pause it and scrub its time.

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
            and marker animated (scales as :meth:`show_point`; one `scales` for all).
        origins : dict, optional
            ``{name: (T, 3)}``: the origin of each point's body [m], joined to it by a stem.
        triads : dict, optional
            ``{name: (rotation (T, 3, 3), position (T, 3))}``: axis triads moving along.
        loop : bool
            Play again and again (default), or once.
        play : bool
            Start playing when the scene has loaded (default); False leaves it
            at the first frame for meshcat's controls.
        repetitions : float, optional
            Number of plays (``inf``: for ever), overriding `loop`.
        frame_camera : bool
            Frame the camera on the whole motion (and a planar mechanism's
            motion along its plane's normal).

        Returns
        -------
        int
            Number of frames T.
        """
        from meshcat.animation import Animation

        qs = np.asarray(q, dtype=float)
        if self._pin_viz is not None:
            qs = self._robot_q(qs, batch=True)
        elif self._mechanism is not None:
            qs = self._mechanism.check_q(qs, batch=True)
        else:
            raise MbkinError("animate: show a robot or a mechanism first")
        T = qs.shape[0]
        fps = as_positive(fps, "fps")
        stamps = np.arange(T) / float(fps) if times is None else np.asarray(times, dtype=float)
        if stamps.shape != (T,) or not np.all(np.isfinite(stamps)) or np.any(np.diff(stamps) <= 0):
            raise InputError(
                f"times: expected increasing finite values, shape ({T},), got {stamps.shape}"
            )
        frames = (stamps - stamps[0]) * float(fps)  # meshcat key times are in frames
        anim = Animation(default_framerate=fps)
        if frame_camera:
            paths = [np.asarray(getattr(m, "position", None), dtype=float) for m in (points or {}).values()]
            self._frame_motion(qs, [p for p in paths if p.shape == (T, 3) and np.all(np.isfinite(p))])

        def add(node, R=None, p=None, scale_y=None):
            tracks = {}
            if p is not None:
                tracks["position"] = ("vector3", frames, p.tolist())
            if R is not None:
                tracks["quaternion"] = ("quaternion", frames, js_quaternion(R).tolist())
            if scale_y is not None:
                scale = np.ones((T, 3))
                scale[:, 1] = scale_y
                tracks["scale"] = ("vector3", frames, scale.tolist())
            anim.clips[node.path] = _clip(tracks, fps)

        if self._pin_viz is not None:
            self.display(qs[0])  # sets the meshes' constant scale
            for path, (R, p) in self._robot_placements(qs).items():
                add(self.vis[path], R, p)
        else:
            base = self.vis[self.mechanism_name]
            self.display(qs[0])
            for node, R, p, scale_y in _mechanism.tracks(base, self._mechanism, qs):
                add(node, R, p, scale_y)
        origins = origins or {}
        for pname, motion in (points or {}).items():
            position, derivs = _overlays.point_arrays(motion)
            if position.shape != (T, 3):
                raise InputError(
                    f"points[{pname!r}].position: expected shape ({T}, 3), got {position.shape}"
                )
            origin = origins.get(pname)
            if origin is not None:
                origin = np.asarray(origin, dtype=float)
                if origin.shape != (T, 3):
                    raise InputError(f"origins[{pname!r}]: expected shape ({T}, 3), got {origin.shape}")
            used = self.show_point(motion, pname, scales=scales, samples=samples, origin=origin)
            node = self.vis["overlays"][pname]
            for k in range(derivs.shape[-2]):
                R, length = frames_along(used[ORDER_NAMES[k]] * derivs[:, k])
                add(node[ORDER_NAMES[k]], R, position, np.maximum(length, 1e-9))
            add(node["marker"], None, position)
            if origin is not None:
                R, length = frames_along(position - origin)
                add(node["stem"], R, origin, np.maximum(length, 1e-9))
        for tname, (R, p) in (triads or {}).items():
            R, p = np.asarray(R, dtype=float), np.asarray(p, dtype=float)
            if R.shape != (T, 3, 3) or p.shape != (T, 3):
                raise InputError(f"triads[{tname!r}]: expected shapes ({T}, 3, 3) and ({T}, 3), "
                                 f"got {R.shape} and {p.shape}")
            self.show_triad(tname, R[0], p[0])
            add(self.vis["overlays"][tname]["triad"], R, p)
        if repetitions is None:
            repetitions = float("inf") if loop else 1
        # paused here: the page plays it once the scene has loaded (see _page)
        self.vis.set_animation(anim, play=False, repetitions=repetitions)
        previous = self._animation["id"] if self._animation else 0
        self._animation = {"id": previous + 1, "loop": repetitions == float("inf"), "play": bool(play)}
        self.animation_frames = T
        self._write_page()
        return T

    def _frame_motion(self, q, paths):
        """Frame the camera on the robot's meshes (or the mechanism) along q (T, n) and on paths."""
        if self._pin_viz is not None:
            cloud = self._cloud()
            picks = np.unique(np.linspace(0, len(q) - 1, min(len(q), 9)).round().astype(int))
            world = np.concatenate([cloud.world(q[t]) for t in picks] + paths)
            plane = getattr(self, "_plane", None)
            self.frame_camera(world, plane, floor=0.0 if plane is None else None)
        else:
            r, A = self._mechanism.poses(q)
            drawn = np.concatenate([self._mechanism.world_points(r, A)] + paths)
            world = np.concatenate([self._mechanism.world_points(r, A, self._bar)] + paths)
            self.frame_camera(world, _camera.plane_normal(drawn))  # the blocks are not in the plane

    def animate_solution(self, solution, times: ArrayLike | None = None, *,
                         points: dict | None = None, **kwargs) -> int:
        """Animate a mechanism analysis :class:`mbkin.Solution` (the mechanism must be shown).

        Parameters
        ----------
        solution : mbkin.Solution
            ``solution.q`` (T, 7 nb); its times are read from ``solution.times``
            (or ``solution.t``) unless `times` is given.
        points : dict, optional
            ``{name: (body, s_local)}``: overlays from ``solution.point(body, s_local)``,
            with a stem from the body's origin.
        **kwargs
            As :meth:`animate`.
        """
        if times is None:
            times = getattr(solution, "times", getattr(solution, "t", None))
        motions, origins = {}, {}
        for pname, (body, s_local) in (points or {}).items():
            motions[pname] = solution.point(body, s_local)
            origins[pname] = solution.point(body, np.zeros(3)).position
        kwargs.setdefault("origins", origins)
        return self.animate(solution.q, times, points=motions, **kwargs)

    # ------------------------------------------------------------------ export
    def static_html(self) -> str:
        """The scene as one self-contained HTML page, with its title, legend and autoplay.

        Returns
        -------
        str
            The document: the viewer's JavaScript, the meshes, the current poses
            and any animation set, inlined (opens from ``file://`` with no network).
        """
        return _page.with_page_script(self.vis.static_html(), self.title or "mbkin")

    def save_html(self, path) -> int:
        """Write :meth:`static_html` to `path` (UTF-8), complete or not at all.

        The page is written to a temporary file in the same folder and moved
        over `path` (replacing a file there), so a reader never sees half a file.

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
        path = check_output(path, "path")
        data = self.static_html().encode("utf-8")
        with atomic_write(path, "wb") as f:
            f.write(data)
        return len(data)

