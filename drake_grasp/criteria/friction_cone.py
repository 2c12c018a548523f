"""The friction cone angle: the larger of the two contacts' angles between the couple axis
and the inward surface normal (0 when both are met head-on, as the paper's couples are)."""

from dataclasses import dataclass

from . import Criterion, register


@dataclass(frozen=True)
class FrictionCone(Criterion):
    def value(self, posture) -> float:
        return max(posture.candidate.friction_cone_deg)


register(FrictionCone("friction_cone", "deg", scale=10.0, order=2, tie_in_degrees=True, before_ik=True))
