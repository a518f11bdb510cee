"""The fast route of :meth:`mbkin.robot.Robot.motion` and :meth:`mbkin.robot.RobotMotion.point` (private).

Float64 arrays of the plain shapes go straight to the compiled kernel, whose own
checks (finite values, unit norms) send any doubtful call back to the general
route's checks (``Robot._inputs``), so the errors are the same; everything else
takes the general route. Also: the checks of ``out=`` and the compiled point of
a 3-vector offset. Tests: ``tests/test_robot_fast.py``.
"""

from __future__ import annotations

import math
import threading

import numpy as np

from .. import _kernels
from ..errors import InputError
from ..kinematics import PointMotion
from . import tree as _tree

__all__ = ["work", "fast_inputs", "batch", "one", "out_arrays", "point_compiled", "plain_offset"]

_F64 = np.dtype(np.float64)  # builtin dtypes are singletons: `is` is the cheap exact test


def work(robot, q, v, a, jerk, snap):
    # samples x steps x levels of a call, for _kernels.compiled (None: unknown, large)
    try:
        N = np.size(q) // max(robot._dims[0], 1)
    except Exception:  # ragged or odd input: the checks will say
        return None
    n = 0
    for x in (v, a, jerk, snap):
        if x is None:
            break
        n += 1
    return max(N, 1) * len(robot._steps) * (n + 1)


def fast_inputs(robot, q, v, a, jerk, snap):
    # (batch, q (N, nq), [v.. (N, nv)]) for float64 arrays of shapes (nq,), (nv,) .. or
    # (N, nq), (N, nv) ..; None for anything else (the general route checks and broadcasts).
    # Values (finite, unit norms) are checked by the kernel.
    if type(q) is not np.ndarray or q.dtype is not _F64:
        return None
    nq, nv, _ = robot._dims
    shape = q.shape
    if len(shape) == 1:
        if shape[0] != nq:
            return None
        want = (nv,)
    elif len(shape) == 2:
        if shape[1] != nq:
            return None
        want = (shape[0], nv)
    else:
        return None
    V = []
    done = False
    for x in (v, a, jerk, snap):
        if x is None:
            done = True
        elif done or type(x) is not np.ndarray or x.dtype is not _F64 or x.shape != want:
            return None
        else:
            V.append(x)
    if len(shape) == 1:
        return (), q.reshape(1, nq), [x.reshape(1, nv) for x in V]
    return shape[:1], q, V


def batch(robot, kern, qf, V, bufs, fast, given):
    # the general route's kernel call: (pos, rot, lin, ang) of qf (N, nq), V [(N, nv)] * n;
    # fast: the inputs were not checked (the compiled kernel's checks send doubts to _inputs)
    nb = robot._dims[2]
    if kern is None:
        return _tree.forward(robot._steps, robot._nslots, nb, qf, V, bufs)
    packed = robot._packed
    if packed is None:
        packed = robot._packed = _tree.pack(robot._steps)
    if bufs is None:
        bufs = _tree.empty_outputs(qf.shape[0], nb, len(V))
    meta, cst = packed
    res, ok = kern.forward_checked(meta, cst, nb, qf, V, bufs,
                                   robot._norm_blocks if fast else None)
    if not ok:  # a non-finite entry or a norm near the tolerance: the exact checks decide
        robot._inputs(*given)
    return res


class _Bundle:
    # what the one-sample route of a robot needs, made once: the kernel's plan, the
    # constants, a zero (nv,) array for the levels not given, the scratch per thread,
    # the output sizes per order, the RobotMotion class of one sample and what it needs
    # per order (bodies, order, the robot's frames for the compiled point)
    __slots__ = ("plan", "cst", "dummy", "local", "sizes", "cls", "specs", "forward", "work")


def _bundle(robot, kern):
    # False for a robot the route does not serve (mimic joints: q is expanded first; no
    # coordinates or no bodies)
    nq, nv, nb = robot._dims
    if robot.mimic_map is not None or nq == 0 or nv == 0 or nb == 0:
        robot.__dict__["_one"] = False
        return False
    from ._one import OneMotion

    packed = robot._packed
    if packed is None:
        packed = robot._packed = _tree.pack(robot._steps)
    meta, cst = packed
    ent = kern.one_entries()
    b = _Bundle()
    b.forward, b.work = ent.forward_one, ent.one_work
    b.plan = ent.one_plan(meta, robot._norm_blocks, nb, nv, nq)
    b.cst, b.dummy, b.local, b.cls = cst, np.zeros(nv), threading.local(), OneMotion
    b.sizes = tuple((12 + 6 * n) * nb for n in range(5))
    frames: dict = {}
    b.specs = tuple((nb, n, frames, ent.point_one) for n in range(5))
    robot.__dict__["_one"] = b
    return b


