"""The reaching motion, stretch by stretch: the straight approach (:mod:`.approach`), home to
the pre-grasp (:mod:`.transfer`), timing (:mod:`.timing`) and the dense checks (:mod:`.checks`)."""

from __future__ import annotations

import dataclasses

import numpy as np

from ..elbow import elbow_elevation
from ..errors import DegenerateArmError
from . import checks
from .approach import approach_path
from .errors import MotionPlanningError
from .human import ElbowFollower, differences_deg, human_home, likeness
from .options import MotionOptions
from .result import Motion
from .timing import time_scale
from .transfer import transfer_path


class MotionPlanner:
    """Plans the reaching motion on a station (plant order positions throughout).

    ``human_elevation`` maps a wrist position in W to the human model's signed elevation
    [rad], recorded along the motion (the paper's Fig. 6).
    """

    def __init__(self, station, human_elevation, options: MotionOptions | None = None):
        self.station = station
        self.human_elevation = human_elevation
        self.options = o = options or MotionOptions()
        plant = station.plant
        r = station.robot
        self.hand = station.frame(r.hand_frame)
        self.p_HP = np.asarray(r.p_HP, float)
        c = np.asarray(r.approach_axis_H, float)
        self.c_H = c / np.linalg.norm(c)
        v = o.velocity_scale * np.abs(plant.GetVelocityUpperLimits())
        self.v_max = np.where(np.isfinite(v), v, o.default_velocity)
        self.a_max = np.full(plant.num_velocities(), o.max_acceleration)
        self.bound = checks.StepBound(station)
        self.follower = ElbowFollower(station, human_elevation, o)
        # With the hand's pose held, an arm of more than six joints can still turn its elbow;
        # one whose geometry keeps the elbow in a plane through its first axis never can.
        self.redundant = plant.num_positions() > 6
        self.plane = station.elbow_plane

    def plan(self, q_home: np.ndarray, q_grasp: np.ndarray) -> Motion:
        """The reaching motion from q_home to q_grasp (plant order).

        Raises:
            MotionPlanningError: with the kind and the stretch that failed.
        """
        st, o = self.station, self.options
        d, pair = st.min_distance(q_home, max_distance=o.query_distance, real=True)
        if d < o.check_clearance:
            raise MotionPlanningError(
                f"the home posture is in collision: {pair[0]} and {pair[1]} at {d * 1000:.1f} mm",
                MotionPlanningError.HOME,
            )
        home_why = None
        turned = False
        if o.human_home and self.plane is not None:
            home_why = "the arm's geometry fixes its elbow's elevation"
        elif o.human_home:
            q_turned, home_why = human_home(self.follower, q_home)
            turned = q_turned is not q_home
            q_home = q_turned
        follow = o.human_follow and self.plane is None
        follower = self.follower if (follow and self.redundant) else None
        try:
            approach, shortened, held = approach_path(
                st, self.hand, self.p_HP, self.c_H, q_grasp, o, follower
            )
        except MotionPlanningError:
            if follower is None:
                raise
            # The elbow turned toward the human's can meet the body where the held one does
            # not: the straight stretch with the hand's pose held, then.
            follower = None
            approach, shortened, held = approach_path(st, self.hand, self.p_HP, self.c_H, q_grasp, o, None)
        q_pre = approach[0]
        # The optimizer can only end where it keeps its margin: check the straight stretch and
        # the pre-grasp first, which is cheap, rather than let it fail slowly.
        for k, qk in enumerate(approach):
            # The pre-grasp keeps the margins; the stretch from it clears everything.
            dist, pair = st.min_distance(qk, max_distance=o.query_distance, real=k > 0)
            need = o.margin - o.margin_slack if k == 0 else o.check_clearance
            if dist < need:
                where = "the pre-grasp" if k == 0 else "the straight stretch"
                real = st.real_distance(dist, pair) if k == 0 else dist
                raise MotionPlanningError(
                    f"{where} collides: {pair[0]} and {pair[1]} at {real * 1000:.1f} mm",
                    MotionPlanningError.COLLISION,
                    stretch=MotionPlanningError.APPROACH,
                )
        path2, s2, T2 = time_scale(st.plant, approach, self.v_max, self.a_max, o)
        error = None
        unfollowed = None
        # The optimizer enforces the margin only at sampled path points: if the dense check
        # finds a collision between them, solve again with more samples.
        for factor in o.collision_refinements:
            transfer = transfer_path(st, q_home, q_pre, self.v_max, o, o.collision_samples * int(factor))
            tries = [(transfer, None)]
            if follow:
                tries.insert(0, self.follower.follow(transfer))
            for path, report in tries:
                context = {"report": report, "unfollowed": unfollowed, "home_why": home_why,
                           "approach_followed": follower is not None, "human_home": turned,
                           "approach_held": held, "approach_waypoints": len(approach) - 1}  # fmt: skip
                try:
                    return self._timed(path, path2, s2, T2, q_pre, q_grasp, shortened, context)
                except MotionPlanningError as exc:
                    if report is not None:  # the re-solved path failed: the plain one next
                        unfollowed = str(exc)
                        continue
                    error = exc
                    if exc.stretch != MotionPlanningError.TRANSFER:
                        raise  # more samples between home and the pre-grasp cannot mend it
        raise error

    def _timed(self, path, path2, s2, T2, q_pre, q_grasp, shortened, context) -> Motion:
        """The transfer path timed and joined to the timed straight stretch, then checked."""
        st, o = self.station, self.options
        path1, s1, T1 = time_scale(st.plant, path, self.v_max, self.a_max, o)
        t_a, q_a = checks.sample(self.bound, path1, s1, T1, 0.0, o)
        t_b, q_b = checks.sample(self.bound, path2, s2, T2, T1, o)
        t = np.r_[t_a, t_b[1:]]
        q = np.vstack([q_a, q_b[1:]])
        q[-1] = q_grasp  # the spline ends there; remove round-off
        # Every stretch stays within the limits by construction (bounded control points,
        # shape-preserving timing); a motion that does not is not one.
        outside = np.flatnonzero(np.any((q < st.q_lower - 1e-9) | (q > st.q_upper + 1e-9), axis=0))
        if outside.size:
            name = st.robot.joint_names[list(st.q_index).index(int(outside[0]))]
            raise MotionPlanningError(
                f"the timed path leaves the limits of {name}", MotionPlanningError.LIMITS,
                stretch=MotionPlanningError.TRANSFER,
            )  # fmt: skip
        return self._finish(t, q, len(t_a) - 1, q_pre, q_grasp, shortened, context)

    def _finish(self, t, q, pre_idx, q_pre, q_grasp, shortened, context) -> Motion:
        st, o = self.station, self.options
        steps = [self.bound.step(q[i], q[i + 1]) for i in range(len(q) - 1)]
        least, closest = checks.clearance(st, q, pre_idx, o)
        dev = checks.deviation(st, self.hand, self.p_HP, self.c_H, q[pre_idx:], q_grasp)
        el, el_s, hu_s = [], [], []
        for qi in q:
            p_WS, p_WE, p_WR = st.arm_points(qi)
            try:
                e = elbow_elevation(p_WS, p_WE, p_WR)
                el.append(e.unsigned_deg)
                el_s.append(e.signed_deg)
            except DegenerateArmError:
                el.append(np.nan)
                el_s.append(np.nan)
            try:
                hu_s.append(np.degrees(self.human_elevation(p_WR)))
            except DegenerateArmError:
                hu_s.append(np.nan)
        hu_s = np.array(hu_s)
        report = context["report"]
        like = likeness(t, el_s, hu_s, pre_idx, followed=report is not None)
        like = dataclasses.replace(like, reasons=self._reasons(like, el_s, hu_s, pre_idx, context))
        return Motion(
            t=t,
            q=np.array([st.q_named(qi) for qi in q]),
            elbow_elevation_deg=np.array(el),
            elbow_elevation_signed_deg=np.array(el_s),
            human_elbow_elevation_deg=np.abs(hu_s),
            pregrasp_index=int(pre_idx),
            q_pregrasp=st.q_named(q_pre),
            max_joint_step_deg=max(s[0] for s in steps) if steps else 0.0,
            max_point_step=max(s[1] for s in steps) if steps else 0.0,
            min_clearance=least,
            closest_pair=closest,
            approach_deviation=dev,
            velocity_limit=self.v_max.copy(),
            acceleration_limit=self.a_max.copy(),
            pregrasp_distance=o.pregrasp_distance if shortened is None else shortened[0],
            shortened_because=None if shortened is None else shortened[1],
            human_elbow_elevation_signed_deg=hu_s,
            human_likeness=like,
            start="human home" if context["human_home"] else "home",
            start_why=context["home_why"],
        )

    def _reasons(self, like, el_s, hu_s, pre_idx, context) -> tuple:
        """Why the elbow is farther from the human's than the goal, where it is."""
        o = self.options
        goal = o.human_goal_deg
        if not like.rms_deg > goal:
            return ()
        d = differences_deg(el_s, hu_s)
        if self.plane is not None:
            return (f"{self.plane.describe()}: no motion can follow the human elevation",)
        out = []
        if abs(d[0]) > goal:
            out.append(
                f"the home posture's elbow is {abs(d[0]):.1f} deg from the human's"
                + ("" if o.human_home else " (MotionOptions(human_home=True) starts from one turned to it)")
                + (f"; the home was kept: {context['home_why']}" if context["home_why"] else "")
            )
        if np.isfinite(d[-1]) and abs(d[-1]) > goal:
            out.append(
                f"the chosen grasp's elbow is {abs(d[-1]):.1f} deg from the human's (the grasp sets it)"
            )
        if like.approach_rms_deg > goal:
            if context["approach_followed"]:
                out.append(
                    "on the straight stretch the elbow turns from the grasp's elevation to the human's"
                )
                if context["approach_held"]:
                    out.append(
                        f"the collision margin held the elbow at {context['approach_held']} of "
                        f"{context['approach_waypoints']} straight-stretch waypoints"
                    )
            else:
                out.append(
                    "on the straight stretch the hand's pose is held: the elbow of a "
                    f"{len(self.station.q_index)}-joint arm follows from it"
                )
        report = context["report"]
        if report is None:
            why = f": {context['unfollowed']}" if context["unfollowed"] else ""
            out.append(f"the transfer is the plain collision-free path, not re-solved for the elbow{why}")
        else:
            if report["constrained"]:
                out.append(
                    f"the collision margin held the elbow off the human elevation at {report['constrained']} "
                    f"of {report['waypoints'] - 2} transfer waypoints"
                )
            if report["kept"]:
                out.append(
                    f"no posture within the joint limits and the margin turned the elbow at {report['kept']} "
                    f"of {report['waypoints'] - 2} transfer waypoints"
                )
            if like.transfer_rms_deg > goal and (abs(d[0]) > goal or abs(d[pre_idx]) > goal):
                out.append(
                    "the transfer blends from the home's and into the pre-grasp's elevation over "
                    f"{o.human_blend * 100:.0f} % of its path at each end"
                )
        return tuple(out)
