"""The closed-form refinement and what makes the fast grasp IK fast: its answers by an
independent plant within the program's own tolerances, the reach bound that lets a collision
rule out postures near it checked against Drake's own poses, and the duplicate search against
its definition."""

import dataclasses

import numpy as np
import pytest
from conftest import (
    OBJECTS,
    grasp_planned,
    independent_plant,
    pads_hold,
    plant_positions,
)

import drake_grasp as dg
from drake_grasp import couples as C
from drake_grasp.evaluate import EVALUATOR
from drake_grasp.grasp_geometry import Grid
from drake_grasp.grasp_refine import Refiner

GRASP = dg.PlanOptions(plan_motion=False)


def _solver(robot="humanoid_right", obj="bottle", options=GRASP):
    if options is GRASP:
        return grasp_planned(robot, obj)  # once per session
    plan = dg.plan_grasp(OBJECTS / f"{obj}.obj", robot=robot, options=options)
    station, solver = EVALUATOR._idle[2:4]
    return plan, station, solver


def _grid_start(B, g, y):
    """The least-cost branch at the pinch point, every 15 deg: what the refinement starts from."""
    grid = Grid.product((1, -1), B.psi, B.slides[:1])
    br = B.branches(g, y, grid, clear_only=True)
    return B.start(br, grid, int(np.argmin(br.cost)))


@pytest.mark.parametrize("robot", ["humanoid_right", "humanoid7_right", "ur5e"])
def test_refined_postures_hold_the_couple_within_the_programs_bounds(robot):
    plan, _st, gik = _solver(robot)
    B = gik.branches
    o = gik.options
    plant, ctx = independent_plant(plan)
    hand = plant.GetFrameByName(plan.robot["frames"]["hand"])
    a_H = np.array(plan.robot["closing_axis_in_hand"])
    p_HP = np.array(plan.robot["pinch_point"])
    face = gik.pad_face
    refined = 0
    for c in plan.feasible[:6]:
        g, y = c.grasp_center, c.closing_axis
        start = _grid_start(B, g, y)
        r = Refiner(B).refine(g, y, start)
        assert r.cost <= start.cost + 1e-12  # never worse than where it started
        refined += r.cost < start.cost - 1e-6
        # The program's bounds: the axis within angle_bound_deg, the line within
        # position_bound of midway, the crossing point on the pad face.
        assert np.degrees(np.linalg.norm(r.tilt)) <= o.angle_bound_deg + 1e-9
        assert abs(r.off) <= o.position_bound + 1e-12
        assert face.approach[0] - 1e-12 <= r.slide[0] <= face.approach[1] + 1e-12
        assert face.third[0] - 1e-12 <= r.slide[1] <= face.third[1] + 1e-12
        # The posture, by an independent plant: the couple's centre where the parameters say.
        q = plant_positions(plant, plan, r.q)
        plant.SetPositions(ctx, q)
        X_WH = hand.CalcPoseInWorld(ctx)
        p_Hg = X_WH.inverse().multiply(g) - p_HP
        assert abs(p_Hg @ a_H - r.off) < 1e-9 or abs(p_Hg @ a_H + r.off) < 1e-9
        axis = X_WH.rotation().multiply(a_H)
        angle = np.degrees(np.arccos(min(1.0, abs(axis @ y))))
        assert abs(angle - np.degrees(np.linalg.norm(r.tilt))) < 1e-6
    assert refined  # it does improve on the grid


def test_the_planned_answers_pass_the_independent_checks_and_beat_the_grid():
    plan, st, gik = _solver()
    B = gik.branches
    for c in plan.feasible:
        assert not pads_hold(plan, c)
        assert c.axis_error_deg <= gik.options.angle_bound_deg + 1e-6
        assert st.min_distance(st.q_full(c.q), real=False)[0] >= 0.009
    c = plan.best
    start = _grid_start(B, c.grasp_center, c.closing_axis)
    assert B.cost(c.q[None])[0] < start.cost


