"""meshcat views of robots, mechanisms and point kinematics (the viewer edge of mbkin).

Lives here: :class:`Viewer` (:mod:`.viewer`), the loopback meshcat server
(:mod:`._server`), the recording window behind offline HTML (:mod:`._window`),
scene geometry helpers (:mod:`._shapes`) and mechanism layouts (:mod:`._mechanism`).
May import: the core, :mod:`mbkin.robot`, meshcat and Pinocchio (inside functions).
"""

from __future__ import annotations

from ._server import MeshcatServer
from ._shapes import _frames_along, _js_quaternion
from .viewer import AUTO_LENGTH, ORDER_COLOURS, ORDER_NAMES, Viewer, rest_configuration

__all__ = [
    "Viewer",
    "MeshcatServer",
    "ORDER_NAMES",
    "ORDER_COLOURS",
    "AUTO_LENGTH",
    "rest_configuration",
]
_ = (_frames_along, _js_quaternion)  # re-exported for the tests' scene checks
