"""The closer look: couples that could still beat the best score are searched again on the
reference's fine grid; the postures it finds are real (independent forward kinematics, the
independent checker), and a plan whose best nothing could beat is left as it was."""

import dataclasses
import re

import pytest
from conftest import OBJECTS, REPO, assert_best_is_real
from pydrake.geometry import Box
from pydrake.math import RigidTransform

import drake_grasp as dg
from benchmarks.reference import installed
from drake_grasp.candidates import Code
from drake_grasp.scene import Obstacle

BOX_IN_FRONT = REPO / "models" / "scenes" / "box_in_front.yaml"
# The witnesses below were found with the object kept at the collision margin (1 cm), as
# every geometry but the pads once was: the stage they test is what finds their grasps there.
GRASP = dg.PlanOptions(plan_motion=False).with_margins({"object_margin": 0.01})
OFF = dataclasses.replace(GRASP, closer_look=None)
BEST_ONLY = dataclasses.replace(GRASP, full_looks=False)


def test_a_better_posture_of_the_best_couple_between_the_grid_rotations(tmp_path):
    # The box in front, the fast grid at 45 deg: the best couple's least-cost posture lies
    # between that grid's rotations, the fine grid finds it.
    ik = dataclasses.replace(GRASP.ik, psi_step_deg=45.0)
    off = dg.plan_scene(BOX_IN_FRONT, options=dataclasses.replace(OFF, ik=ik))
    on = dg.plan_scene(BOX_IN_FRONT, options=dataclasses.replace(GRASP, ik=ik))
    assert on.best_index == off.best_index
    assert on.best.score < 0.99 * off.best.score
    assert any(n.startswith("closer look:") for n in on.notes)
    assert not any(n.startswith("closer look:") for n in off.notes)
    assert_best_is_real(on, tmp_path)


def test_a_couple_the_fast_grid_found_no_posture_for(tmp_path):
    # A bottle raised on a 5 cm support beside the arm: the couple held best by the fine grid
    # has a collision-free window narrower than the fast grid's step. That posture's elbow
    # leaves its range 4 mm out along the approach axis, so the check that the arm follows
    # the hand backing off (on by default) is off here: the window is what is tested.
    kw = _raised(0.25, -0.10, 0.35)
    ik = dataclasses.replace(GRASP.ik, pregrasp_reach=False)
    off = dg.plan_grasp(OBJECTS / "bottle.obj", options=dataclasses.replace(OFF, ik=ik), **kw)
    on = dg.plan_grasp(OBJECTS / "bottle.obj", options=dataclasses.replace(GRASP, ik=ik), **kw)
    was = off.candidates[on.best_index]
    assert was.code in (Code.UNVERIFIED, Code.NO_POSTURE) and on.best.feasible
    assert on.best.score < off.best.score - 1.0
    assert any("found feasible there" in n and "(0 found" not in n for n in on.notes)
    assert_best_is_real(on, tmp_path)


def _raised(x, y, z):
    """A bottle standing on a 5 cm support whose top is 1 mm below its base."""
    top = z - 0.001
    support = Obstacle("support", Box(0.05, 0.05, top), RigidTransform([x, y, top / 2]))
    return dict(X_WO=RigidTransform([x, y, z]), obstacles=(support,))


@pytest.mark.parametrize("where", [(0.25, 0.20, 0.0), (0.45, -0.25, 0.35)])
def test_the_best_couple_held_off_its_better_posture(where, tmp_path):
    # On the open table at (0.25, 0.20) and raised at (0.45, -0.25, 0.35): the best couple's
    # refined grid posture is held off a far better one (another pad-face point, between the
    # grid's rotations) that its estimate on the grid does not show; it is always searched
    # when the IK's part of its score is above the tolerance.
    x, y, z = where
    kw = _raised(x, y, z) if z else {"X_WO": RigidTransform([x, y, 0.0])}
    off = dg.plan_grasp(OBJECTS / "bottle.obj", options=OFF, **kw)
    on = dg.plan_grasp(OBJECTS / "bottle.obj", options=GRASP, **kw)
    assert on.best_index == off.best_index
    assert on.best.score < 0.9 * off.best.score
    assert on.best.search == "reference" and off.best.search == "fast"
    assert [n for n in on.notes if n.startswith("closer look:")]
    if not z:  # with full_looks off, on the open table the best couple alone, to the same posture
        alone = dg.plan_grasp(OBJECTS / "bottle.obj", options=BEST_ONLY, **kw)
        (note,) = [n for n in alone.notes if n.startswith("closer look:")]
        assert "1 couple(s)" in note
        assert alone.best_index == on.best_index
        assert alone.best.score == pytest.approx(on.best.score, rel=1e-9)
    assert_best_is_real(on, tmp_path)


