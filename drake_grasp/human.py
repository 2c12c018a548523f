"""Human elbow elevation models: the 'characteristic equation' (METHOD.md section 7).

Every model maps a wrist target, expressed in the body frame T at the shoulder (x lateral to
the right, y forward, z up), to the signed elbow elevation a person would show (rad, as in
:func:`drake_grasp.elbow.elbow_elevation`). :class:`HumanReference` adds the scaling from the
robot's size to a person's.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from .elbow import elbow_elevation
from .errors import OptionsError

DOWN_T = np.array([0.0, 0.0, -1.0])

# Soechting & Flanders (J Neurophysiol 62, 1989), angles in deg, R in cm, chi and psi in deg.
# Each row: constant, R, chi, psi coefficients.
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


class ElbowModel(Protocol):
    """Anything that predicts a human elbow elevation for a wrist target in T."""

    def elevation(self, p_TW: np.ndarray) -> float:
        """Signed elbow elevation [rad] for the wrist target p_TW [m] (human size)."""


@dataclass(frozen=True)
class HumanArm:
    """A predicted human arm: elbow and wrist in T [m], and the four angles [deg]."""

    p_TE: np.ndarray
    p_TW: np.ndarray
    angles_deg: dict


@dataclass(frozen=True)
class SoechtingFlanders:
    """Linear map from target position to arm angles (Soechting & Flanders 1989).

    ``coefficients`` is ``"dark"`` (pointing in the dark, the default) or ``"accurate"``.
    The fit covers targets within a person's normal reach in front of the shoulder; beyond
    that the map extrapolates (see :meth:`extrapolating`). For a left arm the target's x is
    mirrored, the right-arm map applied, and the elbow mirrored back (SY and EY negated).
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

    def arm(self, p_TW) -> HumanArm:
        """The predicted elbow and wrist for a target p_TW [m]."""
        p = np.asarray(p_TW, float).copy()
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
        return HumanArm(p_TE=e, p_TW=w, angles_deg={k: float(v) for k, v in ang.items()})

    def elevation(self, p_TW) -> float:
        """Section 6 applied to the shoulder (origin), the predicted elbow and the target."""
        return elbow_elevation(np.zeros(3), self.arm(p_TW).p_TE, p_TW, down=DOWN_T).signed

    def extrapolating(self, p_TW) -> bool:
        """True outside the fitted range: beyond reach, very near, or behind the shoulder."""
        p = np.asarray(p_TW, float)
        r = np.linalg.norm(p)
        return bool(
            r > self.upper_arm + self.forearm or r < 0.25 * (self.upper_arm + self.forearm) or p[1] < 0
        )


@dataclass(frozen=True)
class ElbowDown:
    """Data-free criterion: the elbow hangs as low as it can (elevation 0)."""

    def elevation(self, p_TW) -> float:
        return 0.0


def _quadratic_features(u: np.ndarray) -> np.ndarray:
    """[1, u, upper triangle of u u^T] for each row of u (n, k)."""
    u = np.atleast_2d(u)
    iu = np.triu_indices(u.shape[1])
    quad = (u[:, :, None] * u[:, None, :])[:, iu[0], iu[1]]
    return np.hstack([np.ones((len(u), 1)), u, quad])


@dataclass(frozen=True)
class ResponseSurface:
    """Kim, Kim and Park's form: elbow elevation as a second-order polynomial in the hand's
    position (and, optionally, orientation features), fitted by least squares.

    Use :meth:`fit` on recorded shoulder, elbow and wrist samples (in T).
    """

    coef: np.ndarray
    uses_orientation: bool = False

    @classmethod
    def fit(cls, p_TS, p_TE, p_TW, orientation=None) -> ResponseSurface:
        """Fit from samples (n, 3) of shoulder, elbow and wrist; ``orientation`` (n, k)."""
        p_TS, p_TE, p_TW = (np.atleast_2d(np.asarray(a, float)) for a in (p_TS, p_TE, p_TW))
        gamma = np.array(
            [elbow_elevation(s, e, w, down=DOWN_T).signed for s, e, w in zip(p_TS, p_TE, p_TW, strict=True)]
        )
        u = p_TW - p_TS
        if orientation is not None:
            u = np.hstack([u, np.atleast_2d(np.asarray(orientation, float))])
        x = _quadratic_features(u)
        if len(x) < x.shape[1]:
            raise OptionsError(f"need at least {x.shape[1]} samples to fit, got {len(x)}")
        coef, *_ = np.linalg.lstsq(x, gamma, rcond=None)
        return cls(coef=coef, uses_orientation=orientation is not None)

    def elevation(self, p_TW, orientation=None) -> float:
        u = np.asarray(p_TW, float)
        if self.uses_orientation:
            if orientation is None:
                raise OptionsError("this response surface was fitted with orientation features")
            u = np.concatenate([u, np.asarray(orientation, float)])
        return float((_quadratic_features(u) @ self.coef)[0])


@dataclass(frozen=True)
class HumanReference:
    """A human model applied to a robot: scale the robot's wrist target to human size.

    ``robot_arm_length`` and ``human_arm_length`` are shoulder-to-wrist lengths
    (upper arm + forearm) [m].
    """

    model: ElbowModel
    robot_arm_length: float
    human_arm_length: float = 0.60

    @property
    def scale(self) -> float:
        return self.human_arm_length / self.robot_arm_length

    def elevation(self, p_TW_robot) -> float:
        """Predicted signed elevation [rad] for the robot's wrist at p_TW_robot [m]."""
        return float(self.model.elevation(self.scale * np.asarray(p_TW_robot, float)))
