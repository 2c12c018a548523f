"""Choosing the posture: scores, the Pareto set, a lexicographic rule (docs/method.md, "Choice").

The ranking only loops over the criteria it is given (:mod:`drake_grasp.criteria`), each
with a scale and a weight:

- ``score``: the sum over criteria of ``weight * (value / scale)^2``, least wins, ties to the
  lower index;
- ``lexicographic``: the criteria in order, each but the last compared in steps of
  ``tie_deg`` (angles) and the last exactly; the reported score is then the rank (0 = best);
- the Pareto set: candidates no other beats on every criterion at once.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from . import criteria as criteria_mod
from .errors import OptionsError

RULES = ("score", "lexicographic")


@dataclass(frozen=True)
class Weighted:
    """A criterion as one ranking uses it: its scale, weight and lexicographic tie."""

    criterion: criteria_mod.Criterion
    scale: float
    weight: float
    tie: float

    @property
    def name(self) -> str:
        return self.criterion.name

    @property
    def unit(self) -> str:
        return self.criterion.unit

    def magnitude(self, candidate) -> float:
        return abs(float(candidate.criteria[self.name]))

    def to_dict(self) -> dict:
        return {
            "name": self.name,
            "unit": self.unit,
            "scale": self.scale,
            "weight": self.weight,
            "tie": self.tie,
        }


@dataclass(frozen=True)
class RankingOptions:
    """How feasible postures are compared.

    ``weights`` and ``scales`` override a criterion's weight (default 1; 0 leaves it out) and
    scale (default: the criterion's own) by name. ``tie_deg``: the lexicographic rule's step
    for criteria in degrees.
    """

    rule: str = "score"
    weights: dict = field(default_factory=dict)
    scales: dict = field(default_factory=dict)
    tie_deg: float = 1.0

    def __post_init__(self):
        if self.rule not in RULES:
            raise OptionsError(f"unknown ranking rule {self.rule!r}; choose from {', '.join(RULES)}")
        for kind, table in (("weights", self.weights), ("scales", self.scales)):
            if not isinstance(table, dict):
                raise OptionsError(f"ranking {kind} must map criterion names to numbers, got {table!r}")
            for name, v in table.items():
                criteria_mod.get(name)
                if not _number(v) or v < 0 or (kind == "scales" and v == 0):
                    need = "positive" if kind == "scales" else "non-negative"
                    raise OptionsError(f"ranking {kind}[{name!r}] must be a {need} finite number, got {v!r}")
        if not (_number(self.tie_deg) and self.tie_deg >= 0):
            raise OptionsError(f"tie_deg must be a non-negative finite number, got {self.tie_deg!r}")

    def weighted(self, *, paper_only: bool = False, elevation_fixed: bool = False) -> tuple:
        """The criteria with a positive weight, in lexicographic order; ``paper_only``: the
        paper's own. ``elevation_fixed``: for an arm whose geometry fixes its elbow's
        elevation, the criteria for such arms (``arms="fixed"``, counted as the paper's) in
        place of those for arms that can choose it (``arms="free"``)."""
        out = []
        kind = "fixed" if elevation_fixed else "free"
        for c in criteria_mod.registered():
            w = float(self.weights.get(c.name, 1.0))
            if c.arms not in ("any", kind):
                continue
            if w > 0 and (c.paper or c.arms == "fixed" or not paper_only):
                tie = self.tie_deg if c.tie_in_degrees else 0.0
                out.append(Weighted(c, float(self.scales.get(c.name, c.scale)), w, tie))
        return tuple(out)


def _number(v) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and bool(np.isfinite(v))


def values(candidates, weighted) -> np.ndarray:
    """(n, m) magnitudes of each criterion for each candidate."""
    return np.array([[w.magnitude(c) for w in weighted] for c in candidates], float).reshape(
        len(candidates), len(weighted)
    )


def scores(v: np.ndarray, weighted) -> np.ndarray:
    """The weighted sum of squares of each row of ``v`` (n, m)."""
    w = np.array([c.weight for c in weighted], float)
    s = np.array([c.scale for c in weighted], float)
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


def rank(v: np.ndarray, weighted, rule: str = "score") -> tuple:
    """Scores under the rule and the index of the best (None if there are no rows).

    Returns ``(scores (n,), best_index)``; the best has the least score, ties going to the
    lowest index.
    """
    v = np.asarray(v, float)
    if len(v) == 0:
        return np.zeros(0), None
    if rule == "score":
        s = scores(v, weighted)
    else:
        keys = [np.arange(len(v))]
        for k in reversed(range(len(weighted))):
            tie = weighted[k].tie if k < len(weighted) - 1 else 0.0
            keys.append(v[:, k] if tie == 0 else np.floor(v[:, k] / tie))
        order = np.lexsort(keys)
        s = np.empty(len(v))
        s[order] = np.arange(len(v), dtype=float)
    best = int(np.flatnonzero(s == s.min())[0])
    return s, best


def rank_candidates(records: list, weighted, rule: str = "score") -> tuple:
    """Scores and Pareto flags of the feasible candidates, and the best one's index.

    Returns ``(records, best)`` with new records (the input is not changed)."""
    feas = [i for i, c in enumerate(records) if c.feasible]
    v = values([records[i] for i in feas], weighted)
    s, best_k = rank(v, weighted, rule)
    front = set(pareto_front(v).tolist()) if feas else set()
    out = list(records)
    for k, i in enumerate(feas):
        out[i] = dataclasses.replace(records[i], score=float(s[k]), pareto=k in front)
    return out, (feas[best_k] if best_k is not None else None)
