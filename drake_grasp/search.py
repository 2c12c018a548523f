"""The grasp search: one best-first branch and bound over a plan's couples (docs/method.md,
"The search").

A node is a couple at one depth of search, ordered by a lower bound of the score it can
reach:

- ``couple``: the bound is the part of its score known before any IK (friction cone,
  gravity torque: :func:`~drake_grasp.candidates.pre_ik_scores`), since the IK's part is
  never negative. Expanding it computes the bound of the IK's part over every hand pose
  that holds the couple, collisions aside (:meth:`GraspBranches.cost_bounds`, a closed-form
  batch and no collision query), and pushes the ``grid`` node.
- ``grid``: the fast search of the couple (the hand sweep, then the closed form's branches
  on the grid, best first, verified, refined: :mod:`~drake_grasp.grasp_branches`), only
  among postures that could beat the incumbent. A feasible answer becomes the incumbent when
  it is the best; unless it already lies within the gap of the couple's bound, the ``fine``
  node follows with the same bound; so does a couple the grid finds infeasible.
- ``fine``: the same on the fine grid (:mod:`~drake_grasp.grasp_exhaustive`), only
  postures that could beat the incumbent, at the rotations whose bound could; the couple is
  then closed.

A node is pruned when its bound could not beat the incumbent by more than the gap
(``gap``: relative and absolute). The search stops when the least open bound is within the
gap of the incumbent (``gap``) or when nothing is left (``exhausted``); ``budget`` fine
searches at most are made (``budget`` when that left a node open that could win). While
nothing is feasible, the couples the fast grid finds infeasible wait for the fine grid until
every other node is expanded, and are then taken nearest misses first. With ``certify``
every one of them is searched on the fine grid, whatever the budget and the gap, so that no
couple is declared infeasible on the fast grid alone. :meth:`GraspSearch.exclude` withdraws
a grasp (the reaching motion cannot reach it) and searches on.

An arm without a closed form has no bound of the IK's part: its axis groups are searched by
the SNOPT program in the order of their known part, which bounds the score alone (a weak
bound: the certificate says so). So does a ranking whose criteria after the IK are not the
IK cost's own terms (another rule, weight or scale): there, the IK's part is bounded by 0.
"""

from __future__ import annotations

import dataclasses
import heapq
import itertools
import time
from dataclasses import dataclass

import numpy as np

from . import criteria, lifetime
from .candidates import Candidate, Code, pre_ik_scores
from .evaluate import candidate_of, solve_block
from .progress import progress_bar
from .ranking import scores, values

COUPLE, GRID, FINE = 0, 1, 2
LEVELS = ("couple", "grid", "fine")
BOUND_BATCH = 32  # couples whose IK bound is computed in one closed-form batch


@dataclass(frozen=True)
class Certificate:
    """What the search did and how far its answer can be from the best (docs/method.md,
    "The search"): the incumbent's score (None: nothing feasible), the least bound of what
    was left open (the incumbent's when nothing was), the gap between them, the nodes
    expanded at each depth and pruned, why it stopped, and what the bound is."""

    incumbent: float | None
    bound: float
    gap: float  # incumbent - bound (0 when exhausted with nothing left open; inf: nothing found)
    expanded: dict  # depth -> nodes expanded
    seconds: dict  # depth -> time spent expanding its nodes [s]
    pruned: int
    stop: str  # "gap", "exhausted" or "budget"
    bound_kind: str  # "grid" (the closed form's cost bound), "known" (the criteria before the IK)
    requested_gap: float
    infeasible_fast: int  # couples declared infeasible by the fast grid alone

    def to_dict(self) -> dict:
        return {k: (None if isinstance(v, float) and not np.isfinite(v) else v)
                for k, v in dataclasses.asdict(self).items()}  # fmt: skip

    def line(self) -> str:
        """The certificate in one line, for the plan's notes."""
        n = sum(self.expanded.values())
        work = ", ".join(f"{v} {k}" for k, v in self.expanded.items() if v)
        if self.incumbent is None:
            head = "search: no feasible couple"
        else:
            head = f"search: best {self.incumbent:.4g}, bound {self.bound:.4g} (gap {self.gap:.3g})"
        why = {"gap": "the gap was reached", "exhausted": "nothing was left to search",
               "budget": "its budget of fine searches was spent"}[self.stop]  # fmt: skip
        tail = f"; stopped because {why}; {n} nodes expanded ({work}), {self.pruned} pruned"
        if self.bound_kind != "grid":
            tail += "; the bound is the criteria known before the IK alone (" + (
                "this arm has no closed form)"
                if self.bound_kind == "known"
                else "the ranking is not the IK's cost)"
            )
        if self.infeasible_fast:
            tail += (
                f"; {self.infeasible_fast} couples declared infeasible on the fast grid alone "
                "(certify searches them finely)"
            )
        return head + tail


