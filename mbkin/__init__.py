"""mbkin: multibody kinematics in absolute coordinates, to jerk and snap, on Pinocchio models.

Lives here: the core maths at the top level (:mod:`.rotation`,
:mod:`.kinematics`, :mod:`.jacobians`, :mod:`.planar`, :mod:`.errors`,
:mod:`._validate`), the constraints (:mod:`.constraints`), the mechanism builder
(:mod:`.mechanism`), its analysis (:mod:`.analysis`) and model files
(:mod:`.models`); the compiled kernels behind one loader (:mod:`._kernels`); the
Pinocchio bridge (:mod:`.robot`), the viewer (:mod:`.viz`), the benchmark
(:mod:`.bench`) and the command line (:mod:`.cli`, :mod:`.commands`).

May import: the core imports only numpy, scipy and the kernel loader, never
Pinocchio, meshcat, matplotlib, tqdm or numba (``tests/test_architecture.py``).
This module imports the light core eagerly; ``Robot``, ``Mechanism``, ``analyze``
and the other names of ``_LAZY`` load on first access (PEP 562), so
``import mbkin`` stays fast and never imports Pinocchio or scipy. Type checkers
and IDEs see them through the ``TYPE_CHECKING`` imports below.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from . import _quiet, planar  # noqa: F401  (_quiet first: before numpy loads, see _quiet.py)
from ._kernels.threads import set_num_threads
from .errors import (
    AssemblyError,
    InputError,
    MbkinError,
    RedundantConstraintWarning,
    SingularConfigurationError,
    UnsupportedJointError,
)
from .jacobians import point_jacobian, vector_jacobian
from .kinematics import (
    BodyMotion,
    PointMotion,
    angular_to_local,
    angular_to_world,
    point_motion,
    rotation_derivatives,
    vector_derivatives,
)
from .rotation import (
    ep_E,
    ep_from_pin,
    ep_G,
    ep_normalize,
    ep_to_pin,
    ep_to_rotation,
    rotation_to_ep,
    skew,
)

if TYPE_CHECKING:   # what the lazy names below are, for mypy and IDEs (not run)
    from ._mobility import MobilityReport, mobility
    from .analysis import Solution, analyze, assemble
    from .mechanism import Joint, Mechanism
    from .models import load_mechanism
    from .robot import Robot, RobotMotion, load_robot

__version__ = "0.1.0"

# name -> submodule, imported on first attribute access (PEP 562); keep in step with the
# TYPE_CHECKING imports above (tests/test_architecture.py checks that they agree)
_LAZY = {
    "load_robot": "robot",
    "Robot": "robot",
    "RobotMotion": "robot",
    "Mechanism": "mechanism",
    "Joint": "mechanism",
    "assemble": "analysis",
    "analyze": "analysis",
    "Solution": "analysis",
    "load_mechanism": "models",
    "mobility": "_mobility",
    "MobilityReport": "_mobility",
}

__all__ = [
    "__version__",
    # errors
    "MbkinError",
    "InputError",
    "AssemblyError",
    "SingularConfigurationError",
    "UnsupportedJointError",
    "RedundantConstraintWarning",
    # rotations and Euler parameters
    "skew",
    "ep_to_rotation",
    "rotation_to_ep",
    "ep_G",
    "ep_E",
    "ep_normalize",
    "ep_from_pin",
    "ep_to_pin",
    # body and point kinematics
    "BodyMotion",
    "PointMotion",
    "rotation_derivatives",
    "angular_to_local",
    "angular_to_world",
    "point_motion",
    "vector_derivatives",
    "point_jacobian",
    "vector_jacobian",
    "planar",
    # speed controls
    "set_num_threads",
    # loaded on first use
    "Mechanism",
    "Joint",
    "assemble",
    "analyze",
    "Solution",
    "load_mechanism",
    "mobility",
    "MobilityReport",
    "Robot",
    "RobotMotion",
    "load_robot",
]


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'mbkin' has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
