"""``mbkin analyze MODEL [--duration T] [--steps N] [--csv FILE] [--plot FILE] [--point NAME]``.

Kinematic analysis of a model file (a ``.toml`` path, or the name of a shipped model such
as ``fourbar``): positions, velocities, accelerations, jerks and snaps of every named point
and body over ``steps + 1`` equally spaced times from 0 to ``duration``.

- ``--csv FILE``: one row per time, labelled columns with units: ``t [s]``, then for each
  named point ``P.x [m]`` .. ``P.vx [m/s]`` .. ``P.ax [m/s^2]`` .. ``P.jerk_x [m/s^3]`` ..
  ``P.snap_x [m/s^4]``, and for each body its origin (``B.origin.x [m]`` ...), Euler
  parameters (``B.e0 [-]`` ...) and world angular velocity and its derivatives
  (``B.wx [rad/s]``, ``B.dwx [rad/s^2]``, ``B.d2wx [rad/s^3]``, ``B.d3wx [rad/s^4]``).
- ``--plot FILE``: an image (format from the extension: ``.png``, ``.pdf``, ``.svg`` ...,
  any of matplotlib's) of position .. snap of one point (``--point``, default the model's
  ``[analysis] point`` or its first named point; a body name plots its origin).
- Neither: a short summary table.
"""

from __future__ import annotations

import math
import os
import sys
import time
import warnings
from typing import Any

from . import bounded_int

MAX_STEPS = 10 ** 7   # = mbkin.models.MAX_STEPS (not imported: the CLI starts without numpy)

#: The largest analysis result the command builds in memory, [bytes] (positions and every
#: derivative level of every body at every step, plus the CSV columns).
MAX_RESULT_BYTES = 4 * 2 ** 30

HELP = "kinematic analysis of a model (models/ name or .toml): CSV, plot or summary, to snap"

_LEVELS = (("", "m"), ("v", "m/s"), ("a", "m/s^2"), ("jerk_", "m/s^3"), ("snap_", "m/s^4"))
_ANG = (("w", "rad/s"), ("dw", "rad/s^2"), ("d2w", "rad/s^3"), ("d3w", "rad/s^4"))
_TITLES = ("position [m]", "velocity [m/s]", "acceleration [m/s²]", "jerk [m/s³]", "snap [m/s⁴]")


def add_arguments(parser):
    parser.add_argument("model", metavar="MODEL",
                        help="a .toml model file, or the name of a shipped model (e.g. fourbar)")
    parser.add_argument("--duration", type=float, metavar="T",
                        help="end time [s] (default: the model's [analysis] duration)")
    parser.add_argument("--steps", type=bounded_int(MAX_STEPS), metavar="N",
                        help=f"number of time steps, 1 .. {MAX_STEPS} (default: the model's "
                        "[analysis] steps)")
    parser.add_argument("--order", type=int, choices=range(0, 5), metavar="K",
                        help="derivative levels 0..4 (default 4: to snap)")
    parser.add_argument("--csv", metavar="FILE", help="write the time series to a CSV file")
    parser.add_argument("--plot", metavar="FILE",
                        help="write an image of position..snap of --point over time "
                        "(format from the extension: .png, .pdf, .svg, ...)")
    parser.add_argument("--point", metavar="NAME",
                        help="named point (or body) to plot and summarise")


class ProgressBar:
    """``progress(done, total)`` for :func:`mbkin.analyze`: a tqdm bar on stderr.

    Shown when stderr is a terminal and the run lasts more than a second (``show=None``),
    or always (``show=True``, no delay); :meth:`close` removes it (``leave=False``).
    """

    def __init__(self, desc: str = "mbkin analyze", show: bool | None = None) -> None:
        self.desc = desc
        self.show = show
        self._bar: Any = None

    def __call__(self, done: int, total: int) -> None:
        if self._bar is None:
            from tqdm.auto import tqdm

            show = sys.stderr.isatty() if self.show is None else bool(self.show)
            self._bar = tqdm(total=total, disable=not show, mininterval=1.0,
                             delay=1.0 if self.show is None else 0.0, desc=self.desc,
                             unit="step", file=sys.stderr, leave=False)
        self._bar.update(done - self._bar.n)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None


def _check_output(path, option):
    """Refuse an output path that cannot be written as a file (before the analysis runs)."""
    from .._files import check_output

    check_output(path, option)


