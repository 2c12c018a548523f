"""The grasp IK on closed-form branches: its pieces against the per-point functions and
Drake, its answers by an independent plant, and the SNOPT path for arms without one."""

import numpy as np
import pytest
from conftest import (
    OBJECTS,
    assert_holds_the_couple,
    grasp_planned,
    independent_plant,
    pads_hold,
    tilted_robot,
)

import drake_grasp as dg
from drake_grasp.elbow import elbow_elevation, elbow_on_circle, elbows_on_circle, elevations
from drake_grasp.evaluate import EVALUATOR
from drake_grasp.grasp_branches import Grid
from drake_grasp.humans import HumanReference
from drake_grasp.humans.elbow_down import ElbowDown
from drake_grasp.humans.soechting import SoechtingFlanders
from drake_grasp.ik import IKOptions

GRASP = dg.PlanOptions(plan_motion=False)
SNOPT = dg.PlanOptions(plan_motion=False, ik=IKOptions(closed_form=False))


def _solver(robot="humanoid_right", options=GRASP):
    """A bottle plan and the station and grasp IK it was planned on (the planner keeps the
    last ones); with the default options, once per session."""
    if options is GRASP and isinstance(robot, str):
        return grasp_planned(robot)
    plan = dg.plan_grasp(OBJECTS / "bottle.obj", robot=robot, options=options)
    station, solver = EVALUATOR._idle[2:4]
    return plan, station, solver


def test_batched_elevations_and_elbows_are_the_per_point_ones():
    rng = np.random.default_rng(3)
    S, E, W = rng.normal(size=(3, 20, 3))
    phi = elevations(S, E, W)
    for k in range(20):
        assert phi[k] == pytest.approx(elbow_elevation(S[k], E[k], W[k]).signed, abs=1e-12)
    target = elbows_on_circle(S, W, phi, 0.3, 0.28)
    for k in range(20):
        np.testing.assert_allclose(target[k], elbow_on_circle(S[k], W[k], phi[k], 0.3, 0.28), atol=1e-12)
    # A vertical shoulder-wrist line has no elevation: NaN, not a number made up.
    assert np.isnan(elevations(np.zeros((1, 3)), np.array([[0.1, 0, -0.1]]), np.array([[0, 0, -0.5]])))[0]


@pytest.mark.parametrize("side", ["right", "left"])
@pytest.mark.parametrize("coefficients", ["dark", "accurate"])
def test_batched_human_model_is_the_model(side, coefficients):
    human = HumanReference(SoechtingFlanders(coefficients=coefficients, side=side), 0.55)
    P = np.random.default_rng(4).uniform([-0.4, 0.05, -0.4], [0.4, 0.5, 0.3], (30, 3))
    got = human.elevations(P)
    assert np.allclose(got, [human.elevation(p) for p in P], atol=1e-12)
    assert not HumanReference(ElbowDown(), 0.55).elevations(P).any()


def test_arm_points_and_hand_poses_agree_with_drake_and_the_sweep():
    plan, st, gik = _solver()
    B = gik.branches
    rng = np.random.default_rng(5)
    q = rng.uniform(st.q_lower, st.q_upper, (4, len(st.q_lower)))
    for qk, (S, E, W) in zip(q, zip(*B.points(q), strict=True), strict=True):
        for p, ref in zip((S, E, W), st.arm_points(st.q_full(qk)), strict=True):
            np.testing.assert_allclose(p, ref, atol=1e-9)
    c = plan.best
    grid = Grid(np.array([1.0, -1.0]), np.radians([30.0, 200.0]), np.array([[0.0, 0.0], [0.004, -0.002]]))
    R, p = B.hand_poses(c.grasp_center, c.closing_axis, grid)
    for k in range(2):
        X = gik.hand_sweep.X_WH(
            c.grasp_center, c.closing_axis, int(grid.sign[k]), grid.psi[k], slide=grid.slide[k]
        )
        np.testing.assert_allclose(R[k], X.rotation().matrix(), atol=1e-12)
        np.testing.assert_allclose(p[k], X.translation(), atol=1e-12)


@pytest.mark.parametrize("robot", ["humanoid_right", "humanoid7_right", "ur5e"])
def test_closed_form_answers_check_out_by_an_independent_plant(robot):
    plan, st, gik = _solver(robot)
    assert gik.branches is not None and plan.feasible
    plant, ctx = independent_plant(plan)
    for c in plan.feasible:
        assert_holds_the_couple(plan, plant, ctx, c)
        # The collision margin (1 cm, less the verification's slack) by the station's query.
        assert st.min_distance(st.q_full(c.q), real=False)[0] >= 0.009


