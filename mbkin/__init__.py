"""mbkin: multibody kinematics in absolute coordinates, to jerk and snap, on Pinocchio models.

The maths core (rotation, kinematics, jacobians, planar, constraints, mechanism,
analysis) needs only numpy and scipy. The Pinocchio bridge (``load_robot``), the
model files (``load_mechanism``) and the viewer are imported on first use, so
``import mbkin`` stays fast and works without Pinocchio installed.
"""

from __future__ import annotations

import importlib

from . import planar
from .errors import (
    AssemblyError,
    InputError,
    MbkinError,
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

__version__ = "0.1.0"

# name -> submodule, imported on first attribute access (PEP 562)
_LAZY = {
    "load_robot": "robot",
    "Robot": "robot",
    "RobotMotion": "robot",
    "Mechanism": "mechanism",
    "assemble": "analysis",
    "analyze": "analysis",
    "Solution": "analysis",
    "load_mechanism": "models",
    "set_num_threads": "_kernels.threads",
}

__all__ = [
    "__version__",
    # errors
    "MbkinError",
    "InputError",
    "AssemblyError",
    "SingularConfigurationError",
    "UnsupportedJointError",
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
    *_LAZY,
]


def __getattr__(name):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'mbkin' has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
