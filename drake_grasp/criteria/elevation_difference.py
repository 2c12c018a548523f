"""The elbow elevation difference: the human model's elevation for the robot's wrist, less
the robot's own (the paper's second criterion, eq. 2)."""

from dataclasses import dataclass

from . import Criterion, register


@dataclass(frozen=True)
class ElevationDifference(Criterion):
    def value(self, posture) -> float:
        return posture.candidate.elevation_difference_deg


register(
    ElevationDifference(
        "elevation_difference", "deg", scale=10.0, order=1, paper=True, tie_in_degrees=True, arms="free"
    )
)
