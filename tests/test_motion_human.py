"""The elbow along the reaching motion against the human model, recomputed independently."""

import numpy as np
import pytest
from conftest import OBJECTS, REPO, independent_plant
from pydrake.math import RigidTransform

import drake_grasp as dg
from drake_grasp.elbow import elbow_elevation
from drake_grasp.motion.human import differences_deg, likeness, smooth_path

BOTTLE = OBJECTS / "bottle.obj"
X_WO = RigidTransform([0.38, 0.0, 0.0])
GOAL_DEG = 5.0


@pytest.fixture(scope="module")
def redundant():
    """The 7-joint arm, whose elbow can turn with the hand held, in the empty scene."""
    return dg.plan_grasp(BOTTLE, X_WO=X_WO, robot="humanoid7_right")


def recompute(plan):
    """Signed robot and human elevations [deg] of every stored sample, from an independent
    plant's forward kinematics and the human model evaluated here."""
    plant, ctx = independent_plant(plan)
    f = plan.robot["frames"]
    names = plan.robot["joint_names"]

    def points(q):
        full = np.zeros(plant.num_positions())
        for n, v in zip(names, q, strict=True):
            full[plant.GetJointByName(n).position_start()] = v
        plant.SetPositions(ctx, full)
        return [
            plant.GetFrameByName(f[k]).CalcPoseInWorld(ctx).translation()
            for k in ("shoulder", "elbow", "wrist")
        ]

    S, E, R = points(plan.motion.q[0])
    arm = np.linalg.norm(E - S) + np.linalg.norm(R - E)
    model = dg.human_model(plan.options["human"], side=plan.robot["side"])
    X_BW = plant.GetFrameByName(f["body"]).CalcPoseInWorld(ctx).inverse()
    robot, human = [], []
    for q in plan.motion.q:
        S, E, R = points(q)
        robot.append(elbow_elevation(S, E, R).signed_deg)
        human.append(np.degrees(model.elevation(X_BW.multiply(R) * 0.60 / arm)))
    return np.array(robot), np.array(human)


def test_recorded_likeness_equals_an_independent_recomputation(redundant):
    m = redundant.motion
    robot, human = recompute(redundant)
    np.testing.assert_allclose(m.elbow_elevation_signed_deg, robot, atol=1e-6)
    np.testing.assert_allclose(m.human_elbow_elevation_signed_deg, human, atol=1e-6)
    d = (human - robot + 180.0) % 360.0 - 180.0
    like = m.human_likeness
    assert like.rms_deg == pytest.approx(np.sqrt(np.mean(d**2)), abs=1e-6)
    assert like.worst_deg == pytest.approx(np.abs(d).max(), abs=1e-6)
    assert like.worst_time == pytest.approx(m.t[int(np.argmax(np.abs(d)))])
    assert like.samples == len(m.t) and like.excluded == 0
    k = m.pregrasp_index
    assert like.transfer_rms_deg == pytest.approx(np.sqrt(np.mean(d[: k + 1] ** 2)), abs=1e-6)
    assert like.approach_rms_deg == pytest.approx(np.sqrt(np.mean(d[k:] ** 2)), abs=1e-6)


def test_the_redundant_arm_follows_the_human_model(redundant):
    like = redundant.motion.human_likeness
    assert like.followed
    assert like.rms_deg <= GOAL_DEG and like.reasons == ()
    # The plain collision-free path, not re-solved, does not.
    plain = dg.plan_grasp(
        BOTTLE,
        X_WO=X_WO,
        robot="humanoid7_right",
        options=dg.PlanOptions(motion=dg.MotionOptions(human_follow=False)),
    )
    assert plain.best_index == redundant.best_index
    assert plain.motion.human_likeness.rms_deg > like.rms_deg + 1.0
    assert not plain.motion.human_likeness.followed


@pytest.mark.parametrize("robot", ["humanoid_right", "humanoid_left"])
def test_the_six_joint_humanoids_start_human_like_and_follow(robot):
    """The shipped home is turned toward the human elevation (as far as the torso allows), so
    the default arm's motion in the empty scene meets the goal without any option."""
    plan = dg.plan_grasp(BOTTLE, X_WO=X_WO, robot=robot)
    m, like = plan.motion, plan.motion.human_likeness
    assert m.start == "home" and like.followed
    np.testing.assert_allclose(m.q[0], dg.get_robot(robot).home_q, atol=1e-9)
    d0 = differences_deg(m.elbow_elevation_signed_deg[:1], m.human_elbow_elevation_signed_deg[:1])[0]
    assert abs(d0) < 9.0  # the old home was 13.4 deg off
    assert like.rms_deg <= GOAL_DEG and like.reasons == ()


