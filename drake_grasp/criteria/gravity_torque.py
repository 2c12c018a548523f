"""The gravity torque about the closing axis: the object's weight at its COM about the
grasp centre (zero on any line through the COM, as the paper's couples are)."""

from dataclasses import dataclass

from . import Criterion, register


@dataclass(frozen=True)
class GravityTorque(Criterion):
    def value(self, posture) -> float:
        return posture.candidate.gravity_torque


register(GravityTorque("gravity_torque", "N m", scale=0.02, order=3, before_ik=True))
