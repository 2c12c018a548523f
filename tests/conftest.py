import functools
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parent.parent
OBJECTS = REPO / "models" / "objects"
SHIPPED = ("bottle", "box", "ball", "mug")


@pytest.fixture(autouse=True)
def _work_in_tmp(tmp_path, monkeypatch):
    """Tests run in a scratch folder: a CLI run without --out writes its plan there."""
    monkeypatch.chdir(tmp_path)


@pytest.fixture(scope="session")
def repo():
    return REPO


@pytest.fixture(scope="session")
def bottle_plan():
    import drake_grasp as dg

    return dg.plan_grasp(OBJECTS / "bottle.obj")


@pytest.fixture(scope="session")
def ur5e_plan():
    """The bottle by the UR5e (whose geometry fixes its elevation), grasp only, 8 axis groups."""
    import drake_grasp as dg

    return dg.plan_grasp(
        OBJECTS / "bottle.obj", robot="ur5e", options=dg.PlanOptions(plan_motion=False, max_candidates=8)
    )


def grasp_planned(robot: str = "humanoid_right", obj: str = "bottle") -> tuple:
    """``(plan, station, grasp IK)``: a shipped object planned grasp only with the default
    options, and the station and grasp IK it was planned on, once per session (the UR arms'
    open-table plans take half a minute each). For tests that read them: a later plan of the
    same setup may take the station and IK from the evaluator's cache, which is harmless to
    what a test reads (their geometry and branches) but not to their work counts."""
    return _grasp_planned(robot, obj)


@functools.cache
def _grasp_planned(robot: str, obj: str) -> tuple:
    import drake_grasp as dg
    from drake_grasp.evaluate import EVALUATOR

    plan = dg.plan_grasp(OBJECTS / f"{obj}.obj", robot=robot, options=dg.PlanOptions(plan_motion=False))
    station, solver = EVALUATOR._idle[2:4]
    return plan, station, solver


def independent_plant(plan):
    """``(plant, context)``: the model file named in the plan in a fresh plant, apart from the
    planner's station (for forward-kinematics checks)."""
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import MultibodyPlant

    plant = MultibodyPlant(0.0)
    parser = Parser(plant)
    parser.package_map().AddPackageXml(str(REPO / "models" / "package.xml"))
    parser.AddModels(str(REPO / plan.robot["model_file"]))
    plant.Finalize()
    return plant, plant.CreateDefaultContext()


def plant_positions(plant, plan, q_named):
    """A posture in the plan's joint order as the plant's position vector (others zero)."""
    q = np.zeros(plant.num_positions())
    for name, v in zip(plan.robot["joint_names"], q_named, strict=True):
        q[plant.GetJointByName(name).position_start()] = v
    return q


def pads_hold(plan, candidate, tol=1e-3):
    """Whether both contacts of a candidate lie between the robot's two finger pads, by an
    independent plant: inside the gap along the pad-to-pad line, and within both pads' faces
    across it (boxes measured from the model's own geometry). Returns the problems found."""
    from pydrake.geometry import Box, Role
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
    from pydrake.systems.framework import DiagramBuilder

    import drake_grasp as dg

    robot_file = plan.robot.get("robot_file")
    spec = dg.get_robot(str(REPO / robot_file) if robot_file else plan.robot["name"])
    builder = DiagramBuilder()
    plant, sg = AddMultibodyPlantSceneGraph(builder, 0.0)
    parser = Parser(plant)
    parser.package_map().AddPackageXml(str(REPO / "models" / "package.xml"))
    parser.AddModels(str(REPO / plan.robot["model_file"]))
    plant.Finalize()
    diagram = builder.Build()
    ctx = diagram.CreateDefaultContext()
    pctx = plant.GetMyMutableContextFromRoot(ctx)
    plant.SetPositions(pctx, plant_positions(plant, plan, candidate.q))
    query = sg.get_query_output_port().Eval(sg.GetMyContextFromRoot(ctx))
    inspector = query.inspector()
    pads = [
        g
        for g in inspector.GetAllGeometryIds(Role.kProximity)
        if any(p in inspector.GetName(g) for p in spec.pad_geometries)
    ]
    assert len(pads) == 2 and all(isinstance(inspector.GetShape(g), Box) for g in pads)
    boxes = []
    for g in pads:
        X = query.GetPoseInWorld(g)
        sh = inspector.GetShape(g)
        boxes.append((X, 0.5 * np.array([sh.width(), sh.depth(), sh.height()])))
    u = boxes[1][0].translation() - boxes[0][0].translation()
    u /= np.linalg.norm(u)
    problems = []
    along = [half[np.argmax(np.abs(X.rotation().matrix().T @ u))] for X, half in boxes]
    for k, c in enumerate(np.asarray(candidate.contacts)):
        for j, (X, half) in enumerate(boxes):
            p = X.inverse().multiply(c)  # the contact in the pad's own frame
            # Across the pad-to-pad line the contact must lie within the pad's extent.
            axis = np.argmax(np.abs(X.rotation().matrix().T @ u))
            across = [i for i in range(3) if i != axis]
            if np.any(np.abs(p[across]) > half[across] + tol):
                problems.append(f"contact {k} off pad {j}: {p}")
        s = [(c - boxes[0][0].translation()) @ u, (c - boxes[1][0].translation()) @ u]
        if not (s[0] >= along[0] - tol and s[1] <= -along[1] + tol):
            problems.append(f"contact {k} not between the pads' inner faces: {s}")
    return problems


