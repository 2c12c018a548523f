"""The grasp IK on closed-form branches, for arms whose joint axes have a closed form.

A couple fixes the grasp centre g and the closing axis +-y; the hand's rotation psi about
y, the point of the pad face the couple's line crosses (a, t) and, for a 7-joint arm, the
elbow's swivel angle (or the given joint's angle: the Panda) are free. Every hand pose of a
grid over them is solved at once by the arm's closed form (:mod:`~drake_grasp.analytic_ik`),
all branches; those within the joint limits are scored by what the ranking will say of them
after the IK (theta_6 and the elevation difference for the posture's own wrist, or
elbow-down for an arm whose geometry fixes the elevation; where the line crosses the pad
face costs nothing), exactly, since each
branch gives its own wrist. The
branches are then checked best first, by Drake's forward kinematics, the joint limits and
the station's distance query, until one passes; a local refinement of that branch follows
(:mod:`~drake_grasp.grasp_refine`, which drives it from its verified start). The grid goes
from the declared pinch point to the rest of the pad face only when the first finds nothing.

Frames: W world, H the hand frame, B the hand's body, A the pad-face frame (closing,
approach, third axes at the pinch point), T the body frame at the shoulder.
"""

from __future__ import annotations

import numpy as np
from pydrake.geometry import Box

from . import criteria
from .analytic_ik import AnalyticIK, Chain, ClosedForm
from .closed_forms import _cross
from .elbow import elevations
from .grasp_geometry import ArmPoints, BlockedHands, Branches, DeepPostures, Grid, LinkReach, _turns
from .grasp_hand import HandFree
from .grasp_refine import BranchRefinement
from .hand import ApproachArc
from .hand_shape import perpendicular_basis

SWIVEL_STEP_DEG = 15.0
SWIVEL_OFFSETS_DEG = (-30.0, -15.0, 0.0, 15.0, 30.0)  # about the human-predicted elbow (7 joints)
UNDEFINED = 1e6  # the cost of a posture whose elbow elevation is undefined
NEAR_MISS = 0.004  # [m] below the collision margin: SNOPT may clear it within its tolerances
DEEP_BLOCK = 256  # branches per block whose deep postures are ruled out at once
LIMIT_SLACK = 0.25  # [rad] a branch this near the joint limits is tried at other pad-face points
# The verified branch at the pinch point costs more than this times the least-cost branch there,
# plus the slack: collisions forced it, and the rest of the pad face is searched below its cost.
COLLISION_LIMITED, COLLISION_SLACK = 2.0, 0.5


