"""A grasp the hand cannot leave along its approach axis is no grasp: the verification backs
the hand alone off from the grasp and keeps the margin all the way."""

import numpy as np
import pytest
from conftest import REPO
from pydrake.geometry import Box
from pydrake.math import RigidTransform, RotationMatrix

import drake_grasp as dg
from drake_grasp.evaluate import human_reference
from drake_grasp.ik import GraspIK, IKOptions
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
    out_mm, hand, scene, d = _ik(0.025).backoff_blocked(X_WH)
    assert (out_mm, hand, scene) == (20, "hand/palm", "plate")
    assert d == pytest.approx(0.005, abs=1e-6)


def test_a_plate_beyond_the_backoff_and_margin_does_not_block():
    assert _ik(0.045).backoff_blocked(X_WH) is None  # 30 mm out leaves 15 mm
    assert _ik(0.025, backoff=0.01).backoff_blocked(X_WH) is None  # only 10 mm asked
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
