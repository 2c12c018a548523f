"""Choosing the posture: criteria, scores, the Pareto set, a lexicographic rule
(docs/method.md, "Choice").

A :class:`Criterion` is one number of a feasible candidate that should be small (its
magnitude counts), with the unit it is in and the scale at which its term weighs 1. The
ranking only loops over the criteria it is given:

- ``score``: the sum over criteria of ``weight * (value / scale)^2``, least wins, ties to the
  lower index;
- ``lexicographic``: the criteria in order, each but the last compared in steps of its
  ``tie``; the reported score is then the rank (0 = best);
- the Pareto set: candidates no other beats on every weighted criterion at once.

The paper's two criteria are theta_6 (the wrist joint) and the elevation difference; the
default ranking adds the friction cone angle and the gravity torque about the closing axis,
which prefer, as the paper does, contacts met head-on on a line through the COM.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import OptionsError

RULES = ("score", "lexicographic")


@dataclass(frozen=True)
class Criterion:
    """One thing to keep small: ``field`` names the candidate attribute it reads."""

    name: str
    field: str
    unit: str
    scale: float  # the magnitude whose term is 1
    weight: float = 1.0
    tie: float = 0.0  # lexicographic rule: magnitudes within this are equal

    def value(self, candidate) -> float:
        return abs(float(getattr(candidate, self.field)))

    def to_dict(self) -> dict:
        return {
            "name": self.name,
            "field": self.field,
            "unit": self.unit,
            "scale": self.scale,
            "weight": self.weight,
            "tie": self.tie,
        }


@dataclass(frozen=True)
class RankingOptions:
    """How feasible postures are compared: the criteria's scales and weights, and the rule.

    ``score``: ``(difference / elevation_scale_deg)^2 + (theta_6 / wrist_scale_deg)^2 +
    cone_weight (cone / cone_scale_deg)^2 + torque_weight (torque / torque_scale)^2``, ties
    broken by candidate index. ``lexicographic``: least |theta_6| first (within ``tie_deg``),
    then least |difference| (within ``tie_deg``), then the cone angle and the torque; the
    reported score is then the rank (0 = best). A weight of 0 leaves a criterion out.
    """

    rule: str = "score"
    elevation_scale_deg: float = 10.0
    wrist_scale_deg: float = 30.0
    cone_scale_deg: float = 10.0
    torque_scale: float = 0.02  # [N m]
    cone_weight: float = 1.0
    torque_weight: float = 1.0
    tie_deg: float = 1.0

    def __post_init__(self):
        if self.rule not in RULES:
            raise OptionsError(f"unknown ranking rule {self.rule!r}; choose from {', '.join(RULES)}")
        scales = (self.elevation_scale_deg, self.wrist_scale_deg, self.cone_scale_deg, self.torque_scale)
        if not all(_positive(v) for v in scales):
            raise OptionsError("ranking scales must be positive finite numbers")
        if not all(_non_negative(v) for v in (self.cone_weight, self.torque_weight, self.tie_deg)):
            raise OptionsError("ranking weights and tie_deg must be non-negative finite numbers")

    def criteria(self, *, paper_only: bool = False) -> tuple:
        """The criteria with a positive weight, in lexicographic order; ``paper_only``: the
        paper's two (theta_6 and the elevation difference)."""
        all_ = (
            Criterion("theta_6", "wrist_joint_angle_deg", "deg", self.wrist_scale_deg, 1.0, self.tie_deg),
            Criterion(
                "elevation_difference", "elevation_difference_deg", "deg", self.elevation_scale_deg, 1.0,
                self.tie_deg,
            ),
            Criterion("friction_cone", "friction_cone_max_deg", "deg", self.cone_scale_deg, self.cone_weight,
                      self.tie_deg),
            Criterion("gravity_torque", "gravity_torque", "N m", self.torque_scale, self.torque_weight),
        )  # fmt: skip
        return tuple(c for c in all_[: 2 if paper_only else None] if c.weight > 0)


def _positive(v) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and np.isfinite(v) and v > 0


def _non_negative(v) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and np.isfinite(v) and v >= 0


def values(candidates, criteria) -> np.ndarray:
    """(n, m) magnitudes of each criterion for each candidate."""
    return np.array([[c.value(cand) for c in criteria] for cand in candidates], float).reshape(
        len(candidates), len(criteria)
    )


def scores(v: np.ndarray, criteria) -> np.ndarray:
    """The weighted sum of squares of each row of ``v`` (n, m)."""
    w = np.array([c.weight for c in criteria], float)
    s = np.array([c.scale for c in criteria], float)
    return ((v / s) ** 2 * w).sum(axis=1)


def pareto_front(v: np.ndarray) -> np.ndarray:
    """Indices of the rows of ``v`` (n, m) that no other row beats on every column."""
    a = np.abs(np.asarray(v, float))
    keep = []
    for i in range(len(a)):
        dominated = np.any(np.all(a <= a[i], axis=1) & np.any(a < a[i], axis=1))
        if not dominated:
            keep.append(i)
    return np.array(keep, dtype=int)


def rank(v: np.ndarray, criteria, rule: str = "score") -> tuple:
    """Scores under the rule and the index of the best (None if there are no rows).

    Returns ``(scores (n,), best_index)``; the best has the least score, ties going to the
    lowest index.
    """
    v = np.asarray(v, float)
    if len(v) == 0:
        return np.zeros(0), None
    if rule == "score":
        s = scores(v, criteria)
    else:
        # Each criterion but the last is compared in steps of its tie; the last exactly.
        keys = [np.arange(len(v))]
        for k in reversed(range(len(criteria))):
            tie = criteria[k].tie if k < len(criteria) - 1 else 0.0
            keys.append(v[:, k] if tie == 0 else np.floor(v[:, k] / tie))
        order = np.lexsort(keys)
        s = np.empty(len(v))
        s[order] = np.arange(len(v), dtype=float)
    best = int(np.flatnonzero(s == s.min())[0])
    return s, best
