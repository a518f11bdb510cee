"""The RobotMotion of one sample from :func:`mbkin.robot._fastpath.one` (private).

Its results are one flat array, ``(12 + 6 n) nb`` floats (pos, rot, lin, ang, laid
out as :func:`mbkin.robot.tree.empty_outputs` with one sample); the four arrays
of a :class:`~mbkin.robot.model.RobotMotion` are views of it made when first
asked for, and :meth:`OneMotion.point` reads the flat array with the compiled
one-sample point. Everything else is RobotMotion's. Tests:
``tests/test_robot_fast.py``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .. import _kernels
from ..kinematics import PointMotion
from ._fastpath import plain_offset
from .model import RobotMotion

__all__ = ["OneMotion"]

_VIEWS = ("_pos", "_rot", "_lin", "_ang")


class OnePoint(PointMotion):
    """A :class:`~mbkin.kinematics.PointMotion` of one sample: position (3,), derivatives (n, 3)."""

    __slots__ = ()

    def _level(self, k: int) -> Any:
        d = self.derivatives
        return d[k - 1] if d.shape[0] >= k else PointMotion._level(self, k)


class OneMotion(RobotMotion):
    """A :class:`~mbkin.robot.model.RobotMotion` with batch shape () (see the module)."""

    batch_shape: tuple[int, ...] = ()   # (out= sets the instance's)

    def __init__(self, robot: Any, flat: np.ndarray, spec: tuple[int, int, dict, Any]) -> None:
        # (RobotMotion.__init__ is not called: _pos .. _ang are made on first use.) spec: the
        # bodies, the order, the robot's frame name -> (body, [R | p] C-contiguous), point_one
        self.robot = robot
        self._flat = flat
        self._spec = spec

    def __getattr__(self, name: str) -> Any:
        # only for names not set yet: the four views of the flat results
        d = self.__dict__
        if name not in _VIEWS or "_flat" not in d:
            raise AttributeError(name)
        f, (nb, n, _, _) = d["_flat"], d["_spec"]
        a, b, c = 3 * nb, 12 * nb, (12 + 3 * n) * nb
        d["_pos"], d["_rot"] = f[:a].reshape(1, nb, 3), f[a:b].reshape(1, nb, 3, 3)
        d["_lin"], d["_ang"] = f[b:c].reshape(1, nb, n, 3), f[c:].reshape(1, nb, n, 3)
        return d[name]

    @property
    def order(self) -> int:
        """Number of time derivatives carried: 1 velocity .. 4 snap."""
        return self._spec[1]

    def point(self, frame_name: str, offset: ArrayLike = (0.0, 0.0, 0.0)) -> PointMotion:
        """As :meth:`mbkin.robot.RobotMotion.point` (the compiled one-sample point when it can)."""
        nb, n, frames, point_one = self._spec
        e = frames.get(frame_name) if type(frame_name) is str else None
        if e is None:
            j, _, _, Rp = self._frame_entry(frame_name)   # (raises for an unknown frame)
            if j == 0 or type(frame_name) is not str:
                return RobotMotion.point(self, frame_name, offset)
            Rp = np.ascontiguousarray(Rp)   # the one layout the compiled point takes
            Rp.flags.writeable = False
            e = frames[frame_name] = (j - 1, Rp)
        s = plain_offset(offset)
        kern = None if s is None else _kernels.compiled("tree", 100)
        if kern is None:
            return RobotMotion.point(self, frame_name, offset)
        res = np.empty((n + 1, 3))
        point_one(self._flat, nb, n, e[0], e[1], s[0], s[1], s[2], res)
        return OnePoint(res[0], res[1:])
