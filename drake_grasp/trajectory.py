"""The reaching motion: home -> pre-grasp -> grasp (METHOD.md section 9, paper Fig. 5 and 6).

1. The last stretch is straight: the hand backs off along its approach axis by
   ``pregrasp_distance``; IK at waypoints every few millimetres on that line (orientation
   fixed) gives its joint path and the pre-grasp posture.
2. Home to pre-grasp: Drake's ``KinematicTrajectoryOptimization`` (B-spline, duration and
   path-length costs, position/velocity bounds), solved once free of collisions and then with
   ``MinimumDistanceLowerBoundConstraint`` at sampled path points, from that first answer.
3. Each stretch is time-scaled with Drake's TOPPRA under the joint velocity and acceleration
   limits, starting and ending at rest.
4. The timed motion is sampled until no joint moves more than ``max_joint_step_deg`` and no
   point of the arm more than ``max_point_step`` between samples, and every sample is checked
   by a SceneGraph distance query (independent of the optimizer's sampled constraints).
5. For every sample: time, q, the robot's elbow elevation and the human model's elevation
   for the current wrist position (the data of the paper's Fig. 6).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.inverse_kinematics import InverseKinematics, MinimumDistanceLowerBoundConstraint
from pydrake.multibody.optimization import CalcGridPointsOptions, Toppra
from pydrake.planning import KinematicTrajectoryOptimization
from pydrake.solvers import SnoptSolver, Solve, SolverOptions
from pydrake.trajectories import BsplineTrajectory, PiecewisePolynomial

from .elbow import elbow_elevation
from .errors import DegenerateArmError, GraspPlanningError, OptionsError
from .robot import Station


class MotionPlanningError(GraspPlanningError):
    """No collision-free reaching motion was found; the message says which stretch."""


@dataclass(frozen=True)
class MotionOptions:
    """Settings of the reaching motion."""

    pregrasp_distance: float = 0.10  # [m] back-off along the approach axis
    min_pregrasp_distance: float = 0.03  # [m] a shorter back-off is accepted down to this
    approach_step: float = 0.005  # [m] IK waypoint spacing on the straight stretch
    velocity_scale: float = 0.5  # fraction of the model's joint velocity limits
    max_acceleration: float = 3.0  # [rad/s^2] per joint
    num_control_points: int = 10
    collision_samples: int = 30  # path points where the optimizer enforces the margin
    major_iterations_limit: int = 150  # of the collision-constrained solve (a failure stops there)
    margin: float = 0.01  # [m] kept by the optimizer
    check_clearance: float = 0.0  # [m] the dense check requires at least this distance
    max_joint_step_deg: float = 1.0
    max_point_step: float = 0.005  # [m]

    def __post_init__(self):
        bad = [
            k
            for k, ok in {
                "pregrasp_distance": self.pregrasp_distance > 0,
                "approach_step": 0 < self.approach_step <= self.pregrasp_distance,
                "min_pregrasp_distance": 0 < self.min_pregrasp_distance <= self.pregrasp_distance,
                "velocity_scale": 0 < self.velocity_scale <= 1,
                "max_acceleration": self.max_acceleration > 0,
                "num_control_points": self.num_control_points >= 4,
                "collision_samples": self.collision_samples >= 2,
                "margin": self.margin >= 0,
                "max_joint_step_deg": self.max_joint_step_deg > 0,
                "max_point_step": self.max_point_step > 0,
            }.items()
            if not ok
        ]
        if bad:
            raise OptionsError(
                "motion options out of range: " + ", ".join(f"{k}={getattr(self, k)!r}" for k in bad)
            )


@dataclass(frozen=True)
class Motion:
    """A timed, densely sampled joint trajectory with its elbow elevation response."""

    t: np.ndarray  # (n,) [s]
    q: np.ndarray  # (n, dof) [rad], robot joint order
    elbow_elevation_deg: np.ndarray  # (n,) robot, unsigned (NaN where undefined)
    elbow_elevation_signed_deg: np.ndarray
    human_elbow_elevation_deg: np.ndarray  # (n,) human model for the current wrist
    pregrasp_index: int  # sample at the pre-grasp
    q_pregrasp: np.ndarray
    max_joint_step_deg: float
    max_point_step: float  # [m] bound on any arm point's motion between samples
    min_clearance: float  # [m] over every sample
    closest_pair: tuple | None
    approach_deviation: float  # [m] largest distance of the pinch point from the straight line
    velocity_limit: np.ndarray  # [rad/s] used
    acceleration_limit: np.ndarray  # [rad/s^2] used
    pregrasp_distance: float = 0.10  # [m] the back-off used (shorter than asked when blocked)
    shortened_because: str | None = None  # why the back-off is shorter than asked

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0])

    def to_dict(self) -> dict:
        def clean(a):
            return [None if not np.isfinite(v) else float(v) for v in a]

        return {
            "t": self.t.tolist(),
            "q": self.q.tolist(),
            "elbow_elevation_deg": clean(self.elbow_elevation_deg),
            "elbow_elevation_signed_deg": clean(self.elbow_elevation_signed_deg),
            "human_elbow_elevation_deg": clean(self.human_elbow_elevation_deg),
            "pregrasp_index": self.pregrasp_index,
            "q_pregrasp": self.q_pregrasp.tolist(),
            "duration_s": self.duration,
            "checks": {
                "max_joint_step_deg": self.max_joint_step_deg,
                "max_point_step": self.max_point_step,
                "min_clearance": self.min_clearance,
                "closest_pair": list(self.closest_pair) if self.closest_pair else None,
                "approach_deviation": self.approach_deviation,
            },
            "velocity_limit": self.velocity_limit.tolist(),
            "acceleration_limit": self.acceleration_limit.tolist(),
            "pregrasp_distance": self.pregrasp_distance,
            "shortened_because": self.shortened_because,
        }

    @classmethod
    def from_dict(cls, d: dict) -> Motion:
        def arr(v):
            return np.array([np.nan if x is None else x for x in v], float)

        c = d["checks"]
        return cls(
            t=np.asarray(d["t"], float),
            q=np.asarray(d["q"], float),
            elbow_elevation_deg=arr(d["elbow_elevation_deg"]),
            elbow_elevation_signed_deg=arr(d["elbow_elevation_signed_deg"]),
            human_elbow_elevation_deg=arr(d["human_elbow_elevation_deg"]),
            pregrasp_index=int(d["pregrasp_index"]),
            q_pregrasp=np.asarray(d["q_pregrasp"], float),
            max_joint_step_deg=c["max_joint_step_deg"],
            max_point_step=c["max_point_step"],
            min_clearance=c["min_clearance"],
            closest_pair=tuple(c["closest_pair"]) if c["closest_pair"] else None,
            approach_deviation=c["approach_deviation"],
            velocity_limit=np.asarray(d["velocity_limit"], float),
            acceleration_limit=np.asarray(d["acceleration_limit"], float),
            pregrasp_distance=float(d.get("pregrasp_distance", 0.10)),
            shortened_because=d.get("shortened_because"),
        )


class MotionPlanner:
    """Plans the reaching motion on a station (plant order positions throughout)."""

    def __init__(self, station: Station, human_elevation, options: MotionOptions | None = None):
        self.station = station
        self.human_elevation = human_elevation  # callable: wrist position in W -> signed rad
        self.options = options or MotionOptions()
        plant = station.plant
        r = station.robot
        self.hand = station.frame(r.hand_frame)
        self.p_HP = np.asarray(r.p_HP, float)
        c = np.asarray(r.approach_axis_H, float)
        self.c_H = c / np.linalg.norm(c)
        o = self.options
        self.v_max = o.velocity_scale * np.abs(plant.GetVelocityUpperLimits())
        if not np.all(np.isfinite(self.v_max)):
            self.v_max = np.where(np.isfinite(self.v_max), self.v_max, 1.0)
        self.a_max = np.full(plant.num_velocities(), o.max_acceleration)
        self._body_radius = self._radii()

    # -- straight stretch -------------------------------------------------------------------
    def approach_path(self, q_grasp: np.ndarray) -> np.ndarray:
        """Joint waypoints from the pre-grasp (first) to the grasp (last), hand on a line.

        The hand backs off ``pregrasp_distance``; where the IK fails farther out than
        ``min_pregrasp_distance``, the back-off stops at the last waypoint solved (a shorter
        pre-grasp), else the error says why: the joint limits or a collision.
        """
        st, o = self.station, self.options
        st.set_q(q_grasp)
        X_WH = self.hand.CalcPoseInWorld(st.plant_context)
        approach = X_WH.rotation().multiply(self.c_H)
        p_grasp = X_WH.multiply(self.p_HP)
        n = int(np.ceil(o.pregrasp_distance / o.approach_step))
        path = [np.asarray(q_grasp, float)]
        self.shortened = None
        for k in range(1, n + 1):
            out = o.pregrasp_distance * k / n
            p = p_grasp - approach * out
            ik = self._line_ik(p, X_WH, limits=True)
            ik.get_mutable_prog().AddQuadraticErrorCost(np.eye(len(path[-1])), path[-1], ik.q())
            result = Solve(ik.prog(), path[-1])
            if result.is_success() and st.min_distance(result.GetSolution(ik.q()))[0] < o.margin - 0.001:
                # A redundant arm can drift into itself or the scene: keep the margin explicitly.
                ik.AddMinimumDistanceLowerBoundConstraint(o.margin, 0.01)
                result = Solve(ik.prog(), path[-1])
            if not result.is_success():
                done = o.pregrasp_distance * (k - 1) / n
                why = self._why_not(p, X_WH, path[-1])
                if done >= o.min_pregrasp_distance - 1e-9:
                    self.shortened = (done, why)
                    break
                raise MotionPlanningError(
                    f"the hand cannot back off {o.min_pregrasp_distance * 100:.0f} cm along its approach "
                    f"axis: {out * 1000:.0f} mm out, {why}"
                )
            path.append(result.GetSolution(ik.q()))
        return np.array(path[::-1])

    def _line_ik(self, p, X_WH, *, limits: bool):
        st = self.station
        ik = InverseKinematics(st.plant, st.plant_context, with_joint_limits=limits)
        ik.AddPositionConstraint(self.hand, self.p_HP, st.plant.world_frame(), p - 2e-4, p + 2e-4)
        ik.AddOrientationConstraint(
            st.plant.world_frame(), X_WH.rotation(), self.hand, RigidTransform().rotation(), np.radians(0.2)
        )
        return ik

    def _why_not(self, p, X_WH, q_seed) -> str:
        """Why the hand pose at p cannot be held: out of reach, a joint limit or a collision."""
        st = self.station
        free = self._line_ik(p, X_WH, limits=False)
        free.get_mutable_prog().AddQuadraticErrorCost(np.eye(len(q_seed)), q_seed, free.q())
        result = Solve(free.prog(), q_seed)
        if not result.is_success():
            return "the hand pose is out of the arm's reach"
        q = result.GetSolution(free.q())
        over = [
            n
            for n, i in zip(st.robot.joint_names, st.q_index, strict=True)
            if not st.q_lower[i] - 1e-6 <= q[i] <= st.q_upper[i] + 1e-6
        ]
        if over:
            return f"the joint limits stop it ({', '.join(over)} would leave its range)"
        d, pair = st.min_distance(q)
        if pair is not None and d < self.options.margin:
            return f"a collision stops it ({pair[0]} and {pair[1]} at {d * 1000:.1f} mm)"
        return "the solver found no posture (near the joint limits or a collision)"

    # -- home to pre-grasp ------------------------------------------------------------------
    def transfer_path(self, q_home: np.ndarray, q_pre: np.ndarray, samples: int | None = None):
        """A collision-free B-spline path from home to the pre-grasp (normalized time), with
        the margin enforced at ``samples`` path points (default ``collision_samples``)."""
        st, o = self.station, self.options
        plant = st.plant
        nq = plant.num_positions()
        trajopt = KinematicTrajectoryOptimization(nq, o.num_control_points, spline_order=4, duration=2.0)
        prog = trajopt.get_mutable_prog()
        trajopt.AddDurationCost(1.0)
        trajopt.AddPathLengthCost(1.0)
        trajopt.AddPositionBounds(st.q_lower, st.q_upper)
        trajopt.AddVelocityBounds(-self.v_max, self.v_max)
        trajopt.AddDurationConstraint(0.2, 20.0)
        trajopt.AddPathPositionConstraint(q_home, q_home, 0)
        trajopt.AddPathPositionConstraint(q_pre, q_pre, 1)
        trajopt.AddPathVelocityConstraint(np.zeros(nq), np.zeros(nq), 0)
        trajopt.AddPathVelocityConstraint(np.zeros(nq), np.zeros(nq), 1)
        guess = np.linspace(q_home, q_pre, o.num_control_points).T
        trajopt.SetInitialGuess(BsplineTrajectory(trajopt.basis(), guess))
        result = Solve(prog)
        if result.is_success():  # else start the collision-constrained solve from the line
            trajopt.SetInitialGuess(trajopt.ReconstructTrajectory(result))
        # The end points must satisfy the bound themselves: the grasp side may sit just inside
        # the margin (the IK verification allows verify_distance_slack).
        ends = min(
            st.min_distance(q_home, max_distance=0.05)[0], st.min_distance(q_pre, max_distance=0.05)[0]
        )
        bound = max(0.0, min(o.margin, ends - 0.0005))
        collision = MinimumDistanceLowerBoundConstraint(plant, bound, st.plant_context, None, 0.01)
        for s in np.linspace(0, 1, samples or o.collision_samples):
            trajopt.AddPathPositionConstraint(collision, s)
        options = SolverOptions()
        options.SetOption(SnoptSolver.id(), "Major iterations limit", o.major_iterations_limit)
        result = Solve(prog, solver_options=options)
        if not result.is_success():
            raise MotionPlanningError(
                "the trajectory optimizer found no collision-free path from home to the pre-grasp"
            )
        traj = trajopt.ReconstructTrajectory(result)
        s = np.linspace(traj.start_time(), traj.end_time(), 100)
        return np.array([traj.value(t).ravel() for t in s])

    # -- timing -----------------------------------------------------------------------------
    def time_scale(self, waypoints: np.ndarray):
        """Time-optimal timing of a joint path through waypoints, at rest at both ends."""
        st = self.station
        d = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(waypoints, axis=0), axis=1))]
        keep = np.r_[True, np.diff(d) > 1e-9]
        d, wp = d[keep], waypoints[keep]
        if len(d) < 2:
            # Nothing to move: a constant path, and s(t) = 0.
            return PiecewisePolynomial(wp[0]), PiecewisePolynomial(np.zeros(1)), 0.0
        path = PiecewisePolynomial.CubicWithContinuousSecondDerivatives(
            d, wp.T, np.zeros(wp.shape[1]), np.zeros(wp.shape[1])
        )
        grid_options = CalcGridPointsOptions()
        grid_options.max_err = 1e-3
        grid_options.max_iter = 100
        grid_options.max_seg_length = 0.02
        grid_options.min_points = 50
        grid = Toppra.CalcGridPoints(path, grid_options)
        toppra = Toppra(path, st.plant, grid)
        toppra.AddJointVelocityLimit(-self.v_max, self.v_max)
        toppra.AddJointAccelerationLimit(-self.a_max, self.a_max)
        s_of_t = toppra.SolvePathParameterization()
        if s_of_t is None:
            raise MotionPlanningError(
                "TOPPRA found no timing within the joint velocity and acceleration limits"
            )
        return path, s_of_t, float(s_of_t.end_time())

    # -- dense sampling and checks ----------------------------------------------------------
    def _radii(self) -> dict:
        """Per moving body, a radius bounding its collision geometry about its origin."""
        st = self.station
        inspector = st.scene_graph.model_inspector()
        from pydrake.geometry import Role

        out = {}
        for b in (i for m in st.model_instances for i in st.plant.GetBodyIndices(m)):
            body = st.plant.get_body(b)
            fid = st.plant.GetBodyFrameIdIfExists(b)
            if fid is None:
                continue
            r = 0.0
            for gid in inspector.GetGeometries(fid, Role.kProximity):
                X = inspector.GetPoseInFrame(gid)
                aabb_r = _shape_radius(inspector.GetShape(gid))
                r = max(r, np.linalg.norm(X.translation()) + aabb_r)
            if r > 0:
                out[body] = r
        return out

    def _poses(self, q):
        self.station.set_q(q)
        ctx = self.station.plant_context
        return [(b.EvalPoseInWorld(ctx), r) for b, r in self._body_radius.items()]

    def _step(self, qa, qb, pa=None, pb=None) -> tuple:
        """Largest joint step [deg] and bound on any arm point's motion [m] from qa to qb."""
        pa = pa or self._poses(qa)
        pb = pb or self._poses(qb)
        point = 0.0
        for (Xa, r), (Xb, _) in zip(pa, pb, strict=True):
            angle = Xa.rotation().inverse().multiply(Xb.rotation()).ToAngleAxis().angle()
            point = max(point, np.linalg.norm(Xb.translation() - Xa.translation()) + angle * r)
        return float(np.degrees(np.max(np.abs(qb - qa)))), point

    def sample(self, path, s_of_t, duration, t0: float):
        """Times and postures, refined until every step is within the limits."""
        o = self.options

        def q_at(t):
            return path.value(float(s_of_t.value(t).ravel()[0])).ravel()

        ts = list(np.linspace(0.0, duration, max(2, int(np.ceil(duration / 0.02)) + 1)))
        qs = [q_at(t) for t in ts]
        poses = [self._poses(q) for q in qs]
        i = 0
        while i < len(ts) - 1:
            dq, dp = self._step(qs[i], qs[i + 1], poses[i], poses[i + 1])
            if (dq > o.max_joint_step_deg or dp > o.max_point_step) and ts[i + 1] - ts[i] > 1e-6:
                tm = 0.5 * (ts[i] + ts[i + 1])
                qm = q_at(tm)
                ts.insert(i + 1, tm)
                qs.insert(i + 1, qm)
                poses.insert(i + 1, self._poses(qm))
                continue
            i += 1
        return np.array(ts) + t0, np.array(qs)

    # -- all of it --------------------------------------------------------------------------
    def plan(self, q_home: np.ndarray, q_grasp: np.ndarray) -> Motion:
        """The reaching motion from q_home to q_grasp (plant order)."""
        st = self.station
        d, pair = st.min_distance(q_home, max_distance=0.05)
        if d < self.options.check_clearance:
            raise MotionPlanningError(
                f"the home posture is in collision: {pair[0]} and {pair[1]} at {d * 1000:.1f} mm"
            )
        approach = self.approach_path(q_grasp)
        q_pre = approach[0]
        # The optimizer can only end where it keeps its margin: check the straight stretch and
        # the pre-grasp first, which is cheap, rather than let it fail slowly.
        for k, qk in enumerate(approach):
            dist, pair = st.min_distance(qk, max_distance=0.05)
            need = self.options.margin - 0.001 if k == 0 else self.options.check_clearance
            if dist < need:
                where = "the pre-grasp" if k == 0 else "the straight stretch"
                raise MotionPlanningError(
                    f"{where} collides: {pair[0]} and {pair[1]} at {dist * 1000:.1f} mm"
                )
        path2, s2, T2 = self.time_scale(approach)
        error = None
        # The optimizer enforces the margin only at sampled path points: if the dense check
        # finds a collision between them, solve again with more samples.
        for factor in (1, 2, 4):
            transfer = self.transfer_path(q_home, q_pre, self.options.collision_samples * factor)
            path1, s1, T1 = self.time_scale(transfer)
            t_a, q_a = self.sample(path1, s1, T1, 0.0)
            t_b, q_b = self.sample(path2, s2, T2, T1)
            t = np.r_[t_a, t_b[1:]]
            q = np.vstack([q_a, q_b[1:]])
            q[-1] = q_grasp  # the spline ends there; remove round-off
            try:
                motion = self._finish(t, q, len(t_a) - 1, q_pre, q_grasp)
                if self.shortened is None:
                    return dataclasses.replace(motion, pregrasp_distance=self.options.pregrasp_distance)
                return dataclasses.replace(
                    motion, pregrasp_distance=self.shortened[0], shortened_because=self.shortened[1]
                )
            except MotionPlanningError as exc:
                error = exc
                if "straight stretch" in str(exc):
                    break
        raise error

    def _finish(self, t, q, pre_idx, q_pre, q_grasp) -> Motion:
        st, o = self.station, self.options
        steps = [self._step(q[i], q[i + 1]) for i in range(len(q) - 1)]
        clearance, closest, worst = np.inf, None, 0
        for i, qi in enumerate(q):
            dist, pair = st.min_distance(qi, max_distance=0.05)
            if dist < clearance:
                clearance, closest, worst = dist, pair, i
        if clearance < o.check_clearance:
            where = "on the straight stretch" if worst >= pre_idx else "between home and the pre-grasp"
            raise MotionPlanningError(
                f"the motion collides {where}: {closest[0]} and {closest[1]} at {clearance * 1000:.1f} mm"
            )
        # Straightness of the last stretch.
        st.set_q(q_grasp)
        X_WH = self.hand.CalcPoseInWorld(st.plant_context)
        p_g, axis = X_WH.multiply(self.p_HP), X_WH.rotation().multiply(self.c_H)
        dev = 0.0
        for qi in q[pre_idx:]:
            st.set_q(qi)
            p = self.hand.CalcPoseInWorld(st.plant_context).multiply(self.p_HP) - p_g
            dev = max(dev, float(np.linalg.norm(p - (p @ axis) * axis)))
        el, el_s, hu = [], [], []
        for qi in q:
            p_S, p_E, p_W = st.arm_points(qi)
            try:
                e = elbow_elevation(p_S, p_E, p_W)
                el.append(e.unsigned_deg)
                el_s.append(e.signed_deg)
            except DegenerateArmError:
                el.append(np.nan)
                el_s.append(np.nan)
            try:
                hu.append(abs(np.degrees(self.human_elevation(p_W))))
            except DegenerateArmError:
                hu.append(np.nan)
        return Motion(
            t=t,
            q=np.array([st.q_named(qi) for qi in q]),
            elbow_elevation_deg=np.array(el),
            elbow_elevation_signed_deg=np.array(el_s),
            human_elbow_elevation_deg=np.array(hu),
            pregrasp_index=int(pre_idx),
            q_pregrasp=st.q_named(q_pre),
            max_joint_step_deg=max(s[0] for s in steps) if steps else 0.0,
            max_point_step=max(s[1] for s in steps) if steps else 0.0,
            min_clearance=float(clearance),
            closest_pair=closest,
            approach_deviation=dev,
            velocity_limit=self.v_max.copy(),
            acceleration_limit=self.a_max.copy(),
        )


def _shape_radius(shape) -> float:
    """Radius of a ball about the shape's frame origin that contains the shape."""
    from pydrake.geometry import Box, Capsule, Convex, Cylinder, Ellipsoid, Mesh, Sphere

    if isinstance(shape, Box):
        return 0.5 * float(np.linalg.norm([shape.width(), shape.depth(), shape.height()]))
    if isinstance(shape, Cylinder):
        return float(np.hypot(shape.radius(), shape.length() / 2))
    if isinstance(shape, Capsule):
        return shape.radius() + shape.length() / 2
    if isinstance(shape, Sphere):
        return shape.radius()
    if isinstance(shape, Ellipsoid):
        return max(shape.a(), shape.b(), shape.c())
    if isinstance(shape, Convex | Mesh):
        hull = shape.GetConvexHull()
        return max(float(np.linalg.norm(hull.vertex(i))) for i in range(hull.num_vertices()))
    return 1.0  # an unknown shape: a conservative metre
