"""The last look: when no couple is feasible on the fast grid, the most promising planned
couples are searched again on the reference's fine grid; what it finds is real (independent
forward kinematics, the independent checker); the order, the stop rule and what is kept."""

import dataclasses
import re
import types

import numpy as np
import pytest
from conftest import assert_best_is_real

import drake_grasp as dg
from benchmarks import corpus
from drake_grasp import closer_look
from drake_grasp.candidates import BASE_FIELDS, Candidate, Code

# The witnesses below were found with the object kept at the collision margin (1 cm), as
# every geometry but the pads once was: the stage they test is what finds their grasps there.
GRASP = dg.PlanOptions(plan_motion=False).with_margins({"object_margin": 0.01})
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
    looked = int(re.search(r"; (\d+) of the \d+ planned searched", note).group(1))
    assert 1 <= looked <= GRASP.last_look_couples and "(0 found" not in note
    assert not any(n.startswith("last look:") for n in off.notes)
    assert_best_is_real(on, tmp_path)


def test_a_hand_free_only_between_the_grid_rotations(tmp_path):
    """A seeded convex superquadric 119 mm long (the wild benchmark's convex-8), placed as its
    seventh draw: no couple is feasible on the fast grid, and the one the reference grasps had
    its hand blocked at every grid rotation; swept alone on the fine grid first, it is found."""
    item = corpus.superquadrics(n_convex=9, n_star=0)[8]
    rpy = corpus.placements([item])[6].rpy_deg
    off = dg.plan_grasp(
        item.path, scale=item.scale, rpy_deg=rpy, options=dataclasses.replace(GRASP, last_look_couples=0)
    )
    on = dg.plan_grasp(item.path, scale=item.scale, rpy_deg=rpy, options=GRASP)
    assert off.best is None and on.best is not None
    assert off.candidates[on.best_index].code == Code.HAND_BLOCKED
    (note,) = [n for n in on.notes if n.startswith("last look:")]
    swept = int(re.search(r"; (\d+) blocked hands swept", note).group(1))
    assert 1 <= swept <= closer_look.SWEEPS_PER_COUPLE * GRASP.last_look_couples
    assert_best_is_real(on, tmp_path)


def test_last_look_couples_is_checked():
    with pytest.raises(dg.OptionsError, match=r"last_look_couples must be at least 0, got -1"):
        dg.PlanOptions(last_look_couples=-1)


def test_order_stop_rule_and_what_is_kept(monkeypatch):
    # Four couples: two whose grid postures collided (estimates 1 and 2 over the pad face),
    # one with no posture within the limits (0.5 at the pinch point), one hand-blocked couple
    # with no posture at all. The first is found at 1.0: the second cannot beat it and is
    # skipped, the third still can and is searched (found at 0.4); both found are kept.
    codes = [Code.UNVERIFIED, Code.UNVERIFIED, Code.NO_POSTURE, Code.HAND_BLOCKED]
    pad_face_cost = {0: 1.0, 1: 2.0}
    pinch = {2: 0.5, 3: np.inf}
    found = {0: 1.0, 2: 0.4}
    records = []
    for i, code in enumerate(codes):
        base = dict.fromkeys(BASE_FIELDS, 0.0)
        base.update(index=i, grasp_center=np.array([i, 0.0, 0.0]), closing_axis=np.array([0.0, 1.0, 0.0]))
        records.append(Candidate(code=code, feasible=False, reason="none on the grid", search="fast", **base))
    searched = []

    class Fine:
        def solve(self, g, y, *, ceiling, fast):
            i = int(g[0])
            searched.append(i)
            return types.SimpleNamespace(feasible=i in found, closed_form_batches=0, index=i)

        def hand_free(self, g, y):
            searched.append(int(g[0]))
            return types.SimpleNamespace(arcs=[], blocked_by=("palm and table at -2.0 mm",))

    solver = types.SimpleNamespace(
        branches=types.SimpleNamespace(reach=types.SimpleNamespace(ok=True)),
        fine_search=lambda: Fine(),
        counts={"batches": 0},
    )
    monkeypatch.setattr(closer_look, "pre_ik_scores", lambda bases, weighted: np.zeros(len(bases)))

    def least_costs(s, bases, pad_face=False):
        return np.array([(pad_face_cost if pad_face else pinch)[b["index"]] for b in bases])

    def candidate_of(station, s, base, sol, search=None):
        if not sol.feasible:  # the reference's own answer, with its own reason
            return types.SimpleNamespace(feasible=False, index=sol.index, search=search, reason="fine: none")
        return types.SimpleNamespace(feasible=True, index=sol.index, score=found[sol.index], search=search)

    monkeypatch.setattr(closer_look, "_least_costs", least_costs)
    monkeypatch.setattr(closer_look, "candidate_of", candidate_of)
    monkeypatch.setattr(closer_look, "_best", lambda cands, weighted: min(c.score for c in cands))
    weighted = GRASP.ranking.weighted()
    out, note = closer_look.last_look(solver, None, records, weighted, GRASP)
    assert searched == [0, 2]
    assert [r.feasible for r in out] == [True, False, True, False]
    assert "; 2 of the 4 planned searched" in note and "(2 found feasible there)" in note
    assert [r.search for r in out] == ["reference", "fast", "reference", "fast"]  # skipped: the fast word
    # A ranking the IK's cost does not bound: no skipping, the blocked hand is swept too; found
    # blocked on the fine grid, it is not counted as searched.
    searched.clear()
    lexicographic = dataclasses.replace(
        GRASP, ranking=dataclasses.replace(GRASP.ranking, rule="lexicographic")
    )
    out, note = closer_look.last_look(solver, None, records, weighted, lexicographic)
    assert searched == [0, 1, 2, 3] and "; 3 of the 4 planned searched" in note
    assert note.endswith("; 1 blocked hands swept on the fine grid first")
    # What the fine search found nothing for with no ceiling (no score to beat) is the
    # reference's word.
    assert [r.search for r in out] == ["reference"] * 4
    assert out[1].reason == "fine: none"
    assert out[3].reason.endswith(
        "every rotation about the closing axis, 1 deg apart: palm and table at -2.0 mm"
    )
    # At equal estimates (none within the limits) a couple whose hand was free somewhere comes
    # before a blocked one, whatever their order in the plan.
    swapped = [
        dataclasses.replace(records[2], code=Code.HAND_BLOCKED),
        dataclasses.replace(records[3], code=Code.NO_POSTURE),
    ]
    pinch[2] = np.inf
    searched.clear()
    closer_look.last_look(solver, None, records[:2] + swapped, weighted, lexicographic)
    assert searched == [0, 1, 3, 2]
    pinch[2] = 0.5
    # The blocked hands' sweeps have their own budget.
    monkeypatch.setattr(closer_look, "SWEEPS_PER_COUPLE", 0)
    searched.clear()
    out, note = closer_look.last_look(solver, None, records, weighted, lexicographic)
    assert searched == [0, 1, 2] and "swept" not in note
    assert [r.search for r in out] == ["reference", "reference", "reference", "fast"]  # 3: not swept
    # Something feasible already: no last look.
    records[1] = dataclasses.replace(records[1], feasible=True)
    assert closer_look.last_look(solver, None, records, weighted, GRASP) == (records, None)
