"""The exceptions mbkin raises (every one derives from :class:`MbkinError`) and its warnings.

Imports nothing but the standard library, so every module (and ``mbkin/__init__``) can
import it eagerly.
"""

from __future__ import annotations

from collections.abc import Iterable

__all__ = [
    "MbkinError",
    "InputError",
    "AssemblyError",
    "SingularConfigurationError",
    "UnsupportedJointError",
    "RedundantConstraintWarning",
]


class MbkinError(Exception):
    """Base class of every error mbkin raises on purpose."""


class InputError(MbkinError, ValueError):
    """An argument has the wrong shape, type or value.

    The message names the argument, what was expected and what was received.
    """


class AssemblyError(MbkinError):
    """Newton position analysis did not converge.

    Attributes
    ----------
    residual_norm : float
        Norm of the constraint residual at the last iterate.
    iterations : int
        Iterations carried out.
    worst : list of str
        Names of the constraint rows with the largest residuals, worst first.
    """

    def __init__(self, message: str, residual_norm: float = float("nan"), iterations: int = 0,
                 worst: Iterable[str] = ()) -> None:
        super().__init__(message)
        self.residual_norm = float(residual_norm)
        self.iterations = int(iterations)
        self.worst = list(worst)


class SingularConfigurationError(MbkinError):
    """The constraint Jacobian lost rank: the named rows are involved.

    Attributes
    ----------
    constraints : list of str
        Names of the constraint rows involved in the rank loss.
    time : float or None
        Time of the analysis at which it happened, when known.
    """

    def __init__(self, message: str, constraints: Iterable[str] = (),
                 time: float | None = None) -> None:
        super().__init__(message)
        self.constraints = list(constraints)
        self.time = time


class UnsupportedJointError(MbkinError):
    """A joint type mbkin cannot treat; names the joint and its type."""

    def __init__(self, message: str, joint: str | None = None,
                 joint_type: str | None = None) -> None:
        super().__init__(message)
        self.joint = joint
        self.joint_type = joint_type


class RedundantConstraintWarning(UserWarning):
    """Some constraint rows are redundant (dependent on the others); the analysis goes on.

    Emitted once per analysis by :func:`mbkin.assemble` and :func:`mbkin.analyze`, naming
    the rows (a planar linkage modelled with spatial revolute joints has such rows).
    """