def test_a_couple_the_first_look_left_out_that_could_win(tmp_path):
    # Raised beside the arm: the best couple is 5.2 deg off head-on, in an axis group the first
    # look leaves out (16 oblique groups are planned); its cone and torque and the least cost
    # of its postures on the grid are below the first look's best score: it is planned, and wins.
    kw = _raised(0.45, 0.20, 0.175)
    off = dg.plan_grasp(OBJECTS / "bottle.obj", options=OFF, **kw)
    on = dg.plan_grasp(OBJECTS / "bottle.obj", options=GRASP, **kw)
    was = off.candidates[on.best_index]
    assert was.code == Code.NOT_PLANNED and "extra_axes" in was.reason
    assert on.best.score < 0.9 * off.best.score
    assert any("left out that could beat the best score were planned" in n for n in on.notes)
    assert_best_is_real(on, tmp_path)


def test_an_arm_whose_elevation_its_geometry_fixes_takes_it_by_elbow_down():
    # The UR5e ranks by elbow-down in the difference's place, and its IK cost is that term:
    # the cost bounds the score, so its best couple on the table gets the fine search too
    # (alone, with full_looks off).
    o = dataclasses.replace(BEST_ONLY, max_candidates=8)
    on = dg.plan_grasp(OBJECTS / "bottle.obj", robot="ur5e", options=o)
    off = dg.plan_grasp(
        OBJECTS / "bottle.obj", robot="ur5e", options=dataclasses.replace(o, closer_look=None)
    )
    assert "elbow_down" in on.best.criteria and "elevation_difference" not in on.best.criteria
    (note,) = [n for n in on.notes if n.startswith("closer look:")]
    assert "1 couple(s)" in note
    assert not any(n.startswith("closer look:") for n in off.notes)
    assert on.best.score <= off.best.score + 1e-12


def test_the_ur_family_on_an_open_table_gets_its_later_lines(tmp_path):
    # The vendor UR5 and the box: its best couple (the reference's) is a later line of an axis
    # group whose first line is feasible with a poor posture; with the best couple alone
    # searched again it is never planned.
    alone = dg.plan_grasp(OBJECTS / "box.obj", robot="ur5_pinch", options=BEST_ONLY)
    full = dg.plan_grasp(OBJECTS / "box.obj", robot="ur5_pinch", options=GRASP)
    was = alone.candidates[full.best_index]
    assert was.code == Code.NOT_PLANNED and "of its axis group was" in was.reason
    assert full.best.score < 0.6 * alone.best.score
    assert any("left out that could beat the best score were planned" in n for n in full.notes)
    assert not any("left out" in n for n in alone.notes)
    assert_best_is_real(full, tmp_path)


def test_its_options_are_checked():
    with pytest.raises(dg.OptionsError, match="closer_look must be positive or None"):
        dg.PlanOptions(closer_look=0.0)
    with pytest.raises(dg.OptionsError, match="closer_look_couples must be at least 0"):
        dg.PlanOptions(closer_look_couples=-1)
    for bad, why in ((-1.0, "must be at least 0"), (float("nan"), "must be a finite number")):
        with pytest.raises(dg.OptionsError, match=f"closer_look_work {why}"):
            dg.PlanOptions(closer_look_work=bad)


def test_the_couples_the_grid_found_no_posture_for_are_searched_within_a_work_budget(tmp_path):
    # The raised bottle beside the arm, with every check on: the couple held best by the fine
    # grid comes after dozens of couples the fast grid found no posture for (all truly
    # infeasible), by their estimate. The count alone (closer_look_couples, no work budget)
    # does not reach it and the note says how many were left; the default work budget, in
    # proportion to the plan's own closed-form work, does, and the same again in a process
    # that has planned before (the budget is the plan's own, not the solver's lifetime's).
    kw = _raised(0.25, -0.10, 0.35)

    def plan(**options):
        return dg.plan_grasp(OBJECTS / "bottle.obj", options=dataclasses.replace(GRASP, **options), **kw)

    def closer(p):
        (note,) = [n for n in p.notes if n.startswith("closer look:")]
        return note

    count, default, again = plan(closer_look_work=0.0), plan(), plan()
    assert default.best.score < count.best.score - 1.0
    was = count.candidates[default.best_index]
    assert was.code in (Code.UNVERIFIED, Code.NO_POSTURE) and was.search == "fast"
    assert default.best.search == "reference"
    left = re.search(r"no posture for, (\d+) searched on the fine grid and (\d+) more that could beat the "
                     r"best not searched \(closer_look_couples 8\)", closer(count))  # fmt: skip
    assert left and int(left.group(1)) == 8 and int(left.group(2)) > 0
    looked = [int(re.match(r"closer look: (\d+) couple", closer(p)).group(1)) for p in (count, default)]
    assert looked[1] > looked[0]
    assert closer(again) == closer(default) and again.best_index == default.best_index
    assert_best_is_real(default, tmp_path)


