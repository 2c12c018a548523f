"""Choosing the posture: scores, the Pareto set, a lexicographic rule (METHOD.md section 8)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import OptionsError

RULES = ("score", "lexicographic")


@dataclass(frozen=True)
class RankingOptions:
    """How feasible postures are compared.

    ``score``: ``(difference / elevation_scale_deg)^2 + (theta_6 / wrist_scale_deg)^2``,
    ties broken by candidate index. ``lexicographic``: least |theta_6| first (within
    ``tie_deg``), then least |difference|; the reported score is then the rank (0 = best).
    """

    rule: str = "score"
    elevation_scale_deg: float = 10.0
    wrist_scale_deg: float = 30.0
    tie_deg: float = 1.0

    def __post_init__(self):
        if self.rule not in RULES:
            raise OptionsError(f"unknown ranking rule {self.rule!r}; choose from {', '.join(RULES)}")
        if not (self.elevation_scale_deg > 0 and self.wrist_scale_deg > 0 and self.tie_deg >= 0):
            raise OptionsError("ranking scales must be positive and tie_deg non-negative")


def score(difference_deg, wrist_deg, options: RankingOptions | None = None):
    """The default score of a posture (array-friendly)."""
    o = options or RankingOptions()
    d = np.asarray(difference_deg, float) / o.elevation_scale_deg
    w = np.asarray(wrist_deg, float) / o.wrist_scale_deg
    return d * d + w * w


def pareto_front(wrist_deg, difference_deg) -> np.ndarray:
    """Indices of the postures no other beats on both |theta_6| and |difference|."""
    a = np.abs(np.column_stack([wrist_deg, difference_deg]).astype(float))
    keep = []
    for i in range(len(a)):
        dominated = np.any(np.all(a <= a[i], axis=1) & np.any(a < a[i], axis=1))
        if not dominated:
            keep.append(i)
    return np.array(keep, dtype=int)


def rank(wrist_deg, difference_deg, options: RankingOptions | None = None) -> tuple:
    """Scores under the chosen rule and the index of the best (None if empty).

    Returns ``(scores (n,), best_index)``; the best has the least score, ties going to the
    lowest index.
    """
    o = options or RankingOptions()
    w = np.asarray(wrist_deg, float)
    d = np.asarray(difference_deg, float)
    if len(w) == 0:
        return np.zeros(0), None
    if o.rule == "score":
        s = score(d, w, o)
    else:
        primary = np.abs(w) if o.tie_deg == 0 else np.floor(np.abs(w) / o.tie_deg)
        order = np.lexsort((np.arange(len(w)), np.abs(d), primary))
        s = np.empty(len(w))
        s[order] = np.arange(len(w), dtype=float)
    best = int(np.flatnonzero(s == s.min())[0])
    return s, best