def tolerance(score: float, gap: float) -> float:
    """What counts as beating a score: by more than ``gap``, absolute and relative."""
    return max(gap, gap * abs(score))


class GraspSearch:
    """One plan's search: its queue, incumbent and counts (nothing of it outlives the plan)."""

    def __init__(self, station, solver, records: list, couples: list, items: list, weighted, options):
        self.station, self.solver, self.o = station, solver, options
        self.records = list(records)
        self.weighted = weighted
        B = solver.branches
        self.bounded = (
            B is not None and options.ranking.rule == "score" and cost_is_score(weighted, options.ik)
        )
        self.bound_kind = "grid" if self.bounded else ("known" if B is None else "ranking")
        # Scores order candidates only under the score rule: another rule prunes nothing.
        self.prunes = options.ranking.rule == "score"
        self.fine = solver.fine_search() if B is not None else None
        # Closed form: every couple is a node; else the axis groups (each tried by its lines).
        self.nodes = [((i, b),) for i, b in couples] if B is not None else list(items)
        known = pre_ik_scores([item[0][1] for item in self.nodes], weighted)
        self.known = known
        self.queue = []
        self.tie = itertools.count()
        for k in np.argsort(known, kind="stable"):
            self._push(float(known[k]), COUPLE if self.bounded else GRID, int(k))
        self.least = np.full(len(self.nodes), np.inf)  # IK part's least on the bound's grid
        self._near = None  # fine rotations within a fast-grid step of each fast one (_rotations)
        self.by_rotation = {}  # node -> (2, npsi) IK part's bound within a grid step of each rotation
        self.best = np.inf
        self.best_index = None
        self.expanded = dict.fromkeys(LEVELS, 0)
        self.seconds = dict.fromkeys(LEVELS, 0.0)
        self.pruned = 0
        self.over = []  # (bound, node): fine nodes left open because the budget was spent
        self.beaten = []  # (bound, level, node): nodes left with certify, which cannot win
        self.under = []  # (bound, node): grid searches that looked only below the incumbent
        self.settled = []  # bounds of couples left at their grid answer, within the gap of them
        self.fine_done = 0.0  # fine searches made (a hand swept and found blocked: half of one)
        self.failed_fast = set()  # nodes whose grid search found nothing
        self.waiting = []  # ((priority), bound, node): fine nodes waiting for an incumbent

    def _push(self, bound: float, level: int, k: int) -> None:
        heapq.heappush(self.queue, (bound, level, next(self.tie), k, bound))

    def run(self) -> tuple:
        """``(records, certificate)``."""
        o = self.o
        budget = None if o.certify else o.budget
        stop = "exhausted"
        over = self.over  # fine nodes left open because the budget was spent
        bar = progress_bar(o.progress and bool(self.queue), total=len(self.nodes), desc="search", unit="node")
        with bar:
            while self.queue or self.waiting:
                if not self.queue or np.isfinite(self.best):
                    self._release()
                _, level, _, k, bound = self.queue[0]
                beaten = self._beaten(bound)
                if beaten and not o.certify:
                    stop = "gap"
                    break
                lifetime.check()
                heapq.heappop(self.queue)
                if beaten:  # certify: what cannot win is left, but every verdict of the fast grid is checked
                    stop = "gap"
                    if not (level == FINE and k in self.failed_fast):
                        self.beaten.append((bound, level, k))
                        continue
                if level == FINE and budget is not None and self.fine_done >= budget:
                    over.append((bound, k))  # left open: the search goes on without it
                    continue
                t0 = time.perf_counter()
                if level == COUPLE:
                    self._bound([k, *self._more_couples()])
                elif level == GRID:
                    self._grid(k, bound)
                    bar.update(1)
                else:  # a hand the fine sweep finds blocked costs no IK: half a search
                    self.fine_done += 1.0 if self._fine(k) else 0.5
                self.seconds[LEVELS[level]] += time.perf_counter() - t0
        over += [(b, k) for _, b, k in self.waiting]
        self.waiting = []
        if over and (stop == "exhausted" or not all(self._beaten(b) for b, _ in over)):
            stop = "budget"
        left = [(b, level, k) for _, level, _, k, b in self.queue] + [(b, FINE, k) for b, k in over]
        left += self.beaten
        open_bounds = [b for b, _, _ in left]
        self.pruned = len(left)
        for b, level, k in left:
            self._left(k, b, level)
        least = min([*open_bounds, *self.settled], default=self.best)
        least = min(least, self.best)
        infeasible_fast = sum(
            1 for k in self.failed_fast if not self.records[self.nodes[k][0][0]].feasible
            and self.records[self.nodes[k][0][0]].search == "fast"
        )  # fmt: skip
        cert = Certificate(
            incumbent=None if self.best_index is None else float(self.best),
            bound=float(least),
            gap=float(self.best - least) if np.isfinite(self.best) else np.inf,
            expanded=dict(self.expanded),
            seconds={k: round(v, 4) for k, v in self.seconds.items()},
            pruned=self.pruned,
            stop=stop,
            bound_kind=self.bound_kind,
            requested_gap=o.gap,
            infeasible_fast=infeasible_fast,
        )
        return self.records, cert

    def exclude(self, record) -> tuple:
        """The search again without a candidate it found (``record``: what became of it, the
        reaching motion could not reach it): the incumbent is the best feasible one left, and
        the nodes left open are searched on. Returns ``(records, certificate)``."""
        self.records[record.index] = record
        feasible = [(self._score(r), r.index) for r in self.records if r is not None and r.feasible]
        self.best, self.best_index = min(feasible) if feasible else (np.inf, None)
        self.queue = [(b, level, t, k, b) for _, level, t, k, b in self.queue]
        self.queue += [(b, level, next(self.tie), k, b) for b, level, k in self.beaten]
        # What was searched only below the withdrawn incumbent may hold the next best.
        self.queue += [(b, GRID, next(self.tie), k, b) for b, k in self.under]
        self.beaten, self.under = [], []
        heapq.heapify(self.queue)
        return self.run()

    # -- expansions ---------------------------------------------------------------------------
    def _more_couples(self) -> list:
        """Up to ``BOUND_BATCH - 1`` more couple nodes from the top of the queue, to bound in
        the same closed-form batch (only while couple nodes are on top and could still win)."""
        more = []
        while self.queue and len(more) < BOUND_BATCH - 1 and self.queue[0][1] == COUPLE:
            if self._beaten(self.queue[0][0]):
                break
            more.append(heapq.heappop(self.queue)[3])
        return more

    def _bound(self, ks: list) -> None:
        self.expanded["couple"] += len(ks)
        pairs = [(self.nodes[k][0][1]["grasp_center"], self.nodes[k][0][1]["closing_axis"]) for k in ks]
        least, lb, clear, by_rotation = self.solver.branches.cost_bounds(pairs)
        self.least[ks] = least
        for k, low in zip(ks, by_rotation, strict=True):
            self.by_rotation[k] = low
        poses = 2 * len(self.solver.branches.psi) * 9
        for k, b, free in zip(ks, lb, clear, strict=True):
            if np.isfinite(b):
                self._push(float(self.known[k] + b), GRID, k)
                continue
            i, base = self.nodes[k][0]
            why = (
                "joint limits: no closed-form posture within the joint limits holds the couple where "
                "the hand clears the table"
                if free
                else f"no verified posture: the hand meets the table margin at all {poses} poses (both "
                f"signs, every {self.o.ik.psi_step_deg:g} deg, 9 pad-face points)"
            )
            self.records[i] = Candidate(
                feasible=False, reason=why, code=Code.NO_POSTURE, search="fast", **base
            )
            self.failed_fast.add(k)
            if self.o.certify:  # nothing on the grid: the fine grid may differ
                self._push(float(self.known[k]), FINE, k)

    def _ceiling(self, k: int) -> float:
        """What node k's IK cost must stay below to beat the incumbent (inf: anything)."""
        return self.best - float(self.known[k]) if (self.bounded and np.isfinite(self.best)) else np.inf

    def _grid(self, k: int, bound: float) -> None:
        self.expanded["grid"] += 1
        ceiling = self._ceiling(k)
        cands = solve_block(
            self.station,
            self.solver,
            [self.nodes[k]],
            keep_going=self.solver.branches is None,
            ceiling=ceiling,
        )
        if np.isfinite(ceiling) and not any(c.feasible for c in cands):
            self.under.append((bound, k))  # reopened if the incumbent is withdrawn (exclude)
        for cand in cands:
            self.records[cand.index] = cand
        good = [c for c in cands if c.feasible]
        if good:
            s = self._score(good[0])
            self._offer(good[0].index, s)
            if self.bounded and s - bound > tolerance(s, self.o.gap):
                self._push(bound, FINE, k)
            elif self.bounded:  # within the gap of its bound: settled, its bound still counts
                self.settled.append(bound)
        elif self.fine is not None:
            self.failed_fast.add(k)
            if self.bounded or self.o.certify:
                # With nothing feasible yet, it waits: the cheaper grid searches of the other
                # couples come first, then the nearest misses (postures that collided, then a
                # blocked hand, then none within the limits), each by its least score on the
                # bound's grid, collisions aside.
                near = {Code.UNVERIFIED: 0, Code.HAND_BLOCKED: 1}.get(cands[0].code, 2)
                if np.isfinite(self.best):
                    self._push(bound, FINE, k)
                else:
                    self.waiting.append(((near, float(self.known[k] + self.least[k])), bound, k))

    def _fine(self, k: int) -> bool:
        """The fine grid's search of node k; False when its hand alone is blocked there."""
        self.expanded["fine"] += 1
        i, base = self.nodes[k][0]
        r = self.records[i]
        g, y = base["grasp_center"], base["closing_axis"]
        ceiling = self._ceiling(k)
        if r.code == Code.HAND_BLOCKED and not (sweep := self.fine.hand_free(g, y)).arcs:
            why = "the hand meets the scene at every rotation about the closing axis, 1 deg apart: "
            self.records[i] = dataclasses.replace(
                r, search="reference", reason=why + "; ".join(sweep.blocked_by)
            )
            return False
        sol = self.fine.solve(
            g, y, ceiling=ceiling, fast=r.code == Code.HAND_BLOCKED, psi_mask=self._rotations(k, ceiling)
        )
        self.solver.counts["batches"] += sol.closed_form_batches
        if not sol.feasible:
            if not np.isfinite(ceiling):  # the fine grid's own word
                self.records[i] = candidate_of(self.station, self.solver, base, sol, search="reference")
            elif not r.feasible:  # none there could beat the incumbent: that is what counts
                why = f"; on the fine grid, no posture that could beat the best score {self.best:.4g}"
                self.records[i] = dataclasses.replace(r, search="reference", reason=r.reason + why)
            return True
        cand = candidate_of(self.station, self.solver, base, sol, search="reference")
        if not cand.feasible:
            return True
        s = self._score(cand)
        if not r.feasible or s < self._score(r):
            self.records[i] = cand
            self._offer(i, s)
        return True

    def _release(self) -> None:
        """The fine nodes waiting for an incumbent into the queue: by their bound once
        something is feasible, else (nothing else left) nearest misses first."""
        if not self.waiting:
            return
        if np.isfinite(self.best):
            for _, bound, k in self.waiting:
                self._push(bound, FINE, k)
        else:  # priority in place of the bound: nothing is pruned while nothing is feasible
            for rank, (_, bound, k) in enumerate(sorted(self.waiting, key=lambda w: w[0])):
                heapq.heappush(self.queue, (float(rank), FINE, next(self.tie), k, bound))
        self.waiting = []

    def _beaten(self, bound: float) -> bool:
        """Whether a node of this bound could not beat the incumbent by more than the gap."""
        return (
            self.prunes
            and np.isfinite(self.best)
            and not bound < self.best - tolerance(self.best, self.o.gap)
        )

    def _rotations(self, k: int, ceiling: float):
        """(2, npsi) the fine grid's rotations that could beat ``ceiling``: those within a
        fast-grid step of a rotation whose bound is below it or that has no posture on the
        grid (None: every rotation, with no ceiling, with ``certify``, or when the couple has
        no bound by rotation)."""
        low = self.by_rotation.get(k)
        if low is None or self.o.certify or not np.isfinite(ceiling):
            return None
        if self._near is None:  # (nfine, nfast): which fast rotations lie within a step of each fine one
            fast, fine = self.solver.branches.psi, self.fine.psi
            d = np.abs(np.angle(np.exp(1j * (fine[:, None] - fast[None, :]))))
            self._near = d <= self.solver.branches.step + 1e-9
        near = self._near
        # A rotation with no posture on the grid may hold a narrow window of them: searched.
        could = (low < ceiling) | ~np.isfinite(low)
        return (could[:, None, :] & near[None]).any(-1)

    def _offer(self, i: int, s: float) -> None:
        if s < self.best:
            first = not np.isfinite(self.best)
            self.best, self.best_index = s, i
            if first:  # nodes ordered by priority while nothing was feasible: by their bound now
                self.queue = [(b, level, t, k, b) for _, level, t, k, b in self.queue]
                heapq.heapify(self.queue)

    def _score(self, cand) -> float:
        return float(scores(values([cand], self.weighted), self.weighted)[0])

    def _left(self, k: int, bound: float, level: int) -> None:
        """A node left open: its couples not planned (level couple or grid), with why."""
        if level == FINE:
            return
        for i, base in self.nodes[k]:
            if self.records[i] is None or self.records[i].code == Code.NOT_PLANNED:
                why = f"not planned: its bound {bound:.4g} could not beat the best by more than the gap"
                if not np.isfinite(self.best):
                    why = "not planned: the search stopped before it"
                self.records[i] = Candidate(feasible=False, reason=why, code=Code.NOT_PLANNED, **base)


def cost_is_score(weighted, ik) -> bool:
    """Whether the ranking's criteria after the IK are exactly the IK cost's terms (theta_6
    and the elevation difference, or elbow-down for an arm whose elevation is fixed; weights
    1, the same scales): then the closed form's cost bound is one of the score's IK part."""
    scale = {"theta_6": ik.wrist_scale_deg, "elevation_difference": ik.elbow_scale_deg,
             "elbow_down": criteria.get("elbow_down").scale}  # fmt: skip
    after = [w for w in weighted if not w.criterion.before_ik]
    names = {w.name for w in after}
    if names not in ({"theta_6", "elevation_difference"}, {"theta_6", "elbow_down"}):
        return False
    return all(w.weight == 1.0 and w.scale == scale[w.name] for w in after)
