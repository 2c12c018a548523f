"""What could still beat the best (docs/method.md, "What could still beat the best"): after
the looks, the couples that could still beat the best score by more than a tolerance.

A couple's criteria known before the IK (friction cone, gravity torque) bound its score from
below; its estimate adds the least cost the closed form found for it on the fast grid,
collisions aside. First the couples the looks left out whose bound and estimate could beat
the best are planned as the first look's were, lowest estimate first, while they still
could. Then the closer look: planned couples whose estimate could beat the best (their
least-cost postures on the grid collided), and the best couple whenever the IK's part of its
score exceeds the tolerance, are searched again on the exhaustive reference's fine grid
(:mod:`~drake_grasp.grasp_exhaustive`); feasible couples all, of those the grid found no
posture for the ``closer_look_couples`` most promising, then more while the closed-form
solves of their searches are fewer than ``closer_look_work`` times those the plan made before
(a fine search that finds nothing is the costly kind; the budget grows with the plan,
so a plan whose couples mostly fail on the fast grid searches further).

Only for arms with a closed form whose collision geometry the depth bound covers, and when
the ranking's criteria after the IK are the IK cost's own terms (the ``score`` rule, theta_6
and the elevation difference at the IK's scales, or elbow-down for an arm whose geometry fixes
its elbow's elevation; weights 1). The planner calls both; with ``full_looks`` off, on an open
table, the closer look of the best couple alone (the first look's couples hold the reference's
best for the humanoid arms there, not for the UR family: docs/method.md).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from . import criteria, lifetime
from .candidates import BASE_FIELDS, Code, pre_ik_scores
from .errors import OptionsError
from .evaluate import candidate_of, solve_block
from .progress import progress_bar
from .ranking import scores, values

CHUNK = 64  # couples per closed-form batch of their least costs (memory: ~0.1 MB per couple)


def refine_could_lead(solver, station, records: list, weighted, options) -> tuple:
    """``(records, (refined, deferred, second))``: the deferred refinements
    (:meth:`GraspIK.refine`) of the couples that could still lead made, lowest score on the
    grid first, the others' grid postures kept; how many were refined of how many deferred,
    and how many of the leaders were refined from a second start (:func:`_second_starts`).

    A couple could lead while its criteria known before the IK, a bound of its score from
    below whatever the refinement does, are below the best score so far (of the couples
    refined, or not deferred). When the ranking's criteria after the IK are not the IK cost's
    own terms (another rule, weights or scales), a refinement may lower the score by any
    amount or raise it: every one is made."""
    pending = [r for r in records if r.feasible and r.index in solver.unrefined]
    if not pending:
        solver.unrefined.clear()
        return records, (0, 0, 0)
    o = options
    bounded = o.ranking.rule == "score" and _cost_is_score(weighted, o.ik)
    done = [r for r in records if r.feasible and r.index not in solver.unrefined]
    best = _best(done, weighted) if (bounded and done) else np.inf
    known = pre_ik_scores([_base(r) for r in pending], weighted)
    grid = scores(values(pending, weighted), weighted)
    out = list(records)
    refined = {}  # candidate index -> its criteria known before the IK
    for k in np.argsort(grid, kind="stable"):
        if bounded and not known[k] < best:
            continue
        r = pending[k]
        cand = candidate_of(station, solver, _base(r), solver.refine(r.index))
        refined[r.index] = float(known[k])
        out[r.index] = cand if cand.feasible else r
        if bounded:
            best = min(best, _best([out[r.index]], weighted))
    second = _second_starts(solver, station, out, refined, best, weighted, o) if bounded else 0
    solver.unrefined.clear()  # what was not refined keeps its grid posture
    return out, (len(refined), len(pending), second)


#: Refined couples that could lead refined again from a second start, at most.
SECOND_STARTS = 3


def _second_starts(solver, station, out: list, refined: dict, best: float, weighted, o) -> int:
    """The ``SECOND_STARTS`` refined couples (``refined``: index -> criteria known before the
    IK) of least score whose known criteria leave more than the tolerance below the best (the
    best couple itself: when the IK's part of its score exceeds it) refined again from a
    second start too (the pad-face pull, :meth:`GraspBranches.refine`), each better posture
    kept in ``out``. Returns how many."""
    tol = _tolerance(best, o.closer_look if o.closer_look is not None else 0.01)
    leaders = [out[i] for i in refined if out[i].feasible]
    order = np.argsort(scores(values(leaders, weighted), weighted), kind="stable") if leaders else []
    looked = 0
    for k in order[:SECOND_STARTS]:
        r = leaders[k]
        if not refined[r.index] < best - tol:
            continue
        looked += 1
        cand = candidate_of(station, solver, _base(r), solver.refine(r.index, second_start=True))
        if cand.feasible and (new := _best([cand], weighted)) < _best([r], weighted):
            out[r.index] = cand
            best = min(best, new)
    return looked


def refined_note(counts) -> str | None:
    """The plan's note on the refinements :func:`refine_could_lead` made (None: all made, and
    no second start)."""
    refined, deferred, second = counts
    parts = []
    if refined < deferred:
        parts.append(
            f"{refined} of the {deferred} feasible couples refined; the other {deferred - refined}, whose "
            "criteria known before the IK alone could not beat the best score, keep their posture on the grid"
        )
    if second:
        parts.append(f"{second} that could lead refined from a second start too")
    return "refinement: " + "; ".join(parts) if parts else None


def left_out_that_could_win(solver, station, left_out: list, records: list, weighted, options) -> tuple:
    """``(records, note)``: the couples the looks left out (``left_out``, axis groups as
    :meth:`~drake_grasp.candidates.CandidateSet.second_look` gives them) that could beat the
    best score, planned one by one, most promising first, while they still could; the note
    is None when none could.

    A couple could when its criteria known before the IK leave more than the tolerance below
    the best score so far (a bound: nothing else can beat it), and those plus the least cost of
    its closed-form postures at the pinch point on the grid (collisions aside; where there is
    none, the least over the pad face) do too: an estimate, not a
    bound (a rotation between the grid's may cost less)."""
    o = options
    feasible = [r for r in records if r.feasible]
    if not _applies(solver, feasible, weighted, o):
        return records, None
    best = start = _best(feasible, weighted)
    couples = [(i, b) for item in left_out for i, b in item]
    known = pre_ik_scores([b for _, b in couples], weighted)
    maybe = np.flatnonzero(known < best - _tolerance(best, o.closer_look))
    least = _least_costs(solver, [couples[k][1] for k in maybe])
    none = np.flatnonzero(~np.isfinite(least))  # no posture at the pinch point: the whole pad face
    least[none] = _least_costs(solver, [couples[maybe[j]][1] for j in none], pad_face=True)
    estimate = known[maybe] + least
    out = list(records)
    planned = 0
    with _bar(o, int((estimate < best - _tolerance(best, o.closer_look)).sum()), "left out") as bar:
        for j in np.argsort(estimate, kind="stable"):
            if not estimate[j] < best - _tolerance(best, o.closer_look):
                break
            lifetime.check()  # a signal is not left waiting through many couples
            i, base = couples[maybe[j]]
            planned += 1
            (cand,) = solve_block(station, solver, [((i, base),)])
            out[i] = cand
            if cand.feasible:
                best = min(best, _best([cand], weighted))
            bar.update(1)
    if not planned:
        return records, None
    note = f"{planned} couple(s) left out that could beat the best score were planned"
    note += f"; best score {start:.4g} -> {best:.4g}"
    return out, note


def _bar(o, total: int, desc: str):
    """A progress bar over at most ``total`` couples (``o.progress``; a stage may end early,
    when nothing left could beat the best)."""
    return progress_bar(o.progress, total=total, desc=desc, unit="cand", leave=False)


def _least_costs(solver, bases: list, *, pad_face: bool = False) -> np.ndarray:
    """The closed form's least cost of each couple, collisions aside, in batches of
    ``CHUNK`` couples (:meth:`~drake_grasp.grasp_branches.GraspBranches.least_costs`)."""
    pairs = [(b["grasp_center"], b["closing_axis"]) for b in bases]
    k = CHUNK // 8 if pad_face else CHUNK
    parts = [
        solver.branches.least_costs(pairs[j : j + k], pad_face=pad_face) for j in range(0, len(pairs), k)
    ]
    return np.concatenate(parts) if parts else np.zeros(0)


def _best(feasible, weighted) -> float:
    return float(scores(values(feasible, weighted), weighted).min())


#: The couples a given-joint arm's closer look searches at most, in the order of their bound.
GIVEN_JOINT_COUPLES = 12


def closer_look(
    solver, station, records: list, weighted, options, *, best_only: bool = False, since: int = 0
) -> tuple:
    """``(records, note)``: the records with each couple the closer look improved replaced
    by its better posture, and a note for the plan (None when nothing was looked at).
    The best couple is searched whenever the IK's part of its score exceeds the tolerance
    (its posture may be held off a better one by the object, an obstacle, the table or the
    joint limits, between the grid's rotations or pad-face points; its estimate on the grid
    does not say so). ``best_only``: that couple alone (on an open table). ``since``: the
    solver's closed-form solves (``counts["solves"]``) when this plan's IK began; the work
    budget is a multiple of this plan's own. An arm whose
    closed form has a given joint's angle (the Panda) has at most ``GIVEN_JOINT_COUPLES``
    searched: no bound rules out a row by its elevation before its IK (a swivel angle's is
    known), the least cost before the collisions bounds its score far below what the
    collisions leave (dozens of couples could still win), and each fine search takes
    about a second there (docs/method.md)."""
    o = options
    feasible = [r for r in records if r.feasible]
    if not _applies(solver, feasible, weighted, o):
        return records, None
    best = start = _best(feasible, weighted)
    leader = feasible[int(np.argmin(scores(values(feasible, weighted), weighted)))].index
    planned = [r for r in records if r.code in (Code.FEASIBLE, Code.UNVERIFIED, Code.NO_POSTURE)]
    if best_only:
        planned = [records[leader]]
    known = pre_ik_scores([_base(r) for r in planned], weighted)
    # The best couple's own estimate is the cost's floor: its posture may be held off a better
    # one between the grid's samples, which its grid estimate does not say.
    least = np.array([0.0 if r.index == leader else solver.least_costs.get(r.index, np.inf) for r in planned])
    # No posture at the pinch point: the whole pad face, for the couples whose bound could win.
    none = np.flatnonzero(~np.isfinite(least) & (known < best - _tolerance(best, o.closer_look)))
    least[none] = _least_costs(solver, [_base(planned[k]) for k in none], pad_face=True)
    order = np.argsort(known + least, kind="stable")
    fine = solver.fine_search()
    out = list(records)
    looked = found = 0
    budget = _Budget(o.closer_look_couples, o.closer_look_work, solver.counts["solves"] - since)
    could = int((known + least < best - _tolerance(best, o.closer_look)).sum())
    cap = GIVEN_JOINT_COUPLES if solver.branches.given else len(order)
    capped = False
    with _bar(o, min(could, cap), "closer look") as bar:
        for k in order:
            if not known[k] + least[k] < best - _tolerance(best, o.closer_look):
                break
            if looked >= cap:
                capped = True
                break
            bar.update(1)
            r = out[planned[k].index]
            if not (r.feasible or budget.allows()):
                budget.left += 1
                continue
            lifetime.check()  # a signal is not left waiting through many fine searches
            looked += 1
            solves = solver.counts["solves"]
            # Only postures whose score could beat the best (the IK's cost is the score's part
            # after the IK).
            sol = fine.solve(r.grasp_center, r.closing_axis, ceiling=best - known[k], fast=False)
            solver.counts["batches"] += sol.closed_form_batches
            if not r.feasible:
                budget.spend(solver.counts["solves"] - solves)
            if not sol.feasible:
                continue
            cand = candidate_of(station, solver, _base(r), sol, search="reference")
            if not cand.feasible:
                continue
            new = _best([cand], weighted)
            if new < (_best([r], weighted) if r.feasible else np.inf):
                found += not r.feasible
                out[r.index] = cand
                best = min(best, new)
    if not looked:
        return records, None
    note = (
        f"closer look: {looked} couple(s) that could beat the best score by more than the tolerance "
        f"searched on the fine grid ({found} found feasible there); best score {start:.4g} -> {best:.4g}"
    )
    if budget.left:
        note += (
            f"; of the couples the fast grid found no posture for, {budget.searched} searched on the fine "
            f"grid and {budget.left} more that could beat the best not searched ({budget.terms()})"
        )
    if capped:
        note += (
            f"; {cap} at most for an arm whose closed form has a given joint's angle, of the {could} "
            "whose bound could"
        )
    return out, note


@dataclasses.dataclass
class _Budget:
    """The closer look's searches of couples the fast grid found no posture for: ``couples``
    of them, then more while the closed-form solves of their searches (a hand pose at one
    free angle) are fewer than ``factor`` times ``before``, the solves this plan made before
    the closer look's fine searches (the search that crosses it is finished)."""

    couples: int
    factor: float
    before: int
    searched: int = 0
    spent: int = 0  # closed-form solves of their searches
    left: int = 0  # could beat the best, not searched

    def terms(self) -> str:
        """The budget, in words for the plan's note."""
        words = f"closer_look_couples {self.couples}"
        if self.factor > 0:
            words += (
                f", then closed-form solves up to closer_look_work {self.factor:g} times the "
                f"{self.before} this plan made before the closer look"
            )
        return words

    def allows(self) -> bool:
        return self.searched < self.couples or self.spent < self.factor * self.before

    def spend(self, solves: int) -> None:
        self.searched += 1
        self.spent += solves


#: How many fine sweeps of a blocked hand the last look may spend per couple it searches:
#: a sweep that finds the hand blocked costs about what a fine search costs and is not
#: counted as one.
SWEEPS_PER_COUPLE = 2


def last_look(solver, station, records: list, weighted, options) -> tuple:
    """``(records, note)``: when no couple is feasible, up to ``last_look_couples`` of the
    planned ones searched again on the fine grid while their estimate could still beat what
    was found; the note is None when nothing was looked at. First the couples whose grid
    postures within the joint limits all collided, by their estimate (criteria known before
    the IK plus the least cost of their closed-form postures over the pad face, collisions
    aside), then the others by theirs at the pinch point, at equal estimates (none within
    the limits on the grid) those whose hand was free somewhere first. A couple whose hand
    was blocked at every grid rotation is swept on the fine grid of the hand alone first;
    one still blocked there does not count against ``last_look_couples`` (up to
    ``SWEEPS_PER_COUPLE`` times as many sweeps in all, whatever they find). Once one is
    found, and the IK's cost bounds the score, only couples whose estimate could beat it are
    searched; every feasible couple found is kept.

    The fast grid's rotations are 15 deg apart: a couple whose clear postures lie in a
    narrower window between them (a wide object held close to the palm, a hand beside the
    table, an arm near its joint limits) is declared infeasible there and found on the fine
    grid. Only for an arm with a closed form whose collision geometry the depth bound
    covers."""
    o = options
    B = solver.branches
    if (o.last_look_couples < 1 or o.exhaustive or B is None or not B.reach.ok
            or any(r.feasible for r in records)):  # fmt: skip
        return records, None
    planned = [r for r in records if r.code in Code.NO_IK]
    if not planned:
        return records, None
    bases = [_base(r) for r in planned]
    known = pre_ik_scores(bases, weighted)
    # Couples whose grid postures within the joint limits all collided come first, by their
    # least cost over the pad face; the others (none within the limits, the hand blocked)
    # after them, by their least cost at the pinch point (one pad-face point, not all).
    collided = np.array([r.code == Code.UNVERIFIED for r in planned])
    blocked = np.array([r.code == Code.HAND_BLOCKED for r in planned])
    estimate = known.copy()
    for group, pad_face in ((collided, True), (~collided, False)):
        estimate[group] += _least_costs(solver, [bases[i] for i in np.flatnonzero(group)], pad_face=pad_face)
    order = np.lexsort((known, blocked, estimate, ~collided))
    fine = solver.fine_search()
    bounded = o.ranking.rule == "score" and _cost_is_score(weighted, o.ik)
    out = list(records)
    best, looked, swept = np.inf, 0, 0
    for k in order:
        if looked >= o.last_look_couples:
            break
        # Once something is found, with a cost that bounds the score: only what could beat it
        # (the order is two groups, each by estimate: skip, do not stop).
        if bounded and np.isfinite(best) and not estimate[k] < best - _tolerance(best, o.closer_look or 0.01):
            continue
        r = planned[k]
        if blocked[k]:
            if swept >= SWEEPS_PER_COUPLE * o.last_look_couples:
                continue
            swept += 1
        ceiling = best - known[k] if bounded and np.isfinite(best) else np.inf
        new, solved = _searched(solver, station, fine, r, bases[k], ceiling)
        out[r.index] = new
        looked += solved
        if new.feasible:  # every one found is kept: the motion may need another grasp
            best = min(best, _best([new], weighted))
    if not looked and not swept:
        return records, None
    found = sum(r.feasible for r in out)
    note = (
        f"last look: no couple was feasible on the fast grid; {looked} of the {len(planned)} planned "
        f"searched on the fine grid, most promising first ({found} found feasible there)"
    )
    if swept:
        note += f"; {swept} blocked hands swept on the fine grid first"
    return out, note


def prove_infeasible(solver, station, records: list, options) -> tuple:
    """``(records, note)``: with ``options.prove_infeasible``, every planned couple that the
    fast search alone declared infeasible searched again as the exhaustive reference searches
    it (a blocked hand first swept alone on the fine grid): each is then feasible, or
    infeasible on the reference's own word (``search`` "reference"). The note is None when
    there was nothing to search. The caller checks :func:`check_provable` before the IK."""
    o = options
    if not o.prove_infeasible or o.exhaustive:
        return records, None
    todo = [r for r in records if r.code in Code.NO_IK and r.search == "fast"]
    if not todo:
        return records, None
    fine = solver.fine_search()
    out = list(records)
    with progress_bar(o.progress, total=len(todo), desc="proving", unit="cand") as bar:
        for r in todo:
            lifetime.check()  # seconds of work: a signal is not left waiting
            out[r.index] = _searched(solver, station, fine, r, _base(r), np.inf)[0]
            bar.update(1)
    found = sum(out[r.index].feasible for r in todo)
    note = (
        f"proved: the {len(todo)} couples the fast search declared infeasible searched as the reference "
        f"does; {found} found feasible there; the other {len(todo) - found} are infeasible there too"
    )
    return out, note


def check_provable(solver, options) -> None:
    """Raises :class:`OptionsError` when ``prove_infeasible`` is asked of an arm with no
    closed form (the reference's fine grid is the closed form's; ``exhaustive`` plans such an
    arm by its optimizer)."""
    if options.prove_infeasible and not options.exhaustive and solver.fine_search() is None:
        raise OptionsError(
            "prove_infeasible needs an arm with a closed form (the reference's fine grid is its); "
            "this arm has none: plan it with exhaustive=True (--exhaustive) instead"
        )


def _searched(solver, station, fine, record, base: dict, ceiling: float) -> tuple:
    """``(candidate, solved)``: a couple searched as the reference does, only grid postures
    that could be refined below ``ceiling``. The candidate is the reference's answer
    (``search`` "reference") when it is feasible or when nothing was left out (no ceiling),
    else the record as it was. A couple whose hand the fast sweep found blocked is swept alone
    on the fine grid first (``solved`` False when it is blocked there too); it was never
    solved, so its search takes the fast path too, as the reference's does."""
    g, y = record.grasp_center, record.closing_axis
    blocked = record.code == Code.HAND_BLOCKED
    if blocked and not (sweep := fine.hand_free(g, y)).arcs:
        why = "the hand meets the scene at every rotation about the closing axis, 1 deg apart: "
        return dataclasses.replace(
            record, search="reference", reason=why + "; ".join(sweep.blocked_by)
        ), False
    sol = fine.solve(g, y, ceiling=ceiling, fast=blocked)
    solver.counts["batches"] += sol.closed_form_batches
    if not (sol.feasible or np.isinf(ceiling)):
        return record, True
    cand = candidate_of(station, solver, base, sol, search="reference")
    return (cand if cand.feasible or np.isinf(ceiling) else record), True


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
    """Whether the ranking's criteria after the IK are exactly the IK cost's terms (theta_6
    and the elevation difference, or elbow-down for an arm whose elevation is fixed; weights
    1, the same scales): then a ceiling on the score is one on the cost."""
    scale = {"theta_6": ik.wrist_scale_deg, "elevation_difference": ik.elbow_scale_deg,
             "elbow_down": criteria.get("elbow_down").scale}  # fmt: skip
    after = [w for w in weighted if not w.criterion.before_ik]
    names = {w.name for w in after}
    if names not in ({"theta_6", "elevation_difference"}, {"theta_6", "elbow_down"}):
        return False
    return all(w.weight == 1.0 and w.scale == scale[w.name] for w in after)


def _base(record) -> dict:
    """A record's couple fields (what the IK stage starts from)."""
    return {k: getattr(record, k) for k in BASE_FIELDS}