def test_the_bottle_keeps_its_best_couple_and_score():
    closed = dg.plan_grasp(OBJECTS / "bottle.obj", options=GRASP)
    snopt = dg.plan_grasp(OBJECTS / "bottle.obj", options=SNOPT)
    assert closed.best_index == snopt.best_index
    # The same to the solvers' precision (1e-4 is 0.01 deg of elevation here), or better.
    assert closed.best.score <= snopt.best.score + 1e-4
    assert closed.search["bound"] <= snopt.best.score  # the certificate holds against SNOPT's best


@pytest.mark.parametrize("robot, elbow", [("humanoid_right", "elevation_difference"), ("ur5e", "elbow_down")])
def test_the_cost_is_the_ranking_after_the_ik(robot, elbow):
    """The closed form ranks a couple's postures by what the ranking will say of them: its
    cost is the score's part after the IK, whatever the pad-face point (no pull toward the
    pinch point to trade score for), with elbow-down in the difference's place for an arm
    whose geometry fixes the elevation."""
    plan, _, solver = _solver(robot)
    B = solver.branches
    assert B.fixed == (elbow == "elbow_down")
    scale = {"theta_6": 30.0, "elevation_difference": 10.0, "elbow_down": 90.0}
    away = 0
    for c in plan.feasible:
        after = sum((c.criteria[k] / scale[k]) ** 2 for k in ("theta_6", elbow))
        assert B.cost(np.asarray(c.q)[None])[0] == pytest.approx(after, rel=1e-9, abs=1e-12)
        away += np.hypot(*c.pad_point) > 1e-3
    assert away  # some contacts lie off the pinch point: a pad-face term would show there


def test_an_arm_without_a_closed_form_keeps_the_snopt_program(tmp_path):
    plan, _st, gik = _solver(tilted_robot(tmp_path))
    assert gik.branches is None
    assert gik.counts["batches"] == 0 and gik.counts["snopt"] > 0
    assert plan.best is not None and not pads_hold(plan, plan.best)
    sweep = gik.sweep(plan.best.grasp_center, plan.best.closing_axis)
    assert len(sweep.arcs) >= 2  # the full hand sweep, every free arc


def test_closed_form_off_is_the_snopt_path():
    _, _, gik = _solver(options=SNOPT)
    assert gik.branches is None and gik.counts["snopt"] > 0 and gik.counts["batches"] == 0


def test_the_hand_check_agrees_with_the_full_sweep():
    _, _st, gik = _solver()
    rng = np.random.default_rng(6)
    y = rng.normal(size=(12, 3))
    y /= np.linalg.norm(y, axis=1, keepdims=True)
    # Beside the bottle: couples high above the table (free), at its top (blocked by it) and
    # just above it; and inside the bottle (blocked by it).
    for g in ([0.5, 0.25, 0.15], [0.5, 0.25, 0.0], [0.5, 0.25, 0.012], [0.36, 0.0, 0.05]):
        g = np.array(g)
        for yk in y:
            lazy, full = gik.sweep(g, yk), gik.hand_sweep.sweep(g, yk)
            assert bool(lazy.arcs) == bool(full.arcs)
            if lazy.arcs:
                arc = lazy.arcs[0]
                X = gik.hand_sweep.X_WH(g, yk, arc.sign, arc.psi_center, slide=arc.slide)
                assert not gik.hand_sweep.blocking(X)
            else:
                assert lazy.blocked_by == full.blocked_by


def test_out_of_reach_and_joint_limits_are_told_apart():
    _, st, gik = _solver()
    far = gik.solve(np.array([1.6, 0.0, 0.2]), np.array([0.0, 1.0, 0.0]))
    assert not far.feasible and far.verification is None
    assert far.reason.startswith("unreachable: no arm posture holds the couple")
    assert far.closed_form_batches == 1 and far.solves == 0
    # Behind the right shoulder and across, held upright: the arm reaches it only with joints
    # past their limits.
    p_S = st.pose(st.robot.shoulder_frame).translation()
    behind = gik.solve(p_S + np.array([-0.3, -0.2, 0.0]), np.array([0.0, 0.0, 1.0]))
    assert not behind.feasible and behind.verification is None
    assert behind.reason.startswith("joint limits: all ")
    assert "outside the joint limits" in behind.reason


def test_solutions_count_their_work():
    plan, _st, gik = _solver()
    c = plan.best
    sol = gik.solve(c.grasp_center, c.closing_axis)
    assert sol.feasible and sol.method == "closed form"
    assert sol.closed_form_batches >= 1 and sol.fk_evaluations >= 1
    np.testing.assert_allclose(sol.q, c.q, atol=1e-12)  # deterministic: the plan's own answer


