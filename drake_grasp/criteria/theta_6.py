"""theta_6: the angle of the wrist joint the robot names (the paper's first criterion)."""

from dataclasses import dataclass

from . import Criterion, register


@dataclass(frozen=True)
class WristJoint(Criterion):
    def value(self, posture) -> float:
        return posture.candidate.wrist_joint_angle_deg


register(WristJoint("theta_6", "deg", scale=30.0, order=0, paper=True, tie_in_degrees=True))
