"""Soechting and Flanders (J Neurophysiol 62, 1989): a linear map from the target's position
relative to the shoulder to the arm's four angles, in two published coefficient sets
("pointing in the dark" and "accurate pointing")."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..elbow import elbow_elevation
from ..errors import OptionsError
from . import DOWN_B, register

# Angles in deg, R in cm, chi and psi in deg. Each row: constant, R, chi, psi coefficients.
SOECHTING_FLANDERS = {
    "dark": {
        "SE": (-4.0, 1.10, 0.0, 0.90),
        "SY": (13.2, 0.0, 0.86, 0.11),
        "EE": (39.4, 0.54, 0.0, -1.06),
        "EY": (-10.0, 0.0, 1.08, -0.35),
    },
    "accurate": {
        "SE": (-6.7, 1.09, 0.0, 1.10),
        "SY": (67.7, -0.68, 1.00, 0.0),
        "EE": (47.6, 0.33, 0.0, -0.95),
        "EY": (-11.5, 0.0, 1.27, -0.54),
    },
}


@dataclass(frozen=True)
class HumanArm:
    """A predicted human arm: elbow and wrist in B [m], and the four angles [deg]."""

    p_BE: np.ndarray
    p_BR: np.ndarray
    angles_deg: dict


@dataclass(frozen=True)
class SoechtingFlanders:
    """Upper-arm elevation SE and yaw SY, forearm elevation EE and yaw EY, linear in the
    target's distance R, azimuth chi and elevation psi seen from the shoulder.

    ``coefficients`` is ``"dark"`` (pointing in the dark) or ``"accurate"``. The fit covers
    targets within a person's normal reach in front of the shoulder; beyond that the map
    extrapolates (see :meth:`extrapolating`). For a left arm the target's x is mirrored, the
    right-arm map applied, and the elbow mirrored back (SY and EY negated).
    """

    coefficients: str = "dark"
    upper_arm: float = 0.30  # L1 [m]
    forearm: float = 0.30  # L2 [m]
    side: str = "right"

    def __post_init__(self):
        if self.coefficients not in SOECHTING_FLANDERS:
            raise OptionsError(
                f"unknown coefficient set {self.coefficients!r}; choose from " + ", ".join(SOECHTING_FLANDERS)
            )
        if self.side not in ("right", "left"):
            raise OptionsError(f"side must be 'right' or 'left', got {self.side!r}")
        if not (self.upper_arm > 0 and self.forearm > 0):
            raise OptionsError("human segment lengths must be positive")

    def arm(self, p_BR) -> HumanArm:
        """The predicted elbow and wrist for a target p_BR [m]."""
        from ..elbow import as_point

        p = as_point("p_BR", p_BR).copy()
        mirror = -1.0 if self.side == "left" else 1.0
        x, y, z = mirror * p[0], p[1], p[2]
        r_cm = 100.0 * np.sqrt(x * x + y * y + z * z)
        chi = np.degrees(np.arctan2(x, y))
        psi = np.degrees(np.arctan2(z, np.hypot(x, y)))
        c = SOECHTING_FLANDERS[self.coefficients]
        ang = {k: a + b * r_cm + cc * chi + d * psi for k, (a, b, cc, d) in c.items()}
        se, sy, ee, ey = (np.radians(ang[k]) for k in ("SE", "SY", "EE", "EY"))
        e = self.upper_arm * np.array([np.sin(se) * np.sin(sy), np.sin(se) * np.cos(sy), -np.cos(se)])
        w = e + self.forearm * np.array([np.sin(ee) * np.sin(ey), np.sin(ee) * np.cos(ey), np.cos(ee)])
        e[0] *= mirror
        w[0] *= mirror
        return HumanArm(p_BE=e, p_BR=w, angles_deg={k: float(v) for k, v in ang.items()})

    def elevation(self, p_BR) -> float:
        """The elevation of the shoulder (origin), the predicted elbow and the target."""
        return elbow_elevation(np.zeros(3), self.arm(p_BR).p_BE, p_BR, down=DOWN_B).signed

    def elevations(self, p_BR: np.ndarray) -> np.ndarray:
        """:meth:`elevation` of many targets (M, 3) at once; NaN where it is undefined."""
        from ..elbow import elevations

        P = np.atleast_2d(np.asarray(p_BR, float))
        mirror = -1.0 if self.side == "left" else 1.0
        x, y, z = mirror * P[:, 0], P[:, 1], P[:, 2]
        r_cm = 100.0 * np.sqrt(x * x + y * y + z * z)
        chi = np.degrees(np.arctan2(x, y))
        psi = np.degrees(np.arctan2(z, np.hypot(x, y)))
        c = SOECHTING_FLANDERS[self.coefficients]
        se, sy = (np.radians(a + b * r_cm + cc * chi + d * psi) for a, b, cc, d in (c["SE"], c["SY"]))
        E = self.upper_arm * np.column_stack(
            [mirror * np.sin(se) * np.sin(sy), np.sin(se) * np.cos(sy), -np.cos(se)]
        )
        return elevations(np.zeros_like(P), E, P, DOWN_B)

    def extrapolating(self, p_BR) -> bool:
        """True outside the fitted range: beyond reach, very near, or behind the shoulder."""
        from ..elbow import as_point

        p = as_point("p_BR", p_BR)
        r = np.linalg.norm(p)
        reach = self.upper_arm + self.forearm
        return bool(r > reach or r < 0.25 * reach or p[1] < 0)


@register("soechting-dark")
def _dark(*, side, upper_arm, forearm):
    return SoechtingFlanders("dark", upper_arm, forearm, side)


@register("soechting-accurate")
def _accurate(*, side, upper_arm, forearm):
    return SoechtingFlanders("accurate", upper_arm, forearm, side)
