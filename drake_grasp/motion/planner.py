"""The reaching motion, stretch by stretch: the straight approach (:mod:`.approach`), home to
the pre-grasp (:mod:`.transfer`), timing (:mod:`.timing`) and the dense checks (:mod:`.checks`)."""

from __future__ import annotations

import numpy as np

from ..elbow import elbow_elevation
from ..errors import DegenerateArmError
from . import checks
from .approach import approach_path
from .errors import MotionPlanningError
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

    def plan(self, q_home: np.ndarray, q_grasp: np.ndarray) -> Motion:
        """The reaching motion from q_home to q_grasp (plant order).

        Raises:
            MotionPlanningError: with the kind and the stretch that failed.
        """
        st, o = self.station, self.options
        d, pair = st.min_distance(q_home, max_distance=o.query_distance)
        if d < o.check_clearance:
            raise MotionPlanningError(
                f"the home posture is in collision: {pair[0]} and {pair[1]} at {d * 1000:.1f} mm",
                MotionPlanningError.HOME,
            )
        approach, shortened = approach_path(st, self.hand, self.p_HP, self.c_H, q_grasp, o)
        q_pre = approach[0]
        # The optimizer can only end where it keeps its margin: check the straight stretch and
        # the pre-grasp first, which is cheap, rather than let it fail slowly.
        for k, qk in enumerate(approach):
            dist, pair = st.min_distance(qk, max_distance=o.query_distance)
            need = o.margin - o.margin_slack if k == 0 else o.check_clearance
            if dist < need:
                where = "the pre-grasp" if k == 0 else "the straight stretch"
                raise MotionPlanningError(
                    f"{where} collides: {pair[0]} and {pair[1]} at {dist * 1000:.1f} mm",
                    MotionPlanningError.COLLISION,
                    stretch=MotionPlanningError.APPROACH,
                )
        path2, s2, T2 = time_scale(st.plant, approach, self.v_max, self.a_max, o)
        error = None
        # The optimizer enforces the margin only at sampled path points: if the dense check
        # finds a collision between them, solve again with more samples.
        for factor in o.collision_refinements:
            transfer = transfer_path(st, q_home, q_pre, self.v_max, o, o.collision_samples * int(factor))
            path1, s1, T1 = time_scale(st.plant, transfer, self.v_max, self.a_max, o)
            t_a, q_a = checks.sample(self.bound, path1, s1, T1, 0.0, o)
            t_b, q_b = checks.sample(self.bound, path2, s2, T2, T1, o)
            t = np.r_[t_a, t_b[1:]]
            q = np.vstack([q_a, q_b[1:]])
            q[-1] = q_grasp  # the spline ends there; remove round-off
            try:
                return self._finish(t, q, len(t_a) - 1, q_pre, q_grasp, shortened)
            except MotionPlanningError as exc:
                error = exc
                if exc.stretch == MotionPlanningError.APPROACH:
                    break  # more samples between home and the pre-grasp cannot mend it
        raise error

    def _finish(self, t, q, pre_idx, q_pre, q_grasp, shortened) -> Motion:
        st, o = self.station, self.options
        steps = [self.bound.step(q[i], q[i + 1]) for i in range(len(q) - 1)]
        least, closest = checks.clearance(st, q, pre_idx, o)
        dev = checks.deviation(st, self.hand, self.p_HP, self.c_H, q[pre_idx:], q_grasp)
        el, el_s, hu = [], [], []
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
                hu.append(abs(np.degrees(self.human_elevation(p_WR))))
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
            min_clearance=least,
            closest_pair=closest,
            approach_deviation=dev,
            velocity_limit=self.v_max.copy(),
            acceleration_limit=self.a_max.copy(),
            pregrasp_distance=o.pregrasp_distance if shortened is None else shortened[0],
            shortened_because=None if shortened is None else shortened[1],
        )
