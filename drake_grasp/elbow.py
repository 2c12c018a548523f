"""Elbow elevation of an arm posture (docs/method.md, "Elbow elevation"; paper eq. 1)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import DegenerateArmError

DOWN_W = np.array([0.0, 0.0, -1.0])
VERTICAL_TOL = 1e-6  # |n x g| below this: the shoulder-wrist line is vertical
STRAIGHT_TOL = 1e-9  # elbow this close [m] to the shoulder-wrist line: no arm plane


@dataclass(frozen=True)
class ElbowElevation:
    """Signed elevation phi and the paper's theta_elbow = |phi| [rad]."""

    signed: float
    unsigned: float

    @property
    def signed_deg(self) -> float:
        return float(np.degrees(self.signed))

    @property
    def unsigned_deg(self) -> float:
        return float(np.degrees(self.unsigned))


def as_point(name: str, p) -> np.ndarray:
    """A finite 3-vector [m], or InvalidPoseError naming it."""
    from .errors import InvalidPoseError

    try:
        a = np.asarray(p, dtype=float)
    except (TypeError, ValueError):
        a = None
    if a is None or a.shape != (3,) or not np.all(np.isfinite(a)):
        raise InvalidPoseError(f"{name} must be a finite 3-vector [m], got {p!r:.80}")
    return a


_point = as_point


def elbow_elevation(p_S, p_E, p_R, *, down=DOWN_W) -> ElbowElevation:
    """Elevation of the elbow E about the shoulder-wrist line S-R.

    With n = unit(R - S) and the down direction g: u = unit(g - (g.n) n) is the elbow-down
    reference and v = unit((E - S) - ((E - S).n) n) the actual elbow direction, both in the
    plane normal to n; ``phi = atan2(n . (u x v), u . v)``. phi = 0 when the elbow hangs in
    the vertical plane through S-R, below the line; |phi| = pi when it points straight up.

    Raises:
        DegenerateArmError: S-R is vertical (no elbow-down reference), or E lies on S-R.
    """
    p_S, p_E, p_R = _point("p_S", p_S), _point("p_E", p_E), _point("p_R", p_R)
    g = _point("down", down)
    g = g / np.linalg.norm(g)
    sw = p_R - p_S
    length = np.linalg.norm(sw)
    if length < STRAIGHT_TOL:
        raise DegenerateArmError("the wrist is at the shoulder: the elbow elevation is undefined")
    n = sw / length
    u = g - g.dot(n) * n
    if np.linalg.norm(u) < VERTICAL_TOL:
        raise DegenerateArmError("the shoulder-wrist line is vertical: the elbow elevation is undefined")
    u /= np.linalg.norm(u)
    se = p_E - p_S
    v = se - se.dot(n) * n
    if np.linalg.norm(v) < STRAIGHT_TOL:
        raise DegenerateArmError("the elbow lies on the shoulder-wrist line: the arm is straight")
    v /= np.linalg.norm(v)
    phi = float(np.arctan2(n.dot(np.cross(u, v)), u.dot(v)))
    return ElbowElevation(signed=phi, unsigned=abs(phi))


def elbow_on_circle(p_S, p_R, phi: float, l_upper: float, l_fore: float, *, down=DOWN_W) -> np.ndarray:
    """The elbow point with elevation phi for an arm of the given segment lengths.

    The inverse of :func:`elbow_elevation` for a fixed shoulder and wrist: the elbow lies on
    the circle of points at ``l_upper`` from S and ``l_fore`` from R. If the wrist is out of
    reach the circle shrinks to the point on the line (arm straight toward the wrist).
    """
    p_S, p_R = np.asarray(p_S, float), np.asarray(p_R, float)
    g = np.asarray(down, float) / np.linalg.norm(down)
    sw = p_R - p_S
    d = np.linalg.norm(sw)
    n = sw / d
    a = np.clip((l_upper**2 - l_fore**2 + d**2) / (2 * d), -l_upper, l_upper)
    r = np.sqrt(max(l_upper**2 - a**2, 0.0))
    u = g - g.dot(n) * n
    if np.linalg.norm(u) < VERTICAL_TOL:
        raise DegenerateArmError("the shoulder-wrist line is vertical: the elbow elevation is undefined")
    u /= np.linalg.norm(u)
    w = np.cross(n, u)  # phi = +90 deg direction: n . (u x w) = 1
    return p_S + a * n + r * (np.cos(phi) * u + np.sin(phi) * w)


def elevations(p_S, p_E, p_R, down=DOWN_W) -> np.ndarray:
    """Signed elbow elevations (M,) [rad] of the rows of p_S, p_E, p_R (M, 3), as
    :func:`elbow_elevation` defines them; NaN where undefined. (Plain ufuncs: the IK calls
    this on small batches many times.)"""
    with np.errstate(invalid="ignore", divide="ignore"):
        n = p_R - p_S
        n = n / np.sqrt((n * n).sum(1))[:, None]
        u = down - (n @ down)[:, None] * n
        lu = np.sqrt((u * u).sum(1))
        u = u / lu[:, None]
        se = p_E - p_S
        v = se - (se * n).sum(1)[:, None] * n
        lv = np.sqrt((v * v).sum(1))
        v = v / lv[:, None]
        cross = u[:, [1, 2, 0]] * v[:, [2, 0, 1]] - u[:, [2, 0, 1]] * v[:, [1, 2, 0]]
        phi = np.arctan2((n * cross).sum(1), (u * v).sum(1))
    return np.where((lu > 1e-6) & (lv > 1e-9), phi, np.nan)


def elbows_on_circle(p_S, p_R, phi, l_upper: float, l_fore: float, down=DOWN_W) -> np.ndarray:
    """The elbow points (M, 3) with elevations phi (M,), as
    :func:`elbow_on_circle` gives them, batched."""
    sw = p_R - p_S
    d = np.linalg.norm(sw, axis=1)
    n = sw / d[:, None]
    a = np.clip((l_upper**2 - l_fore**2 + d**2) / (2 * d), -l_upper, l_upper)
    r = np.sqrt(np.maximum(l_upper**2 - a**2, 0.0))
    u = down - (n @ down)[:, None] * n
    u = u / np.linalg.norm(u, axis=1, keepdims=True)
    w = np.cross(n, u)
    return p_S + a[:, None] * n + r[:, None] * (np.cos(phi)[:, None] * u + np.sin(phi)[:, None] * w)
