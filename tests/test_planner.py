import dataclasses
import json

import numpy as np
import pytest
from conftest import OBJECTS, assert_holds_the_couple, independent_plant
from pydrake.math import RigidTransform

import drake_grasp as dg
from drake_grasp.elbow import elbow_elevation


def test_every_feasible_answer_checks_out_by_forward_kinematics(bottle_plan):
    plan = bottle_plan
    assert plan.best is not None and len(plan.feasible) >= 2
    plant, ctx = independent_plant(plan)
    frames = plan.robot["frames"]
    for c in plan.feasible:
        # The couple's line crosses the pad faces midway between the pads, not always at the
        # pinch point: anywhere on the pads' shared face.
        assert_holds_the_couple(plan, plant, ctx, c)
        S, E, W = (
            plant.GetFrameByName(frames[k]).CalcPoseInWorld(ctx).translation()
            for k in ("shoulder", "elbow", "wrist")
        )
        phi = elbow_elevation(S, E, W)
        assert phi.unsigned_deg == pytest.approx(c.elbow_elevation_deg, abs=1e-6)
        assert c.elevation_difference_deg == pytest.approx(
            c.human_elbow_elevation_deg - c.elbow_elevation_deg
        )
        q = plant.GetPositions(ctx)
        assert np.degrees(q[plant.GetJointByName("wrist_flexion").position_start()]) == pytest.approx(
            c.wrist_joint_angle_deg
        )
        # The real distance of the pair nearest its margin: the object's (2 mm) at least, less
        # the verification's slack (each pair's own margin: tests/test_margins.py).
        assert c.min_distance >= plan.options["ik"]["object_margin"] - 0.001


def test_best_is_the_minimum_score_and_pareto_contains_it(bottle_plan):
    scores = [c.score for c in bottle_plan.feasible]
    assert bottle_plan.best.score == min(scores)
    assert bottle_plan.best.pareto
    for c in bottle_plan.candidates:
        assert c.feasible or c.reason


def test_contacts_lie_on_the_object(bottle_plan):
    mesh = dg.load_mesh(OBJECTS / "bottle.obj")
    mesh.apply_transform(np.array(bottle_plan.object["X_WO"]))
    for c in bottle_plan.feasible:
        _, dist, _ = mesh.nearest.on_surface(c.contacts)
        assert dist.max() < 1e-4


def test_json_round_trip(bottle_plan, tmp_path):
    path = bottle_plan.to_json(tmp_path / "p.json")
    data = json.loads(path.read_text())
    assert data["object"]["path"] == "models/objects/bottle.obj"
    assert np.array(data["object"]["X_WO"]).shape == (4, 4)
    assert data["options"]["voxel_pitch"] == pytest.approx(bottle_plan.object["voxel_pitch"])
    back = dg.load_plan(path)
    assert back.best_index == bottle_plan.best_index
    assert json.loads(json.dumps(back.to_dict())) == json.loads(json.dumps(bottle_plan.to_dict()))
    np.testing.assert_array_equal(back.best.q, bottle_plan.best.q)


def test_load_plan_rejects_other_files(tmp_path):
    p = tmp_path / "x.json"
    p.write_text('{"a": 1}')
    with pytest.raises(dg.OptionsError, match="not a drake-grasp plan"):
        dg.load_plan(p)


def test_default_pose_rests_on_the_table(bottle_plan):
    X = np.array(bottle_plan.object["X_WO"])
    np.testing.assert_allclose(X[:3, 3], [0.36, 0.0, 0.0], atol=1e-9)


@pytest.mark.parametrize("bad", [np.full((4, 4), np.nan), np.eye(3), np.diag([2.0, 1, 1, 1])])
def test_bad_pose(bad):
    with pytest.raises(dg.InvalidPoseError):
        dg.plan_grasp(OBJECTS / "box.obj", X_WO=bad)


def test_object_below_the_table():
    with pytest.raises(dg.InvalidPoseError, match="below the table"):
        dg.plan_grasp(OBJECTS / "box.obj", X_WO=RigidTransform([0.36, 0, -0.05]))


def test_too_wide():
    with pytest.raises(dg.ObjectTooWideError, match="too wide for the hand"):
        dg.plan_grasp(OBJECTS / "ball.obj", scale=2.0)