class GraspBranches(HandFree, BranchRefinement):
    """The closed-form grasp IK of one :class:`~drake_grasp.ik.GraspIK` (its station, human
    model, options and hand sweep). :meth:`build` returns None for an arm without a closed
    form of its hand frame."""

    def __init__(self, gik, analytic: AnalyticIK, points: ArmPoints):
        self.gik = gik
        st = gik.station
        o = gik.options
        self.ik, self.points = analytic, points
        self.prune = True  # rule out postures by the depth of a colliding one (the reach bound)
        self.srs = analytic.form is ClosedForm.SRS
        self.free = analytic.form.free  # a 7-joint arm's free angle (swivel, or a given joint's)
        self.given = analytic.form is ClosedForm.GIVEN_JOINT
        self.given_joint = (0 if analytic._solver.first else analytic.chain.n - 1) if self.given else None
        self.wrist_col = int(np.flatnonzero(st.q_index == st.wrist_index)[0])
        a, c = gik.a_H, gik.c_H
        c = c - (c @ a) * a
        c = c / np.linalg.norm(c)
        self.R_HA = np.column_stack([a, c, _cross(a, c)])  # (closing, approach, third) in H
        self.p_HP = gik.p_HP
        hs = gik.hand_sweep
        self.X_HL = hs.X_HL
        self.R_HL, self.p_HL = self.X_HL.rotation().matrix(), self.X_HL.translation()
        self.pinch = hs.pad_face.samples()[0]
        self.slides = hs.pad_face.samples()
        self.w6 = 1.0 / np.radians(o.wrist_scale_deg) ** 2
        # An arm whose geometry fixes the elevation (0 or 180 deg) is ranked by elbow-down in
        # place of the difference (criteria/elbow_down.py): its cost's elbow term is that one.
        self.fixed = st.elbow_plane is not None
        elbow_deg = criteria.get("elbow_down").scale if self.fixed else o.elbow_scale_deg
        self.w_elbow = 1.0 / np.radians(elbow_deg) ** 2
        self.psi = np.radians(np.arange(0.0, 360.0, o.psi_step_deg))
        self.step = np.radians(o.psi_step_deg)
        inspector = st.scene_graph.model_inspector()
        self.hand_ids = {
            gid
            for b in st.plant.GetBodiesWeldedTo(gik.hand.body())
            for gid in inspector.GetGeometries(st.plant.GetBodyFrameIdOrThrow(b.index()))
        }
        self.scene_ids = set(inspector.GetGeometries(inspector.world_frame_id()))
        # The hull points of the hand's geometry in H, and the farthest of them from H's origin
        # (a millimetre covers a primitive's, as LinkReach's).
        self.p_H_hull = hs._points_B @ self.R_HL.T + self.p_HL
        self.hand_radius = float(np.linalg.norm(self.p_H_hull, axis=1).max()) + 0.001
        self._query = (
            st.scene_graph.get_query_output_port(),
            st.scene_graph.GetMyContextFromRoot(st.context),
        )
        self._refiner = None
        self._pulled = None  # the refiner with the pad-face pull (second starts)
        self.reach = LinkReach(st, points)
        self.table = None  # (lo, hi) corners of the (lowered) table box [m]
        for name, X_WG, shape, _ in st.environment:
            if name == "table" and isinstance(shape, Box):
                half = 0.5 * np.array([shape.width(), shape.depth(), shape.height()])
                self.table = (X_WG.translation() - half, X_WG.translation() + half)

    @classmethod
    def build(cls, gik) -> GraspBranches | None:
        st = gik.station
        chain = Chain.from_station(st, st.robot.hand_frame)
        if chain is None:
            return None
        idx = st.q_index
        reference = st.home_q.copy()
        reference[np.flatnonzero(idx == st.wrist_index)] = 0.0  # theta_6's turn nearest zero
        analytic = AnalyticIK(chain, st.q_lower[idx], st.q_upper[idx], reference=reference)
        if analytic.form is None:
            return None
        try:
            points = ArmPoints(st)
        except ValueError:
            return None
        return cls(gik, analytic, points)

    # -- hand poses ------------------------------------------------------------------------
    def hand_poses(self, g, y, grid: Grid, tilt=None, off=None) -> tuple:
        """Rotations (N, 3, 3) and positions (N, 3) of H in W: the closing axis along
        sign * y, the approach at psi from :func:`~drake_grasp.hand_shape.perpendicular_basis`,
        and the couple's line through g crossing the pad face at (a, t). ``tilt`` (N, 2)
        [rad] turns each hand about g by those small angles about e1 and e2 (the closing
        axis leaves y by their norm); ``off`` (N,) [m] moves the line off midway between the
        pads, along the closing axis."""
        e1, e2 = perpendicular_basis(y)
        close = grid.sign[:, None] * y
        cos, sin = np.cos(grid.psi)[:, None], np.sin(grid.psi)[:, None]
        approach = cos * e1 + sin * e2
        third = _cross(close, approach)
        M = np.stack([close, approach, third], axis=-1)  # (N, 3, 3): columns in W
        if tilt is not None:
            M = _turns(tilt[:, :1] * e1 + tilt[:, 1:2] * e2) @ M
        R = M @ self.R_HA.T
        p_HQ = self.p_HP + grid.slide @ self.R_HA[:, 1:].T
        if off is not None:
            p_HQ = p_HQ + off[:, None] * self.R_HA[:, 0]
        return R, g - np.einsum("nij,nj->ni", R, p_HQ)

    def table_gaps(self, R_WH, p_WH) -> np.ndarray:
        """Height above the (lowered) table of the hand's lowest point at each pose [m]."""
        return self.gik.hand_sweep.table_gaps(R_WH @ self.R_HL, p_WH + R_WH @ self.p_HL)[0]

    # -- branches --------------------------------------------------------------------------
    def branches(self, g, y, grid: Grid, swivel=None, *, clear_only: bool = False) -> Branches:
        """Every branch within the joint limits of every hand pose of the grid, scored.

        ``swivel`` (N, K) [rad]: a 7-joint arm's free angles per pose (default: the
        human-predicted elbow and ``SWIVEL_OFFSETS_DEG`` about it for a swivel angle, every
        ``SWIVEL_STEP_DEG`` within its limits for a given joint's angle). ``clear_only``: only the
        poses whose hand clears the table by the margin are solved (no posture of the others
        can pass); ``pose`` still numbers the grid's poses."""
        gik = self.gik
        R, p = self.hand_poses(g, y, grid)
        solved = np.arange(len(grid))
        if clear_only:
            solved = np.flatnonzero(self.table_gaps(R, p) >= gik.options.collision_margin)
        sw_in = None if swivel is None else swivel[solved]
        pose, cost, q, which, sw, b = self.branches_at(R[solved], p[solved], grid.slide[solved], sw_in)
        near = solved[np.flatnonzero((b.exact & (b.excess <= LIMIT_SLACK)).any(-1))]
        return Branches(q, cost, solved[pose], which % 8, sw, int(b.exact.sum()), R, p, near, len(solved))

    def cost_bounds(self, couples) -> tuple:
        """``(least, bound, clear, by_rotation)``: for each couple (g, y) of ``couples``, the
        least :meth:`cost` on the grid below, a lower bound of the cost over every
        hand pose that holds it (both signs, every rotation, the whole pad face), collisions
        aside (inf: no posture within the joint limits anywhere near the grid): the search's
        bound of the IK's part of the score (docs/method.md, "The search").

        The cost is evaluated on a grid (both signs, every ``psi_step_deg``, the pad face's
        3 x 3 points through the declared pinch point; poses whose hand meets the table are left
        out); the bound is its least
        value less the grid's error there: along each of the three axes, how far the
        parabola through a sample and its two neighbours dips below it between them (where a
        neighbour has no posture, the slope to the other, one step on)."""
        if not len(couples):
            return np.zeros(0), np.zeros(0), np.zeros(0, bool), np.zeros((0, 2, len(self.psi)))
        f = self.gik.pad_face
        # Through the declared pinch point (the middle when it lies on an edge), so that the
        # grid holds what the fast grid starts from.
        a, t = (
            np.array([lo, x if lo + 1e-6 < x < hi - 1e-6 else 0.5 * (lo + hi), hi])
            for (lo, hi), x in zip((f.approach, f.third), self.pinch, strict=True)
        )
        slides = np.array([(x, z) for x in a for z in t])
        grid = Grid.product((1, -1), self.psi, slides)
        poses = [self.hand_poses(np.asarray(g, float), np.asarray(y, float), grid) for g, y in couples]
        R = np.concatenate([r for r, _ in poses])
        p = np.concatenate([v for _, v in poses])
        clear = np.flatnonzero(self.table_gaps(R, p) >= self.gik.options.collision_margin)
        R, p, slides = R[clear], p[clear], np.tile(grid.slide, (len(couples), 1))[clear]
        pose, cost = self.branches_at(R, p, slides, self.fine_angles(R, p))[:2]
        least = np.full(len(couples) * len(grid), np.inf)
        np.minimum.at(least, clear[pose], np.where(cost < UNDEFINED, cost, np.inf))
        c = least.reshape(len(couples), 2, len(self.psi), 3, 3)
        drop = _dip(c, axis=2, circular=True) + _dip(c, axis=3, x=a) + _dip(c, axis=4, x=t)
        flat = len(couples), -1
        clear_any = np.bincount(clear // len(grid), minlength=len(couples)) > 0
        low = np.where(np.isfinite(c), np.maximum(c - drop, 0.0), np.inf)
        return c.reshape(flat).min(axis=1), low.reshape(flat).min(axis=1), clear_any, low.min(axis=(3, 4))

    def fine_angles(self, R, p):
        """A 7-joint arm's free angles on the fine grid at hand poses (R, p): (N, K) swivel
        angles (about the human-predicted elbow and its mirror, finely, and all round
        coarsely), or (K,) a given joint's angles; None for a 6-joint arm."""
        from .grasp_exhaustive import GIVEN_STEP_DEG, SWIVEL_COARSE_DEG, SWIVEL_FINE_DEG

        if not self.free:
            return None
        if not self.srs:
            return self.given_angles(GIVEN_STEP_DEG)
        gik = self.gik
        p_WR = R @ self.ik._solver.w0_T + p
        gamma = np.nan_to_num(gik.human.elevations(gik.X_BW.multiply(p_WR.T).T))
        fine = np.radians(SWIVEL_FINE_DEG)
        coarse = np.broadcast_to(np.radians(SWIVEL_COARSE_DEG), (len(gamma), len(SWIVEL_COARSE_DEG)))
        return np.angle(np.exp(1j * np.hstack([gamma[:, None] + fine, -gamma[:, None] + fine, coarse])))

    def branches_at(self, R, p, slides, swivel=None) -> tuple:
        """``(pose, cost, q, which, swivel, valid)`` of every branch within the joint limits
        of the hand poses (R, p) whose couple's line crosses the pad face at ``slides``."""
        gik = self.gik
        X = np.zeros((len(R), 4, 4))
        X[:, :3, :3], X[:, :3, 3], X[:, 3, 3] = R, p, 1.0
        if swivel is None and self.srs:
            p_WR = R @ self.ik._solver.w0_T + p  # the wrist centre, fixed by the hand pose
            gamma = gik.human.elevations(gik.X_BW.multiply(p_WR.T).T)
            swivel = np.nan_to_num(gamma)[:, None] + np.radians(SWIVEL_OFFSETS_DEG)
        elif swivel is None and self.free:
            swivel = self.given_angles(SWIVEL_STEP_DEG)
        b = self.ik.solve(X, swivel=swivel)
        gik.counts["poses"] += len(X)
        gik.counts["solves"] += len(X) * (1 if swivel is None else np.shape(swivel)[-1])
        pose, which = np.nonzero(b.valid)
        q = b.q[pose, which]
        sw = None if b.swivel is None else np.broadcast_to(b.swivel, b.valid.shape)[pose, which]
        return pose, self.cost(q), q, which, sw, b

    def given_angles(self, step_deg: float) -> np.ndarray:
        """A given joint's angles (``ClosedForm.GIVEN_JOINT``) every ``step_deg`` within its
        limits, 0 among them [rad]."""
        lo, hi = self.ik.lower[self.given_joint], self.ik.upper[self.given_joint]
        step = np.radians(step_deg)
        return np.arange(np.ceil(lo / step), np.floor(hi / step) + 1) * step

    def cost(self, q: np.ndarray) -> np.ndarray:
        """What the ranking will say of postures q (M, n) after the IK, its own terms at the
        IK's scales: ``(theta_6 / wrist_scale)^2 + (difference / elbow_scale)^2``, the
        difference between the human-predicted elevation for the posture's own wrist and the
        posture's elbow elevation (both unsigned, as ranked); for an arm whose geometry fixes
        the elevation, ``(elevation / elbow_down scale)^2`` in its place. Where the couple's
        line crosses the pad face is free (no term: the SNOPT program's pull toward the pinch
        point would trade score for it). A posture whose elevation is undefined costs
        ``UNDEFINED`` (the planner would reject it)."""
        r = self.residuals(q)
        return np.where(np.isfinite(r[:, 1]), (np.nan_to_num(r) ** 2).sum(1), UNDEFINED)

    def residuals(self, q: np.ndarray) -> np.ndarray:
        """The cost's terms before squaring (M, 2): theta_6 and the elbow's term (the
        elevation difference, or the elevation itself for a fixed-elevation arm), each over
        its scale (NaN where the elevation is undefined)."""
        gik = self.gik
        r = np.empty((len(q), 2))
        r[:, 0] = np.sqrt(self.w6) * q[:, self.wrist_col]
        if len(q):
            p_WS, p_WE, p_WR = self.points(q)
            with np.errstate(invalid="ignore", divide="ignore"):
                robot = np.abs(elevations(p_WS, p_WE, p_WR))
                if self.fixed:
                    r[:, 1] = np.sqrt(self.w_elbow) * robot
                else:
                    gamma = gik.human.elevations(gik.X_BW.multiply(p_WR.T).T)
                    r[:, 1] = np.sqrt(self.w_elbow) * (np.abs(gamma) - robot)
        return r

    # -- one couple ------------------------------------------------------------------------
    def solve(self, g, y, *, pulled: bool = False, ceiling: float = np.inf):
        """The least-cost verified branch of the couple (g, y), refined, as an
        :class:`~drake_grasp.ik.IKSolution` (``pulled``: the refinement's second start too,
        :meth:`refine`; ``ceiling``: only branches whose cost could be refined below it,
        :func:`near`, are looked at: the search's incumbent less the couple's known criteria).

        First the declared pinch point at every rotation and both signs (hand poses whose
        hand meets the table are not solved). The rest of the pad face follows when no branch
        passes (at the rotations where a branch came within ``LIMIT_SLACK`` of the joint
        limits or the hand met the table: a pad-face point moves the hand by centimetres at
        most), or when the branch that passed costs far more than the least-cost one
        (``COLLISION_LIMITED``: collisions forced it; at every rotation, below its cost). The
        least-cost branch that passed is refined (:meth:`refine`). When none passes, the
        least-cost branch that missed the margin by at most ``NEAR_MISS`` is given to the
        SNOPT program with the distance constraint (``rescue``)."""
        o = self.gik.options
        g, y = np.asarray(g, float), np.asarray(y, float)
        work = {"batches": 0, "fk": 0, "snopt": 0}
        tally = {"exact": 0, "within": 0, "clear": 0}
        pinch = Grid.product((1, -1), self.psi, self.slides[:1])
        limit = near(ceiling)
        br, found, first, miss, held = self._stage(g, y, pinch, limit, work, tally)
        rest = None
        if len(self.slides) > 1:
            if found is None:
                blocked = np.flatnonzero(self.table_gaps(br.R, br.p) < o.collision_margin)
                rest = np.union1d(br.near, blocked)
            elif found[0] > COLLISION_LIMITED * br.cost.min() + COLLISION_SLACK:
                rest = np.arange(len(pinch))
        if rest is not None and len(rest):
            m = len(self.slides) - 1
            grid = Grid(np.repeat(pinch.sign[rest], m), np.repeat(pinch.psi[rest], m),
                        np.tile(self.slides[1:], (len(rest), 1)))  # fmt: skip
            below = limit if found is None else min(limit, found[0])
            _, better, first2, miss2, held2 = self._stage(g, y, grid, below, work, tally)
            found = better or found
            if held is None or (held2 is not None and held2[0] < held[0]):
                held = held2
            first = first or first2
            if miss is None or (miss2 is not None and miss2[0] < miss[0]):
                miss = miss2
        if o.refine and held is not None and (found is None or held[0] < found[0]):
            # The least-cost branch failed only because the arm cannot follow the hand backing
            # off from it; its refinement, verified again, often can (the refined posture
            # moves the joint off its limit), and the branch that passed costs more.
            q, check, cost = self.refine(g, y, held[1], held[2], work, local=o.local_search, pulled=pulled)
            if check.ok and (found is None or cost < found[0]):
                return self._solution(True, q, "", check, held[1].sign, work)
        if found is not None:
            _, start, check = found
            q = start.q.copy()
            if o.refine:
                q, check, _ = self.refine(g, y, start, check, work, local=o.local_search, pulled=pulled)
            if o.polish:
                q, check = self._polish(g, y, start.sign, start.psi, q, start.slide, check, work)
            return self._solution(True, q, "", check, start.sign, work)
        if o.rescue and miss is not None and miss[0] < limit:
            start = miss[1]
            polished = self._polish(
                g, y, start.sign, start.psi, start.q, start.slide, None, work, collisions=True
            )
            if polished[1] is not None:
                return self._solution(True, polished[0], "", polished[1], start.sign, work)
        why = self._reason(first, tally, work)
        if np.isfinite(ceiling):
            why += "; only postures that could beat the best score were checked"
        return self._solution(False, None, why, first, 0, work)

    def _stage(self, g, y, grid: Grid, ceiling: float, work: dict, tally: dict) -> tuple:
        """One grid of hand poses: ``(branches, found, first, miss, held)`` with ``found`` the
        least-cost verified branch below ``ceiling`` as ``(cost, Start, verification)`` (or
        None), ``first`` the first verification made, ``miss`` ``(cost, Start)`` of the
        least-cost near miss, ``held`` ``(cost, Start, verification)`` of a cheaper branch
        that failed only because the arm cannot follow the hand backing off (or None)."""
        br = self.branches(g, y, grid, clear_only=True)
        work["batches"] += 1
        tally["exact"] += br.exact
        tally["within"] += len(br.q)
        tally["clear"] += br.solved
        i, check, j, h = self._first_verified(g, y, br, self.gik.options.branch_checks, work, ceiling=ceiling)
        found = None if i is None else (float(br.cost[i]), self.start(br, grid, i), check)
        miss = None if j is None else (float(br.cost[j]), self.start(br, grid, j))
        held = None if h is None else (float(br.cost[h[0]]), self.start(br, grid, h[0]), h[1])
        return br, found, check, miss, held

    def _reason(self, first, tally: dict, work: dict) -> str:
        """Why no posture of the couple passed, in words."""
        every = f"both signs, every {np.degrees(self.step):g} deg about its axis"
        if first is not None:
            return (
                f"no verified posture: none of the {work['fk']} best of {tally['within']} closed-form "
                f"postures within the joint limits passes; the best: {first.reason}"
            )
        if not tally["clear"]:
            poses = 2 * len(self.psi)
            return f"no verified posture: the hand meets the table margin at all {poses} poses ({every})"
        if tally["exact"]:
            return (
                f"joint limits: all {tally['exact']} closed-form postures that hold the couple where the "
                f"hand clears the table ({every}) are outside the joint limits"
            )
        return (
            f"unreachable: no arm posture holds the couple at {tally['clear']} hand poses clear of the table"
        )

    @staticmethod
    def _solution(feasible, q, reason, check, sign, work):
        from .ik import IKSolution

        fk, snopt, batches = work["fk"], work["snopt"], work["batches"]
        return IKSolution(feasible, q, reason, check, fk, snopt, sign, fk, batches, "closed form")

    def _polish(self, g, y, sign: int, psi: float, q, slide, check, work: dict, *, collisions=False) -> tuple:
        """SNOPT from a branch, as the SNOPT path's elbow rounds: the grasp program with the
        elbow target for the posture's own wrist, re-targeted up to ``elbow_rounds`` times,
        the approach within a grid step of the branch's rotation (and the distance
        constraint when ``collisions``). Returns ``(q, verification)`` of the verified
        posture of least :meth:`cost` met, the branch's own when ``check`` (its
        verification) is given; ``(None, None)`` when nothing was verified."""
        gik, o = self.gik, self.gik.options
        e1, e2 = perpendicular_basis(y)
        arc = ApproachArc(sign, psi, self.step, np.cos(psi) * e1 + np.sin(psi) * e2, tuple(self.pinch))
        best = (self.cost(q[None])[0] if check else np.inf, q, check)
        q_full = gik.station.q_full(q)
        target = None
        for _ in range(o.elbow_rounds):
            if (target := gik.elbow_round(q_full, target)) is None:
                break
            work["snopt"] += 1
            ok, q_full, _ = gik._solve(g, y, arc, target, q_full, collisions=collisions)
            if not ok:
                break
            named = gik.station.q_named(q_full)
            cost = self.cost(named[None])[0]
            if cost < best[0]:
                work["fk"] += 1
                check1 = gik.verify(q_full, g, y)
                if check1.ok:
                    best = (cost, named, check1)
        return (None, None) if best[2] is None else (best[1].copy(), best[2])

    def _first_verified(
        self, g, y, br: Branches, max_checks: int | None, work: dict, ceiling=np.inf, hand_id=None
    ) -> tuple:
        """``(i, verification, miss, held)``: the least-cost branch that passes
        :meth:`GraspIK.verify` (at most ``max_checks`` distance queries, None: all) and its
        verification, or ``(None, verification of the first checked or None, miss, held)``
        when none passes; ``miss`` is the least-cost branch checked that missed the collision
        margin by at most ``NEAR_MISS`` and nothing else (or None), ``held`` ``(branch,
        verification)`` of the least-cost one checked that failed only because the arm cannot
        follow the hand backing off (``Verification.follow_lost``; or None).

        Branches are taken by cost, each first by one distance query (:meth:`_shortfall`),
        verified only when that is clear. Not checked: hand poses whose hand is closer to
        the table than the margin, the other branches of a hand pose whose hand met the
        scene, postures nearer to a colliding one than its depth (see :class:`LinkReach`),
        and branches that cost ``ceiling`` or more. Checked last: branches with a joint
        inside the table. ``hand_id`` (M,) numbers each branch's hand pose for the hand check
        (default ``br.pose``: rows of one hand pose at several swivel angles share it)."""
        gik = self.gik
        if not len(br.q):
            return None, None, None, None
        miss = held = None
        blocked = set()
        hand_id = br.pose if hand_id is None else hand_id
        # The table gap once per hand pose (rows of one hand pose at several free angles
        # share it).
        _, rep, inv = np.unique(hand_id, return_index=True, return_inverse=True)
        R_u, p_u = br.R[br.pose[rep]], br.p[br.pose[rep]]
        clear = self.table_gaps(R_u, p_u) >= gik.options.collision_margin
        first, checks = None, 0
        keep = clear[inv] & (br.cost < ceiling)
        order = np.argsort(br.cost, kind="stable")
        order = order[keep[order]]
        order = order[np.argsort(self._in_table(br.q[order]), kind="stable")]
        deep = DeepPostures(self.reach.ok and self.prune)
        hands = BlockedHands(self.hand_radius, self.prune)
        # Taken in blocks: each block's postures ruled out by the deep postures and blocked
        # hands at once.
        for b in range(0, len(order), DEEP_BLOCK):
            block = order[b : b + DEEP_BLOCK]
            R_b, p_b = br.R[br.pose[block]], br.p[br.pose[block]]
            ruled = deep.rules_out(br.q[block]) | hands.rules_out(R_b, p_b)
            for j, i in enumerate(block.tolist()):
                if max_checks is not None and checks >= max_checks:
                    return None, first, miss, held
                k = int(hand_id[i])
                if k in blocked or ruled[j]:
                    continue
                checks += 1
                q_full = gik.station.q_full(br.q[i])
                short, hand, weights = self._shortfall(q_full)
                if short > 0.0 and deep.add(br.q[i], weights, short):
                    ruled |= deep.rules_out(br.q[block], last=True)
                if short > 0.0 and hand and hands.add(br.R[br.pose[i]], br.p[br.pose[i]], short):
                    ruled |= hands.rules_out(R_b, p_b, last=True)
                if short <= 0.0 or first is None:
                    work["fk"] += 1
                    check = gik.verify(q_full, g, y)
                    if check.ok:
                        return i, check, None, held
                    if check.follow_lost is not None and held is None:
                        held = (i, check)
                    if first is None or (check.clear and not first.clear):
                        first = check  # a clear posture's reason (its hand cannot back off) says more
                if miss is None and 0.0 < short <= NEAR_MISS:
                    miss = i
                if hand:
                    blocked.add(k)
        return None, first, miss, held

    def _shortfall(self, q_full) -> tuple:
        """``(short, hand, weights)``: by how much [m] the closest checked pair at the posture
        misses the collision margin the verification keeps (0 when it keeps it), whether that
        pair is the hand against the scene, and that pair's :class:`LinkReach` weights. One
        distance query, no names: the cheap check before :meth:`GraspIK.verify`."""
        o = self.gik.options
        keep = o.collision_margin - o.verify_distance_slack
        self.gik.station.set_q(q_full)
        self.gik.counts["distance_queries"] += 1
        port, ctx = self._query
        st = self.gik.station
        objects, offset = st.object_geometry_ids, st.object_offset  # the station's measure
        pairs = port.Eval(ctx).ComputeSignedDistancePairwiseClosestPoints(keep + max(0.0, -offset))
        close = [(d.distance + (offset if d.id_A in objects or d.id_B in objects else 0.0), d) for d in pairs]
        close = [(dist, d) for dist, d in close if dist < keep]
        if not close:
            return 0.0, False, None
        dist, d = min(close, key=lambda x: x[0])
        ids = {d.id_A, d.id_B}
        hand = bool(ids & self.hand_ids and ids & self.scene_ids)
        return keep - dist, hand, self.reach.pair(d.id_A, d.id_B)

    def _in_table(self, q: np.ndarray) -> np.ndarray:
        """Whether some joint's axis point lies inside the table box, per posture (M,)."""
        if self.table is None or not len(q):
            return np.zeros(len(q), bool)
        lo, hi = self.table
        p = self.points.joints(q)[:, 1:]
        return ((p >= lo) & (p <= hi)).all(-1).any(-1)


def _dip(c: np.ndarray, axis: int, circular: bool = False, x=None) -> np.ndarray:
    """How far below each sample of ``c`` (couples first) the cost may dip between it and
    its neighbours along ``axis`` (>= 0; 0 at inf samples): the parabola through the sample
    and its two neighbours, at its least within their span. Where a neighbour has no posture
    (inf), the couple's steepest step between neighbouring samples along the axis, one step
    on (with none, the whole sample). At the grid's ends (not ``circular``) the span is the
    inner neighbour's, whose parabola covers it. ``x``: the samples' coordinates along a
    non-circular axis (default: evenly spaced); a circular one is evenly spaced."""
    c = np.moveaxis(c, axis, -1)
    n = c.shape[-1]
    if circular:
        left, right = np.roll(c, 1, -1), np.roll(c, -1, -1)
        hl = hr = np.ones(n)
    else:
        x = np.arange(n, dtype=float) if x is None else np.asarray(x, float)
        end = np.full((*c.shape[:-1], 1), np.nan)  # beyond the grid: nothing to cover
        left = np.concatenate([end, c[..., :-1]], -1)
        right = np.concatenate([c[..., 1:], end], -1)
        gaps = np.maximum(np.diff(x), 1e-12)
        hl, hr = np.concatenate([[1.0], gaps]), np.concatenate([gaps, [1.0]])
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
        step = np.abs(right - c)
        step = np.where(np.isfinite(step), step, -np.inf).reshape(len(c), -1).max(1)
        steepest = np.where(np.isfinite(step), step, np.inf).reshape((-1,) + (1,) * (c.ndim - 1))
        # The parabola through (-hl, left), (0, c), (hr, right): c + b u + a2 u^2.
        s1, s2 = (c - left) / hl, (right - c) / hr
        a2 = (s2 - s1) / (hl + hr)
        b = s1 + a2 * hl
        u = -b / (2 * a2)
        vertex = np.where((a2 > 0) & (u >= -hl) & (u <= hr), b**2 / (4 * a2), 0.0)
        fl, fr = np.isfinite(left), np.isfinite(right)
        edge = np.isnan(left) | np.isnan(right)
        inner = np.where(np.isnan(left), right, left)
        dip = np.where(fl & fr, vertex, np.minimum(c, steepest))
        dip = np.where(edge, np.where(np.isfinite(inner), 0.0, np.minimum(c, steepest)), dip)
    dip = np.where(np.isfinite(c), np.nan_to_num(dip, nan=0.0, posinf=0.0), 0.0)
    return np.moveaxis(dip, -1, axis)


def near(cost: float) -> float:
    """Costs this close to ``cost`` are worth a refinement of their own (the refinement lowers
    a grid posture's cost by up to a few tenths of it)."""
    return 1.2 * cost + 0.01