def assert_holds_the_couple(plan, plant, ctx, candidate):
    """A feasible candidate's posture by an independent plant: within the joint limits, the
    couple's centre on the pads' mid-plane (within 1 mm along the closing axis), the closing
    axis within 1 deg of the couple's, both contacts between the pads. Returns X_WH."""
    q = plant_positions(plant, plan, candidate.q)
    lo, hi = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    assert np.all(q >= lo - 1e-9) and np.all(q <= hi + 1e-9)
    plant.SetPositions(ctx, q)
    X_WH = plant.GetFrameByName(plan.robot["frames"]["hand"]).CalcPoseInWorld(ctx)
    a_H = np.array(plan.robot["closing_axis_in_hand"])
    p_HG = X_WH.inverse().multiply(candidate.grasp_center) - np.array(plan.robot["pinch_point"])
    assert abs(p_HG @ a_H) < 0.001
    axis = X_WH.rotation().multiply(a_H)
    assert np.degrees(np.arccos(min(1.0, abs(axis @ candidate.closing_axis)))) < 1.0
    assert not pads_hold(plan, candidate)
    return X_WH


def assert_checker_passes(plan, tmp_path):
    """The plan, written to a file, through the independent checker (when it is there)."""
    import subprocess
    import sys

    from drake_grasp.batch import verifier

    checker = verifier()
    if checker is None:
        return
    path = tmp_path / "checked.plan.json"
    plan.to_json(path)
    out = subprocess.run([sys.executable, str(checker), str(path), "--repo", str(REPO)], capture_output=True,
                         text=True)  # fmt: skip
    assert out.returncode == 0, out.stdout + out.stderr


def assert_best_is_real(plan, tmp_path):
    """The plan's best posture holds its couple by independent forward kinematics, keeps the
    margins (the table's is the smaller; the independent checker tells the table from the rest),
    and the plan passes the independent checker (when it is there)."""
    import drake_grasp as dg

    ik = dg.PlanOptions.from_dict(plan.options).ik  # the margins the plan was made with
    plant, ctx = independent_plant(plan)
    assert_holds_the_couple(plan, plant, ctx, plan.best)
    least = min(ik.collision_margin, ik.table_margin, ik.object_margin)
    assert plan.best.min_distance >= least - ik.verify_distance_slack
    assert_checker_passes(plan, tmp_path)


def tilted_robot(tmp_path):
    """The humanoid with the shoulder's second axis raised 1 cm off the first: no closed form
    applies (the SNOPT path's arm)."""
    import dataclasses

    import drake_grasp as dg

    spec = dg.get_robot("humanoid_right")
    text = spec.model_file.read_text()
    old = '<child link="shoulder_link2"/><origin xyz="0 0 0"'
    assert old in text
    path = tmp_path / "tilted.urdf"
    path.write_text(text.replace(old, '<child link="shoulder_link2"/><origin xyz="0 0 0.01"'))
    return dataclasses.replace(spec, model_file=path)