def _plot_format(path):
    """The image format of the --plot file, from its extension (matplotlib's formats)."""
    import shutil

    import matplotlib
    from matplotlib.backend_bases import FigureCanvasBase

    from ..errors import InputError

    formats = dict(FigureCanvasBase.get_supported_filetypes())   # {"png": "Portable ...", ...}
    if shutil.which(matplotlib.rcParams["pgf.texsystem"]) is None:
        formats.pop("pgf", None)   # written through LaTeX
    ext = os.path.splitext(path)[1].lower().lstrip(".")
    if ext not in formats:
        got = f"extension {'.' + ext!r}" if ext else "no extension"
        raise InputError(f"--plot: expected a file name ending in one of "
                         f"{', '.join('.' + f for f in sorted(formats))} (e.g. plot.png), "
                         f"got {path!r} ({got})")
    return ext


def _point_series(sol, model, name):
    # PointMotion of a named point, or of a body's origin
    if name in model.points:
        return sol.point(name)
    return sol.point(name, (0.0, 0.0, 0.0))


def _columns(sol, model):
    """(labels, arrays (T,) ...) of the CSV, in order."""
    import numpy as np

    labels, cols = ["t [s]"], [sol.times]
    n = sol.order

    def levels(prefix, pm):
        for k in range(n + 1):
            data = pm.position if k == 0 else pm.derivatives[:, k - 1]
            tag, unit = _LEVELS[k]
            for c, axis in enumerate("xyz"):
                labels.append(f"{prefix}.{tag}{axis} [{unit}]")
                cols.append(data[:, c])

    for name in model.points:
        levels(name, sol.point(name))
    for b in sol.body_names:
        bm = sol.body(b)
        levels(f"{b}.origin", sol.point(b, (0.0, 0.0, 0.0)))
        ep = bm.ep()
        # rotation_to_ep gives e0 >= 0; keep the sign continuous along the run
        flip = np.cumprod(np.where(np.einsum("ti,ti->t", ep[1:], ep[:-1]) < 0, -1.0, 1.0))
        ep[1:] *= flip[:, None]
        for c in range(4):
            labels.append(f"{b}.e{c} [-]")
            cols.append(ep[:, c])
        for k in range(n):
            tag, unit = _ANG[k]
            for c, axis in enumerate("xyz"):
                labels.append(f"{b}.{tag}{axis} [{unit}]")
                cols.append(bm.angular[:, k, c])
    return labels, cols


def _csv_header(labels):
    """The header row, each label quoted as CSV needs (a point named "a,b" or with a quote)."""
    import csv
    import io

    buf = io.StringIO()
    csv.writer(buf, lineterminator="").writerow(labels)
    return buf.getvalue()


def _write_csv(path, sol, model):
    import numpy as np

    from .._files import atomic_write

    labels, cols = _columns(sol, model)
    with atomic_write(path) as f:   # complete or not at all: the old file stays until then
        np.savetxt(f, np.column_stack(cols), delimiter=",", fmt="%.15g",
                   header=_csv_header(labels), comments="")
    return len(labels)


def _write_plot(path, sol, model, name):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pm = _point_series(sol, model, name)
    n = sol.order
    fig, axes = plt.subplots(n + 1, 1, figsize=(8, 2.0 * (n + 1) + 0.6), sharex=True,
                             squeeze=False)
    for k in range(n + 1):
        ax = axes[k, 0]
        data = pm.position if k == 0 else pm.derivatives[:, k - 1]
        for c, axis in enumerate("xyz"):
            ax.plot(sol.times, data[:, c], label=axis)
        ax.set_ylabel(_TITLES[k])
        ax.grid(True, alpha=0.3)
    axes[0, 0].legend(loc="upper right", ncol=3, fontsize="small")
    axes[-1, 0].set_xlabel("t [s]")
    fig.suptitle(f"{model.name}: point {name!r}, world frame")
    fig.tight_layout()
    from .._files import atomic_write

    try:
        with atomic_write(path, "wb") as f:
            fig.savefig(f, dpi=100, format=_plot_format(path))
    finally:
        plt.close(fig)


