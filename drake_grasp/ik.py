"""One Drake InverseKinematics program per grasp candidate (docs/method.md, "IK").

The couple's line through its centre g must cross both pad faces (the hand's pad-face
rectangle, :class:`~drake_grasp.hand_shape.PadFace`), midway between the pads, and the hand's
closing axis must lie along the couple axis y_G (either sign, since the hand is symmetric);
the rotation psi about y_G is left to the optimizer. Costs: the elbow toward the
human-predicted elbow (a native position cost, re-targeted for a few rounds as the wrist
moves), theta_6 toward zero, and the pad-face point toward the one the hand sweep found
free. Every answer is verified by forward kinematics, joint limits and a distance query
before it is accepted.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.solvers import SnoptSolver, SolverOptions

from .elbow import elbow_on_circle
from .errors import DegenerateArmError, OptionsError
from .grasp_backoff import Backoff
from .hand import ApproachArc, HandSweep, SweepResult
from .humans import HumanReference
from .settings import MARGIN_MAX, check_types
from .station import Station


@dataclass(frozen=True)
class IKOptions:
    """Settings of the per-candidate IK programs."""

    position_bound: float = 0.0005  # [m] the contact line's offset from midway between the pads
    angle_bound_deg: float = 0.5  # closing axis tolerance in the program [deg]
    # The three margins (docs/method.md, "Margins") [m]: from the obstacles and the arm's
    # own links; from the support surface the object rests on; and from the grasped object,
    # for every geometry of the hand and arm but the two pads (which touch it).
    collision_margin: float = 0.01
    table_margin: float = 0.003
    object_margin: float = 0.002
    pad_inset: float = 0.001  # [m] contacts stay this far inside the pads' edges
    # The hand alone must back off this far along its approach axis from the grasp, clear by
    # the margin (checked every backoff_step): a grasp the hand cannot leave it cannot reach
    # either. 0: not checked.
    backoff: float = 0.03  # [m]
    backoff_step: float = 0.01  # [m]
    # The arm must follow the hand there too: Newton steps from the grasp posture, one
    # backoff_step at a time, reach the backed-off hand pose within the joint limits.
    pregrasp_reach: bool = True
    slide_scale: float = 0.01  # [m] pad-face point off the pinch point that costs 1 (SNOPT program)
    # The SNOPT program (arms without a closed form): on the Panda's bottle, 2 seeds on 2
    # arcs ended 78-80 deg off the human elbow; 4 on 4 find the grasps the reference finds.
    restarts: int = 4  # seeds per approach arc: warm start or home, then seeded random
    max_arcs: int = 4  # collision-free approach arcs tried per candidate; the best is kept
    psi_step_deg: float = 15.0  # sampling of the hand's rotation about the closing axis
    elbow_rounds: int = 2  # re-targeting rounds of the elbow cost, at most
    elbow_target_tol: float = 0.002  # [m] re-targeting stops when the elbow target moves less
    elbow_scale_deg: float = 10.0  # elevation error that costs 1 (a fixed-elevation arm: elbow_down's)
    wrist_scale_deg: float = 30.0  # theta_6 that costs 1
    seed: int = 0
    # Verification (looser than the program's bounds: solvers land on the bound).
    verify_position_tol: float = 0.001  # [m]
    verify_angle_tol_deg: float = 1.0
    verify_distance_slack: float = 0.001  # [m] below the margin still accepted
    major_iterations_limit: int = 40
    # Arms with a closed form: every branch of a grid of hand poses, checked best first.
    closed_form: bool = True  # False: the SNOPT program for every arm
    branch_checks: int | None = None  # distance queries per grid stage before giving up (None: all)
    refine: bool = True  # the verified branch refined locally in psi, the pad-face point (and free angle)
    local_search: bool = True  # before it, the branch's clear postures every 1 deg within half a step
    refine_iterations: int = 6  # Gauss-Newton iterations of the refinement, at most
    polish: bool = False  # then SNOPT from it (it may use the program's tolerances)
    rescue: bool = True  # no branch clear: SNOPT with the distance constraint from a near miss

    def __post_init__(self):
        check_types(self)
        margin, verify = f"in [0, {MARGIN_MAX:g}) m", "in (0, the verification's tolerance)"
        checks = {  # name: (in range, the range)
            "position_bound": (0 < self.position_bound < self.verify_position_tol, verify),
            "angle_bound_deg": (0 < self.angle_bound_deg < self.verify_angle_tol_deg, verify),
            "collision_margin": (0 <= self.collision_margin < MARGIN_MAX, margin),
            "table_margin": (0 <= self.table_margin < MARGIN_MAX, margin),
            "object_margin": (0 <= self.object_margin < MARGIN_MAX, margin),
            "pad_inset": (0 <= self.pad_inset < 0.02, "in [0, 0.02) m"),
            "backoff": (0 <= self.backoff <= 0.5, "in [0, 0.5] m"),
            "backoff_step": (self.backoff_step > 0, "> 0"),
            "slide_scale": (self.slide_scale > 0, "> 0"),
            "restarts": (self.restarts >= 1, ">= 1"),
            "max_arcs": (self.max_arcs >= 1, ">= 1"),
            "psi_step_deg": (1.0 <= self.psi_step_deg <= 90.0, "in [1, 90] deg"),
            "elbow_rounds": (self.elbow_rounds >= 0, ">= 0"),
            "elbow_target_tol": (self.elbow_target_tol >= 0, ">= 0"),
            "elbow_scale_deg": (self.elbow_scale_deg > 0, "> 0"),
            "wrist_scale_deg": (self.wrist_scale_deg > 0, "> 0"),
            "branch_checks": (self.branch_checks is None or self.branch_checks >= 1, "None or >= 1"),
        }  # fmt: skip
        bad = [k for k, (ok, _) in checks.items() if not ok]
        if bad:
            raise OptionsError(
                "IK options out of range: "
                + ", ".join(f"{k}={getattr(self, k)!r} (must be {checks[k][1]})" for k in bad)
            )


@dataclass(frozen=True)
class Verification:
    """Independent check of a posture against a grasp target."""

    position_error: float  # [m]
    angle_error_deg: float
    within_limits: bool
    min_distance: float  # [m] real distance of the pair nearest its margin (inf when nothing is near)
    closest_pair: tuple | None
    ok: bool
    reason: str  # empty when ok
    clear: bool = True  # the margins are kept
    # [mm] out along the approach axis where the arm loses the hand backing off, when that
    # alone fails (``pregrasp_reach``): a refinement from the posture may still pass.
    follow_lost: int | None = None


@dataclass(frozen=True)
class IKSolution:
    """The result of one candidate's IK: a verified posture or the reason there is none."""

    feasible: bool
    q: np.ndarray | None  # in the order of the robot's joint names [rad]
    reason: str
    verification: Verification | None
    attempts: int
    solves: int  # SNOPT solves
    sign: int = 0  # which way the hand's closing axis points along the couple axis
    fk_evaluations: int = 0  # postures checked by Drake's forward kinematics (verifications)
    closed_form_batches: int = 0  # calls of the arm's closed form (each a batch of hand poses)
    method: str = "snopt"  # or "closed form"


