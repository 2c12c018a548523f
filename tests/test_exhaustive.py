"""The fine grid and the reference (``--exhaustive``: the search at gap 0, certified): its
answers by the independent checks, the default held against it on a small object, and the
pieces the fine grid is made of against brute force."""

import dataclasses
import json

import numpy as np
from conftest import OBJECTS, pads_hold

import drake_grasp as dg
from drake_grasp.evaluate import EVALUATOR
from drake_grasp.grasp_exhaustive import ExhaustiveBranches
from drake_grasp.grasp_geometry import Grid


def test_exhaustive_is_gap_0_certified(tmp_path):
    from drake_grasp.cli import main

    out = tmp_path / "box.plan.json"
    argv = ["plan", str(OBJECTS / "box.obj"), "--exhaustive", "--no-motion", "--quiet", "--out", str(out)]
    assert main(argv) == 0
    raw = json.loads(out.read_text())
    assert raw["options"]["gap"] == 0.0 and raw["options"]["certify"] is True
    assert raw["search"]["stop"] in ("gap", "exhausted") and raw["search"]["infeasible_fast"] == 0


def test_the_reference_comes_within_its_gap_of_the_default_and_proves_its_infeasible(tmp_path):
    from benchmarks.reference import INFEASIBLE, within

    o = dg.PlanOptions(plan_motion=False)
    ref = dg.plan_grasp(OBJECTS / "box.obj", options=dataclasses.replace(o, gap=0.0, certify=True))
    EVALUATOR._idle = None
    fast = dg.plan_grasp(OBJECTS / "box.obj", options=o)
    for c in ref.feasible:
        assert not pads_hold(ref, c)
    assert ref.counts["fitting"] == fast.counts["fitting"]
    assert within(fast.best.score, ref.best.score)  # the goal: within 1 % or 0.01
    assert fast.search["bound"] <= ref.best.score + 1e-12  # the default's certificate holds
    # Whatever the reference declares infeasible rests on the fine grid; whatever the default
    # declares infeasible there, the reference does not solve.
    assert {c.search for c in ref.candidates if c.code in INFEASIBLE} <= {"reference"}
    declared = [c.index for c in fast.candidates if c.code in INFEASIBLE and c.search == "reference"]
    assert not [i for i in declared if ref.candidates[i].feasible]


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
