"""The closer look (docs/method.md, "IK"): after the fast grasp IK, the couples that could
still beat the best score by more than a tolerance are searched again on the exhaustive
reference's fine grid (:mod:`~drake_grasp.grasp_exhaustive`).

A couple could beat the best when its criteria known before the IK (friction cone, gravity
torque) plus the least cost the closed form found for it on the fast grid (collisions
aside) leave more than the tolerance below the best score: the fast grid's postures of
least cost collide, and the fine grid may find one between them that does not. Feasible
couples are looked at all; of those the fast grid found no posture for, the
``closer_look_couples`` most promising (a fine search that finds nothing is the costly
kind). Only arms with a closed form, and only under the ``score`` rule (the one whose
numbers the IK's cost shares).
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from .candidates import Code
from .criteria import Posture
from .evaluate import candidate_of
from .ranking import scores, values


def closer_look(solver, station, records: list, weighted, options) -> tuple:
    """``(records, note)``: the records with each couple the closer look improved replaced
    by its better posture, and a note for the plan (None when nothing was looked at)."""
    o = options
    B = solver.branches
    feasible = [r for r in records if r.feasible]
    if o.closer_look is None or o.exhaustive or B is None or o.ranking.rule != "score" or not feasible:
        return records, None
    best = float(scores(values(feasible, weighted), weighted).min())
    start = best
    before = [w for w in weighted if w.criterion.before_ik]
    exact = _cost_is_score(weighted, o.ik)
    slide = float((B.c_slide * ((B.slides - B.pinch) ** 2).sum(1)).max())  # the cost's pad-face term, at most

    def pre(r) -> float:
        p = Posture(SimpleNamespace(**_base(r)), None, None)
        v = np.array([[abs(w.criterion.value(p)) for w in before]])
        return float(scores(v, before)[0]) if before else 0.0

    planned = [r for r in records if r.code in (Code.FEASIBLE, Code.UNVERIFIED, Code.NO_POSTURE)]
    looks = sorted(
        ((pre(r) + solver.least_costs.get(r.index, np.inf), pre(r), r.index) for r in planned),
        key=lambda t: t[0],
    )
    fine = solver.fine_search()
    out = list(records)
    looked = found = 0
    infeasible = o.closer_look_couples
    for bound, known, i in looks:
        if not bound < best - _tolerance(best, o.closer_look):
            break
        r = out[i]
        if not r.feasible:
            if infeasible <= 0:
                continue
            infeasible -= 1
        looked += 1
        ceiling = best - known + slide if exact else np.inf
        sol = fine.solve(r.grasp_center, r.closing_axis, ceiling=ceiling, fast=False)
        solver.counts["batches"] += sol.closed_form_batches
        if not sol.feasible:
            continue
        cand = candidate_of(station, solver, _base(r), sol)
        if not cand.feasible:
            continue
        new = float(scores(values([cand], weighted), weighted)[0])
        old = float(scores(values([r], weighted), weighted)[0]) if r.feasible else np.inf
        if not r.feasible or new < old:
            found += not r.feasible
            out[i] = cand
            best = min(best, float(new))
    if not looked:
        return records, None
    note = (
        f"closer look: {looked} couple(s) that could beat the best score by more than the tolerance "
        f"searched on the fine grid ({found} found feasible there); best score {start:.4g} -> {best:.4g}"
    )
    return out, note


def _tolerance(score: float, tol: float) -> float:
    """What counts as beating a score: by more than ``tol``, absolute and relative."""
    return max(tol, tol * score)


def _cost_is_score(weighted, ik) -> bool:
    """Whether the IK's cost terms are the ranking's own (weights 1, the same scales): then
    a ceiling on the score is one on the cost."""
    scale = {"theta_6": ik.wrist_scale_deg, "elevation_difference": ik.elbow_scale_deg}
    after = [w for w in weighted if not w.criterion.before_ik]
    return all(w.name in scale and w.weight == 1.0 and w.scale == scale[w.name] for w in after)


BASE = ("index", "section", "ray", "alpha_deg", "beta_deg", "contacts", "grasp_center", "closing_axis",
        "width", "friction_cone_deg", "offset", "gravity_torque", "group")  # fmt: skip


def _base(record) -> dict:
    """A record's couple fields (what the IK stage starts from)."""
    return {k: getattr(record, k) for k in BASE}
