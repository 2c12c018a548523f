"""The exhaustive reference: one switch for the couples and the IK, every fitting couple
planned, its answers by the independent checks, the fast planner held against it on a small
object, and the pieces it is made of against brute force."""

import itertools
import json

import numpy as np
import pytest
from conftest import OBJECTS, pads_hold

import drake_grasp as dg
from drake_grasp.candidates import Code
from drake_grasp.evaluate import EVALUATOR
from drake_grasp.grasp_exhaustive import ARC_PIECE_DEG, ExhaustiveBranches, split_arcs
from drake_grasp.grasp_geometry import Grid
from drake_grasp.hand import ApproachArc
from drake_grasp.hand_shape import perpendicular_basis


def test_one_switch_for_the_couples_and_the_ik():
    assert dg.PlanOptions(exhaustive=True).ik.exhaustive
    assert dg.PlanOptions(ik=dg.IKOptions(exhaustive=True)).exhaustive
    o = dg.PlanOptions(exhaustive=True)
    back = dg.PlanOptions.from_dict(json.loads(json.dumps(o.to_dict())))
    assert back.exhaustive and back.ik.exhaustive
    assert not dg.PlanOptions().exhaustive and not dg.PlanOptions().ik.exhaustive


def test_the_reference_plans_every_couple_and_the_fast_planner_comes_within_it(tmp_path):
    from benchmarks.reference import INFEASIBLE, within
    from drake_grasp.cli import main

    out = tmp_path / "box.plan.json"
    code = main(
        ["plan", str(OBJECTS / "box.obj"), "--exhaustive", "--no-motion", "--quiet", "--out", str(out)]
    )
    assert code == 0
    raw = json.loads(out.read_text())
    assert raw["options"]["exhaustive"] and raw["options"]["ik"]["exhaustive"]
    assert any("exhaustive reference" in n for n in raw["notes"])
    ref = dg.load_plan(out)
    # Every fitting couple within reach is solved: none left out by the axis groups' budgets.
    assert not [c for c in ref.candidates if c.code == Code.NOT_PLANNED]
    assert ref.counts["feasible"] > 20
    for c in ref.feasible:
        assert not pads_hold(ref, c)
    EVALUATOR._idle = None
    fast = dg.plan_grasp(OBJECTS / "box.obj", options=dg.PlanOptions(plan_motion=False))
    assert ref.counts["fitting"] == fast.counts["fitting"]
    assert within(fast.best.score, ref.best.score)  # the goal: within 1 % or 0.01
    # Whatever the fast planner declares infeasible, the reference does not solve; each says
    # which search it rests on.
    declared = [c.index for c in fast.candidates if c.code in INFEASIBLE]
    assert declared and not [i for i in declared if ref.candidates[i].feasible]
    assert {fast.candidates[i].search for i in declared} == {"fast"}
    assert {c.search for c in ref.candidates if c.code in INFEASIBLE or c.feasible} == {"reference"}
    assert any("declared infeasible by the fast search alone" in n for n in fast.notes)
    # Proved: every one of them searched as the reference does, which agrees couple by couple.
    proved = dg.plan_grasp(
        OBJECTS / "box.obj", options=dg.PlanOptions(plan_motion=False, prove_infeasible=True)
    )
    for i in declared:
        c, r = proved.candidates[i], ref.candidates[i]
        assert c.search == "reference" and (c.feasible, c.code) == (r.feasible, r.code), (
            i,
            c.reason,
            r.reason,
        )
    assert proved.best.score <= fast.best.score
    (note,) = [n for n in proved.notes if n.startswith("proved:")]
    assert f"the {len(declared)} couples the fast search declared infeasible" in note
    assert not any("by the fast search alone" in n for n in proved.notes)
    # (Every couple the fast planner solves the reference solves too, by construction: it takes
    # the fast path's answer per couple. So that is not asserted here.)


def test_the_fine_hand_check_agrees_with_every_pose():
    """The fine hand check skips poses a blocked neighbour rules out; its verdict is that of
    querying every pose of the fine grid."""
    dg.plan_grasp(OBJECTS / "bottle.obj", options=dg.PlanOptions(plan_motion=False, max_candidates=2))
    _st, gik = EVALUATOR._idle[2:4]
    E = ExhaustiveBranches(gik.branches)
    B, hs = gik.branches, gik.hand_sweep
    margin = gik.options.collision_margin
    rng = np.random.default_rng(5)
    y = rng.normal(size=(3, 3))
    y /= np.linalg.norm(y, axis=1, keepdims=True)
    verdicts = set()
    for g in ([0.36, 0.0, 0.005], [0.36, 0.0, 0.05], [0.36, 0.0, 0.17]):
        for yk in y:
            g = np.asarray(g)
            lazy = E.hand_free(g, yk)
            free = False
            for slide in E.slides:
                grid = Grid.product((1, -1), E.psi, slide[None])
                R, p = B.hand_poses(g, yk, grid)
                gaps = B.table_gaps(R, p)
                for k in np.flatnonzero(gaps >= margin):
                    X = hs.X_WH(g, yk, int(grid.sign[k]), grid.psi[k], slide=tuple(slide))
                    if not [d for _, _, d in hs.blocking_pairs(X) if d < margin]:
                        free = True
                        break
                if free:
                    break
            assert bool(lazy.arcs) == free
            verdicts.add(free)
            if lazy.arcs:
                arc = lazy.arcs[0]
                X = hs.X_WH(g, yk, arc.sign, arc.psi_center, slide=arc.slide)
                assert not hs.blocking(X)
    assert verdicts == {True, False}  # both kinds of couple were met