def _summary(sol, model, m, elapsed, name):
    import numpy as np

    out = [f"model {model.name!r} ({model.path}): {model.description}".rstrip(": "),
           f"  {m.n_bodies} bodies, {m.n_constraints} equations on {6 * m.n_bodies} "
           f"coordinates, {len(sol.redundant)} redundant",
           f"  {len(sol)} times 0 .. {sol.times[-1]:g} s, order {sol.order}: "
           f"max |Phi| = {sol.residual.max():.2g}, Newton iterations "
           f"{sol.iterations.mean():.2f} per step (max {sol.iterations.max()}), "
           f"{elapsed:.2f} s"]
    heads = ["|r| [m]", "|v| [m/s]", "|a| [m/s^2]", "|jerk| [m/s^3]", "|snap| [m/s^4]"]
    names = list(model.points) or list(sol.body_names)
    width = max(len(p) for p in names) + 2
    out.append("  max over the run:")
    out.append("  " + "point".ljust(width) + "".join(h.rjust(16) for h in heads[:sol.order + 1]))
    for p in names:
        pm = _point_series(sol, model, p)
        vals = [np.linalg.norm(pm.position, axis=-1).max()]
        vals += [np.linalg.norm(pm.derivatives[:, k], axis=-1).max() for k in range(sol.order)]
        mark = " *" if p == name else ""
        out.append("  " + p.ljust(width) + "".join(f"{v:16.6g}" for v in vals) + mark)
    return "\n".join(out)


def run(args):
    import numpy as np

    from ..analysis import analyze
    from ..errors import InputError, RedundantConstraintWarning
    from ..models import DURATION_RANGE, load_mechanism

    lo, hi = DURATION_RANGE
    if args.duration is not None and not (math.isfinite(args.duration) and lo <= args.duration <= hi):
        raise InputError(f"--duration: expected a time {lo:g} .. {hi:g} s, got {args.duration}")
    if args.point is not None and not args.point:
        raise InputError("--point: expected a point or body name, got ''")
    if args.steps is not None and args.steps < 1:
        raise InputError(f"--steps: expected an integer >= 1 (steps + 1 >= 2 times), "
                         f"got {args.steps}")
    for path, option in ((args.csv, "--csv"), (args.plot, "--plot")):
        if path is not None:
            _check_output(path, option)
    if args.plot is not None:
        _plot_format(args.plot)
    m, model = load_mechanism(args.model, return_model=True)
    duration = model.analysis["duration"] if args.duration is None else args.duration
    steps = model.analysis["steps"] if args.steps is None else args.steps
    order = model.analysis["order"] if args.order is None else args.order
    name = args.point if args.point is not None else (
        model.analysis["point"] or (m.body_names[0] if m.body_names else None))
    if name not in model.points and name not in m.body_names:
        raise InputError(f"--point: unknown point {name!r}; named points: "
                         f"{', '.join(model.points) or '(none)'}; bodies: "
                         f"{', '.join(m.body_names)}")
    need = (steps + 1) * m.n_bodies * (7 + 6 * order) * 8 * (3 if args.csv else 1)
    if need > MAX_RESULT_BYTES:
        raise InputError(f"--steps: {steps} steps of {m.n_bodies} bodies to order {order} need "
                         f"about {need / 2 ** 30:.0f} GiB, more than the {MAX_RESULT_BYTES / 2 ** 30:.0f}"
                         " GiB this command allows; use fewer steps")
    times = np.linspace(0.0, duration, steps + 1)
    t0 = time.perf_counter()
    bar = ProgressBar()
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always", RedundantConstraintWarning)
        try:
            sol = analyze(m, times, order=order, progress=bar)
        finally:
            bar.close()
    elapsed = time.perf_counter() - t0
    for w in rec:
        if issubclass(w.category, RedundantConstraintWarning):
            print(f"mbkin analyze: note: {w.message}", file=sys.stderr)
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)

    if args.csv is not None:
        ncol = _write_csv(args.csv, sol, model)
        print(f"wrote {args.csv}: {len(sol)} rows x {ncol} columns")
    if args.plot is not None:
        _write_plot(args.plot, sol, model, name)
        print(f"wrote {args.plot}: position..{('snap', 'velocity', 'acceleration', 'jerk', 'snap')[order]}"
              f" of {name!r}")
    if args.csv is None and args.plot is None:
        print(_summary(sol, model, m, elapsed, name))
    return 0
