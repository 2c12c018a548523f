"""A grasp the arm can leave: the back-off checks of a verified posture (docs/method.md,
"Every answer is checked").

From the grasp, the hand is backed off along its approach axis every ``backoff_step`` up to
``backoff`` (the reaching motion's shortest pre-grasp). The hand alone (the hand sweep's
floating copy) must keep the margin all the way: a palm wedged against an obstacle behind it
cannot be reached either. The arm must follow it there too (``pregrasp_reach``): Newton
steps from the grasp posture alone, one step at a time, within the joint limits; an arm
without a free angle (six joints or fewer) must keep the margins there too, since the hand's
pose alone fixes its posture and the motion's straight stretch passes through those very
postures (an arm with one can turn its elbow away, as the motion's waypoints do). Only the
grasp posture's own continuation counts, since the motion's straight stretch is that
continuation; another branch reaching the pose would not be reached by it.
"""

from __future__ import annotations

import numpy as np
from pydrake.math import RigidTransform

from .pose_ik import PoseIK


class Backoff:
    """The back-off checks of one :class:`~drake_grasp.ik.GraspIK` (its station, hand sweep,
    options and counts)."""

    def __init__(self, gik):
        self.gik = gik
        self._follower = None  # PoseIK of the hand frame, Newton steps only

    def poses(self, X_WH: RigidTransform) -> list:
        """``(mm out, hand pose)`` of each step backed off from X_WH."""
        o = self.gik.options
        c_W = X_WH.rotation().multiply(self.gik.c_H)
        n = max(1, int(np.ceil(o.backoff / o.backoff_step - 1e-9)))
        return [(round(out * 1000), RigidTransform(X_WH.rotation(), X_WH.translation() - out * c_W))
                for out in o.backoff * np.arange(1, n + 1) / n]  # fmt: skip

    def blocked(self, X_WH: RigidTransform) -> tuple | None:
        """None when the hand alone keeps the margin (less the verification's slack) all the
        way, else ``(mm out, hand geometry, scene geometry, distance [m])`` at the first step
        that does not."""
        gik = self.gik
        keep = gik.options.collision_margin - gik.options.verify_distance_slack
        for mm, X in self.poses(X_WH):
            gik.counts["hand_queries"] += 1
            near = [x for x in gik.hand_sweep.blocking_pairs(X) if x[2] < keep]
            if near:
                hand, scene, d = min(near, key=lambda x: x[2])
                return mm, hand, scene, gik.hand_sweep.real_distance(scene, d)
        return None

    def unreachable(self, q_full: np.ndarray, X_WH: RigidTransform) -> tuple | None:
        """``(mm out, why)`` where the arm loses the hand (Newton steps from the last posture
        reached): out of reach or the joint limits, or (without a free angle) within the
        margin of something; None when it follows all the way."""
        gik, o = self.gik, self.gik.options
        st = gik.station
        if self._follower is None:
            self._follower = PoseIK(st, st.robot.hand_frame, analytic=False, library_size=0)
        keep = o.collision_margin - o.verify_distance_slack
        fixed = len(st.q_index) <= 6  # no free angle: these postures are the motion's
        q = np.asarray(q_full, float)
        for mm, X in self.poses(X_WH):
            gik.counts["follow_steps"] += 1
            q = self._follower.follow(X, q)
            if q is None:
                return mm, "out of reach or joint limits"
            if not fixed:
                continue
            gik.counts["distance_queries"] += 1
            dist, pair = st.min_distance(q, max_distance=keep)
            if dist < keep:
                return mm, f"{pair[0]} and {pair[1]} at {st.real_distance(dist, pair) * 1000:.1f} mm"
        return None

    def check(self, q_full: np.ndarray, X_WH: RigidTransform) -> tuple:
        """``(reason or None, mm out where the arm lost the hand or None)`` of a posture that
        passed every other check (the arm is followed only where the hand alone is free)."""
        o = self.gik.options
        if o.backoff <= 0:
            return None, None
        blocked = self.blocked(X_WH)
        if blocked:
            return (
                f"the hand cannot back off {o.backoff * 1000:.0f} mm along its approach axis: "
                f"{blocked[0]} mm out, {blocked[1]} and {blocked[2]} at {blocked[3] * 1000:.1f} mm"
            ), None
        if not o.pregrasp_reach:
            return None, None
        lost = self.unreachable(q_full, X_WH)
        if lost is None:
            return None, None
        return (
            f"the arm cannot follow the hand backing off {o.backoff * 1000:.0f} mm along its "
            f"approach axis: lost {lost[0]} mm out ({lost[1]})"
        ), lost[0]
