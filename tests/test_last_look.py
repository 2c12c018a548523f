"""The last look: when no couple is feasible on the fast grid, the most promising planned
couples are searched again on the reference's fine grid; what it finds is real (independent
forward kinematics, the independent checker), and a plan with a feasible couple takes none."""

import dataclasses

import pytest
from test_closer_look import assert_best_is_real

import drake_grasp as dg
from benchmarks import corpus
from drake_grasp.candidates import Code

GRASP = dg.PlanOptions(plan_motion=False)
# robosuite's bread (nobody here wrote it) at 74 mm, lying as the wild benchmark's eighth draw
# puts it: nearly as wide as the hand's 80 mm opening, its clear postures lie between the fast
# grid's rotations.
BREAD = dict(scale=1.24, rpy_deg=(-85.85, 45.9, 61.31))


@pytest.fixture(scope="module")
def bread():
    return corpus.robosuite_meshes()["bread"]


def test_a_wide_loaf_the_fast_grid_found_nothing_for(bread, tmp_path):
    off = dg.plan_grasp(bread, options=dataclasses.replace(GRASP, last_look_couples=0), **BREAD)
    on = dg.plan_grasp(bread, options=GRASP, **BREAD)
    assert off.best is None and not any(c.feasible for c in off.candidates)
    assert on.best is not None and on.best.feasible
    assert off.candidates[on.best_index].code in (Code.UNVERIFIED, Code.NO_POSTURE, Code.HAND_BLOCKED)
    (note,) = [n for n in on.notes if n.startswith("last look:")]
    assert f"{GRASP.last_look_couples} of the" in note and "(0 found" not in note
    assert not any(n.startswith("last look:") for n in off.notes)
    assert_best_is_real(on, tmp_path)


def test_a_plan_with_a_feasible_couple_takes_no_last_look(bottle_plan):
    assert bottle_plan.best is not None
    assert not any(n.startswith("last look:") for n in bottle_plan.notes)


def test_last_look_couples_is_checked():
    with pytest.raises(dg.OptionsError, match=r"last_look_couples must be at least 0, got -1"):
        dg.PlanOptions(last_look_couples=-1)
