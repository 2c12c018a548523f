"""Arms whose geometry fixes the elbow's elevation, found from their joint axes, and what the
arm can reach at the chosen grasp."""

from types import SimpleNamespace

import numpy as np
import pytest
from conftest import OBJECTS
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant

import drake_grasp as dg
from drake_grasp import derive
from drake_grasp.cli import main
from drake_grasp.elbow import elbow_elevation
from drake_grasp.station import StationSetup, build_station


def sampled_elevations(station, n=200):
    """Unsigned elevations [deg] at seeded random postures within the limits."""
    rng = np.random.default_rng(11)
    out = []
    for q in rng.uniform(station.q_lower, station.q_upper, (n, len(station.q_lower))):
        try:
            out.append(elbow_elevation(*station.arm_points(q)).unsigned_deg)
        except dg.GraspPlanningError:
            pass
    return np.array(out)


def test_the_ur5e_keeps_its_elbow_in_the_plane_of_its_pan_axis():
    st = build_station(StationSetup(dg.get_robot("ur5e")))
    plane = st.elbow_plane
    assert plane is not None and plane.vertical and plane.joint == "shoulder_pan"
    assert plane.moving == ("shoulder_lift", "elbow")
    # Whatever the posture, the elevation is 0 or 180 deg.
    el = sampled_elevations(st)
    assert len(el) > 150 and np.all(np.minimum(el, 180.0 - el) < 1e-6)


@pytest.mark.parametrize("name", ["humanoid_right", "humanoid_left", "humanoid7_right"])
def test_the_humanoids_can_turn_their_elbow(name):
    st = build_station(StationSetup(dg.get_robot(name)))
    assert st.elbow_plane is None
    el = sampled_elevations(st)
    assert np.mean(np.minimum(el, 180.0 - el) > 5.0) > 0.8


PLANAR = """<?xml version="1.0"?>
<robot name="planar">
  <link name="base"/>
  <link name="l1"/><link name="l2"/><link name="l3"/><link name="l4"/>
  <joint name="pan" type="revolute"><parent link="base"/><child link="l1"/>
    <origin xyz="0 0 0.3"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="lift" type="revolute"><parent link="l1"/><child link="l2"/>
    <origin xyz="0 0 0.1"/><axis xyz="{lift}"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="elbow" type="revolute"><parent link="l2"/><child link="l3"/>
    <origin xyz="0.3 0 0"/><axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="wrist" type="revolute"><parent link="l3"/><child link="l4"/><origin xyz="0.25 {offset} 0"/>
    <axis xyz="1 0 0"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <link name="s"/><link name="e"/><link name="w"/>
  <joint name="fs" type="fixed"><parent link="l2"/><child link="s"/></joint>
  <joint name="fe" type="fixed"><parent link="l3"/><child link="e"/></joint>
  <joint name="fw" type="fixed"><parent link="l4"/><child link="w"/></joint>
</robot>
"""


def synthetic(tmp_path, *, lift="0 1 0", offset="0"):
    """A four-joint arm: pan (z), lift and elbow (y), a wrist roll at the wrist centre."""
    path = tmp_path / "arm.urdf"
    path.write_text(PLANAR.format(lift=lift, offset=offset))
    plant = MultibodyPlant(0.0)
    Parser(plant).AddModels(str(path))
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("base"))
    plant.Finalize()
    st = SimpleNamespace(plant=plant, plant_context=plant.CreateDefaultContext(), frame=plant.GetFrameByName)
    rng = np.random.default_rng(0)
    postures = [np.zeros(4), *rng.uniform(-2, 2, (3, 4))]
    return derive.elbow_plane(
        st, ("pan", "lift", "elbow", "wrist"), {"shoulder": "s", "elbow": "e", "wrist": "w"}, postures
    )


def test_a_synthetic_planar_arm(tmp_path):
    plane = synthetic(tmp_path)
    assert plane is not None and plane.vertical and plane.moving == ("lift", "elbow")
    assert "0 (elbow down) or 180 deg (elbow up)" in plane.describe()
    # A lift axis tilted out of square with the pan axis, or a wrist centre off the plane, frees it.
    assert synthetic(tmp_path, lift="0 0.995 0.0998") is None
    assert synthetic(tmp_path, offset="0.05") is None


def test_check_robot_says_whether_the_elevation_is_fixed(capsys):
    assert main(["check-robot", "ur5e"]) == 0
    out = capsys.readouterr().out
    assert (
        "elbow    fixed: the shoulder, elbow and wrist stay in a plane through the axis of shoulder_pan"
        in out
    )
    assert main(["check-robot", "humanoid7_right"]) == 0
    out = capsys.readouterr().out
    assert "elbow    not fixed by the joint geometry" in out
    assert "elbow elevation -8.0 deg at home, the human model's (soechting-dark) 0.4 deg" in out


def test_a_fixed_arm_is_ranked_elbow_down_and_says_so(ur5e_plan, capsys):
    names = [c["name"] for c in ur5e_plan.criteria]
    assert names == ["theta_6", "elbow_down", "friction_cone", "gravity_torque"]
    assert ur5e_plan.robot["elevation"]["fixed"] and ur5e_plan.robot["elevation"]["values_deg"] == [
        0.0,
        180.0,
    ]
    assert any("the ranking uses theta_6, elbow_down" in n for n in ur5e_plan.notes)
    # The score is the sum over those criteria: the elevation difference plays no part.
    for c in ur5e_plan.feasible:
        expected = sum(w["weight"] * (c.criteria[w["name"]] / w["scale"]) ** 2 for w in ur5e_plan.criteria)
        assert c.score == pytest.approx(expected)
    from drake_grasp.cli import _summary

    assert "difference not ranked (the arm's geometry fixes the elevation)" in _summary(ur5e_plan, None)


def test_the_elevation_range_at_the_chosen_grasp(ur5e_plan, bottle_plan):
    r = ur5e_plan.elevation_range
    assert r.postures >= 1 and r.method == "closed form"
    assert min(r.lo_deg, 180.0 - r.lo_deg) < 1e-6 and min(r.hi_deg, 180.0 - r.hi_deg) < 1e-6
    assert r.chosen_deg == pytest.approx(ur5e_plan.best.elbow_elevation_deg)
    h = bottle_plan.elevation_range
    assert h.lo_deg <= bottle_plan.best.elbow_elevation_deg <= h.hi_deg
    assert h.chosen_difference_deg == pytest.approx(bottle_plan.best.elevation_difference_deg, abs=1e-9)
    assert abs(h.best_difference_deg) <= abs(h.chosen_difference_deg) + 1e-9
    assert h.hand_poses == 72


def test_the_elevation_range_of_a_seven_joint_arm_is_its_swivel():
    plan = dg.plan_grasp(
        OBJECTS / "bottle.obj", robot="humanoid7_right", options=dg.PlanOptions(plan_motion=False)
    )
    r = plan.elevation_range
    assert r.signed_lo_deg <= plan.best.elbow_elevation_signed_deg <= r.signed_hi_deg
    assert r.postures > 2
