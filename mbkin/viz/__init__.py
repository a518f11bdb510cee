"""meshcat views of robots, mechanisms and point kinematics (the viewer edge of mbkin).

Lives here: :class:`Viewer` (:mod:`.viewer`), the loopback meshcat server
(:mod:`._server`), the recording window behind offline HTML (:mod:`._window`),
the page around the canvas — title, legend, autoplay (:mod:`._page`), point
overlays (:mod:`._overlays`), mechanism drawings (:mod:`._mechanism`), what is
read of a robot's meshes (:mod:`._robot`), camera framing (:mod:`._camera`) and
shape placements (:mod:`._shapes`).
May import: the core, :mod:`mbkin.robot`, meshcat and Pinocchio (inside functions).
"""

from __future__ import annotations

from ._page import scale_words
from ._robot import default_point, has_floating_base, standing
from ._server import MeshcatServer
from .viewer import (
    AUTO_LENGTH,
    ORDER_COLOURS,
    ORDER_NAMES,
    Viewer,
    rest_configuration,
)

__all__ = [
    "Viewer",
    "MeshcatServer",
    "ORDER_NAMES",
    "ORDER_COLOURS",
    "AUTO_LENGTH",
    "rest_configuration",
    "standing",
    "default_point",
    "has_floating_base",
    "scale_words",
]
