"""The straight stretch: the hand backs off along its approach axis, orientation fixed, by IK
at waypoints a few millimetres apart; its first waypoint is the pre-grasp."""

from __future__ import annotations

import numpy as np
from pydrake.math import RotationMatrix
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.solvers import Solve

from .errors import MotionPlanningError
from .human import smoothstep, wrap


def approach_path(station, hand, p_HP, c_H, q_grasp, o, follower=None) -> tuple:
    """Joint waypoints from the pre-grasp (first) to the grasp (last), hand on a line.

    The hand backs off ``pregrasp_distance``; where the IK fails farther out than
    ``min_pregrasp_distance``, the back-off stops at the last waypoint solved (a shorter
    pre-grasp), else :class:`MotionPlanningError` says why (reach, joint limits, collision).
    With a ``follower`` (:class:`~.human.ElbowFollower`; for an arm whose elbow can turn with
    the hand's pose held), each waypoint's elbow is also pulled toward the human elevation,
    the grasp's own difference fading over the back-off. A waypoint the IK cannot solve is
    tried again at half the step from the last one solved (``approach_halvings`` times),
    since a nearer warm start often succeeds where the farther one stalls.
    Returns ``(waypoints, shortened, held)``: ``shortened`` is ``(distance, why)`` or None,
    ``held`` the number of waypoints at which the margin had to be imposed.
    """
    st = station
    st.set_q(q_grasp)
    X_WH = hand.CalcPoseInWorld(st.plant_context)
    approach = X_WH.rotation().multiply(c_H)
    p_grasp = X_WH.multiply(p_HP)
    total = o.pregrasp_distance
    path = [np.asarray(q_grasp, float)]
    held = 0
    offset = 0.0
    if follower is not None:
        phi, gamma = follower.elevations(path[0])
        offset = 0.0 if phi is None or gamma is None else wrap(phi - gamma)
    done, step = 0.0, o.approach_step
    while done < total - 1e-12:
        out = min(total, done + step)
        q = _waypoint(st, hand, p_HP, p_grasp - approach * out, X_WH, path[-1], o, follower,
                      -approach * (out - done), offset * (1.0 - smoothstep(out / total)))  # fmt: skip
        if q is None and step > o.approach_step / 2**o.approach_halvings * 1.5:
            step /= 2.0  # a waypoint nearer the last one solved starts the IK closer to it
            continue
        if q is None:
            kind, why = why_not(st, hand, p_HP, p_grasp - approach * out, X_WH, path[-1], o)
            if done >= o.min_pregrasp_distance - 1e-9:
                return np.array(path[::-1]), (done, why), held
            raise MotionPlanningError(
                f"the hand cannot back off {o.min_pregrasp_distance * 100:.0f} cm along its approach "
                f"axis: {out * 1000:.0f} mm out, {why}",
                kind,
                stretch=MotionPlanningError.APPROACH,
            )
        q, was_held = q
        held += was_held
        path.append(q)
        done, step = out, min(o.approach_step, 2.0 * step)
    return np.array(path[::-1]), None, held


def _waypoint(st, hand, p_HP, p, X_WH, q_last, o, follower, dp_W, elbow_offset):
    """The posture holding the pinch point at p with the grasp's orientation, near
    ``q_last``: ``(q, held)`` with ``held`` 1 when the margin had to be imposed, or None."""
    ik = _line_ik(st, hand, p_HP, p, X_WH, o, limits=True)
    ik.get_mutable_prog().AddQuadraticErrorCost(np.eye(len(q_last)), q_last, ik.q())
    if follower is not None:
        # The hand keeps its orientation: the wrist centre moves with it.
        follower.add_elbow_cost(ik, q_last, dp_W, elbow_offset)
    result = Solve(ik.prog(), q_last)
    held = 0
    if result.is_success() and st.min_distance(result.GetSolution(ik.q()))[0] < o.margin - o.margin_slack:
        # A redundant arm can drift into itself or the scene: keep the margin explicitly.
        for c in st.distance_constraints(o.margin, o.influence_distance):
            ik.get_mutable_prog().AddConstraint(c, ik.q())
        result = Solve(ik.prog(), q_last)
        held = 1
    return (result.GetSolution(ik.q()), held) if result.is_success() else None


def _line_ik(st, hand, p_HP, p, X_WH, o, *, limits: bool):
    b = o.line_position_bound
    ik = InverseKinematics(st.plant, st.plant_context, with_joint_limits=limits)
    ik.AddPositionConstraint(hand, p_HP, st.plant.world_frame(), p - b, p + b)
    ik.AddOrientationConstraint(
        st.plant.world_frame(), X_WH.rotation(), hand, RotationMatrix(), np.radians(o.line_angle_bound_deg)
    )
    return ik


def why_not(st, hand, p_HP, p, X_WH, q_seed, o) -> tuple:
    """Why the hand pose at p cannot be held: ``(kind, words)``: out of reach, a joint
    limit or a collision (solved once more without the joint limits to tell)."""
    free = _line_ik(st, hand, p_HP, p, X_WH, o, limits=False)
    free.get_mutable_prog().AddQuadraticErrorCost(np.eye(len(q_seed)), q_seed, free.q())
    result = Solve(free.prog(), q_seed)
    if not result.is_success():
        return MotionPlanningError.REACH, "the hand pose is out of the arm's reach"
    q = result.GetSolution(free.q())
    over = [
        n
        for n, i in zip(st.robot.joint_names, st.q_index, strict=True)
        if not st.q_lower[i] - 1e-6 <= q[i] <= st.q_upper[i] + 1e-6
    ]
    if over:
        return (
            MotionPlanningError.LIMITS,
            f"the joint limits stop it ({', '.join(over)} would leave its range)",
        )
    d, pair = st.min_distance(q)
    if pair is not None and d < o.margin:
        return (
            MotionPlanningError.COLLISION,
            f"a collision stops it ({pair[0]} and {pair[1]} at {st.real_distance(d, pair) * 1000:.1f} mm)",
        )
    return MotionPlanningError.OPTIMIZER, "the solver found no posture (near the joint limits or a collision)"
