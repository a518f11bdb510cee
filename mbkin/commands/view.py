"""``mbkin view ROBOT_OR_MODEL [--html FILE] [--point FRAME X Y Z] [--animate]``.

A robot (example-robot-data name, ``.urdf`` or MJCF ``.xml``) or a model file
(``.toml`` from ``models/``) in meshcat. With ``--html`` the scene is written to
a self-contained HTML file and the command exits; without it a viewer is served
on loopback and its URL printed, until Ctrl-C.

The robot moves along a demonstration trajectory
``q(t) = integrate(q0, s(t) u)``, ``s(t) = sin(2 pi t / D + phi)``, with a fixed
tangent direction ``u``: along that one-parameter path ``v = s' u``,
``a = s'' u``, ``jerk = s''' u``, ``snap = s'''' u`` exactly, for any joint type.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import sys
import warnings

HELP = "show a robot or a model in meshcat (live, or as an offline HTML file)"

_MODEL_SUFFIXES = (".toml",)
_ROBOT_SUFFIXES = (".urdf", ".xml")
_PHASE = 0.7  # [rad] so that no derivative of s vanishes at t = 0


def add_arguments(parser):
    parser.add_argument(
        "target",
        metavar="ROBOT_OR_MODEL",
        help="example-robot-data name, .urdf / .xml path, or a .toml model file",
    )
    parser.add_argument("--html", metavar="FILE", help="write a self-contained HTML file and exit")
    parser.add_argument(
        "--point",
        nargs=4,
        metavar=("FRAME", "X", "Y", "Z"),
        help="overlay velocity..snap arrows and the path of a point fixed in FRAME "
        "(a robot frame, or a model's body), offset X Y Z [m] in that frame",
    )
    parser.add_argument("--animate", action="store_true", help="animate the demonstration motion")
    parser.add_argument("--duration", type=float, default=2.0, metavar="T",
                        help="trajectory duration [s] (default: 2)")
    parser.add_argument("--frames", type=int, default=61, metavar="N",
                        help="trajectory samples (default: 61)")
    parser.add_argument(
        "--scale",
        nargs=4,
        type=float,
        metavar=("SV", "SA", "SJ", "SS"),
        help="arrow scales [s]^k per order (default: longest arrow 0.2 m)",
    )
    parser.add_argument("--collision", action="store_true", help="also load the collision meshes")
    parser.add_argument(
        "--host",
        default="127.0.0.1",
        help="interface to serve on (default 127.0.0.1: this machine only)",
    )
    parser.add_argument("--port", type=int, default=7000, help="web port (default: 7000; the next free one if taken)")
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
        if os.path.isdir(args.html):
            raise InputError(f"--html: {args.html!r} is a directory; expected a file name "
                             "(e.g. scene.html)")
        folder = os.path.dirname(os.path.abspath(args.html))
        if not os.path.isdir(folder):
            raise InputError(f"--html: directory {folder!r} does not exist")
        if not os.access(folder, os.W_OK):
            raise InputError(f"--html: directory {folder!r} is not writable")
    if args.frames < 2:
        raise InputError(f"--frames: expected at least 2, got {args.frames}")
    if not (math.isfinite(args.duration) and args.duration > 0):
        raise InputError(f"--duration: expected a finite positive time [s], got {args.duration}")
    offset = None
    if args.point is not None:
        try:
            offset = [float(x) for x in args.point[1:]]
        except ValueError:
            raise InputError(
                f"--point: expected FRAME X Y Z with numbers, got {args.point}"
            ) from None
    return target.lower().endswith(_MODEL_SUFFIXES), offset


@contextlib.contextmanager
def _redundancy_noted():
    """Print each RedundantConstraintWarning once as a ``note:`` line (as mbkin analyze does)."""
    from ..analysis import RedundantConstraintWarning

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


def demo_trajectory(model, times, duration, q0=None, amplitude=0.3):
    """Demonstration motion of a Pinocchio model and its derivatives.

    Parameters
    ----------
    model : pinocchio.Model
    times : array-like, shape (T,)
        Sample times [s].
    duration : float
        Period D [s].
    q0 : array-like, shape (nq,), optional
        Centre configuration; default :func:`mbkin.viz.rest_configuration`.
    amplitude : float
        Largest joint excursion [rad] or [m], reduced to stay in the limits.

    Returns
    -------
    q : (T, nq)
    derivs : list of four (T, nv) arrays: v, a, jerk, snap
    """
    import numpy as np
    import pinocchio as pin

    from ..viz import rest_configuration

    q0 = rest_configuration(model) if q0 is None else np.asarray(q0, dtype=float)
    t = np.asarray(times, dtype=float)
    rng = np.random.default_rng(7)
    u = rng.uniform(0.5, 1.0, model.nv) * rng.choice([-1.0, 1.0], model.nv)  # (nv,)
    u *= amplitude
    lo, hi = np.asarray(model.lowerPositionLimit), np.asarray(model.upperPositionLimit)
    for joint in model.joints[1:]:
        if joint.nq == 1 and joint.nv == 1:
            i, k = joint.idx_q, joint.idx_v
            room = min(q0[i] - lo[i], hi[i] - q0[i])
            if np.isfinite(room):
                u[k] = np.sign(u[k]) * min(abs(u[k]), 0.9 * max(room, 0.0))
    w = 2.0 * np.pi / duration  # [rad/s]
    phase = w * t + _PHASE  # (T,)
    s = np.sin(phase)
    # s^(k) = w^k sin(phase + k pi/2)
    ds = [w**k * np.sin(phase + 0.5 * k * np.pi) for k in range(1, 5)]
    q = np.stack([pin.integrate(model, q0, si * u) for si in s])  # (T, nq), one call per sample
    return q, [d[:, None] * u for d in ds]


def run(args):
    import numpy as np

    from ..errors import InputError, MbkinError

    is_model, offset = _check_paths(args)
    from ..viz import Viewer

    times = np.linspace(0.0, args.duration, args.frames)  # [s]
    scales = None if args.scale is None else list(args.scale)

    def build(viewer):
        if is_model:
            from .. import assemble, load_mechanism

            mech = load_mechanism(args.target)
            names = list(getattr(mech, "body_names", []))
            if args.point is not None and args.point[0] not in names:
                raise InputError(
                    f"--point: unknown body {args.point[0]!r}; bodies: {', '.join(names)}"
                )
            with _redundancy_noted():
                q = assemble(mech)
                sol = None
                if args.animate or args.point is not None:
                    from .. import analyze

                    sol = analyze(mech, times, order=4)
            viewer.show_mechanism(mech, q)
            if sol is not None:
                points = {}
                if args.point is not None:
                    points[args.point[0]] = sol.point(args.point[0], np.asarray(offset))
                if args.animate:
                    viewer.animate(sol.q, times, points=points, scales=scales)
                else:
                    for name, pm in points.items():
                        viewer.show_point(pm, name, scales=scales)
            return
        from .. import load_robot

        robot = load_robot(args.target)
        model = robot.model
        if args.point is not None and not model.existFrame(args.point[0]):
            frames = list(dict.fromkeys(f.name for f in model.frames))  # a body and its joint
            raise InputError(
                f"--point: unknown frame {args.point[0]!r}; frames: {', '.join(frames[:12])}"
                + (", ..." if len(frames) > 12 else "")
            )
        if robot.loops and not (args.animate or args.point is not None):
            viewer.show_robot(robot, robot.q0, collision=args.collision)
            return
        if robot.loops:
            # closed chains: the actuated joints on sines, the passive ones closing the loops
            from ..robot.closure_demo import demo_motion

            q, derivs = demo_motion(robot, times, args.duration)
        else:
            q, derivs = demo_trajectory(model, times, args.duration)
        viewer.show_robot(robot, q[0], collision=args.collision)
        points = {}
        if args.point is not None:
            points[args.point[0]] = robot.motion(q, *derivs).point(
                args.point[0], np.asarray(offset)
            )
        if args.animate:
            viewer.animate(q, times, points=points, scales=scales)
        else:
            for name, pm in points.items():
                viewer.show_point(pm, name, scales=scales)

    if args.html is not None:
        with Viewer(serve=False) as viewer:
            build(viewer)
            size = viewer.save_html(args.html)
        print(f"wrote {args.html} ({size / 1e6:.1f} MB)")
        return 0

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

        try:  # a polite kill stops the server too (main thread only)
            previous = signal.signal(signal.SIGTERM, stop)
        except ValueError:
            previous = None
        try:
            print(viewer.url, flush=True)
            if args.no_wait:
                return 0
            print("serving; Ctrl-C to stop", file=sys.stderr, flush=True)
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
