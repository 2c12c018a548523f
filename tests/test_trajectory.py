"""The blocked-grasp scene, its chosen posture and its reaching motion, checked independently."""

import numpy as np
import pytest
from conftest import OBJECTS, REPO
from pydrake.geometry import Cylinder, ProximityProperties
from pydrake.math import RigidTransform
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.framework import DiagramBuilder

import drake_grasp as dg
from drake_grasp.cli import main

SCENE = REPO / "models" / "scenes" / "post_blocks_front.yaml"


@pytest.fixture(scope="module")
def blocked():
    return dg.plan_scene(SCENE)


@pytest.fixture(scope="module")
def empty():
    return dg.plan_grasp(OBJECTS / "bottle.obj", X_WO=RigidTransform([0.38, 0.0, 0.0]))


class Independent:
    """The robot and the post in a plant of their own, for distance queries."""

    def __init__(self, plan):
        builder = DiagramBuilder()
        self.plant, self.sg = AddMultibodyPlantSceneGraph(builder, 0.0)
        parser = Parser(self.plant)
        parser.package_map().AddPackageXml(str(REPO / "models" / "package.xml"))
        parser.AddModels(str(REPO / plan.robot["model_file"]))
        post = plan.scene["obstacles"][0]
        self.plant.RegisterCollisionGeometry(
            self.plant.world_body(),
            RigidTransform(np.array(post["X_WG"])),
            Cylinder(post["radius"], post["length"]),
            "post",
            ProximityProperties(),
        )
        self.plant.Finalize()
        self.diagram = builder.Build()
        self.ctx = self.diagram.CreateDefaultContext()
        self.pctx = self.plant.GetMyMutableContextFromRoot(self.ctx)
        self.names = plan.robot["joint_names"]

    def set(self, q):
        full = np.zeros(self.plant.num_positions())
        for n, v in zip(self.names, q, strict=True):
            full[self.plant.GetJointByName(n).position_start()] = v
        self.plant.SetPositions(self.pctx, full)

    def post_distance(self, q):
        self.set(q)
        query = self.sg.get_query_output_port().Eval(self.sg.GetMyContextFromRoot(self.ctx))
        insp = query.inspector()
        return min(
            d.distance
            for d in query.ComputeSignedDistancePairwiseClosestPoints(1.0)
            if "post" in (insp.GetName(d.id_A), insp.GetName(d.id_B))
        )

    def pinch(self, q, plan):
        self.set(q)
        X = self.plant.GetFrameByName(plan.robot["frames"]["hand"]).CalcPoseInWorld(self.pctx)
        return X, X.multiply(np.array(plan.robot["pinch_point"]))


def test_the_obstacle_changes_the_choice(blocked, empty):
    assert empty.best is not None and blocked.best is not None
    assert blocked.best_index != empty.best_index
    # The empty scene's best is not feasible among the obstacles.
    assert not blocked.candidates[empty.best_index].feasible


def test_chosen_posture_clears_the_obstacle_by_the_margin(blocked):
    ind = Independent(blocked)
    margin = blocked.options["ik"]["collision_margin"]
    assert ind.post_distance(blocked.best.q) >= margin - 0.001


def test_motion_starts_at_home_passes_the_pregrasp_and_ends_at_the_grasp(blocked):
    m = blocked.motion
    np.testing.assert_allclose(m.q[0], dg.humanoid_arm().home_q, atol=1e-9)
    np.testing.assert_allclose(m.q[-1], blocked.best.q, atol=1e-9)
    np.testing.assert_allclose(m.q[m.pregrasp_index], m.q_pregrasp, atol=1e-6)
    ind = Independent(blocked)
    X_g, p_g = ind.pinch(m.q[-1], blocked)
    _, p_pre = ind.pinch(m.q_pregrasp, blocked)
    approach = X_g.rotation().multiply(np.array(blocked.robot["approach_axis_in_hand"]))
    # Backed off along the approach axis by the distance the motion reports: 10 cm, or less
    # (not under 3 cm) with the reason when the straight line is blocked.
    assert 0.03 <= m.pregrasp_distance <= 0.10
    assert (m.pregrasp_distance < 0.10) == (m.shortened_because is not None)
    np.testing.assert_allclose(p_pre, p_g - m.pregrasp_distance * approach, atol=0.001)
    # The last stretch is straight along the approach axis.
    for q in m.q[m.pregrasp_index :]:
        d = ind.pinch(q, blocked)[1] - p_g
        assert np.linalg.norm(d - (d @ approach) * approach) < 0.002


def test_motion_respects_the_limits_and_is_dense(blocked):
    m = blocked.motion
    dq = np.diff(m.q, axis=0)
    assert np.degrees(np.abs(dq)).max() <= 1.0 + 1e-9
    dt = np.diff(m.t)
    assert np.all(dt > 0)
    v = dq / dt[:, None]
    assert np.all(np.abs(v) <= m.velocity_limit * 1.05)
    lo = np.array([-0.8, -0.6, -1.3, 0.0873, -1.4, -1.2])
    hi = np.array([3.0, 2.6, 1.4, 2.5, 1.4, 1.2])
    assert np.all(m.q >= lo - 1e-6) and np.all(m.q <= hi + 1e-6)


