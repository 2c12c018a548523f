"""The fine grid: the search's deepest look at a couple (docs/method.md, "IK" and "The
search").

A couple is searched on a fine grid: the rotation psi about the closing axis every
``PSI_STEP_DEG``, both signs, the pad face's points of the hand sweep (the pinch point, its
corners, edge midpoints and centre), every branch of the arm's closed form (a 7-joint arm's
swivel angle on a fine set about the human-predicted elbow and its mirror, and coarsely all
round; a given joint's angle every ``GIVEN_STEP_DEG`` within its limits). Postures are taken
by cost (the ranking's own terms after the IK:
:meth:`~drake_grasp.grasp_branches.GraspBranches.cost`) with the same margins and
verification as the fast path, until one passes; pad-face points are visited from the pinch
point outward (ties go to the nearer), each only below the best verified cost so far. The
best posture found is refined locally as the fast path's is
(:mod:`~drake_grasp.grasp_refine`), also from the best posture of each other branch kind
that comes near it, and from the second start (:meth:`GraspBranches.refine`, ``pulled``) for
the one that ends lowest. With ``fast``, the fast path's answer for the couple, with its
second start, is one more candidate (its refinement and SNOPT rescue reach postures between
the grid's). Only postures whose cost could beat a ceiling (the search's incumbent less the
couple's known criteria) are looked at.

The hand alone is checked on the same fine grid, before the IK of a pose with
``HAND_FIRST_ROWS`` rows or more (a 7-joint arm's free angles): no arm posture at a hand pose
where the hand alone misses the margin the verification keeps can pass, and on a couple's
fine grid many hand poses clear of the table are such, and their IK is not solved.
A rotation where it misses the margin by ``s`` also rules out its neighbours within ``s / R``
radians (R: the farthest the hand's geometry reaches from the closing axis), so a hand
blocked everywhere costs far fewer queries than the grid has poses.
"""

from __future__ import annotations

import numpy as np

from .grasp_branches import Grid, near
from .hand import ApproachArc, SweepResult
from .hand_shape import perpendicular_basis

PSI_STEP_DEG = 1.0
SWIVEL_FINE_DEG = np.array([0.0, -5, 5, -10, 10, -20, 20, -30, 30, -45, 45])  # about the
# human-predicted elbow and its mirror
SWIVEL_COARSE_DEG = np.arange(-180.0, 180.0, 30.0)  # all round
GIVEN_STEP_DEG = 5.0  # a given joint's angle (ClosedForm.GIVEN_JOINT)
CHUNK = 4  # pad-face points per closed-form batch (7-joint arms: 1)
# Rows a pose needs for its hand to be checked alone before their IK: a hand query costs
# about what the closed form of a few rows does.
HAND_FIRST_ROWS = 8
HULL_SLACK = 0.005  # [m] on the hand's reach: primitives are bounded by their hull points plus this


