"""The grasp IK on closed-form branches, for arms whose joint axes have a closed form.

A couple fixes the grasp centre g and the closing axis +-y; the hand's rotation psi about
y, the point of the pad face the couple's line crosses (a, t) and, for a 7-joint arm, the
elbow's swivel angle are free. Every hand pose of a grid over them is solved at once by the
arm's closed form (:mod:`~drake_grasp.analytic_ik`), all branches; those within the joint
limits are scored by the costs the per-candidate SNOPT program minimises (theta_6, the
elbow toward the human-predicted elbow for the posture's own wrist, the pad-face point
toward the declared pinch point), exactly, since each branch gives its own wrist. The
branches are then checked best first, by Drake's forward kinematics, the joint limits and
the station's distance query, until one passes; a 1-D refinement of psi (and of the
swivel) on that branch follows. The grid goes from the declared pinch point to the rest of
the pad face only when the first finds nothing.

Frames: W world, H the hand frame, B the hand's body, A the pad-face frame (closing,
approach, third axes at the pinch point), T the body frame at the shoulder.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.geometry import Box
from pydrake.multibody.tree import RevoluteJoint

from .analytic_ik import AnalyticIK, Chain, ClosedForm, _cross
from .elbow import elevations
from .hand import ApproachArc, SweepResult, perpendicular_basis
from .subproblems import Axis, rotate, rotation

SWIVEL_STEP_DEG = 15.0
SWIVEL_OFFSETS_DEG = (-30.0, -15.0, 0.0, 15.0, 30.0)  # about the human-predicted elbow (7 joints)
UNDEFINED = 1e6  # the cost of a posture whose elbow elevation is undefined
NEAR_MISS = 0.004  # [m] below the collision margin: SNOPT may clear it within its tolerances
LIMIT_SLACK = 0.25  # [rad] a branch this near the joint limits is tried at other pad-face points


def _turns(w: np.ndarray) -> np.ndarray:
    """Rotation matrices (N, 3, 3) of the rotation vectors w (N, 3) (Rodrigues)."""
    th = np.sqrt((w * w).sum(1))
    k = w / np.where(th > 0, th, 1.0)[:, None]
    K = np.zeros((len(w), 3, 3))
    K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -k[:, 2], k[:, 1], -k[:, 0]
    K -= np.swapaxes(K, 1, 2)
    s, c = np.sin(th)[:, None, None], (1.0 - np.cos(th))[:, None, None]
    return np.eye(3) + s * K + c * (K @ K)


class ArmPoints:
    """Shoulder, elbow and wrist centres as products of exponentials of the joints that move
    them, batched over postures (joint angles in the robot's joint order)."""

    def __init__(self, station):
        plant, r = station.plant, station.robot
        ctx = plant.CreateDefaultContext()
        plant.SetPositions(ctx, np.zeros(plant.num_positions()))
        self.axes, self.r = [], []
        for name in r.joint_names:
            joint = plant.GetJointByName(name)
            if not isinstance(joint, RevoluteJoint):
                raise ValueError(f"joint {name!r} is not revolute")
            X_WF = joint.frame_on_parent().CalcPoseInWorld(ctx)
            self.axes.append(Axis(X_WF.rotation().multiply(joint.revolute_axis())))
            self.r.append(X_WF.translation())
        self.frames, self.k, self.p0 = [], [], []
        for name in (r.shoulder_frame, r.elbow_frame, r.wrist_frame):
            frame = station.frame(name)
            body = frame.body().index()
            movers = [
                i
                for i, n in enumerate(r.joint_names)
                if body in plant.GetBodiesKinematicallyAffectedBy([plant.GetJointByName(n).index()])
            ]
            if movers != list(range(len(movers))):
                raise ValueError(f"frame {name!r} is not moved by a prefix of the joints")
            self.frames.append(frame)
            self.k.append(len(movers))
            self.p0.append(frame.CalcPoseInWorld(ctx).translation())
        rng = np.random.default_rng(1)
        for q in rng.uniform(-np.pi, np.pi, (3, len(r.joint_names))):
            full = np.zeros(plant.num_positions())
            full[station.q_index] = q
            plant.SetPositions(ctx, full)
            for frame, p in zip(self.frames, self(q[None]), strict=True):
                if np.abs(frame.CalcPoseInWorld(ctx).translation() - p[0]).max() > 1e-9:
                    raise ValueError(f"frame {frame.name()!r} does not follow the joints' exponentials")

    def joints(self, q: np.ndarray) -> np.ndarray:
        """Where each joint's axis point lies (M, n, 3) at postures q (M, n)."""
        M, n = q.shape
        out = np.empty((M, n, 3))
        R = np.broadcast_to(np.eye(3), (M, 3, 3))
        t = np.zeros((M, 3))
        for i in range(n):
            out[:, i] = R @ self.r[i] + t
            Ri = rotation(self.axes[i], q[:, i])
            t = np.einsum("mij,mj->mi", R, self.r[i] - Ri @ self.r[i]) + t
            R = R @ Ri
        return out

    def __call__(self, q: np.ndarray) -> tuple:
        """``(p_WS, p_WE, p_WR)``, each (M, 3), at postures q (M, n)."""
        out = []
        for k, p0 in zip(self.k, self.p0, strict=True):
            p = np.broadcast_to(p0, (len(q), 3))
            for i in reversed(range(k)):
                p = self.r[i] + rotate(self.axes[i], q[:, i], p - self.r[i])
            out.append(p)
        return tuple(out)


@dataclass(frozen=True)
class Branches:
    """The branches within the joint limits of a batch of hand poses, with their costs."""

    q: np.ndarray  # (M, n) joint angles, the robot's joint order [rad]
    cost: np.ndarray  # (M,) the SNOPT program's objective at q
    pose: np.ndarray  # (M,) index of the hand pose of each branch
    kind: np.ndarray  # (M,) which of the closed form's 8 sign choices (elbow up or down, ...)
    swivel: np.ndarray | None  # (M,) [rad], 7-joint arms
    exact: int  # branches that reach the pose (within the limits or not)
    R: np.ndarray  # (N, 3, 3) the hand poses, R_WH
    p: np.ndarray  # (N, 3) p_WH [m]
    near: np.ndarray  # hand poses with a branch within LIMIT_SLACK of the limits


@dataclass(frozen=True)
class Grid:
    """Hand poses: closing-axis sign, rotation psi [rad] and pad-face point (a, t) [m]."""

    sign: np.ndarray  # (N,)
    psi: np.ndarray  # (N,)
    slide: np.ndarray  # (N, 2)

    @classmethod
    def product(cls, signs, psi, slides) -> Grid:
        s, p, k = np.meshgrid(
            np.asarray(signs, float), np.asarray(psi, float), np.arange(len(slides)), indexing="ij"
        )
        return cls(s.ravel(), p.ravel(), np.asarray(slides, float)[k.ravel()])

    def __len__(self) -> int:
        return len(self.psi)


class GraspBranches:
    """The closed-form grasp IK of one :class:`~drake_grasp.ik.GraspIK` (its station, human
    model, options and hand sweep). :meth:`build` returns None for an arm without a closed
    form of its hand frame."""

    def __init__(self, gik, analytic: AnalyticIK, points: ArmPoints):
        self.gik = gik
        st = gik.station
        o = gik.options
        self.ik, self.points = analytic, points
        self.srs = analytic.form is ClosedForm.SRS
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
        self.w_elbow = 1.0 / np.radians(o.elbow_scale_deg) ** 2
        self.c_slide = 1.0 / o.slide_scale**2
        self.psi = np.radians(np.arange(0.0, 360.0, o.psi_step_deg))
        self.step = np.radians(o.psi_step_deg)
        inspector = st.scene_graph.model_inspector()
        self.hand_ids = {
            gid
            for b in st.plant.GetBodiesWeldedTo(gik.hand.body())
            for gid in inspector.GetGeometries(st.plant.GetBodyFrameIdOrThrow(b.index()))
        }
        self.scene_ids = set(inspector.GetGeometries(inspector.world_frame_id()))
        self._query = (
            st.scene_graph.get_query_output_port(),
            st.scene_graph.GetMyContextFromRoot(st.context),
        )
        self._refiner = None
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
        sign * y, the approach at psi from :func:`~drake_grasp.hand.perpendicular_basis`,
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
    def branches(self, g, y, grid: Grid, swivel=None) -> Branches:
        """Every branch within the joint limits of every hand pose of the grid, scored.

        ``swivel`` (N, K) [rad]: a 7-joint arm's swivel angles per pose (default: the
        human-predicted elbow and ``SWIVEL_OFFSETS_DEG`` about it)."""
        gik = self.gik
        R, p = self.hand_poses(g, y, grid)
        X = np.zeros((len(grid), 4, 4))
        X[:, :3, :3], X[:, :3, 3], X[:, 3, 3] = R, p, 1.0
        if self.srs and swivel is None:
            p_WR = R @ self.ik._solver.w0_T + p  # the wrist centre, fixed by the hand pose
            gamma = gik.human.elevations(gik.X_BW.multiply(p_WR.T).T)
            swivel = np.nan_to_num(gamma)[:, None] + np.radians(SWIVEL_OFFSETS_DEG)
        b = self.ik.solve(X, swivel=swivel)
        pose, which = np.nonzero(b.valid)
        q = b.q[pose, which]
        sw = None if b.swivel is None else np.broadcast_to(b.swivel, b.valid.shape)[pose, which]
        cost = self.cost(q, grid.slide[pose])
        near = np.flatnonzero((b.exact & (b.excess <= LIMIT_SLACK)).any(-1))
        return Branches(q, cost, pose, which % 8, sw, int(b.exact.sum()), R, p, near)

    def cost(self, q: np.ndarray, slide: np.ndarray) -> np.ndarray:
        """What the ranking will say of postures q (M, n) whose couple's line crosses the pad
        face at ``slide`` (M, 2): ``(theta_6 / wrist_scale)^2 + (difference /
        elbow_scale)^2``, the difference between the human-predicted elevation for the
        posture's own wrist and the posture's elbow elevation (both unsigned, as ranked),
        plus the SNOPT program's pad-face cost toward the pinch point. A posture whose
        elevation is undefined costs ``UNDEFINED`` (the planner would reject it)."""
        r = self.residuals(q, slide)
        return np.where(np.isfinite(r[:, 3]), (np.nan_to_num(r) ** 2).sum(1), UNDEFINED)

    def residuals(self, q: np.ndarray, slide: np.ndarray) -> np.ndarray:
        """The cost's terms before squaring (M, 4): theta_6, the pad-face point's two
        coordinates off the pinch point, and the elevation difference, each over its scale
        (NaN where the elevation is undefined)."""
        gik = self.gik
        r = np.empty((len(q), 4))
        r[:, 0] = np.sqrt(self.w6) * q[:, self.wrist_col]
        r[:, 1:3] = np.sqrt(self.c_slide) * (slide - self.pinch)
        if len(q):
            p_WS, p_WE, p_WR = self.points(q)
            with np.errstate(invalid="ignore", divide="ignore"):
                gamma = gik.human.elevations(gik.X_BW.multiply(p_WR.T).T)
                r[:, 3] = np.sqrt(self.w_elbow) * (np.abs(gamma) - np.abs(elevations(p_WS, p_WE, p_WR)))
        return r

    # -- one couple ------------------------------------------------------------------------
    def solve(self, g, y):
        """The least-cost verified branch of the couple (g, y), polished, as an
        :class:`~drake_grasp.ik.IKSolution`.

        First the declared pinch point at every rotation and both signs; when no branch
        passes, the rest of the pad face at the rotations where a branch came within
        ``LIMIT_SLACK`` of the joint limits (a pad-face point moves the hand by millimetres:
        it cannot bring a far-off branch within them). When none passes either, the
        least-cost branch that missed the margin by at most ``NEAR_MISS`` is given to the
        SNOPT program with the distance constraint, which may use the program's tolerances
        on the pad face and the closing axis to clear it."""
        o = self.gik.options
        g, y = np.asarray(g, float), np.asarray(y, float)
        work = {"batches": 0, "fk": 0, "snopt": 0}
        exact = within = 0
        first = miss = None  # the best-cost branch's verification; (cost, q, sign, psi, slide)
        grid, near = Grid.product((1, -1), self.psi, self.slides[:1]), None
        for stage in range(2):
            if stage == 1:
                if not len(near) or len(self.slides) < 2:
                    break
                m = len(self.slides) - 1
                grid = Grid(
                    np.repeat(grid.sign[near], m),
                    np.repeat(grid.psi[near], m),
                    np.tile(self.slides[1:], (len(near), 1)),
                )
            br = self.branches(g, y, grid)
            near = br.near
            work["batches"] += 1
            exact += br.exact
            within += len(br.q)
            i, check, j = self._first_verified(g, y, br, o.branch_checks, work)
            if j is not None and (miss is None or br.cost[j] < miss[0]):
                k = int(br.pose[j])
                miss = (br.cost[j], br.q[j], int(grid.sign[k]), float(grid.psi[k]), grid.slide[k])
            if i is not None:
                k = int(br.pose[i])
                q, sign = br.q[i].copy(), int(grid.sign[k])
                if o.refine:
                    q, check, _ = self.refine(g, y, self.start(br, grid, i), check, work)
                if o.polish:
                    q, check = self._polish(g, y, sign, float(grid.psi[k]), q, grid.slide[k], check, work)
                return self._solution(True, q, "", check, sign, work)
            first = first or check
        if o.rescue and miss is not None:
            found = self._polish(g, y, *miss[2:4], miss[1], miss[4], None, work, collisions=True)
            if found[1] is not None:
                return self._solution(True, found[0], "", found[1], miss[2], work)
        poses = 2 * len(self.psi)
        if first is not None:
            reason = (
                f"no verified posture: none of the {work['fk']} best of {within} closed-form postures "
                f"within the joint limits is clear; the best: {first.reason}"
            )
        elif within:
            reason = (
                f"no verified posture: the hand comes within the table margin at every one of the {within} "
                "closed-form postures within the joint limits"
            )
        elif exact:
            reason = (
                f"joint limits: all {exact} closed-form postures that hold the couple (both signs, every "
                f"{np.degrees(self.step):g} deg about its axis) are outside the joint limits"
            )
        else:
            reason = f"unreachable: no arm posture holds the couple at any of {poses} hand poses"
        return self._solution(False, None, reason, first, 0, work)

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
        best = (self.cost(q[None], np.asarray(slide, float)[None])[0] if check else np.inf, q, check)
        q_full, previous = gik.station.q_full(q), None
        for _ in range(o.elbow_rounds):
            target = gik.elbow_target(q_full)
            if target is None or (
                previous is not None and np.linalg.norm(target - previous) < o.elbow_target_tol
            ):
                break
            previous = target
            work["snopt"] += 1
            ok, q_full, _ = gik._solve(g, y, arc, target, q_full, collisions=collisions)
            if not ok:
                break
            named = gik.station.q_named(q_full)
            cost = self.cost(named[None], self._slide_of(named, g)[None])[0]
            if cost < best[0]:
                work["fk"] += 1
                check1 = gik.verify(q_full, g, y)
                if check1.ok:
                    best = (cost, named, check1)
        return (None, None) if best[2] is None else (best[1].copy(), best[2])

    def start(self, br: Branches, grid: Grid, i: int):
        """Branch i of a batch as the refinement's :class:`~drake_grasp.grasp_refine.Start`."""
        from .grasp_refine import Start

        k = int(br.pose[i])
        sw = None if br.swivel is None else float(br.swivel[i])
        return Start(int(grid.sign[k]), float(grid.psi[k]), grid.slide[k].copy(), sw, int(br.kind[i]),
                     br.q[i].copy(), float(br.cost[i]))  # fmt: skip

    def refine(self, g, y, start, check, work: dict) -> tuple:
        """A verified branch refined locally (:mod:`~drake_grasp.grasp_refine`): ``(q,
        verification, cost)`` of its posture of least cost nearby when that passes the
        verification too, else of the branch itself."""
        from .grasp_refine import Refiner

        if self._refiner is None:
            self._refiner = Refiner(self)
        r = self._refiner.refine(g, y, start)
        work["batches"] += r.batches
        work["evaluations"] = work.get("evaluations", 0) + r.evaluations
        # The refined posture, else the last one on the way to it that is clear.
        for cost, q in [(r.cost, r.q), *reversed(r.path)]:
            if not cost < start.cost:
                break
            work["fk"] += 1
            check1 = self.gik.verify(self.gik.station.q_full(q), g, y)
            if check1.ok:
                return np.asarray(q).copy(), check1, cost
            if check1.clear:  # not a collision: the steps between do not help
                break
        return start.q.copy(), check, start.cost

    def _slide_of(self, q, g) -> np.ndarray:
        """Where the couple's line crosses the pad face at posture q (named order) [m]."""
        gik = self.gik
        gik.station.set_q(gik.station.q_full(q))
        return gik.pad_point(gik.hand.CalcPoseInWorld(gik.station.plant_context), g)[1:]

    def _first_verified(
        self, g, y, br: Branches, max_checks: int | None, work: dict, ceiling=np.inf, hand_id=None
    ) -> tuple:
        """``(i, verification, miss)``: the least-cost branch that passes
        :meth:`GraspIK.verify` (at most ``max_checks`` distance queries, None: all) and its
        verification, or ``(None, verification of the first checked or None, miss)`` when
        none passes; ``miss`` is the least-cost branch checked that missed the collision
        margin by at most ``NEAR_MISS`` and nothing else (or None).

        Branches are taken by cost, each first by one distance query (:meth:`_shortfall`),
        verified only when that is clear. Not checked: hand poses whose hand is closer to
        the table than the margin, and the other branches of a hand pose whose hand met the
        scene. Checked last: branches with a joint inside the table. Branches that cost
        ``ceiling`` or more are not checked. ``hand_id`` (M,) numbers each branch's hand pose for
        the hand check (default ``br.pose``: rows of one hand pose solved at several swivel
        angles share it)."""
        gik = self.gik
        if not len(br.q):
            return None, None, None
        miss = None
        clear = self.table_gaps(br.R, br.p) >= gik.options.collision_margin
        blocked = set()
        hand_id = br.pose if hand_id is None else hand_id
        first, checks = None, 0
        keep = clear[br.pose] & (br.cost < ceiling)
        order = np.array([i for i in np.argsort(br.cost, kind="stable") if keep[i]], int)
        order = order[np.argsort(self._in_table(br.q[order]), kind="stable")].tolist()
        for i in order:
            if max_checks is not None and checks >= max_checks:
                break
            k = int(hand_id[i])
            if k in blocked:
                continue
            checks += 1
            q_full = gik.station.q_full(br.q[i])
            short, hand = self._shortfall(q_full)
            if short <= 0.0 or first is None:
                work["fk"] += 1
                check = gik.verify(q_full, g, y)
                if check.ok:
                    return i, check, None
                first = first or check
            if miss is None and 0.0 < short <= NEAR_MISS:
                miss = i
            if hand:
                blocked.add(k)
        return None, first, miss

    def _shortfall(self, q_full) -> tuple:
        """``(short, hand)``: by how much [m] the closest checked pair at the posture misses
        the collision margin the verification keeps (0 when it keeps it), and whether that
        pair is the hand against the scene. One distance query, no names: the cheap check
        before :meth:`GraspIK.verify`."""
        o = self.gik.options
        keep = o.collision_margin - o.verify_distance_slack
        self.gik.station.set_q(q_full)
        self.gik.counts["distance_queries"] += 1
        port, ctx = self._query
        pairs = port.Eval(ctx).ComputeSignedDistancePairwiseClosestPoints(keep)
        close = [d for d in pairs if d.distance < keep]
        if not close:
            return 0.0, False
        d = min(close, key=lambda d: d.distance)
        ids = {d.id_A, d.id_B}
        return keep - d.distance, bool(ids & self.hand_ids and ids & self.scene_ids)

    def _in_table(self, q: np.ndarray) -> np.ndarray:
        """Whether some joint's axis point lies inside the table box, per posture (M,)."""
        if self.table is None or not len(q):
            return np.zeros(len(q), bool)
        lo, hi = self.table
        p = self.points.joints(q)[:, 1:]
        return ((p >= lo) & (p <= hi)).all(-1).any(-1)

    # -- the hand alone --------------------------------------------------------------------
    def hand_free(self, g, y) -> SweepResult:
        """Whether the hand alone is free at some rotation and pad-face point of the hand
        sweep's grid (the same samples as :meth:`HandSweep.sweep`), found lazily: the
        result's one arc is the first free rotation met; with none, ``blocked_by`` is the
        sweep's own.

        The table is checked for every pose at once (in numpy), the rest by a distance query
        per pose, the pinch point first at every rotation (the freest first). A query that
        finds the hand ``s`` inside the margin rules out, at that rotation, every pad-face
        point nearer than ``s`` to it: the hand only moves by that much between them."""
        hs, margin = self.gik.hand_sweep, self.gik.options.collision_margin
        g, y = np.asarray(g, float), np.asarray(y, float)
        basis = perpendicular_basis(y)
        slides = self.slides
        n, m = len(self.psi), len(slides)
        apart = np.linalg.norm(slides[:, None] - slides[None], axis=-1)  # (m, m) [m]
        counts = self.gik.counts
        for sign in (1,) if hs.symmetric else (1, -1):
            R, p = self.hand_poses(g, y, Grid.product((sign,), self.psi, slides))
            R_WL, p_WL = R @ self.R_HL, p + R @ self.p_HL
            gaps = hs.table_gaps(R_WL, p_WL)[0].reshape(n, m)

            def short(k, j, R_WL=R_WL, p_WL=p_WL) -> float:
                """How far the hand misses the margin at pose (k, j) [m], the table aside."""
                counts["hand_queries"] += 1
                close = hs._blocked(R_WL[k * m + j], p_WL[k * m + j])[1]
                return max(0.0, margin - min((d.distance for d in close), default=margin))

            deficit = np.maximum(0.0, margin - gaps[:, 0])
            for k in np.argsort(-gaps[:, 0], kind="stable"):
                if deficit[k] == 0.0:
                    deficit[k] = short(k, 0)
                    if deficit[k] == 0.0:
                        return self._arc(sign, self.psi[k], slides[0], basis)
            for k in np.flatnonzero(deficit <= apart[0].max()):
                known = [(0, deficit[k])]
                for j in np.flatnonzero(gaps[k] >= margin):
                    if j == 0 or any(apart[i, j] < s for i, s in known):
                        continue
                    s = short(k, j)
                    if s == 0.0:
                        return self._arc(sign, self.psi[k], slides[j], basis)
                    known.append((j, s))
        # Blocked: what is in the way, in the sweep's own words.
        return SweepResult((), hs.blockers(g, y, ()))

    def _arc(self, sign, psi, slide, basis) -> SweepResult:
        e1, e2 = basis
        arc = ApproachArc(int(sign), float(psi), self.step / 2, np.cos(psi) * e1 + np.sin(psi) * e2,
                          (float(slide[0]), float(slide[1])))  # fmt: skip
        return SweepResult((arc,), ())