def test_out_of_reach():
    with pytest.raises(dg.ObjectOutOfReachError, match="out of reach"):
        dg.plan_grasp(OBJECTS / "box.obj", X_WO=RigidTransform([1.5, 0, 0]))


def test_infeasible_is_a_result_with_reasons():
    # A box lying flat: its only fitting couples pass 20 mm above the table, too low for
    # the fingers with the 1 cm margin.
    plan = dg.plan_grasp(OBJECTS / "box.obj", rpy_deg=(90, 0, 0), options=dg.PlanOptions(max_candidates=4))
    assert plan.best is None and plan.counts["feasible"] == 0
    assert all(c.reason and not c.feasible for c in plan.candidates)
    assert any("the hand meets" in c.reason and "table" in c.reason for c in plan.candidates)


def test_max_candidates_spreads_over_the_couples():
    o = dict(plan_motion=False)
    every = dg.plan_grasp(OBJECTS / "bottle.obj", options=dg.PlanOptions(**o))
    few = dg.plan_grasp(OBJECTS / "bottle.obj", options=dg.PlanOptions(max_candidates=5, **o))
    skipped = [c.index for c in few.candidates if c.reason == "not planned (max_candidates)"]
    fit = ("too_wide", "too_narrow", "oblique", "outside_cone", "out_of_reach")
    searched = [c.index for c in every.candidates if c.code not in fit]
    kept = [i for i in searched if i not in skipped]
    assert len(kept) == 5 and len(skipped) == len(searched) - 5
    # Spread over the couples (in the order of their axis groups): five groups, not one.
    assert len({few.candidates[i].group for i in kept}) == 5


def test_stage_api_alone():
    shape = dg.analyze_object(OBJECTS / "ball.obj")
    contacts = dg.sample_contacts(shape, alpha_step_deg=30, beta_step_deg=10)
    assert contacts.points_O.shape == (6, 36, 3)
    search = dg.find_couples(contacts)
    assert all(c.fits for c in search.fitting)


def test_a_plan_is_repeatable():
    o = dict(plan_motion=False, max_candidates=24)
    first = dg.plan_grasp(OBJECTS / "bottle.obj", options=dg.PlanOptions(**o))
    again = dg.plan_grasp(OBJECTS / "bottle.obj", options=dg.PlanOptions(**o))
    assert json.dumps([c.to_dict() for c in first.candidates]) == json.dumps(
        [c.to_dict() for c in again.candidates]
    )
    assert first.best_index == again.best_index is not None


def _plan_dicts(plan):
    return json.dumps([c.to_dict() for c in plan.candidates], sort_keys=True)


def test_an_edited_model_file_is_read_again(tmp_path):
    import shutil

    spec = dg.get_robot("humanoid_right")
    urdf = tmp_path / spec.model_file.name
    shutil.copy(spec.model_file, urdf)
    mine = dataclasses.replace(spec, model_file=urdf)
    # The lexicographic rule prunes nothing: every couple of the 40 is searched.
    o = dg.PlanOptions(plan_motion=False, ranking=dg.RankingOptions(rule="lexicographic"), max_candidates=40)
    before = dg.plan_grasp(OBJECTS / "bottle.obj", robot=mine, options=o)
    assert max(abs(c.wrist_joint_angle_deg) for c in before.feasible) > 10
    text = urdf.read_text()
    wrist = text.index('<joint name="wrist_flexion"')
    limit = text.index('<limit lower="-1.2" upper="1.2"', wrist)
    urdf.write_text(text[:limit] + '<limit lower="-0.1" upper="0.1"' + text[limit + 31 :])
    after = dg.plan_grasp(OBJECTS / "bottle.obj", robot=mine, options=o)
    assert after.feasible
    assert max(abs(c.wrist_joint_angle_deg) for c in after.feasible) <= np.degrees(0.1) + 1e-6


def test_plans_in_threads_are_the_serial_ones():
    import concurrent.futures as cf
    import sys

    o = dg.PlanOptions(plan_motion=False, max_candidates=24)
    serial = _plan_dicts(dg.plan_grasp(OBJECTS / "ball.obj", options=o))
    interval = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)  # switch threads often, to let plans interleave
    try:
        with cf.ThreadPoolExecutor(4) as ex:
            plans = list(ex.map(lambda _: dg.plan_grasp(OBJECTS / "ball.obj", options=o), range(4)))
    finally:
        sys.setswitchinterval(interval)
    assert all(_plan_dicts(p) == serial for p in plans)