def test_the_work_budget_counts_and_stops():
    from drake_grasp.closer_look import _Budget

    b = _Budget(couples=2, factor=1.5, before=100)
    b.spend(90)
    b.spend(50)  # two by count
    assert b.allows()  # 140 < 150
    b.spend(20)
    assert not b.allows() and b.searched == 3
    assert "closer_look_work 1.5 times the 100" in b.terms()
    off = _Budget(couples=0, factor=0.0, before=100)
    assert not off.allows() and off.terms() == "closer_look_couples 0"


def test_not_when_the_ranking_is_not_the_iks_cost():
    # A criterion weighted out, or another rule: the IK's cost no longer bounds the score.
    for ranking in (
        dg.RankingOptions(weights={"elevation_difference": 0}),
        dg.RankingOptions(rule="lexicographic"),
    ):
        o = dataclasses.replace(GRASP, ranking=ranking)
        plan = dg.plan_scene(BOX_IN_FRONT, options=o)
        assert not any("closer look" in n or "could beat" in n for n in plan.notes)


def test_the_fine_search_keeps_to_its_ceiling():
    from drake_grasp.evaluate import EVALUATOR

    plan = dg.plan_grasp(OBJECTS / "bottle.obj", options=GRASP)
    solver = EVALUATOR._idle[3]
    fine, B = solver.fine_search(), solver.branches
    c = plan.best
    free = fine.solve(c.grasp_center, c.closing_axis, fast=False)
    assert free.feasible
    cost = float(B.cost(free.q[None])[0])
    fast = float(B.cost(c.q[None])[0])
    assert cost <= fast + 1e-9  # the fine grid holds the fast grid's postures
    nothing = fine.solve(c.grasp_center, c.closing_axis, ceiling=0.0, fast=False)
    assert not nothing.feasible and "no verified posture" in nothing.reason


def test_the_command_line_searches_the_best_couple_alone_when_asked(tmp_path):
    # The bottle on the open table at (0.25, 0.20): the full looks search every planned couple
    # that could beat the best; --best-couple-only the best couple alone, and the plan says so.
    import json

    from drake_grasp.cli import main

    notes = {}
    for flag in ("", "--best-couple-only"):
        out = tmp_path / f"bottle{flag}.plan.json"
        args = ["plan", str(OBJECTS / "bottle.obj"), "--xyz", "0.25", "0.20", "0", "--no-motion", "--quiet"]
        assert main([*args, *([flag] if flag else []), "--out", str(out)]) == 0
        raw = json.loads(out.read_text())
        assert raw["options"]["full_looks"] is (not flag)
        (notes[flag],) = [n for n in raw["notes"] if n.startswith("closer look:")]
    assert notes["--best-couple-only"].startswith("closer look: 1 couple(s)")
    assert not notes[""].startswith("closer look: 1 couple(s)")


def test_the_looks_show_their_progress(capsys):
    # Raised beside the arm: couples left out are planned and planned ones searched on the fine
    # grid, each stage with its own bar when progress is asked (minutes on some arms).
    kw = _raised(0.45, 0.20, 0.175)
    plan = dg.plan_grasp(OBJECTS / "bottle.obj", options=dataclasses.replace(GRASP, progress=True), **kw)
    err = capsys.readouterr().err
    assert any("left out that could beat the best score were planned" in n for n in plan.notes)
    assert any(n.startswith("closer look:") for n in plan.notes)
    for desc in ("candidates", "left out", "closer look"):
        assert f"{desc}:" in err, err[-500:]
    dg.plan_grasp(OBJECTS / "bottle.obj", options=GRASP, **kw)
    assert "closer look:" not in capsys.readouterr().err  # no bar unless asked


@pytest.mark.skipif(
    not installed("panda"), reason="example-robot-data is not installed (the dev extra installs it)"
)
def test_an_arm_with_a_given_joint_searches_its_lowest_bounds_up_to_the_cap(tmp_path):
    """The Panda (its closed form with the seventh joint's angle given): of the dozens of box
    couples whose bound could beat the best, the closer look searches the lowest 12 on the
    reference's grid and finds a better posture among them; the best is real."""
    from drake_grasp import closer_look

    options = dg.PlanOptions(plan_motion=False, ik=dg.IKOptions(collision_margin=0.005))
    plan = dg.plan_grasp(OBJECTS / "box.obj", robot="panda", options=options)
    (note,) = [n for n in plan.notes if n.startswith("closer look:")]
    looked, before, after, cap, could = re.search(
        r"closer look: (\d+) couple.*best score ([\d.]+) -> ([\d.]+); (\d+) at most .* of the (\d+) whose",
        note,
    ).groups()
    assert int(looked) == int(cap) == closer_look.GIVEN_JOINT_COUPLES < int(could)
    assert float(after) < float(before)
    assert plan.best.search == "reference"
    assert_best_is_real(plan, tmp_path)
