"""The search: a best-first branch and bound over the couples. Its certificate holds (the
bound is below every score it finds and below a deeper search's best; a stop on the gap is
within it), its answers are real (independent forward kinematics, the independent checker),
its effort settings do what they say, and the cases the fast grid alone gets wrong are found
at the default settings."""

import dataclasses

import pytest
from conftest import OBJECTS, assert_best_is_real
from pydrake.geometry import Box
from pydrake.math import RigidTransform

import drake_grasp as dg
from benchmarks import corpus
from drake_grasp.candidates import Code
from drake_grasp.plan import load_plan
from drake_grasp.scene import Obstacle
from drake_grasp.search import tolerance

GRASP = dg.PlanOptions(plan_motion=False, elevation_range=False)
FAST_ONLY = dataclasses.replace(GRASP, budget=0)  # no fine search: the fast grid's answer
BOTTLE = OBJECTS / "bottle.obj"


def _raised(x, y, z):
    """A bottle standing on a 5 cm support whose top is 1 mm below its base."""
    top = z - 0.001
    support = Obstacle("support", Box(0.05, 0.05, top), RigidTransform([x, y, top / 2]))
    return dict(X_WO=RigidTransform([x, y, z]), obstacles=(support,))


def _holds(plan):
    """The certificate's own claims, against the plan's candidates."""
    s = plan.search
    feasible = [c.score for c in plan.candidates if c.feasible]
    if plan.best is None:
        assert s["incumbent"] is None and not feasible
        return
    assert s["incumbent"] == pytest.approx(plan.best.score, rel=1e-12)
    assert s["bound"] <= plan.best.score + 1e-12
    assert min(feasible) == pytest.approx(plan.best.score, rel=1e-12)
    assert s["gap"] == pytest.approx(plan.best.score - s["bound"], abs=1e-12)
    if s["stop"] == "gap":
        assert s["gap"] <= tolerance(plan.best.score, plan.options["gap"]) + 1e-12


def test_the_certificate_holds_and_a_deeper_search_stays_above_its_bound(tmp_path):
    default = dg.plan_grasp(BOTTLE, options=GRASP)
    exact = dg.plan_grasp(BOTTLE, options=dataclasses.replace(GRASP, gap=0.0, budget=None))
    for plan in (default, exact):
        _holds(plan)
    assert default.search["stop"] == "gap" and default.search["bound_kind"] == "grid"
    # The default's bound is a bound of what the deeper search finds; its best within its gap.
    assert default.search["bound"] <= exact.best.score + 1e-12
    assert default.best.score <= exact.best.score + tolerance(exact.best.score, GRASP.gap)
    assert sum(exact.search["expanded"].values()) >= sum(default.search["expanded"].values())
    assert_best_is_real(default, tmp_path)


def test_the_counts_do_not_drift_between_plans_of_one_process():
    first = dg.plan_grasp(BOTTLE, options=GRASP)
    second = dg.plan_grasp(BOTTLE, options=GRASP)
    assert first.search["expanded"] == second.search["expanded"]
    assert first.search["pruned"] == second.search["pruned"]
    assert first.best.score == second.best.score


def test_the_budget_stops_the_fine_searches_and_says_so():
    plan = dg.plan_grasp(BOTTLE, options=FAST_ONLY)
    _holds(plan)
    assert plan.search["expanded"]["fine"] == 0
    assert plan.search["stop"] == "budget"
    assert all(c.search != "reference" for c in plan.candidates)
    assert plan.notes[0].startswith("search:") and "budget" in plan.notes[0]


def test_certify_leaves_no_couple_infeasible_on_the_fast_grid_alone():
    # On the UR5e (its elevation fixed by its geometry, ranked by elbow-down: the IK cost is
    # still the score's part) a few couples, so that every fine search is quick to make.
    o = dataclasses.replace(GRASP, certify=True, max_candidates=12)
    plan = dg.plan_grasp(BOTTLE, robot="ur5e", options=o)
    _holds(plan)
    assert plan.search["infeasible_fast"] == 0
    planned = [c for c in plan.candidates if c.code in Code.NO_IK]
    assert all(c.search == "reference" for c in planned)


def test_a_ranking_that_is_not_the_iks_cost_is_bounded_by_the_known_criteria_alone():
    o = dataclasses.replace(GRASP, ranking=dg.RankingOptions(rule="lexicographic"), max_candidates=8)
    plan = dg.plan_grasp(BOTTLE, options=o)
    assert plan.search["bound_kind"] == "ranking"
    assert plan.search["expanded"]["couple"] == 0 and plan.search["expanded"]["fine"] == 0


@pytest.mark.parametrize(
    "options",
    [dict(gap=-0.1), dict(gap=1.0), dict(budget=-1), dict(budget=1.5), dict(certify="yes")],
)
def test_its_options_are_checked(options):
    with pytest.raises(dg.OptionsError):
        dg.PlanOptions(**options)


