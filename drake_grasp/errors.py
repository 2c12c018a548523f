"""The exceptions drake-grasp raises. Every one derives from :class:`GraspPlanningError`."""

from __future__ import annotations


class GraspPlanningError(Exception):
    """Root of every error drake-grasp raises on purpose."""


class InputError(GraspPlanningError, ValueError):
    """Something the caller gave is malformed (a path, a pose, an option)."""


class MeshLoadError(InputError):
    """The object file is missing, unreadable, not a mesh, or empty."""


class InvalidPoseError(InputError):
    """A pose or point has the wrong shape, is not finite, or is not a rigid transform."""


class OptionsError(InputError):
    """A planning option is out of its allowed range."""


class ModelError(InputError):
    """The robot model cannot be loaded, or names a frame or joint it does not have."""


class UnknownFrameError(ModelError):
    """A frame name the model does not have."""


class ObjectTooWideError(GraspPlanningError):
    """No couple of contacts fits between the fingers of the (fixed) hand."""


class ObjectOutOfReachError(GraspPlanningError):
    """Every grasp candidate lies beyond the arm's reach."""


class DegenerateArmError(GraspPlanningError, ArithmeticError):
    """The elbow elevation is undefined (shoulder-wrist line vertical, or elbow on it)."""


class ResourceLimitError(GraspPlanningError):
    """A step of the plan ran past its bound of memory or time, or its native code crashed
    (:mod:`drake_grasp.bounds`).

    Attributes:
        step: the step, in words ("the convex decomposition", "voxelizing the mesh").
        kind: ``"memory"``, ``"time"`` or ``"crashed"``.
        limit: the bound it ran into [bytes of memory], or None.
    """

    KINDS = ("memory", "time", "crashed")

    def __init__(self, message: str, *, step: str, kind: str, limit: int | None = None):
        super().__init__(message)
        if kind not in self.KINDS:
            raise ValueError(f"kind must be one of {self.KINDS}, got {kind!r}")
        self.step, self.kind, self.limit = step, kind, limit

    def __reduce__(self):  # through a batch's worker processes whole
        return _resource_limit_error, (str(self), self.step, self.kind, self.limit)


def _resource_limit_error(message, step, kind, limit):
    return ResourceLimitError(message, step=step, kind=kind, limit=limit)
