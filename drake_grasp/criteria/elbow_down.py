"""Elbow down: the robot's unsigned elbow elevation, 0 with the elbow hanging below the
shoulder-wrist line, 180 deg pointing up. It ranks the arms whose geometry fixes the elevation
(:class:`~drake_grasp.derive.ElbowPlane`: 0 or 180 deg), where the difference from a human
model only measures which side the elbow is on; there it takes the elevation difference's
place, so that the elbow-down posture a person would take is preferred."""

from dataclasses import dataclass

from . import Criterion, register


@dataclass(frozen=True)
class ElbowDown(Criterion):
    def value(self, posture) -> float:
        return posture.candidate.elbow_elevation_deg


register(ElbowDown("elbow_down", "deg", scale=90.0, order=1, tie_in_degrees=True, arms="fixed"))