class GraspIK:
    """The grasp IK of each candidate on one station: on the closed-form branches of an arm
    that has them (:mod:`~drake_grasp.grasp_branches`), else one SNOPT program per candidate.

    ``counts`` adds up the work done (verifications, closed-form batches, the hand poses
    given to them and their solves, one pose at one free angle, SNOPT solves, distance queries
    of the hand alone and of the arm): numbers that do not move with the machine's load.
    """

    def __init__(self, station: Station, human: HumanReference, options: IKOptions | None = None):
        self.station = station
        self.human = human
        self.options = options or IKOptions()
        r = station.robot
        plant = station.plant
        self.hand = station.frame(r.hand_frame)
        self.elbow = station.frame(r.elbow_frame)
        self.world = plant.world_frame()
        self.p_HP = np.asarray(r.p_HP, float)
        a = np.asarray(r.closing_axis_H, float)
        self.a_H = a / np.linalg.norm(a)
        c = np.asarray(r.approach_axis_H, float)
        self.c_H = c / np.linalg.norm(c)
        self.hand_sweep = HandSweep(
            station,
            margin=self.options.collision_margin,
            psi_step_deg=self.options.psi_step_deg,
            pad_inset=self.options.pad_inset,
        )
        self._fine = None  # the fine grid's search (fine_search)
        self.pad_face = self.hand_sweep.pad_face
        # Frame A of the pad face: origin at the pinch point, axes closing, approach, third.
        e = np.cross(self.a_H, self.c_H)
        self.X_HA = RigidTransform(RotationMatrix(np.column_stack([self.a_H, self.c_H, e])), self.p_HP)
        self._plain = None  # (key, ik, prog) of the last program without an elbow target
        self.backoff = Backoff(self)  # the grasp must be one the arm can back off from
        self.l_upper, self.l_fore = station.arm_length()
        self.solver = SnoptSolver()
        self.solver_options = SolverOptions()
        self.solver_options.SetOption(
            self.solver.solver_id(), "Major iterations limit", self.options.major_iterations_limit
        )
        self.X_BW = station.pose(r.body_frame).inverse()
        # "solves": closed-form solves, a hand pose at one free angle (a 7-joint arm's swivel
        # or given angle); "poses": hand poses given to the closed form.
        self.counts = {"verifications": 0, "batches": 0, "poses": 0, "solves": 0, "snopt": 0,
                       "hand_queries": 0, "distance_queries": 0, "follow_steps": 0}  # fmt: skip
        self.branches = None
        if self.options.closed_form:
            from .grasp_branches import GraspBranches

            self.branches = GraspBranches.build(self)

    def fine_search(self):
        """The fine grid's search of the closed form (``ExhaustiveBranches``): the search's
        deepest expansion of a couple. Built once; None for an arm without a closed form."""
        if self.branches is None:
            return None
        if self._fine is None:
            from .grasp_exhaustive import ExhaustiveBranches

            self._fine = ExhaustiveBranches(self.branches)
        return self._fine

    # -- human prediction ------------------------------------------------------------------
    def human_elevation(self, p_WR: np.ndarray) -> float:
        """Signed human elevation [rad] for the robot's wrist at p_WR (world)."""
        return self.human.elevation(self.X_BW.multiply(p_WR))

    # -- program ---------------------------------------------------------------------------
    def _program(self, g, y, arc: ApproachArc, elbow_target, *, collisions: bool):
        o = self.options
        st = self.station
        ik = InverseKinematics(st.plant, st.plant_context, with_joint_limits=True)
        q = ik.q()
        b, face = o.position_bound, self.pad_face
        # g, seen from the hand: midway between the pads, on their shared face.
        ik.AddPositionConstraint(
            self.world,
            g,
            self.hand,
            self.X_HA,
            np.array([-b, face.approach[0], face.third[0]]),
            np.array([b, face.approach[1], face.third[1]]),
        )
        p_HQ = self.X_HA.multiply(np.array([0.0, *arc.slide]))
        ik.AddPositionCost(self.world, g, self.hand, p_HQ, np.eye(3) / o.slide_scale**2)
        ik.AddAngleBetweenVectorsConstraint(
            self.world, arc.sign * y, self.hand, self.a_H, 0.0, np.radians(o.angle_bound_deg)
        )
        if arc.half_width < np.pi:
            ik.AddAngleBetweenVectorsConstraint(
                self.world, arc.approach_W, self.hand, self.c_H, 0.0, arc.half_width
            )
        if collisions:
            for c in st.distance_constraints(o.collision_margin, 0.01):
                ik.get_mutable_prog().AddConstraint(c, q)
        prog = ik.get_mutable_prog()
        w6 = 1.0 / np.radians(o.wrist_scale_deg) ** 2
        prog.AddQuadraticCost(np.array([[2 * w6]]), np.zeros(1), [q[st.wrist_index]])
        if elbow_target is not None:
            # Elbow displacement r * dphi on its circle of radius r ~ elevation error dphi.
            r = self.l_upper * 0.8
            c = 1.0 / (r * np.radians(o.elbow_scale_deg)) ** 2
            ik.AddPositionCost(self.elbow, np.zeros(3), self.world, elbow_target, c * np.eye(3))
        return ik, prog

    def _solve(self, g, y, arc, elbow_target, q0, *, collisions=False):
        if elbow_target is None:
            # The seeds of one arc share the program: build it once.
            key = (g.tobytes(), y.tobytes(), arc.sign, arc.psi_center, arc.half_width, arc.slide, collisions)
            if self._plain is None or self._plain[0] != key:
                self._plain = (key, *self._program(g, y, arc, None, collisions=collisions))
            _, ik, prog = self._plain
        else:
            ik, prog = self._program(g, y, arc, elbow_target, collisions=collisions)
        result = self.solver.Solve(prog, q0, self.solver_options)
        self.counts["snopt"] += 1
        return result.is_success(), result.GetSolution(ik.q()), result.get_optimal_cost()

    def elbow_target(self, q_full: np.ndarray) -> np.ndarray | None:
        p_WS, _, p_WR = self.station.arm_points(q_full)
        try:
            gamma = self.human_elevation(p_WR)
            return elbow_on_circle(p_WS, p_WR, gamma, self.l_upper, self.l_fore)
        except DegenerateArmError:
            return None

    # -- verification ----------------------------------------------------------------------
    def verify(self, q_full: np.ndarray, g: np.ndarray, y: np.ndarray) -> Verification:
        o = self.options
        st = self.station
        self.counts["verifications"] += 1
        st.set_q(q_full)
        X_WH = self.hand.CalcPoseInWorld(st.plant_context)
        perr = self.pad_face_error(X_WH, g)
        a_W = X_WH.rotation().multiply(self.a_H)
        aerr = float(np.degrees(np.arccos(min(1.0, abs(float(a_W @ y))))))
        within = bool(np.all(q_full >= st.q_lower - 1e-9) and np.all(q_full <= st.q_upper + 1e-9))
        dist, pair = st.min_distance(q_full, max_distance=o.collision_margin + 0.01)
        reasons = []
        if not within:
            reasons.append("joint limits exceeded")
        if perr > o.verify_position_tol:
            reasons.append(f"the couple's line passes {perr * 1000:.2f} mm off the pad faces")
        if aerr > o.verify_angle_tol_deg:
            reasons.append(f"closing axis {aerr:.2f} deg off the couple")
        if dist < o.collision_margin - o.verify_distance_slack:
            real = st.real_distance(dist, pair)
            kind = "collision" if real < 0 else "too close"
            reasons.append(f"{kind}: {pair[0]} and {pair[1]} at {real * 1000:.1f} mm")
        clear = not dist < o.collision_margin - o.verify_distance_slack
        lost = None
        if not reasons:
            why, lost = self.backoff.check(q_full, X_WH)
            reasons += [why] if why else []
        dist = st.real_distance(dist, pair)  # reported as it is
        return Verification(perr, aerr, within, dist, pair, not reasons, "; ".join(reasons), clear, lost)

    def pad_point(self, X_WH: RigidTransform, g: np.ndarray) -> np.ndarray:
        """Where g lies in the pad-face frame A: (off midway, along approach, across) [m]."""
        return (self.X_HA.inverse() @ X_WH.inverse()).multiply(np.asarray(g, float))

    def pad_face_error(self, X_WH: RigidTransform, g: np.ndarray) -> float:
        """How far [m] the couple's centre g lies outside the allowed region: off midway
        between the pads, or off the shared pad face (0 when inside)."""
        q = self.pad_point(X_WH, g)
        f = self.pad_face
        lo = np.array([0.0, f.approach[0], f.third[0]])
        hi = np.array([0.0, f.approach[1], f.third[1]])
        return float(np.linalg.norm(q - np.clip(q, lo, hi)))

    # -- one candidate ---------------------------------------------------------------------
    def seeds(self, index: int, warm=None, restarts: int | None = None):
        """Deterministic seeds for candidate ``index``: a warm start if given (a neighbouring
        candidate's answer), the home posture, then seeded random postures (``restarts``
        seeds in all past the warm start, default the options')."""
        st = self.station
        if warm is not None:
            yield np.asarray(warm, float)
        yield st.q_full(st.home_q)
        rng = np.random.default_rng([self.options.seed, index])
        lo, hi = st.q_lower, st.q_upper
        for _ in range((restarts or self.options.restarts) - 1):
            yield rng.uniform(lo, hi)

    def _verified(self, g, y, arc, target, q0, collisions, *, resolve=True):
        """Solve, verify, and on a collision re-solve with the distance constraint (when
        ``resolve``). Returns ``(q, check, cost, solves, collisions, resolved)``."""
        ok, q, cost = self._solve(g, y, arc, target, q0, collisions=collisions)
        if not ok:
            return None, None, cost, 1, collisions, False
        check = self.verify(q, g, y)
        if resolve and not check.ok and not collisions and not check.clear:
            ok, q2, cost = self._solve(g, y, arc, target, q, collisions=True)
            if ok:
                q, check = q2, self.verify(q2, g, y)
            return q, check, cost, 2, True, True
        return q, check, cost, 1, collisions, False

    def solve(
        self, g: np.ndarray, y: np.ndarray, *, index: int = 0, arcs=None, warm=None, ceiling: float = np.inf
    ) -> IKSolution:
        """Solve the candidate with grasp centre g and closing axis y (world).

        An arm with a closed form searches its branches over every rotation about the
        closing axis (:meth:`GraspBranches.solve`; ``arcs``, ``index`` and ``warm`` are not
        needed there: the hand's collisions are part of each posture's verification).
        Otherwise ``arcs`` are the collision-free approach arcs of the hand (default: swept here).
        Each of the first ``max_arcs`` in the order of :meth:`order_arcs` (by default the
        two signs of the first approach) is tried from up to ``restarts`` seeds until a
        verified posture is found; the elbow cost is then re-targeted up to
        ``elbow_rounds`` times, until the target moves less than ``elbow_target_tol``; the
        arc whose final posture has the least cost is kept.

        A posture that collides is re-solved with the distance constraint, once per
        candidate in the first stage (such re-solves are slow, and when the first fails the
        others rarely succeed) and at every elbow round.
        """
        o = self.options
        g = np.asarray(g, float)
        y = np.asarray(y, float) / np.linalg.norm(y)
        if self.branches is not None:
            sol = self.branches.solve(g, y, ceiling=ceiling)
            self.counts["batches"] += sol.closed_form_batches
            return sol
        before = self.counts["verifications"]
        if arcs is None:
            arcs = self.sweep(g, y).arcs
        arcs = self.order_arcs(g, arcs)
        max_arcs, restarts = o.max_arcs, o.restarts
        solves = attempts = 0
        last = None
        best = None
        resolve = True
        for arc in arcs[:max_arcs]:
            for q0 in self.seeds(index, warm, restarts):
                attempts += 1
                q, check, cost, n, coll, resolved = self._verified(
                    g, y, arc, None, q0, False, resolve=resolve
                )
                resolve = resolve and not resolved
                solves += n
                if check is None or not check.ok:
                    last = check or last
                    continue
                target = None
                for _ in range(o.elbow_rounds):
                    if (target := self.elbow_round(q, target)) is None:
                        break
                    q2, check2, cost2, n, coll, _ = self._verified(g, y, arc, target, q, coll)
                    solves += n
                    if check2 is None or not check2.ok:
                        break
                    q, check, cost = q2, check2, cost2
                if best is None or cost < best[0]:
                    best = (cost, q, check, arc.sign)
                break
        if best is not None:
            _, q, check, sign = best
            fk = self.counts["verifications"] - before
            return IKSolution(True, self.station.q_named(q), "", check, attempts, solves, sign, fk)
        if last is not None:
            reason = f"no verified posture from {attempts} seeds; last answer: {last.reason}"
        else:
            reason = f"IK found no posture from {attempts} seeds (out of reach or joint limits)"
        return IKSolution(
            False, None, reason, last, attempts, solves, 0, self.counts["verifications"] - before
        )

    def elbow_round(self, q: np.ndarray, previous) -> np.ndarray | None:
        """The next elbow round's target for posture q (plant order): None when the elevation
        is undefined there or the target moved less than ``elbow_target_tol`` from
        ``previous`` (the last round's, or None)."""
        target = self.elbow_target(q)
        if target is None or (
            previous is not None and np.linalg.norm(target - previous) < self.options.elbow_target_tol
        ):
            return None
        return target

    def order_arcs(self, g, arcs) -> list:
        """Arcs whose approach points along the reach (shoulder to grasp) first, then wider.

        A hand that comes from the shoulder's side needs the least contortion; the two signs
        of the same approach stay next to each other, so ``max_arcs=2`` tries both.
        """
        p_S = self.station.pose(self.station.robot.shoulder_frame).translation()
        u = (g - p_S) / np.linalg.norm(g - p_S)
        return sorted(arcs, key=lambda a: (-round(float(a.approach_W @ u), 3), -a.half_width, -a.sign))

    def sweep(self, g, y) -> SweepResult:
        """Whether the hand alone can be placed at the couple: its collision-free arcs.

        For an arm with a closed form only the first free rotation is looked for (its
        branches are searched over every rotation anyway, see :meth:`solve`), so the result
        has one arc, or none with what blocks the hand, as the full sweep would say;
        otherwise the full :meth:`HandSweep.sweep`."""
        if self.branches is not None:
            return self.branches.hand_free(np.asarray(g, float), np.asarray(y, float) / np.linalg.norm(y))
        return self.hand_sweep.sweep(g, y)
