"""Why there is no reaching motion: a kind for programs, the message for people."""

from __future__ import annotations

from ..errors import GraspPlanningError


class MotionPlanningError(GraspPlanningError):
    """No collision-free reaching motion was found.

    ``kind`` is what stopped it (REACH, LIMITS, COLLISION, OPTIMIZER, TIMING, HOME) and
    ``stretch`` where (APPROACH: the straight stretch or the pre-grasp; TRANSFER: home to the
    pre-grasp; None: before either).
    """

    REACH, LIMITS, COLLISION, OPTIMIZER, TIMING, HOME = (
        "reach",
        "limits",
        "collision",
        "optimizer",
        "timing",
        "home",
    )
    APPROACH, TRANSFER = "approach", "transfer"

    def __init__(self, message: str, kind: str, *, stretch: str | None = None):
        super().__init__(message)
        self.kind = kind
        self.stretch = stretch