def test_the_plan_file_keeps_the_certificate(tmp_path):
    plan = dg.plan_grasp(BOTTLE, options=FAST_ONLY)
    back = load_plan(plan.to_json(tmp_path / "p.json"))
    assert back.search == plan.search


# -- what the fast grid alone gets wrong --------------------------------------------------------
# The witnesses below were found with the object kept at the collision margin (1 cm).
TIGHT = GRASP.with_margins({"object_margin": 0.01})


@pytest.mark.parametrize("where", [(0.25, 0.20, 0.0), (0.45, -0.25, 0.35)])
def test_the_best_couple_held_off_its_better_posture(where, tmp_path):
    # On the open table and raised: the best couple's refined grid posture is held off a far
    # better one (another pad-face point, between the grid's rotations) on the fine grid.
    x, y, z = where
    kw = _raised(x, y, z) if z else {"X_WO": RigidTransform([x, y, 0.0])}
    fast = dg.plan_grasp(BOTTLE, options=dataclasses.replace(TIGHT, budget=0), **kw)
    plan = dg.plan_grasp(BOTTLE, options=TIGHT, **kw)
    _holds(plan)
    assert plan.best.score < 0.9 * fast.best.score
    assert plan.best.search == "reference" and fast.best.search == "fast"
    assert_best_is_real(plan, tmp_path)


def test_a_couple_the_fast_grid_found_no_posture_for(tmp_path):
    # Raised beside the arm: the couple held best on the fine grid has a collision-free window
    # narrower than the fast grid's step (the arm's follow of the hand backing off is off:
    # the window is what is tested).
    kw = _raised(0.25, -0.10, 0.35)
    o = dataclasses.replace(TIGHT, ik=dataclasses.replace(TIGHT.ik, pregrasp_reach=False))
    fast = dg.plan_grasp(BOTTLE, options=dataclasses.replace(o, budget=0), **kw)
    plan = dg.plan_grasp(BOTTLE, options=o, **kw)
    _holds(plan)
    assert fast.candidates[plan.best_index].code in (Code.UNVERIFIED, Code.NO_POSTURE)
    assert plan.best.score < fast.best.score - 1.0
    assert_best_is_real(plan, tmp_path)


def test_a_wide_loaf_the_fast_grid_found_nothing_for(tmp_path):
    # robosuite's bread (nobody here wrote it) at 74 mm, nearly as wide as the hand's 80 mm
    # opening: its clear postures lie between the fast grid's rotations.
    bread = corpus.robosuite_meshes()["bread"]
    kw = dict(scale=1.24, rpy_deg=(-85.85, 45.9, 61.31))
    fast = dg.plan_grasp(bread, options=dataclasses.replace(TIGHT, budget=0), **kw)
    plan = dg.plan_grasp(bread, options=TIGHT, **kw)
    assert fast.best is None and plan.best is not None
    assert fast.candidates[plan.best_index].code in Code.NO_IK
    _holds(plan)
    assert_best_is_real(plan, tmp_path)


def test_a_hand_free_only_between_the_grid_rotations(tmp_path):
    # A seeded convex superquadric 119 mm long (the wild benchmark's convex-8), placed as its
    # seventh draw: the couple found had its hand blocked at every grid rotation.
    item = corpus.superquadrics(n_convex=9, n_star=0)[8]
    rpy = corpus.placements([item])[6].rpy_deg
    kw = dict(scale=item.scale, rpy_deg=rpy)
    fast = dg.plan_grasp(item.path, options=dataclasses.replace(TIGHT, budget=0), **kw)
    plan = dg.plan_grasp(item.path, options=TIGHT, **kw)
    assert fast.best is None and plan.best is not None
    assert fast.candidates[plan.best_index].code == Code.HAND_BLOCKED
    assert_best_is_real(plan, tmp_path)


def test_the_command_line_sets_the_search(tmp_path, capsys):
    from drake_grasp.cli import EXIT_INPUT, main

    out = tmp_path / "b.json"
    argv = ["plan", str(BOTTLE), "--no-motion", "--quiet", "--out", str(out)]
    assert main([*argv, "--gap", "0.05", "--budget", "none"]) == 0
    plan = load_plan(out)
    assert (plan.options["gap"], plan.options["budget"], plan.options["certify"]) == (0.05, None, False)
    assert plan.search["requested_gap"] == 0.05
    assert capsys.readouterr().out.count("note     search: best") == 1  # the certificate, one line
    assert main([*argv, "--gap", "1.5", "--force"]) == EXIT_INPUT  # an OptionsError, typed
    with pytest.raises(SystemExit) as exc:  # not a number: argparse's usage error
        main([*argv, "--budget", "lots", "--force"])
    assert exc.value.code == 2
