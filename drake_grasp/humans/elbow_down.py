"""A data-free criterion: the elbow hangs as low as it can."""

from __future__ import annotations

from dataclasses import dataclass

from . import register


@dataclass(frozen=True)
class ElbowDown:
    """Elevation 0 for every target: the elbow in the vertical plane below the arm."""

    def elevation(self, p_BR) -> float:
        return 0.0

    def elevations(self, p_BR):
        import numpy as np

        return np.zeros(len(np.atleast_2d(p_BR)))

    def extrapolating(self, p_BR) -> bool:
        return False


@register("elbow-down")
def _elbow_down(*, side, upper_arm, forearm):
    return ElbowDown()