@pytest.mark.parametrize("robot", ["humanoid_right", "ur5_pinch"])
def test_reach_weights_bound_how_far_the_arm_moves(robot):
    """Every collision geometry moves by at most w . |q' - q| between two postures, by
    Drake's own geometry poses (hull points of its shape); the vendor UR5 too, whose visual
    meshes (COLLADA, no hull) play no part in the distance queries."""
    from pydrake.geometry import Role

    from drake_grasp.evaluate import PlanSetup, build
    from drake_grasp.hand_shape import hull_points
    from drake_grasp.station import StationSetup

    st, gik = build(PlanSetup(StationSetup(dg.get_robot(robot)), GRASP.ik, GRASP.human))  # no plan needed
    reach = gik.branches.reach
    assert reach.ok and reach.weights
    inspector = st.scene_graph.model_inspector()
    arm = st.plant.GetBodiesKinematicallyAffectedBy(
        [st.plant.GetJointByName(st.robot.joint_names[0]).index()]
    )
    moving = {
        gid
        for gid in inspector.GetAllGeometryIds(Role.kProximity)
        if st.plant.GetBodyFromFrameId(inspector.GetFrameId(gid)).index() in arm
    }
    assert moving <= set(reach.weights)
    rng = np.random.default_rng(7)
    lo, hi = st.q_lower[st.q_index], st.q_upper[st.q_index]
    pts = {gid: hull_points(inspector.GetShape(gid)) for gid in reach.weights}

    def world(q):
        st.set_q(st.q_full(q))
        query = st.scene_graph.get_query_output_port().Eval(st.scene_graph.GetMyContextFromRoot(st.context))
        return {gid: query.GetPoseInWorld(gid).multiply(p.T).T for gid, p in pts.items()}

    tight = 0.0
    for _ in range(30):
        q = rng.uniform(lo, hi)
        dq = rng.normal(size=len(q)) * rng.choice([0.01, 0.1, 0.5])
        a, b = world(q), world(np.clip(q + dq, lo, hi))
        dq = np.clip(q + dq, lo, hi) - q
        for gid, w in reach.weights.items():
            moved = np.linalg.norm(b[gid] - a[gid], axis=1).max()
            bound = w @ np.abs(dq)
            assert moved <= bound + 1e-9
            tight = max(tight, moved / max(bound, 1e-12))
    assert tight > 0.3  # a bound, not a wild overestimate


def test_pruned_checks_find_what_every_check_finds():
    """Postures ruled out by a deeper collision near them are not queried; the answers are
    those of querying every one."""
    plan, _st, gik = _solver("ur5e", "box")
    B = gik.branches
    planned = [c for c in plan.candidates if c.code in ("feasible", "no_posture", "unverified")]
    assert planned
    saved = 0
    for c in planned:
        before = gik.counts["distance_queries"]
        a = gik.solve(c.grasp_center, c.closing_axis)
        pruned = gik.counts["distance_queries"] - before
        B.prune = False
        try:
            before = gik.counts["distance_queries"]
            b = gik.solve(c.grasp_center, c.closing_axis)
            saved += gik.counts["distance_queries"] - before - pruned
        finally:
            B.prune = True
        assert a.feasible == b.feasible
        if a.feasible:
            np.testing.assert_allclose(a.q, b.q, atol=1e-12)
    assert saved > 0


def _dedupe_by_definition(axes, centres, cos_merge, tol, eligible, rank):
    """Couples in rank order; each repeats the first kept one before it that is near in axis
    (either sign) and centre."""
    n = len(axes)
    dup, kept = np.full(n, -1), []
    for k in sorted(np.flatnonzero(eligible), key=lambda m: rank[m]):
        near = [
            m
            for m in kept
            if abs(axes[m] @ axes[k]) >= cos_merge and np.linalg.norm(centres[m] - centres[k]) <= tol
        ]
        if near:
            dup[k] = min(near, key=lambda m: rank[m])
        else:
            kept.append(k)
    return dup


def test_duplicate_search_is_its_definition():
    rng = np.random.default_rng(3)
    for trial in range(60):
        n = int(rng.integers(1, 120))
        base = rng.normal(size=(max(1, n // 4), 3))
        axes = np.resize(np.repeat(base, 4, axis=0), (n, 3)) + 0.03 * rng.normal(size=(n, 3))
        axes /= np.linalg.norm(axes, axis=1, keepdims=True)
        centres = rng.uniform(0, 0.01, (n, 3))
        eligible = rng.random(n) > 0.2
        rank = rng.permutation(n)
        got = C._first_of_duplicates(axes, centres, np.cos(np.radians(5.0)), 0.004, eligible, rank)
        want = _dedupe_by_definition(axes, centres, np.cos(np.radians(5.0)), 0.004, eligible, rank)
        np.testing.assert_array_equal(got, want, err_msg=f"trial {trial}")


def test_the_local_search_finds_the_postures_between_the_grid_points():
    """The bottle at (0.35, -0.10): the cheapest posture of the chosen couple lies between
    two 15 deg grid points, against a collision; the 1 deg search about the verified branch
    finds it (a score of 0.39 against the grid's 0.46), and its posture holds the couple by
    an independent plant."""
    from pydrake.math import RigidTransform

    X_WO = RigidTransform([0.35, -0.10, 0.0])
    # The fine grid finds it too: no fine search (budget 0), to see this one.
    alone = dataclasses.replace(GRASP, budget=0)
    coarse = dataclasses.replace(alone, ik=dataclasses.replace(alone.ik, local_search=False))
    without = dg.plan_grasp(OBJECTS / "bottle.obj", X_WO=X_WO, options=coarse)
    plan = dg.plan_grasp(OBJECTS / "bottle.obj", X_WO=X_WO, options=alone)
    assert plan.best.score < 0.9 * without.best.score
    for c in plan.feasible:  # couple by couple, worse by 1 % at most (steps only to clear postures)
        other = without.candidates[c.index]
        assert other.score is None or c.score <= 1.01 * other.score + 1e-6
    assert not pads_hold(plan, plan.best)
    st = EVALUATOR._idle[2]
    assert st.min_distance(st.q_full(plan.best.q), real=False)[0] >= 0.009
