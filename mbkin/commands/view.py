"""``mbkin view ROBOT_OR_MODEL [--html FILE] [--point NAME | --point FRAME X Y Z] [--animate]``.

A robot (example-robot-data name, ``.urdf`` or MJCF ``.xml``) or a model file
(``.toml`` from ``models/``, or a shipped model's name) in meshcat. With ``--html``
the scene is written to a self-contained HTML file and the command exits;
without it a viewer is served on loopback and its URL printed, until Ctrl-C or
SIGTERM.

A robot stands in its loader's reference pose (``robot.q0``; a floating base
lifted so its lowest mesh point is on z = 0) and moves along
:func:`mbkin.robot.demo.demo_trajectory` (each joint at its own harmonic, the
base still unless ``--move-base``); a model moves along its analysis. The
tracked point (``--point``, or a default) gets its velocity..snap arrows, a
marker, a stem from its body's origin and its path; ``--triads`` adds the axes
of its frame.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import sys
import warnings

from . import bounded_int, finite_float

MAX_FRAMES = 100_000  # samples of a view's trajectory (an HTML export of 1e5 frames is ~1 GB)

HELP = "show a robot or a model in meshcat (live, or as an offline HTML file)"

_MODEL_SUFFIXES = (".toml",)
_ROBOT_SUFFIXES = (".urdf", ".xml")


def add_arguments(parser):
    parser.add_argument(
        "target",
        metavar="ROBOT_OR_MODEL",
        help="example-robot-data name, .urdf / .xml path, or a .toml model file (or its name)",
    )
    parser.add_argument("--html", metavar="FILE", help="write a self-contained HTML file and exit")
    parser.add_argument(
        "--point",
        nargs="+",
        metavar=("NAME", "X Y Z"),
        help="track a point: a model's named point or body (as mbkin analyze --point), a robot "
        "frame, or FRAME X Y Z: offset X Y Z [m] in that frame or body "
        "(default: the model's [analysis] point; for a robot, just past its end link's meshes)",
    )
    parser.add_argument("--animate", action="store_true",
                        help="animate the demonstration motion (a robot) or the analysis (a model)")
    parser.add_argument("--once", action="store_true",
                        help="with --animate: play once (default: loop)")
    parser.add_argument("--duration", type=finite_float, default=None, metavar="T",
                        help="trajectory duration [s] (default: the model's [analysis] duration; "
                        "4 for a robot)")
    parser.add_argument("--frames", type=bounded_int(MAX_FRAMES, 2), default=61, metavar="N",
                        help=f"trajectory samples, 2 .. {MAX_FRAMES} (default: 61)")
    parser.add_argument(
        "--scale",
        nargs=4,
        type=finite_float,
        metavar=("SV", "SA", "SJ", "SS"),
        help="arrow scales [s]^k per order (default: round values, longest arrow <= 0.2 m)",
    )
    parser.add_argument("--triads", action="store_true",
                        help="draw the axes of the tracked point's frame (or body)")
    parser.add_argument("--move-base", action="store_true",
                        help="a floating-base robot's demonstration moves its base too")
    parser.add_argument("--collision", action="store_true", help="also load the collision meshes")
    parser.add_argument(
        "--host",
        default="127.0.0.1",
        help="interface to serve on (default 127.0.0.1: this machine only)",
    )
    parser.add_argument("--port", type=bounded_int(65535, 0, why=""), default=7000,
                        help="web port 1 .. 65535, 0 for any free one (default: 7000; the next "
                        "free one if taken); the URL printed is the port served")
    parser.add_argument("--no-wait", action="store_true", help=argparse.SUPPRESS)  # tests


def _check_paths(args):
    from ..errors import InputError

    target = args.target
    if os.sep not in target and not os.path.exists(target):
        # a shipped model by name, as `mbkin analyze` takes it: fourbar, fourbar.toml
        from ..models import available_models, model_path

        stem = target[:-5] if target.lower().endswith(".toml") else target
        if stem in available_models():
            target = args.target = str(model_path(stem))
    looks_like_path = os.sep in target or target.lower().endswith(_MODEL_SUFFIXES + _ROBOT_SUFFIXES)
    if looks_like_path and not os.path.exists(target):
        raise InputError(f"ROBOT_OR_MODEL: file {target!r} does not exist")
    if args.html is not None:
        from .._files import check_output

        check_output(args.html, "--html")
    if args.frames < 2:
        raise InputError(f"--frames: expected at least 2, got {args.frames}")
    from ..models import DURATION_RANGE

    lo, hi = DURATION_RANGE
    if args.duration is not None and not (math.isfinite(args.duration) and lo <= args.duration <= hi):
        raise InputError(f"--duration: expected a time {lo:g} .. {hi:g} s, got {args.duration}")
    if args.scale is not None and not all(math.isfinite(x) and x >= 0 for x in args.scale):
        raise InputError(f"--scale: expected finite scales >= 0, got {args.scale}")
    offset = None
    if args.point is not None:
        if len(args.point) not in (1, 4):
            raise InputError(f"--point: expected NAME or FRAME X Y Z, got {' '.join(args.point)}")
        if len(args.point) == 4:
            try:
                offset = [float(x) for x in args.point[1:]]
            except ValueError:
                offset = None
            if offset is None or not all(map(math.isfinite, offset)):
                raise InputError(f"--point: expected FRAME X Y Z with finite numbers, got "
                                 f"{' '.join(args.point)}")
    return target.lower().endswith(_MODEL_SUFFIXES), offset


@contextlib.contextmanager
def _redundancy_noted():
    """Print each RedundantConstraintWarning once as a ``note:`` line (as mbkin analyze does)."""
    from ..errors import RedundantConstraintWarning

    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always", RedundantConstraintWarning)
        try:
            yield
        finally:
            seen = set()
            for w in rec:
                if issubclass(w.category, RedundantConstraintWarning):
                    text = str(w.message)
                    if text not in seen:
                        seen.add(text)
                        print(f"mbkin view: note: {text}", file=sys.stderr)
                else:
                    warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)


def _model_point(args, mech, model, offset):
    """(name, body, s_local) of the point to track on a model, or None."""
    from ..errors import InputError

    names = list(mech.body_names)
    if args.point is None:
        name = model.analysis.get("point") or next(iter(model.points), None)
        if name is None:
            return None
    else:
        name = args.point[0]
    if offset is not None:
        if name not in names:
            raise InputError(f"--point: unknown body {name!r}; bodies: {', '.join(names)}")
        return name, name, offset
    if name in model.points:
        p = model.points[name]
        return name, p.body, p.s_local
    if name in names:
        return name, name, (0.0, 0.0, 0.0)
    raise InputError(f"--point: unknown point {name!r}; named points: "
                     f"{', '.join(model.points) or '(none)'}; bodies: {', '.join(names)}")


def _show_model(viewer, args, offset):
    import numpy as np

    from .. import analyze, assemble, load_mechanism

    mech, model = load_mechanism(args.target, return_model=True)
    viewer.title = model.name
    tracked = _model_point(args, mech, model, offset)
    duration = model.analysis["duration"] if args.duration is None else args.duration
    times = np.linspace(0.0, duration, args.frames)  # [s]
    with _redundancy_noted():
        q = assemble(mech)
        sol = analyze(mech, times, order=4) if (args.animate or tracked) else None
    named = {n: (p.body, p.s_local) for n, p in model.points.items()}
    viewer.show_mechanism(mech, q if sol is None else sol.q[0], name="mechanism", points=named)
    if sol is None:
        return
    points, origins, triads = {}, {}, {}
    if tracked is not None:
        name, body, s_local = tracked
        points[name] = sol.point(body, np.asarray(s_local, dtype=float))
        bm = sol.body(body)
        origins[name] = bm.position
        if args.triads:
            triads[body] = (bm.rotation, bm.position)
    _show_motion(viewer, args, sol.q, times, points, origins, triads)


def _show_motion(viewer, args, q, times, points, origins, triads):
    scales = None if args.scale is None else list(args.scale)
    if args.animate:
        viewer.animate(q, times, points=points, origins=origins, triads=triads, scales=scales,
                       loop=not args.once)
        return
    for name, pm in points.items():
        viewer.show_point(pm, name, scales=scales, origin=origins.get(name))
    for name, (R, p) in triads.items():
        viewer.show_triad(name, R[0], p[0])


def _robot_point(args, robot, q0, offset):
    """(frame, s_local) of the point to track on a robot."""
    import numpy as np

    from ..errors import InputError
    from ..viz import default_point

    model = robot.model
    if args.point is None:
        return default_point(robot, q0)
    frame = args.point[0]
    if not model.existFrame(frame):
        frames = list(dict.fromkeys(f.name for f in model.frames))  # a body and its joint
        raise InputError(
            f"--point: unknown frame {frame!r}; frames: {', '.join(frames[:12])}"
            + (", ..." if len(frames) > 12 else "")
        )
    return frame, np.zeros(3) if offset is None else np.asarray(offset, dtype=float)


def _show_robot(viewer, args, offset):
    import numpy as np

    from .. import load_robot
    from ..robot.demo import demo_trajectory
    from ..viz import standing

    robot = load_robot(args.target)
    viewer.title = robot.name
    q0 = standing(robot, robot.q0)
    if args.point is not None:
        frame, s_local = _robot_point(args, robot, q0, offset)  # an unknown frame is named first
    if robot.loops and not (args.animate or args.point is not None):
        viewer.show_robot(robot, q0, collision=args.collision)
        return
    if args.point is None:
        frame, s_local = _robot_point(args, robot, q0, offset)
    duration = 4.0 if args.duration is None else args.duration
    times = np.linspace(0.0, duration, args.frames)  # [s]
    if robot.loops:
        # closed chains: the actuated joints on sines, the passive ones closing the loops
        from ..robot.closure_demo import demo_motion

        q, derivs = demo_motion(robot, times, duration)
    else:
        q, derivs = demo_trajectory(robot.model, times, duration, q0=q0, move_base=args.move_base)
    viewer.show_robot(robot, q[0], collision=args.collision)
    motion = robot.motion(q, *derivs)
    fm = motion.frame(frame)
    name = frame
    points = {name: motion.point(frame, s_local)}
    origins = {name: fm.position}
    triads = {frame: (fm.rotation, fm.position)} if args.triads else {}
    _show_motion(viewer, args, q, times, points, origins, triads)


def run(args):
    from ..errors import MbkinError

    is_model, offset = _check_paths(args)
    from ..viz import Viewer

    def build(viewer):
        if is_model:
            _show_model(viewer, args, offset)
        else:
            _show_robot(viewer, args, offset)

    if args.html is not None:
        with Viewer(serve=False) as viewer:
            build(viewer)
            size = viewer.save_html(args.html)
        print(f"wrote {args.html} ({size / 1e6:.1f} MB)")
        return 0

    from ..viz._server import check_host

    try:
        check_host(args.host)
    except MbkinError as exc:
        raise type(exc)(f"--{exc}") from None
    viewer = Viewer(serve=True, host=args.host, port=args.port)
    try:
        if viewer.note:
            print(f"mbkin view: {viewer.note}", file=sys.stderr)
        if args.host not in ("127.0.0.1", "localhost", "::1"):
            print(
                f"mbkin view: serving on {args.host}: reachable from the network", file=sys.stderr
            )
        build(viewer)
        import signal
        import time

        def stop(signum, frame):
            raise KeyboardInterrupt

        try:  # a polite kill (SIGTERM) stops the server too (main thread only)
            previous = signal.signal(signal.SIGTERM, stop)
        except ValueError:
            previous = None
        try:
            print(viewer.url, flush=True)
            if args.no_wait:
                return 0
            print(f"serving; Ctrl-C (or kill {os.getpid()}) to stop", file=sys.stderr, flush=True)
            while viewer.server.running:
                time.sleep(0.2)
        except KeyboardInterrupt:
            return 0
        finally:
            if previous is not None:
                signal.signal(signal.SIGTERM, previous)
        raise MbkinError("the meshcat server stopped")
    finally:
        viewer.close()
