"""A grasp the hand cannot leave along its approach axis is no grasp: the verification backs
the hand alone off from the grasp and keeps the margin all the way, and the arm must follow
it there within its joint limits."""

import dataclasses

import numpy as np
import pytest
from conftest import REPO
from pydrake.geometry import Box
from pydrake.math import RigidTransform, RotationMatrix

import drake_grasp as dg
from drake_grasp.evaluate import human_reference
from drake_grasp.ik import GraspIK, IKOptions
from drake_grasp.motion.approach import approach_path
from drake_grasp.motion.errors import MotionPlanningError
from drake_grasp.motion.options import MotionOptions
from drake_grasp.scene import Obstacle
from drake_grasp.station import StationSetup, build_station

P_WH = np.array([0.40, 0.0, 0.30])  # hand frame, approach straight down (-z): backs off up
PALM_TOP = P_WH[2] - 0.02  # the shipped hand's palm box spans 20-80 mm behind the hand frame


def _ik(gap: float, **options) -> GraspIK:
    """A station with a 20 mm plate ``gap`` above the palm's back face."""
    plate = Obstacle("plate", Box(0.3, 0.3, 0.02), RigidTransform([0.40, 0.0, PALM_TOP + gap + 0.01]))
    station = build_station(StationSetup(dg.get_robot("humanoid_right"), obstacles=(plate,)))
    return GraspIK(station, human_reference(station, "soechting-dark", 0.3, 0.3), IKOptions(**options))


X_WH = RigidTransform(RotationMatrix.MakeYRotation(np.pi), P_WH)


def test_backing_off_toward_a_plate_stops_where_the_margin_is_lost():
    # 25 mm above the palm: 10 mm out leaves 15 mm, 20 mm out leaves 5 mm < the 10 mm margin.
    out_mm, hand, scene, d = _ik(0.025).backoff.blocked(X_WH)
    assert (out_mm, hand, scene) == (20, "hand/palm", "plate")
    assert d == pytest.approx(0.005, abs=1e-6)


def test_a_plate_beyond_the_backoff_and_margin_does_not_block():
    assert _ik(0.045).backoff.blocked(X_WH) is None  # 30 mm out leaves 15 mm
    assert _ik(0.025, backoff=0.01).backoff.blocked(X_WH) is None  # only 10 mm asked
    with pytest.raises(dg.OptionsError, match=r"backoff=-0.01"):
        IKOptions(backoff=-0.01)


def test_a_wedged_grasp_is_rejected_before_the_motion():
    """The post in front of the bottle leaves grasps with the palm against it: they are not
    feasible, so every grasp the ranking offers has its reaching motion."""
    plan = dg.plan_scene(REPO / "models" / "scenes" / "post_blocks_front.yaml")
    wedged = [c for c in plan.candidates if "cannot back off" in c.reason]
    assert wedged and all(c.code == "unverified" for c in wedged)
    assert all("post" in c.reason for c in wedged)
    assert not [c for c in plan.candidates if c.code == "no_motion"]
    assert plan.motion is not None and plan.best.feasible


def test_a_grasp_the_arm_cannot_back_off_from_is_rejected():
    """The bottle raised at (0.25, -0.10, 0.35) m beside the arm: without the check, the best
    posture has its elbow at the end of its range, and the motion's own straight stretch
    (SNOPT, 0.2 mm and 0.2 deg at each waypoint) cannot back the hand off 3 cm from it. With
    the check (the default) the best posture can be backed off, by both."""
    top = 0.35 - 0.001
    kw = dict(
        X_WO=RigidTransform([0.25, -0.10, 0.35]),
        obstacles=(Obstacle("support", Box(0.05, 0.05, top), RigidTransform([0.25, -0.10, top / 2])),),
    )
    grasp = dg.PlanOptions(plan_motion=False)
    loose = dataclasses.replace(grasp, ik=dataclasses.replace(grasp.ik, pregrasp_reach=False))
    plans = {o.ik.pregrasp_reach: dg.plan_grasp(REPO / "models" / "objects" / "bottle.obj", options=o, **kw)
             for o in (grasp, loose)}  # fmt: skip
    station = build_station(StationSetup(dg.get_robot("humanoid_right")))
    gik = GraspIK(station, human_reference(station, "soechting-dark", 0.3, 0.3), IKOptions())
    hand = station.frame(station.robot.hand_frame)
    motion = MotionOptions(pregrasp_distance=0.03)
    for reach, plan in plans.items():
        q = station.q_full(np.asarray(plan.best.q))
        station.set_q(q)
        X_WH_grasp = hand.CalcPoseInWorld(station.plant_context)
        lost = gik.backoff.unreachable(q, X_WH_grasp)
        if reach:
            assert lost is None
            path, shortened, _ = approach_path(station, hand, gik.p_HP, gik.c_H, q, motion)
            assert shortened is None and len(path) > 1
        else:
            assert lost is not None and lost[0] <= 30
            with pytest.raises(MotionPlanningError, match="joint limits"):
                approach_path(station, hand, gik.p_HP, gik.c_H, q, motion)
    assert plans[True].best.score > plans[False].best.score