def test_the_followed_motion_stays_within_its_checks(redundant):
    m = redundant.motion
    assert m.min_clearance > 0.0
    assert np.degrees(np.abs(np.diff(m.q, axis=0))).max() <= 1.0 + 1e-9
    np.testing.assert_allclose(m.q[0], dg.get_robot("humanoid7_right").home_q, atol=1e-9)
    np.testing.assert_allclose(m.q[-1], redundant.best.q, atol=1e-9)


def test_likeness_round_trips_through_the_plan_file(redundant, tmp_path):
    back = dg.load_plan(redundant.to_json(tmp_path / "p.json"))
    assert back.motion.human_likeness == redundant.motion.human_likeness
    np.testing.assert_allclose(
        back.motion.human_elbow_elevation_signed_deg, redundant.motion.human_elbow_elevation_signed_deg
    )


def test_a_human_home_keeps_the_wrist_and_turns_the_elbow():
    q_home = (0.0, 0.2, 0.0, 2.3, 0.0, 0.0, 0.0)  # elbow -13 deg, the human's 0.4 deg
    plan = dg.plan_grasp(
        BOTTLE,
        X_WO=X_WO,
        robot="humanoid7_right",
        home_q=q_home,
        options=dg.PlanOptions(motion=dg.MotionOptions(human_home=True)),
    )
    m = plan.motion
    assert m.start == "human home" and m.start_why is None
    from drake_grasp.station import StationSetup, build_station

    st = build_station(StationSetup(dg.get_robot("humanoid7_right")))
    home = st.arm_points(st.q_full(np.array(q_home)))
    start = st.arm_points(st.q_full(m.q[0]))
    np.testing.assert_allclose(start[2], home[2], atol=0.0011)  # the wrist stays
    d0 = differences_deg(m.elbow_elevation_signed_deg[:1], m.human_elbow_elevation_signed_deg[:1])[0]
    d_home = differences_deg([elbow_elevation(*home).signed_deg], m.human_elbow_elevation_signed_deg[:1])[0]
    assert abs(d0) < abs(d_home) - 3.0  # the torso keeps it from the human's 0.4 deg
    assert st.min_distance(st.q_full(m.q[0]), real=True)[0] >= 0.02 - 1e-3


def test_a_six_joint_arm_says_why_among_obstacles():
    plan = dg.plan_scene(REPO / "models" / "scenes" / "box_in_front.yaml")
    like = plan.motion.human_likeness
    assert like.rms_deg > GOAL_DEG
    text = " ".join(like.reasons)
    assert "chosen grasp's elbow is" in text and "6-joint arm follows from it" in text


def test_an_arm_whose_geometry_fixes_the_elevation_says_so():
    plan = dg.plan_grasp(BOTTLE, robot="ur5e", options=dg.PlanOptions(max_candidates=8))
    like = plan.motion.human_likeness
    assert not like.followed
    assert any("0 (elbow down) or 180 deg (elbow up): no motion can follow" in r for r in like.reasons)


def test_likeness_wraps_and_skips_undefined_samples():
    t = np.arange(5.0)
    robot = np.array([179.0, 10.0, np.nan, -20.0, 0.0])
    human = np.array([-179.0, 13.0, 5.0, -20.0, 4.0])
    like = likeness(t, robot, human, 2, followed=True)
    d = np.array([2.0, 3.0, 0.0, 4.0])  # -179 - 179 is 2 deg across the back, not -358
    assert like.rms_deg == pytest.approx(np.sqrt(np.mean(d**2)))
    assert like.worst_deg == 4.0 and like.worst_index == 4 and like.worst_time == 4.0
    assert like.samples == 4 and like.excluded == 1
    assert like.transfer_rms_deg == pytest.approx(np.sqrt((4 + 9) / 2))
    assert like.approach_rms_deg == pytest.approx(np.sqrt(16 / 2))


def test_smoothing_keeps_the_ends_at_rest():
    s = np.linspace(0.0, 1.0, 31)
    rng = np.random.default_rng(0)
    waypoints = np.c_[s, s**2] + rng.normal(0.0, 1e-3, (31, 2))
    waypoints[0], waypoints[-1] = [0.0, 0.0], [1.0, 1.0]
    out = smooth_path(waypoints, s, 10, 101)
    np.testing.assert_allclose(out[0], [0.0, 0.0])
    np.testing.assert_allclose(out[-1], [1.0, 1.0])
    # At rest at both ends: the steps grow from zero as under constant acceleration (1, 3, 5, ...),
    # where a start at speed would make the first two about equal.
    steps = np.linalg.norm(np.diff(out, axis=0), axis=1)
    assert steps[0] < 0.5 * steps[1] and steps[-1] < 0.5 * steps[-2]
    np.testing.assert_allclose(out[50], [0.5, 0.25], atol=5e-3)  # the scatter is smoothed away
