"""The closer look (docs/method.md, "IK"): after the fast grasp IK, the couples that could
still beat the best score by more than a tolerance are searched again on the exhaustive
reference's fine grid (:mod:`~drake_grasp.grasp_exhaustive`).

First the couples the first look left out (other axis groups, a group's later lines) whose
criteria known before the IK (friction cone, gravity torque) leave more than the tolerance
below the best score are planned as the first look's were (no other can beat it). Then a
couple could beat the best when those criteria plus the least cost the closed form found
for it on the fast grid (collisions aside) leave more than the tolerance below the best:
its postures of least cost on the grid collide, and the fine grid may find one between them
that does not. Feasible couples are looked at all; of those the fast grid found no posture
for, the ``closer_look_couples`` most promising (a fine search that finds nothing is the
costly kind).

Only for arms with a closed form whose collision geometry the depth bound covers, and when
the ranking's criteria after the IK are the IK cost's own terms (the ``score`` rule,
theta_6 and the elevation difference at the IK's scales, weights 1): then the cost bounds
the score. Not for an arm whose geometry fixes its elbow's elevation (its ranking has other
criteria).
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from .candidates import Code
from .criteria import Posture
from .evaluate import candidate_of, solve_block
from .ranking import scores, values


def left_out_that_could_win(solver, station, left_out: list, records: list, weighted, options) -> tuple:
    """``(records, note)``: the couples the looks left out (``left_out``, axis groups as
    :meth:`~drake_grasp.candidates.CandidateSet.second_look` gives them) that could beat the
    best score, planned one by one, most promising first, while they still could; the note
    is None when none could.

    A couple could when its criteria known before the IK, and those plus the least cost of
    its closed-form postures on the grid (collisions aside, all couples in one batch), leave
    more than the tolerance below the best score so far."""
    o = options
    feasible = [r for r in records if r.feasible]
    if not _applies(solver, feasible, weighted, o):
        return records, None
    best = start = _best(feasible, weighted)
    pre = _pre_ik(weighted)
    bar = best - _tolerance(best, o.closer_look)
    maybe = [(k, i, b) for item in left_out for i, b in item if (k := pre(b)) < bar]
    least = solver.branches.least_costs([(b["grasp_center"], b["closing_axis"]) for _, _, b in maybe])
    order = sorted(
        ((k + c, i, b) for (k, i, b), c in zip(maybe, least, strict=True)), key=lambda t: (t[0], t[1])
    )
    out = list(records)
    planned = 0
    for bound, i, base in order:
        if not bound < best - _tolerance(best, o.closer_look):
            break
        planned += 1
        (cand,) = solve_block(station, solver, [((i, base),)])
        out[i] = cand
        if cand.feasible:
            best = min(best, _best([cand], weighted))
    if not planned:
        return records, None
    note = f"{planned} couple(s) left out that could beat the best score were planned"
    note += f"; best score {start:.4g} -> {best:.4g}"
    return out, note


def _best(feasible, weighted) -> float:
    return float(scores(values(feasible, weighted), weighted).min())


def _pre_ik(weighted):
    """The part of a couple's score known before the IK (friction cone, gravity torque), of
    its fields (a record or a dict of base fields)."""
    before = [w for w in weighted if w.criterion.before_ik]

    def pre(couple) -> float:
        fields = couple if isinstance(couple, dict) else _base(couple)
        p = Posture(SimpleNamespace(**fields), None, None)
        v = np.array([[abs(w.criterion.value(p)) for w in before]])
        return float(scores(v, before)[0]) if before else 0.0

    return pre


def closer_look(solver, station, records: list, weighted, options) -> tuple:
    """``(records, note)``: the records with each couple the closer look improved replaced
    by its better posture, and a note for the plan (None when nothing was looked at)."""
    o = options
    B = solver.branches
    feasible = [r for r in records if r.feasible]
    if not _applies(solver, feasible, weighted, o):
        return records, None
    best = _best(feasible, weighted)
    start = best
    slide = float((B.c_slide * ((B.slides - B.pinch) ** 2).sum(1)).max())  # the cost's pad-face term, at most
    pre = _pre_ik(weighted)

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
        ceiling = best - known + slide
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


def _applies(solver, feasible, weighted, o) -> bool:
    """Whether the looks for what could beat the best apply: on, a closed form whose
    collision geometry the depth bound covers (:class:`~drake_grasp.grasp_geometry.LinkReach`:
    without it every posture of the fine grid costs a distance query, seconds per couple),
    something feasible, and a ranking whose terms after the IK are the IK's cost's own."""
    if o.closer_look is None or o.exhaustive or solver.branches is None or not feasible:
        return False
    if not solver.branches.reach.ok:
        return False
    return o.ranking.rule == "score" and _cost_is_score(weighted, o.ik)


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