def one(robot, q, v, a, jerk, snap):
    # one sample, q (nq,) and v.. (nv,) float64 C-contiguous writable arrays, through the
    # compiled one-sample entry (whose dispatcher refuses other types and which checks the
    # lengths); None: take the general route (which also raises the typed errors)
    kern = _kernels.compiled("tree", 100)
    if kern is None:
        return None
    b = robot.__dict__.get("_one")
    if b is None:
        b = _bundle(robot, kern)
    if b is False:
        return None
    d = b.dummy
    if snap is not None:
        if v is None or a is None or jerk is None:
            return None
        n, v1, v2, v3, v4 = 4, v, a, jerk, snap
    elif jerk is not None:
        if v is None or a is None:
            return None
        n, v1, v2, v3, v4 = 3, v, a, jerk, d
    elif a is not None:
        if v is None:
            return None
        n, v1, v2, v3, v4 = 2, v, a, d, d
    else:
        n, v1, v2, v3, v4 = (0, d, d, d, d) if v is None else (1, v, d, d, d)
    w = getattr(b.local, "w", None)
    if w is None:   # this thread's constants and scratch (two threads never share one)
        w = b.local.w = b.work(b.plan, b.cst)
    out = np.empty(b.sizes[n])   # fresh: a result held by the caller is never overwritten
    try:
        flagged = b.forward(q, v1, v2, v3, v4, n, b.plan, w, out)
    except TypeError:   # not float64, not contiguous, read-only, ...: the general route
        return None
    if flagged:
        if flagged < 0:   # a wrong length: the general route says which
            return None
        robot._inputs(q, v, a, jerk, snap)   # a non-finite value or a norm off 1: raises
    return b.cls(robot, out, b.specs[n])


def out_arrays(robot, out, N, n):
    # the arrays of a RobotMotion to overwrite, checked
    from .model import RobotMotion

    ok = (isinstance(out, RobotMotion) and out.robot is robot and out._pos.shape[0] == N
          and out.order == n
          and all(x.flags.c_contiguous and x.flags.writeable
                  for x in (out._pos, out._rot, out._lin, out._ang)))
    if not ok:
        got = (f"RobotMotion of {out.robot.name!r} with {out._pos.shape[0]} samples, order "
               f"{out.order}" if isinstance(out, RobotMotion) else type(out).__name__)
        raise InputError(f"out: expected a RobotMotion of this robot ({robot.name!r}) from an "
                         f"earlier call with {N} samples and order {n}, got {got}")
    return out._pos, out._rot, out._lin, out._ang


def point_compiled(mo, kern, b, Rp, s):
    # the point p + R s in body b's joint frame (Rp = [R | p]), by the compiled twin of
    # point(); position and derivatives are views of one (N, n + 1, 3) array
    N, n = mo._pos.shape[0], mo._lin.shape[2]
    res = np.empty((N, n + 1, 3))
    kern.point_kernel(mo._pos, mo._rot, mo._lin, mo._ang, b, Rp, s[0], s[1], s[2], res)
    bs = mo.batch_shape
    if len(bs) != 1:
        res = res.reshape(bs + (n + 1, 3))
    return PointMotion(res[..., 0, :], res[..., 1:, :])


def plain_offset(offset):
    # (s0, s1, s2) Python floats from a list/tuple of 3 Python numbers or a (3,) float64 array,
    # all finite; None for anything else (the general route checks, broadcasts and raises)
    t = type(offset)
    if t is list or t is tuple:
        if len(offset) != 3:
            return None
        s0, s1, s2 = offset
        if type(s0) is not float or type(s1) is not float or type(s2) is not float:
            for x in offset:   # ints are fine too
                if type(x) is not float and type(x) is not int:
                    return None
            try:
                s0, s1, s2 = float(s0), float(s1), float(s2)
            except OverflowError:  # an int too large for a float
                return None
    elif t is np.ndarray:
        if offset.dtype is not _F64 or offset.shape != (3,):
            return None
        s0, s1, s2 = offset.tolist()
    else:
        return None
    if math.isfinite(s0) and math.isfinite(s1) and math.isfinite(s2):
        return s0, s1, s2
    return None