def test_the_hand_check_before_the_ik_rules_out_exactly_the_blocked_poses():
    """``hand_clear`` skips poses a blocked neighbour rules out; its mask is that of querying
    the hand alone at every pose, with the verification's margin, and only where asked."""
    dg.plan_grasp(OBJECTS / "bottle.obj", options=dg.PlanOptions(plan_motion=False, max_candidates=2))
    gik = EVALUATOR._idle[3]
    E = ExhaustiveBranches(gik.branches)
    B, hs = gik.branches, gik.hand_sweep
    keep = gik.options.collision_margin - gik.options.verify_distance_slack
    slides = E.slides[[0, -1]]
    rng = np.random.default_rng(7)
    kinds = set()
    for g in ([0.36, 0.0, 0.05], [0.36, 0.0, 0.12]):
        y = rng.normal(size=3)
        y[2] *= 0.2  # across the bottle, nearly level: the hand meets it at many rotations
        y /= np.linalg.norm(y)
        g = np.asarray(g)
        grid = Grid.product((1, -1), E.psi, slides)
        todo = B.table_gaps(*B.hand_poses(g, y, grid)) >= gik.options.collision_margin
        todo[::7] = False  # poses not asked about stay False
        mask = E.hand_clear(g, y, slides, todo)
        for k in range(len(grid)):
            X = hs.X_WH(g, y, int(grid.sign[k]), grid.psi[k], slide=tuple(grid.slide[k]))
            free = not [d for _, _, d in hs.blocking_pairs(X) if d < keep]
            assert mask[k] == (todo[k] and free), k
            kinds.add((bool(todo[k]), free))
    assert {(True, True), (True, False)} <= kinds  # free and blocked poses were both met


def test_arcs_cut_into_pieces_cover_them():
    y = np.array([0.0, 0.6, 0.8])
    e1, e2 = perpendicular_basis(y)
    arcs = [
        ApproachArc(1, 0.3, np.radians(50.0), np.cos(0.3) * e1 + np.sin(0.3) * e2, (0.0, 0.0)),
        ApproachArc(-1, 2.0, np.radians(4.0), np.cos(2.0) * e1 + np.sin(2.0) * e2, (0.01, 0.0)),
    ]
    pieces = split_arcs(arcs, y)
    assert len(pieces) == 5 + 1  # 100 deg in pieces of at most 20 deg, and the narrow one whole
    for arc in arcs:
        mine = sorted((p for p in pieces if p.sign == arc.sign), key=lambda p: p.psi_center)
        assert all(2 * p.half_width <= np.radians(ARC_PIECE_DEG) + 1e-12 for p in mine)
        lo = mine[0].psi_center - mine[0].half_width
        hi = mine[-1].psi_center + mine[-1].half_width
        assert lo == pytest.approx(arc.psi_center - arc.half_width)
        assert hi == pytest.approx(arc.psi_center + arc.half_width)
        for a, b in itertools.pairwise(mine):  # contiguous
            assert a.psi_center + a.half_width == pytest.approx(b.psi_center - b.half_width)
        for p in mine:
            want = np.cos(p.psi_center) * e1 + np.sin(p.psi_center) * e2
            np.testing.assert_allclose(p.approach_W, want, atol=1e-12)
            assert p.slide == arc.slide


def test_the_reference_goal_names_a_case_off_it():
    """The goal row's worst case is one that misses the goal, not the largest relative gap
    between two scores both near zero."""
    from benchmarks.reference import goal_rows

    tiny = dict(robot="a", case="tiny", within=True, gap=2e-16, gap_rel=1e3, fast_score=2e-16,
                reference_score=1e-19, missed=0, missed_examples=[])  # fmt: skip
    off = dict(robot="b", case="off", within=False, gap=0.1, gap_rel=0.055, fast_score=1.928,
               reference_score=1.828, missed=0, missed_examples=[])  # fmt: skip
    row = goal_rows([tiny, off])[0]
    assert row["met"] == "no" and row["measured"] == "1 of 2 within; worst b off: 1.928 vs 1.828"
    assert goal_rows([tiny])[0]["measured"].startswith("1 of 1 within; worst a tiny")
