"""Ranking criteria: numbers of a feasible posture that should be small (docs/method.md,
"Choice").

A criterion has a name, a unit, a default scale (the magnitude whose score term is 1), a
place in the lexicographic order, and a ``value`` read from a :class:`Posture`. Each lives
in a module of this package and registers itself with :func:`register`; the ranking, the
plan file, the plots and the summary only loop over :func:`registered`. ``paper`` marks the
paper's own two (theta_6 and the elevation difference), the only ones of the strict rule.
``arms`` says which arms a criterion ranks: ``"free"`` those whose elbow can turn (the
elevation difference), ``"fixed"`` those whose geometry fixes the elbow's elevation (the
elbow-down preference, standing in for the difference there, in the strict rule too), ``"any"``
all.

Adding a criterion is one module here (found and imported by this package) and its test.
"""

from __future__ import annotations

import importlib
import pkgutil
from dataclasses import dataclass

_REGISTRY: dict = {}


@dataclass(frozen=True)
class Posture:
    """What a criterion may read of a feasible candidate: its fields (a
    :class:`~drake_grasp.candidates.Candidate` before ranking), the plant positions and the
    station it was solved on (for criteria that need the model, such as joint torques)."""

    candidate: object
    q_full: object
    station: object


@dataclass(frozen=True)
class Criterion:
    """One number to keep small. ``value`` is signed where the sign means something; the
    ranking uses its magnitude."""

    name: str
    unit: str
    scale: float  # default: the magnitude whose term weighs 1
    order: int  # place in the lexicographic rule (and in reports)
    paper: bool = False  # one of the paper's two criteria
    tie_in_degrees: bool = False  # the lexicographic rule compares it in steps of tie_deg
    before_ik: bool = False  # known from the couple alone (it orders a couple's alternatives)
    arms: str = "any"  # "free": arms that can choose their elevation; "fixed": arms that cannot

    def value(self, posture: Posture) -> float:
        raise NotImplementedError


def register(criterion: Criterion) -> Criterion:
    _REGISTRY[criterion.name] = criterion
    return criterion


def registered() -> tuple:
    """Every criterion, in lexicographic order."""
    return tuple(sorted(_REGISTRY.values(), key=lambda c: (c.order, c.name)))


def get(name: str) -> Criterion:
    from ..errors import OptionsError

    if name not in _REGISTRY:
        raise OptionsError(f"unknown ranking criterion {name!r}; criteria are: {', '.join(_REGISTRY)}")
    return _REGISTRY[name]


def evaluate(posture: Posture) -> dict:
    """The value of every criterion that ranks the posture's arm (``arms``: any, and free or
    fixed as the station's geometry fixes the elbow's elevation or not)."""
    kind = "fixed" if getattr(posture.station, "elbow_plane", None) is not None else "free"
    return {c.name: float(c.value(posture)) for c in registered() if c.arms in ("any", kind)}


for _module in pkgutil.iter_modules(__path__):
    importlib.import_module(f"{__name__}.{_module.name}")