def test_motion_passes_an_independent_dense_collision_check(blocked):
    ind = Independent(blocked)
    assert min(ind.post_distance(q) for q in blocked.motion.q) > 0.0
    assert blocked.motion.min_clearance > 0.0


def test_elbow_response_is_stored_and_plotted(blocked, tmp_path):
    m = blocked.motion
    assert len(m.elbow_elevation_deg) == len(m.t) == len(m.human_elbow_elevation_deg)
    assert np.isfinite(m.elbow_elevation_deg).all()
    assert m.elbow_elevation_deg[-1] == pytest.approx(blocked.best.elbow_elevation_deg, abs=1e-6)
    path = tmp_path / "plan.json"
    blocked.to_json(path)
    back = dg.load_plan(path)
    np.testing.assert_allclose(back.motion.q, m.q)
    from drake_grasp.plots import plot_elbow_response

    png = plot_elbow_response(back, tmp_path / "fig6.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_walled_off_object_is_a_result_with_reasons(tmp_path):
    out = tmp_path / "walled.json"
    code = main(
        ["plan", "--scene", str(REPO / "models" / "scenes" / "walled_off.yaml"), "--out", str(out), "--quiet"]
    )
    assert code == 3
    plan = dg.load_plan(out)
    assert plan.best is None and plan.motion is None
    assert all(c.reason for c in plan.candidates)
    assert any("front" in c.reason or "lid" in c.reason for c in plan.candidates)


def test_cli_scene_and_plot(tmp_path, capsys):
    out, png = tmp_path / "p.json", tmp_path / "fig.png"
    code = main(["plan", "--scene", str(SCENE), "--out", str(out), "--plot", str(png), "--quiet"])
    text = capsys.readouterr().out
    assert code == 0, text
    assert "motion" in text and png.is_file()
    assert main(["plan", str(OBJECTS / "bottle.obj"), "--scene", str(SCENE), "--quiet"]) == 2


def test_a_motion_that_does_not_move():
    """A path with nowhere to go has zero duration and samples, not an error."""
    from drake_grasp.motion import MotionOptions, checks, timing
    from drake_grasp.station import StationSetup, build_station

    station = build_station(StationSetup(dg.humanoid_arm()))
    o = MotionOptions()
    q = station.q_full(station.home_q)
    v, a = np.ones(len(q)), np.ones(len(q))
    path, s_of_t, duration = timing.time_scale(station.plant, np.array([q, q, q]), v, a, o)
    assert duration == 0.0
    t, qs = checks.sample(checks.StepBound(station), path, s_of_t, duration, 0.0, o)
    np.testing.assert_allclose(t, [0.0, 0.0])
    np.testing.assert_allclose(qs, [q, q])


class _Stalled:
    """A solver result that says it failed (SNOPT's "cannot be improved") over a real one."""

    def __init__(self, result, infeasible=()):
        self._result, self._infeasible = result, list(infeasible)

    def is_success(self):
        return False

    def GetInfeasibleConstraintNames(self, prog, tol=None):
        return self._infeasible or self._result.GetInfeasibleConstraintNames(prog, tol=tol)

    def __getattr__(self, name):
        return getattr(self._result, name)


@pytest.mark.parametrize("infeasible", [(), ("minimum distance",)])
def test_a_stalled_transfer_solve_is_kept_only_when_feasible(monkeypatch, infeasible):
    """SNOPT can stop where it cannot improve (info 41) on a path that meets every
    constraint: that path is kept (and checked densely after); one that misses a constraint
    is not a path."""
    from drake_grasp.motion import MotionOptions, transfer
    from drake_grasp.motion.errors import MotionPlanningError
    from drake_grasp.station import StationSetup, build_station

    station = build_station(StationSetup(dg.humanoid_arm()))
    q_home = station.q_full(station.home_q)
    q_pre = q_home.copy()
    q_pre[:2] += 0.3
    real = transfer.Solve
    calls = []

    def stalled(prog, *args, **kwargs):
        result = real(prog, *args, **kwargs)
        calls.append(result.is_success())
        return _Stalled(result, infeasible) if kwargs.get("solver_options") else result

    monkeypatch.setattr(transfer, "Solve", stalled)
    o = MotionOptions()
    v = np.ones(len(q_home))
    if infeasible:
        with pytest.raises(MotionPlanningError, match="found no collision-free path"):
            transfer.transfer_path(station, q_home, q_pre, v, o, 10)
        return
    path = transfer.transfer_path(station, q_home, q_pre, v, o, 10)
    assert calls and all(calls)  # the real solves succeeded: only the wrapper said no
    np.testing.assert_allclose(path[0], q_home, atol=1e-6)
    np.testing.assert_allclose(path[-1], q_pre, atol=1e-6)
    assert min(station.min_distance(q)[0] for q in path) >= o.margin - 1e-4