class ExhaustiveBranches:
    """The exhaustive search on the closed form of one
    :class:`~drake_grasp.grasp_branches.GraspBranches`."""

    def __init__(self, branches):
        self.B = branches
        gik = branches.gik
        self.gik = gik
        self.psi = np.radians(np.arange(0.0, 360.0, PSI_STEP_DEG))
        self.step = np.radians(PSI_STEP_DEG)
        slides = branches.slides
        order = np.argsort(((slides - branches.pinch) ** 2).sum(1), kind="stable")  # pinch point first
        self.slides = slides[order]
        reach = np.linalg.norm(branches.p_H_hull - gik.p_HP, axis=1).max()
        self.hand_reach = float(reach + np.abs(self.slides - branches.pinch).sum(1).max() + HULL_SLACK)
        self.exact_swivel = branches.srs and _elevation_is_swivel(branches)
        # Pad-face points in batches: the pinch point alone, then the others outward.
        c = 1 if branches.free else CHUNK
        self.chunks = [slice(0, 1)] + [
            slice(k, min(k + c, len(self.slides))) for k in range(1, len(self.slides), c)
        ]

    # -- postures ---------------------------------------------------------------------------
    def rows(self, g, y, slides: np.ndarray, ceiling: float, psi_mask=None) -> tuple:
        """``(grid, free angles, pose, counts)``: the fine grid's hand poses at ``slides``
        whose hand clears the table and (7-joint arms), alone, the object and the obstacles
        (:meth:`hand_clear`), as a Grid, with their free angles (7-joint arms: each pose once
        per swivel or given joint's angle, (M, 1); else None), the hand pose each row is, and
        ``(clear, checked, free, unchecked)``: how many poses clear the table, how many of
        those the hand was checked at, how many it was free at, and how many with rows it was
        not checked at. For a 7-joint arm only the rows whose elbow can span the wrist and
        whose cost term known from that angle alone is below ``ceiling`` are kept (the
        elevation term for a swivel, the elbow's elevation being its swivel angle; the theta_6
        term for a given joint that is the wrist's), and the hand is checked at the poses with
        ``HAND_FIRST_ROWS`` rows or more left; the others' (a 6-joint arm's: one row a pose)
        are solved and checked by the verification's first distance query. ``psi_mask``
        (2, npsi): the rotations to search at each sign (default: all)."""
        B, gik = self.B, self.gik
        grid = Grid.product((1, -1), self.psi, slides)
        R, p = B.hand_poses(g, y, grid)
        keep = np.zeros(len(grid), bool)
        on = slice(None) if psi_mask is None else np.repeat(np.asarray(psi_mask).ravel(), len(slides))
        keep[on] = B.table_gaps(R[on], p[on]) >= gik.options.collision_margin
        pose = np.arange(len(grid))
        clear = int(keep.sum())
        if not B.free:  # one row a pose: its IK costs less than a hand query
            k = pose[keep]
            return Grid(grid.sign[k], grid.psi[k], grid.slide[k]), None, k, (clear, 0, 0, len(k))
        if not B.srs:  # a given joint's angle: its own cost term is known when it is the wrist's
            t = B.given_angles(GIVEN_STEP_DEG)
            ok = np.zeros((len(keep), len(t)), bool)
            ok[keep] = B.ik._solver.reaches(R[keep], p[keep], t)  # the elbow spans the wrist
            if B.given_joint == B.wrist_col:
                ok &= (B.w6 * t**2 < ceiling)[None]
            k, i = np.nonzero(ok)
            sw = t[i][:, None]
        else:
            form = B.ik._solver
            p_WR = R @ form.w0_T + p
            keep &= form.sp3(np.sqrt(((p_WR - form.S) ** 2).sum(1)))[1]  # the elbow reaches the wrist
            gamma = np.nan_to_num(gik.human.elevations(gik.X_BW.multiply(p_WR.T).T))
            sw = B.fine_angles(R, p)
            ok = np.broadcast_to(keep[:, None], sw.shape)
            if self.exact_swivel:
                ok = ok & (B.w_elbow * (np.abs(gamma)[:, None] - np.abs(sw)) ** 2 < ceiling)
            k, j = np.nonzero(ok)
            sw = sw[k, j][:, None]
        # A pose with many rows has its hand checked first (their IK costs more than a hand
        # query); one with a few left (a swivel's, below the elevation bound) is solved, and
        # its hand checked by the verification's distance query.
        n_rows = np.bincount(k, minlength=len(grid))
        many = n_rows >= HAND_FIRST_ROWS
        free = self.hand_clear(g, y, slides, many)
        rows = free[k] | ~many[k]
        k = k[rows]
        counts = (clear, int(many.sum()), int(free.sum()), int(((n_rows > 0) & ~many).sum()))
        return Grid(grid.sign[k], grid.psi[k], grid.slide[k]), sw[rows], k, counts

    def solve(self, g, y, *, ceiling: float = np.inf, fast: bool = True, psi_mask=None):
        """The least-cost verified posture of the couple on the fine grid, refined, as an
        :class:`~drake_grasp.ik.IKSolution`; only grid postures whose cost (the ranking's own
        terms after the IK) could be refined below ``ceiling`` are looked at (below
        ``near(ceiling)``: the refinement lowers a cost by up to a few tenths of it), none
        found: infeasible, with the reason. ``fast``: the fast path's answer is one more
        candidate. ``psi_mask`` (2, npsi): only these rotations at each sign (:meth:`rows`)."""
        B = self.B
        g, y = np.asarray(g, float), np.asarray(y, float)
        work = {"batches": 0, "fk": 0, "snopt": 0, "evaluations": 0}
        exact = within = clear = checked = free = unchecked = 0
        first = None
        seeds = {}  # (sign, kind) -> (start, verification): the least-cost verified of each kind
        best = np.inf
        for chunk in self.chunks:
            grid, sw, pose, counts = self.rows(g, y, self.slides[chunk], min(best, near(ceiling)), psi_mask)
            clear, checked, free = clear + counts[0], checked + counts[1], free + counts[2]
            unchecked += counts[3]
            if not len(grid):
                continue
            br = B.branches(g, y, grid, sw)
            work["batches"] += 1
            work["evaluations"] += len(grid)
            exact += br.exact
            within += len(br.q)
            limit = min(best, near(ceiling))
            i, check, _, _ = B._first_verified(g, y, br, None, work, ceiling=limit, hand_id=pose[br.pose])
            first = first or check
            if i is None:
                continue
            start = B.start(br, grid, i)
            best = start.cost
            seeds[(start.sign, start.kind)] = (start, check)
            # Every other kind's least-cost verified posture near it: seeds of the refinement.
            for sign, kind in {(int(grid.sign[k]), int(c)) for k, c in zip(br.pose, br.kind, strict=True)}:
                if (sign, kind) in seeds:
                    continue
                pick = np.flatnonzero(
                    (br.kind == kind) & (grid.sign[br.pose] == sign) & (br.cost < near(best))
                )
                if len(pick):
                    j, check_j, _, _ = B._first_verified(
                        g, y, _subset(br, pick), None, work, hand_id=pose[br.pose[pick]]
                    )
                    if j is not None:
                        seeds[(sign, kind)] = (B.start(br, grid, int(pick[j])), check_j)
        # The fast path's own answer is one more: its refinement and SNOPT rescue reach
        # postures between the grid's, so the reference holds whatever the fast path finds.
        fast_sol = B.solve(g, y, pulled=True) if fast else None
        if fast_sol is not None:
            work["batches"] += fast_sol.closed_form_batches
            work["snopt"] += fast_sol.solves
        if not seeds and not (fast_sol and fast_sol.feasible):
            reason = self._reason(first, within, exact, clear, checked and not (free or unchecked))
            return B._solution(False, None, reason, first, 0, work)
        found = (np.inf, None, None, 0)
        if seeds:
            found = min(((s.cost, s.q, c, s.sign) for s, c in seeds.values()), key=lambda f: f[0])
        if seeds and self.gik.options.refine:
            # The seed whose refinement ends lowest takes the second start too.
            lead = min(seeds.values(), key=lambda seed: seed[0].cost)
            for start, check in seeds.values():
                if start.cost < near(found[0]):
                    q, check1, cost = B.refine(g, y, start, check, work, local=False)
                    if cost < found[0]:
                        found, lead = (cost, q, check1, start.sign), (start, check)
            q, check1, cost = B.refine(g, y, *lead, work, local=False, pulled=True, first=False)
            if cost < found[0]:
                found = (cost, q, check1, lead[0].sign)
        if fast_sol and fast_sol.feasible:
            cost = float(B.cost(fast_sol.q[None])[0])
            if cost < found[0]:
                found = (cost, fast_sol.q, fast_sol.verification, fast_sol.sign)
        return B._solution(True, np.asarray(found[1]).copy(), "", found[2], found[3], work)

    def _reason(self, first, within, exact, clear, hand_blocked) -> str:
        poses = 2 * len(self.psi) * len(self.slides)
        grid = f"every {PSI_STEP_DEG:g} deg about the axis, both signs, {len(self.slides)} pad-face points"
        if first is not None:
            return (
                f"no verified posture: none of the {within} closed-form postures within the joint limits "
                f"({grid}) passes; the best: {first.reason}"
            )
        if not clear:
            return f"no verified posture: the hand meets the table margin at all {poses} hand poses ({grid})"
        if hand_blocked:
            return (
                f"no verified posture: the hand alone comes within the margin of the object or an obstacle "
                f"at all {clear} hand poses clear of the table ({grid})"
            )
        if within:
            return (
                f"no verified posture: the hand comes within the table margin at every one of the {within} "
                f"closed-form postures within the joint limits ({grid})"
            )
        if exact:
            return (
                f"joint limits: all {exact} closed-form postures that hold the couple where the hand "
                f"clears the table ({grid}) are outside the joint limits"
            )
        return (
            f"unreachable: no arm posture holds the couple at {clear} hand poses clear of the table ({grid})"
        )

    # -- the hand alone -----------------------------------------------------------------------
    def hand_clear(self, g, y, slides: np.ndarray, todo: np.ndarray) -> np.ndarray:
        """Whether the hand alone keeps the margin (less the verification's slack, as
        :meth:`GraspIK.verify <drake_grasp.ik.GraspIK.verify>` does) from the object and the
        obstacles at each pose of ``Grid.product((1, -1), psi, slides)`` where ``todo``
        (False where not checked). No arm posture at a pose where it does not can pass, so
        this spares their IK and distance queries."""
        basis = perpendicular_basis(y)
        todo = todo.reshape(2, len(self.psi), len(slides))
        out = np.zeros(todo.shape, bool)
        keep = self.gik.options.collision_margin - self.gik.options.verify_distance_slack
        for i, sign in enumerate((1, -1)):
            for j, slide in enumerate(slides):
                if todo[i, :, j].any():
                    out[i, :, j] = self._scan(g, y, sign, slide, todo[i, :, j], basis, keep)
        return out.ravel()

    def _scan(self, g, y, sign, slide, todo, basis, keep: float, *, first: bool = False) -> np.ndarray:
        """The hand alone at each rotation of the fine grid where ``todo`` (npsi,), with the
        closing axis along sign * y and the couple's line at the pad-face point ``slide``:
        whether it keeps ``keep`` [m] from the object and the obstacles. A rotation where it
        misses by ``s`` also rules out its neighbours within ``s / R`` radians (R: the
        farthest the hand's geometry reaches from the closing axis). ``first``: up to the
        first free rotation."""
        gik = self.gik
        hs = gik.hand_sweep
        R, p = hs.body_poses(g, y, sign, self.psi, basis, tuple(slide))
        n = len(self.psi)
        free = np.zeros(n, bool)
        k = 0
        while k < n:
            if not todo[k]:
                k += 1
                continue
            gik.counts["hand_queries"] += 1
            d = hs.scene_gaps(R[k : k + 1], p[k : k + 1])[0]
            if not d < keep:
                free[k] = True
                if first:
                    break
                k += 1
                continue
            # Rotations nearer than (keep - d) / R are blocked by the same pair.
            k += 1 + int(np.floor((keep - d) / (self.hand_reach * self.step) - 1e-9))
        return free

    def hand_free(self, g, y) -> SweepResult:
        """Whether the hand alone is free somewhere on the fine grid, with the margin the fast
        hand sweep keeps: the first free pose met as the result's one arc, or, with none,
        what is in the way (the sweep's words)."""
        B, gik = self.B, self.gik
        hs, margin = gik.hand_sweep, gik.options.collision_margin
        g, y = np.asarray(g, float), np.asarray(y, float)
        basis = perpendicular_basis(y)
        for slide in self.slides:
            for sign in (1,) if hs.symmetric else (1, -1):
                grid = Grid.product((sign,), self.psi, slide[None])
                todo = B.table_gaps(*B.hand_poses(g, y, grid)) >= margin
                free = np.flatnonzero(self._scan(g, y, sign, slide, todo, basis, margin, first=True))
                if len(free):
                    e1, e2 = basis
                    psi = float(self.psi[free[0]])
                    arc = ApproachArc(int(sign), psi, self.step / 2, np.cos(psi) * e1 + np.sin(psi) * e2,
                                      (float(slide[0]), float(slide[1])))  # fmt: skip
                    return SweepResult((arc,), ())
        return SweepResult((), hs.blockers(g, y, ()))


def _elevation_is_swivel(B) -> bool:
    """Whether a 7-joint arm's elbow elevation (by its own shoulder, elbow and wrist frames)
    is the closed form's swivel angle, at random hand poses: then the elevation term of a
    posture's cost is known before it is solved."""
    from .elbow import elevations

    rng = np.random.default_rng(2)
    X = np.tile(np.eye(4), (64, 1, 1))
    q = rng.uniform(B.ik.lower, B.ik.upper, (64, B.ik.chain.n))
    X = B.ik.chain.fk(q)
    sw = rng.uniform(-np.pi, np.pi, (64, 1))
    b = B.ik.solve(X, swivel=sw)
    n, k = np.nonzero(b.valid)
    if len(n) < 8:
        return False
    S, E, W = B.points(b.q[n, k])
    d = np.angle(np.exp(1j * (elevations(S, E, W) - sw[n, 0])))
    return bool(np.nanmax(np.abs(d)) < 1e-6)


def _subset(br, pick):
    from dataclasses import replace

    sw = None if br.swivel is None else br.swivel[pick]
    return replace(br, q=br.q[pick], cost=br.cost[pick], pose=br.pose[pick], kind=br.kind[pick], swivel=sw)
