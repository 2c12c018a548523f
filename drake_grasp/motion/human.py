"""The elbow along the reaching motion, kept near the human model's elevation for the current
wrist position (docs/method.md, "Reaching motion"; the paper's Fig. 6).

The arm's redundancy is used for the elbow: with the wrist centre held on a path, the elbow
can still turn about the shoulder-wrist line (the swivel of a 7-joint arm; for a 6-joint arm
with its hand orientation free, the same turn changes the hand's roll). Each posture is one
Drake ``InverseKinematics`` program: the wrist centre in a small box about its point of the
path, a native ``AddPositionCost`` pulling the elbow to the point of its circle at the target
elevation (:func:`~drake_grasp.elbow.elbow_on_circle`), a small quadratic cost toward a
reference posture for the joints the elbow does not decide, the joint limits, and the
collision margin where the answer without it comes too close.

- :func:`human_home`: the home posture with its wrist kept and its elbow turned to the human
  elevation.
- :meth:`ElbowFollower.follow`: the collision-free path home -> pre-grasp re-solved at
  waypoints along its wrist path, the target elevation blended from the home's and into the
  pre-grasp's (whose elevation the straight stretch and the grasp fix).
- :func:`likeness`: the RMS and the worst difference along the samples.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.math import BsplineBasis, KnotVectorType, RotationMatrix
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.solvers import SnoptSolver

from ..elbow import elbow_elevation, elbow_on_circle
from ..errors import DegenerateArmError

ELBOW_SCALE_DEG = 10.0  # elevation error that costs 1 (as in the grasp IK)
ELBOW_RADIUS = 0.8  # of the upper arm: the elbow circle's radius used to weigh the cost


def wrap(angle: float) -> float:
    """An angle [rad] into [-pi, pi)."""
    return float((angle + np.pi) % (2 * np.pi) - np.pi)


@dataclass(frozen=True)
class Likeness:
    """How near the robot's elbow stays to the human model's along a motion.

    The difference of a sample is the angle between the robot's elbow and the human model's
    elbow about the shoulder-wrist line: the signed elevations' difference, human less robot,
    wrapped to [-180, 180) deg (at least the paper's unsigned difference). Samples where
    either elevation is undefined (a straight arm, a vertical shoulder-wrist line) are left
    out and counted.
    """

    rms_deg: float
    worst_deg: float  # the largest |difference|
    worst_index: int  # the sample where it is
    worst_time: float  # [s]
    samples: int  # samples counted
    excluded: int  # samples left out (undefined elevation)
    transfer_rms_deg: float  # home to the pre-grasp (samples up to the pre-grasp's)
    transfer_worst_deg: float
    approach_rms_deg: float  # the straight stretch (the pre-grasp's sample to the grasp)
    approach_worst_deg: float
    followed: bool  # the transfer's elbow was steered toward the human elevation
    reasons: tuple = ()  # why the difference is larger where it is, in words

    def to_dict(self) -> dict:
        """The JSON form; a number that could not be had (no sample counted) is null."""
        return {
            "rms_deg": _json(self.rms_deg),
            "worst_deg": _json(self.worst_deg),
            "worst_index": self.worst_index,
            "worst_time_s": self.worst_time,
            "samples": self.samples,
            "excluded_samples": self.excluded,
            "over": "every sample, home to grasp, where both elevations are defined",
            "difference": "human less robot signed elevation, wrapped to [-180, 180) deg",
            "transfer": {
                "rms_deg": _json(self.transfer_rms_deg),
                "worst_deg": _json(self.transfer_worst_deg),
            },
            "approach": {
                "rms_deg": _json(self.approach_rms_deg),
                "worst_deg": _json(self.approach_worst_deg),
            },
            "followed": self.followed,
            "reasons": list(self.reasons),
        }

    @classmethod
    def from_dict(cls, d: dict) -> Likeness:
        return cls(
            rms_deg=_num(d["rms_deg"]),
            worst_deg=_num(d["worst_deg"]),
            worst_index=int(d["worst_index"]),
            worst_time=_num(d["worst_time_s"]),
            samples=int(d["samples"]),
            excluded=int(d["excluded_samples"]),
            transfer_rms_deg=_num(d["transfer"]["rms_deg"]),
            transfer_worst_deg=_num(d["transfer"]["worst_deg"]),
            approach_rms_deg=_num(d["approach"]["rms_deg"]),
            approach_worst_deg=_num(d["approach"]["worst_deg"]),
            followed=bool(d["followed"]),
            reasons=tuple(d.get("reasons", ())),
        )


def _num(v) -> float:
    return float("nan") if v is None else float(v)


def _json(v: float):
    return float(v) if np.isfinite(v) else None


def differences_deg(robot_signed_deg, human_signed_deg) -> np.ndarray:
    """Human less robot signed elevation per sample, wrapped to [-180, 180) deg (NaN stays)."""
    d = np.asarray(human_signed_deg, float) - np.asarray(robot_signed_deg, float)
    return (d + 180.0) % 360.0 - 180.0


def likeness(t, robot_signed_deg, human_signed_deg, pre_index: int, *, followed: bool, reasons=()):
    """The RMS and worst difference over the samples, a :class:`Likeness`."""
    d = differences_deg(robot_signed_deg, human_signed_deg)
    ok = np.isfinite(d)

    def stats(mask):
        v = d[mask & ok]
        if v.size == 0:
            return float("nan"), float("nan")
        return float(np.sqrt(np.mean(v**2))), float(np.abs(v).max())

    idx = np.arange(len(d))
    rms, worst = stats(np.ones(len(d), bool))
    worst_i = int(np.nanargmax(np.where(ok, np.abs(d), -1.0))) if ok.any() else 0
    tr, tw = stats(idx <= pre_index)
    ar, aw = stats(idx >= pre_index)
    return Likeness(rms, worst, worst_i, float(t[worst_i]), int(ok.sum()), int((~ok).sum()), tr, tw, ar, aw,
                    followed, tuple(reasons))  # fmt: skip


def smoothstep(x: float) -> float:
    x = min(max(x, 0.0), 1.0)
    return x * x * (3.0 - 2.0 * x)


class ElbowFollower:
    """Postures whose elbow sits at a target elevation for a given wrist centre, on a station.

    ``human_elevation`` maps a wrist position in W to the human model's signed elevation [rad].
    """

    def __init__(self, station, human_elevation, options):
        self.station = st = station
        self.human_elevation = human_elevation
        self.options = options
        r = st.robot
        self.elbow = st.frame(r.elbow_frame)
        self.wrist = st.frame(r.wrist_frame)
        self.hand = st.frame(r.hand_frame)
        self.world = st.plant.world_frame()
        self.l_upper, self.l_fore = st.arm_length()
        rad = ELBOW_RADIUS * self.l_upper
        self.elbow_weight = 1.0 / (rad * np.radians(ELBOW_SCALE_DEG)) ** 2
        self.solver = SnoptSolver()

    # -- elevations --------------------------------------------------------------------------
    def elevations(self, q_full) -> tuple:
        """``(robot, human)`` signed elevations [rad] at q (plant order); None where undefined."""
        p_S, p_E, p_R = self.station.arm_points(q_full)
        try:
            phi = elbow_elevation(p_S, p_E, p_R).signed
        except DegenerateArmError:
            phi = None
        try:
            gamma = self.human_elevation(p_R)
        except DegenerateArmError:
            gamma = None
        return phi, gamma

    def add_elbow_cost(self, ik, q_near, dp_WR, offset: float = 0.0) -> None:
        """Pull the elbow of an IK program toward the human elevation (plus ``offset`` [rad])
        for the wrist of posture ``q_near`` moved by ``dp_WR`` [m]."""
        p_S, _, p_R = self.station.arm_points(q_near)
        p_R = p_R + dp_WR
        try:
            phi = self.human_elevation(p_R) + offset
            target = elbow_on_circle(p_S, p_R, phi, self.l_upper, self.l_fore)
        except DegenerateArmError:
            return
        ik.AddPositionCost(self.elbow, np.zeros(3), self.world, target, self.elbow_weight * np.eye(3))

    # -- one posture -------------------------------------------------------------------------
    def posture(self, p_WR, phi: float, q_ref, *, seed=None, tol=None, clearance=None) -> tuple:
        """A posture with the wrist centre at p_WR and the elbow near elevation phi [rad],
        the other joints near q_ref, within the limits and clear by the margin (``clearance``
        [m] when given), or by as much as q_ref is when that is less.

        Where the elbow at phi comes too close, the target is moved back toward q_ref's own
        elevation by bisection (``human_bisections`` halvings), keeping the nearest clear.
        Returns ``(q or None, held)``: ``held`` when the margin held the elbow off phi.
        """
        st, o = self.station, self.options
        p_S = st.arm_points(q_ref)[0]
        R_WH = self.hand.CalcPoseInWorld(st.plant_context).rotation()  # at q_ref (arm_points set it)
        b = o.human_wrist_bound if tol is None else tol
        own = st.min_distance(q_ref, max_distance=o.query_distance)[0]
        need = min(o.margin + o.human_extra_clearance if clearance is None else clearance, own)

        def solve(angle, start):
            try:
                target = elbow_on_circle(p_S, p_WR, angle, self.l_upper, self.l_fore)
            except DegenerateArmError:
                return None
            ik = InverseKinematics(st.plant, st.plant_context, with_joint_limits=True)
            ik.AddPositionConstraint(self.wrist, np.zeros(3), self.world, p_WR - b, p_WR + b)
            ik.AddPositionCost(self.elbow, np.zeros(3), self.world, target, self.elbow_weight * np.eye(3))
            if o.human_hand_scale_deg > 0:  # the hand keeps near the path's orientation
                c = 2.0 / np.radians(o.human_hand_scale_deg) ** 2  # c (1 - cos theta) ~ (theta / scale)^2
                ik.AddOrientationCost(self.world, R_WH, self.hand, RotationMatrix(), c)
            n = len(q_ref)
            ik.get_mutable_prog().AddQuadraticErrorCost(o.human_joint_weight * np.eye(n), q_ref, ik.q())
            result = self.solver.Solve(ik.prog(), start, None)
            if not result.is_success():
                return None
            q = result.GetSolution(ik.q())
            return q if st.min_distance(q, max_distance=o.query_distance)[0] >= need else None

        start = q_ref if seed is None else seed
        q = solve(phi, start)
        if q is not None:
            return q, False
        phi_ref, _ = self.elevations(q_ref)
        if phi_ref is None:
            return None, True
        gap = wrap(phi - phi_ref)
        lo, hi, best = 0.0, 1.0, None
        for _ in range(o.human_bisections):
            mid = 0.5 * (lo + hi)
            q = solve(phi_ref + mid * gap, start if best is None else best)
            if q is not None:
                lo, best = mid, q
            else:
                hi = mid
        return best, True

    # -- the transfer ------------------------------------------------------------------------
    def follow(self, path: np.ndarray) -> tuple:
        """The path home -> pre-grasp (waypoints, plant order) re-solved at waypoints along its
        wrist path with the elbow at the human elevation; the ends are kept.

        The target is the human elevation plus an offset that fades from the home's
        difference over the first ``human_blend`` of the path and grows into the pre-grasp's
        over the last (the home and the pre-grasp are fixed postures). A waypoint whose
        posture cannot be found keeps the path's. Returns ``(waypoints, report)`` with the
        report's counts: ``constrained`` (the margin held the elbow off the target), ``kept``
        (the path's posture kept).
        """
        st, o = self.station, self.options
        n = len(path)
        m = max(2, int(o.human_waypoints))
        idx = np.unique(np.round(np.linspace(0, n - 1, m + 1)).astype(int))
        off = []
        for q in (path[0], path[-1]):
            phi, gamma = self.elevations(q)
            off.append(0.0 if phi is None or gamma is None else wrap(phi - gamma))
        out = [path[0]]
        constrained = kept = 0
        prev = path[0]
        for k in idx[1:-1]:
            s = k / (n - 1)
            q_ref = path[k]
            p_WR = st.arm_points(q_ref)[2]
            try:
                gamma = self.human_elevation(p_WR)
            except DegenerateArmError:
                out.append(q_ref)
                kept += 1
                continue
            b = o.human_blend
            phi = gamma + off[0] * (1.0 - smoothstep(s / b)) + off[1] * smoothstep((s - 1.0 + b) / b)
            q, hit = self.posture(p_WR, phi, q_ref, seed=prev)
            constrained += hit
            if q is None:
                q = q_ref
                kept += 1
            out.append(q)
            prev = q
        out.append(path[-1])
        smooth = smooth_path(np.array(out), idx / (n - 1), o.num_control_points, n, st.q_lower, st.q_upper)
        return smooth, {"constrained": constrained, "kept": kept, "waypoints": len(idx)}


def smooth_path(
    waypoints: np.ndarray, s: np.ndarray, control_points: int, samples: int, lower=None, upper=None
) -> np.ndarray:
    """A least-squares cubic B-spline (clamped, ``control_points`` of them) through waypoints
    at parameters s in [0, 1], at rest and exact at both ends, sampled at ``samples`` points;
    with ``lower`` and ``upper`` (the joint limits) its control points are held within them,
    so that the whole spline is (it lies in their convex hull), however the waypoints jump.

    The re-solved postures carry the IK's small scatter; the spline, of the same form as the
    trajectory optimizer's, removes it so that the timing is not slowed by it.
    """
    n = max(4, int(control_points))
    basis = BsplineBasis(4, n, KnotVectorType.kClampedUniform, 0.0, 1.0)

    def matrix(params):
        return np.array([[basis.EvaluateBasisFunctionI(i, float(p)) for i in range(n)] for p in params])

    A = matrix(s)
    q0, q1 = waypoints[0], waypoints[-1]
    fixed = np.zeros((n, waypoints.shape[1]))
    fixed[:2], fixed[-2:] = q0, q1  # clamped ends at rest: the first two and last two points
    free = np.arange(2, n - 2)
    rhs = waypoints - A @ fixed
    P = fixed.copy()
    P[free] = np.linalg.lstsq(A[:, free], rhs, rcond=None)[0]
    if lower is not None:  # a joint whose fit leaves its limits is fitted again within them
        from scipy.optimize import lsq_linear

        for j in np.flatnonzero(np.any((P[free] < lower) | (P[free] > upper), axis=0)):
            P[free, j] = lsq_linear(A[:, free], rhs[:, j], bounds=(lower[j], upper[j])).x
    out = matrix(np.linspace(0.0, 1.0, samples)) @ P
    out[0], out[-1] = q0, q1
    return out


def human_home(follower: ElbowFollower, q_home) -> tuple:
    """The home posture with its wrist centre kept and its elbow turned to the human model's
    elevation for it, within the limits and clear by ``human_home_clearance`` (the trajectory
    optimizer starts more easily from a home with room around it), or as near it as that
    allows. Returns ``(q, why)``: the posture, or the robot's home and why it was kept."""
    st, o = follower.station, follower.options
    phi, gamma = follower.elevations(q_home)
    if phi is None or gamma is None:
        return q_home, "the home posture has no elbow elevation (a straight arm or a vertical upper arm)"
    if abs(wrap(phi - gamma)) < np.radians(o.human_home_tol_deg):
        return q_home, None
    p_WR = st.arm_points(q_home)[2]
    q, _ = follower.posture(p_WR, gamma, q_home, clearance=o.human_home_clearance)
    if q is None:
        return (
            q_home,
            "no posture within the joint limits and the clearance turns its elbow toward the human's",
        )
    phi_q, _ = follower.elevations(q)
    if phi_q is None or abs(wrap(phi_q - gamma)) > abs(wrap(phi - gamma)):
        return q_home, "the joint limits keep its elbow where it is"
    return q, None