@pytest.mark.parametrize("robot", ["humanoid_right", "humanoid7_right"])
def test_the_cost_bound_is_below_every_answer_of_the_couple(robot):
    # The search's bound of the IK's part, for many couples in one batch: at most the cost
    # of the fast and the fine grid's answers for each, and at most its least on its grid.
    plan, _, solver = _solver(robot)
    B = solver.branches
    rejected = ("too_wide", "too_narrow", "oblique", "outside_cone", "out_of_reach")
    fitting = [c for c in plan.candidates if c.code not in rejected]
    couples = [(c.grasp_center, c.closing_axis) for c in fitting[:: max(1, len(fitting) // 16)]]
    least, bound, clear, by_rotation = B.cost_bounds(couples)
    assert clear.all() and (bound <= least).all() and (bound > 0).sum() >= 3  # not a bound of 0 alone
    np.testing.assert_array_equal(by_rotation.min(axis=(1, 2)), bound)
    fine = solver.fine_search()
    answered = 0
    for (g, y), b in zip(couples, bound, strict=True):
        for sol in (B.solve(g, y), fine.solve(g, y)):
            if sol.feasible:
                answered += 1
                assert b <= B.cost(sol.q[None])[0] + 1e-9
    assert answered >= 4


def test_deep_postures_rule_out_what_their_depth_covers():
    """A posture nearer to a kept one (in its pair's weights) than its depth is ruled out, in
    blocks and 64 kept postures at a time, as one by one; ``last`` is the last kept alone."""
    from drake_grasp.grasp_geometry import DeepPostures

    rng = np.random.default_rng(5)
    deep = DeepPostures(True)
    assert not DeepPostures(False).add(np.zeros(6), np.ones(6), 0.1)
    assert not deep.add(np.zeros(6), None, 0.1)  # no weights: no bound
    kept = [(rng.normal(size=6), rng.uniform(0.1, 1.0, 6), rng.uniform(0.05, 0.6)) for _ in range(150)]
    Q = rng.normal(size=(300, 6))
    assert not deep.rules_out(Q).any()
    for q, w, s in kept:
        assert deep.add(q, w, s)

    def by_one(of):
        return np.array([any((np.abs(x - q) * w).sum() < s for q, w, s in of) for x in Q])

    ruled = deep.rules_out(Q)
    assert 0 < ruled.sum() < len(Q)
    np.testing.assert_array_equal(ruled, by_one(kept))
    np.testing.assert_array_equal(deep.rules_out(Q, last=True), by_one(kept[-1:]))


def test_blocked_hands_bound_how_far_the_hand_moves():
    """The bound between hand poses holds every point within the radius (the largest
    displacement, over points, of random rigid moves), and a pose is ruled out exactly when
    the bound, by the rotation's angle from scipy, is below a kept pose's depth."""
    from scipy.spatial.transform import Rotation

    from drake_grasp.grasp_geometry import BlockedHands

    rng = np.random.default_rng(6)
    radius = 0.12
    x = rng.normal(size=(400, 3))
    x *= radius * rng.uniform(0.0, 1.0, (400, 1)) / np.linalg.norm(x, axis=1, keepdims=True)
    R0, p0 = Rotation.random(random_state=1).as_matrix(), rng.normal(scale=0.1, size=3)
    turn = Rotation.from_rotvec(rng.normal(scale=0.2, size=(200, 3)))
    R = (Rotation.from_matrix(R0) * turn).as_matrix()
    p = p0 + rng.normal(scale=0.01, size=(200, 3))
    moved = np.linalg.norm((x @ R.transpose(0, 2, 1) + p[:, None]) - (x @ R0.T + p0), axis=-1).max(1)
    bound = 2 * np.sin(turn.magnitude() / 2) * radius + np.linalg.norm(p - p0, axis=1)
    assert (moved <= bound + 1e-12).all() and (moved > 0.8 * bound).mean() > 0.5  # tight, too

    hands = BlockedHands(radius)
    assert not BlockedHands(radius, on=False).add(R0, p0, 0.05)
    assert not hands.rules_out(R, p).any()
    depths = (0.03, 0.01)
    for s in depths:
        hands.add(R0, p0, s)
    np.testing.assert_array_equal(hands.rules_out(R, p), bound < max(depths))
    np.testing.assert_array_equal(hands.rules_out(R, p, last=True), bound < depths[-1])
    assert 0 < (bound < max(depths)).sum() < len(p)
