r"""Point kinematics of many or very long trajectories with dask (optional: ``pip install "mbkin[dask]"``).

.. code-block:: python

    import dask.array as da
    import mbkin, mbkin.dask as mbd

    robot = mbkin.load_robot("panda")
    q = da.from_array(q_np, chunks=(50_000, -1))            # (T, nq), chunked along samples
    v, a, jerk, snap = (da.from_array(x, chunks=(50_000, -1)) for x in (v_np, a_np, j_np, s_np))
    pm = mbd.point_motion(robot, "panda_hand", [0, 0, 0.1], q, v, a, jerk, snap)
    peak = da.linalg.norm(pm["snap"], axis=1).max().compute()   # [m/s^4]

Each chunk of samples is one task: ``robot.motion(q, v, ...).point(frame, offset)``
on that chunk, run by whichever scheduler is active (threads by default, a
``dask.distributed`` cluster when a ``Client`` exists). The robot is one key of
the graph, pickled once (its kinematics only, see :mod:`mbkin.robot._pickle`) and
sent to each worker once, not once per task.

Reach for it when one process is not enough: a trajectory whose inputs or results
do not fit in memory (stored as zarr/HDF5 and read chunk by chunk), or very many
trajectories to spread over the cores of several machines. On one machine with the
data in memory, :meth:`mbkin.Robot.motion_chunks` (bounded memory) or one
``robot.motion`` call are simpler and faster: a task costs dask some 100 µs to
schedule, and a chunk should hold 10^4 .. 10^5 samples to amortise it.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .errors import InputError

__all__ = ["point_motion"]

_NAMES = ("position", "velocity", "acceleration", "jerk", "snap")
_ARGS = ("v", "a", "jerk", "snap")


def _dask_array():
    try:
        import dask.array as da
    except ImportError as exc:  # pragma: no cover - the extra is not installed
        raise ImportError('mbkin.dask needs dask: pip install "mbkin[dask]"') from exc
    return da


def _check_array(da, name, x, width, width_name):
    if not isinstance(x, da.Array):
        raise InputError(f"{name}: expected a dask array of shape (T, {width_name}={width}) chunked "
                         f"along samples (dask.array.from_array(x, chunks=(n, -1))), got "
                         f"{type(x).__name__}")
    if x.ndim != 2 or x.shape[1] != width:
        raise InputError(f"{name}: expected shape (T, {width_name}={width}), got {x.shape}")
    if len(x.chunks[1]) != 1:
        raise InputError(f"{name}: expected chunks along the sample axis only (one chunk of "
                         f"{width} columns), got column chunks {x.chunks[1]}; rechunk with "
                         f"x.rechunk({{1: -1}})")
    if np.isnan(x.shape[0]) or any(np.isnan(c) for c in x.chunks[0]):
        raise InputError(f"{name}: expected known chunk sizes along samples, got {x.chunks[0]}; "
                         "call compute_chunk_sizes() first")
    if not np.issubdtype(x.dtype, np.number) or np.issubdtype(x.dtype, np.complexfloating):
        raise InputError(f"{name}: expected real numbers, got dtype {x.dtype}")


def _chunk(robot, frame_name, offset, q, *derivs):
    # one task: (t, nq), (t, nv) * n -> (t, 1 + n, 3) = [position, derivatives]
    pm = robot.motion(q, *derivs).point(frame_name, offset)
    out = np.empty((q.shape[0], 1 + len(derivs), 3))
    out[:, 0] = pm.position
    out[:, 1:] = pm.derivatives
    return out


def point_motion(robot: Any, frame_name: str, offset: Any, q: Any, v: Any, a: Any = None,
                 jerk: Any = None, snap: Any = None) -> dict[str, Any]:
    r"""Motion of a point fixed in a robot frame over trajectories held as dask arrays.

    Parameters
    ----------
    robot : Robot
        From :func:`mbkin.load_robot`.
    frame_name : str
        A Pinocchio frame (or body/joint) name of the robot.
    offset : array-like, shape (3,)
        The point in that frame, [m].
    q : dask.array.Array, shape (T, nq)
        Configurations (Pinocchio's convention, as :meth:`mbkin.Robot.motion`),
        chunked along the sample axis only.
    v, a, jerk, snap : dask.array.Array, shape (T, nv), optional
        Velocity and its time derivatives, given in sequence; chunked along the
        sample axis only (chunks that differ from q's are rechunked to q's).

    Returns
    -------
    dict of str to dask.array.Array
        ``"position"`` (T, 3) [m] and ``"velocity"``, ``"acceleration"``,
        ``"jerk"``, ``"snap"`` (as many as given), each (T, 3) [m/s^k], world
        frame, chunked like q. Nothing is computed until asked; compute them
        together (``dask.compute(pm)``) so that each chunk is evaluated once.
        The numbers are those of one in-process ``robot.motion(...).point(...)``
        call on all samples.

    Raises
    ------
    InputError
        Not a Robot, an unknown frame, an offset that is not 3 numbers, an input
        that is not a 2-D dask array of the right width, chunked across columns,
        of unknown chunk sizes, or of another length than q; derivatives not given
        in sequence. Non-finite values and bad quaternion norms are found when the
        chunk is computed (the task raises ``InputError``).
    """
    import dask

    da = _dask_array()
    from .robot import Robot

    if not isinstance(robot, Robot):
        raise InputError(f"robot: expected an mbkin.Robot (mbkin.load_robot), got "
                         f"{type(robot).__name__}")
    if not isinstance(frame_name, str) or not robot.model.existFrame(frame_name):
        import difflib

        names = list(dict.fromkeys(robot.frame_names()))
        close = difflib.get_close_matches(str(frame_name), names, n=6, cutoff=0.4)
        raise InputError(f"frame_name: unknown name {frame_name!r}; closest: "
                         f"{', '.join(close) or ', '.join(names[:10])}")
    try:
        s = np.asarray(offset, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"offset: expected 3 numbers [m], got {offset!r}") from None
    if s.shape != (3,) or not np.all(np.isfinite(s)):
        raise InputError(f"offset: expected 3 finite numbers [m] (one point for all samples), got "
                         f"shape {s.shape}" + ("" if s.shape != (3,) else " with non-finite values"))
    given = [(nm, x) for nm, x in zip(_ARGS, (v, a, jerk, snap)) if x is not None]
    if [nm for nm, _ in given] != list(_ARGS[:len(given)]):
        raise InputError(f"derivatives: give them in sequence v, a, jerk, snap; got "
                         f"{[nm for nm, _ in given]}")
    _check_array(da, "q", q, robot.nq, "nq")
    derivs = []
    for nm, x in given:
        _check_array(da, nm, x, robot.nv, "nv")
        if x.shape[0] != q.shape[0]:
            raise InputError(f"{nm}: expected {q.shape[0]} samples (as q), got {x.shape[0]}")
        derivs.append(x if x.chunks[0] == q.chunks[0] else x.rechunk({0: q.chunks[0]}))
    n = len(derivs)
    rob = dask.delayed(robot, pure=True)   # one key: shipped to each worker once
    args = [q.astype(float, copy=False), "tq"]
    for x in derivs:
        args += [x.astype(float, copy=False), "tv"]
    out = da.blockwise(_chunk, "tlc", rob, None, frame_name, None, s, None, *args,
                       new_axes={"l": 1 + n, "c": 3}, concatenate=True, dtype=np.float64,
                       meta=np.empty((0, 0, 0)))
    return {name: out[:, k, :] for k, name in enumerate(_NAMES[:1 + n])}
