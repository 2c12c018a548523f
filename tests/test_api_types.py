"""The Python API with values of the wrong kind, and placements that cannot be: every one is
a GraspPlanningError subclass with a message naming the value, never a plain Python error."""

import numpy as np
import pytest
import trimesh
from conftest import OBJECTS
from pydrake.geometry import Box
from pydrake.math import RigidTransform

import drake_grasp as dg
from drake_grasp.plan_schema import PlanFileError

BOX = OBJECTS / "box.obj"
NO_MOTION = dg.PlanOptions(plan_motion=False)

WRONG = [
    (lambda: dg.plan_grasp(42), dg.MeshLoadError, "give a file path"),
    (lambda: dg.plan_grasp([str(BOX)]), dg.MeshLoadError, "got list"),
    (lambda: dg.plan_grasp(BOX, options={"block_size": 8}), dg.OptionsError, "options must be a PlanOptions"),
    (lambda: dg.plan_grasp(BOX, scale="0.001"), dg.OptionsError, "scale must be a positive finite number"),
    (lambda: dg.plan_grasp(BOX, rpy_deg="0 0 45"), dg.InvalidPoseError, "rpy_deg must be 3 numbers"),
    (lambda: dg.plan_grasp(BOX, rpy_deg=(0, 1)), dg.InvalidPoseError, "rpy_deg must have 3 values"),
    (lambda: dg.plan_grasp(BOX, X_WO="eye"), dg.InvalidPoseError, "X_WO must be a 4x4"),
    (lambda: dg.plan_grasp(BOX, X_WO=np.eye(3)), dg.InvalidPoseError, "X_WO must be 4x4"),
    (lambda: dg.plan_grasp(BOX, body="0"), dg.OptionsError, "body must be a whole number"),
    (lambda: dg.plan_grasp(BOX, body=-1), dg.OptionsError, "body must be a whole number >= 0"),
    (lambda: dg.plan_grasp(BOX, robot=42), dg.ModelError, "got int"),
    (lambda: dg.plan_grasp(BOX, robot=["ur5e"]), dg.ModelError, "got list"),
    (lambda: dg.plan_grasp(BOX, obstacles="wall"), dg.SceneError, "obstacles must be a sequence of Obstacle"),
    (lambda: dg.plan_grasp(BOX, obstacles=[1]), dg.SceneError, "obstacles[0] must be an Obstacle"),
    (lambda: dg.plan_grasp(BOX, table="big"), dg.SceneError, "table must be a Table"),
    (lambda: dg.plan_grasp(BOX, home_q="up"), dg.InvalidPoseError, "home_q must be a list of finite numbers"),
    (lambda: dg.plan_grasp(BOX, home_q=[np.nan] * 6), dg.InvalidPoseError, "home_q"),
    (lambda: dg.plan_grasp(BOX, home_q=[0.0] * 5), dg.InvalidPoseError, "home posture must be 6"),
    (lambda: dg.Table(size="big"), dg.SceneError, "Table.size must be 3 positive finite numbers"),
    (lambda: dg.Table(size=(1, -1, 0.04)), dg.SceneError, "Table.size must be 3 positive"),
    (lambda: dg.Table(center_xy=(0, np.inf)), dg.SceneError, "Table.center_xy"),
    (lambda: dg.Obstacle("a", "box", RigidTransform()), dg.SceneError, "shape must be a pydrake Box"),
    (lambda: dg.Obstacle("a", Box(1, 1, 1), np.eye(4)), dg.SceneError, "X_WK must be a RigidTransform"),
    (lambda: dg.Obstacle("", Box(1, 1, 1), RigidTransform()), dg.SceneError, "name must be a non-empty"),
    (lambda: dg.Target(mesh=3), dg.MeshLoadError, "give a file path"),
    (lambda: dg.PlanOptions(voxel_pitch="x"), dg.OptionsError, "voxel_pitch must be a finite number"),
    (lambda: dg.PlanOptions(block_size=2.5), dg.OptionsError, "block_size must be a whole number"),
    (lambda: dg.PlanOptions(plan_motion="no"), dg.OptionsError, "plan_motion must be True or False"),
    (lambda: dg.PlanOptions(ik="x"), dg.OptionsError, "ik must be a IKOptions"),
    (lambda: dg.MotionOptions(margin=float("nan")), dg.OptionsError, "MotionOptions.margin must be a finite"),
    (lambda: dg.MotionOptions(margin="x"), dg.OptionsError, "MotionOptions.margin must be a finite number"),
    (
        lambda: dg.IKOptions(collision_margin="x"),
        dg.OptionsError,
        "IKOptions.collision_margin must be a finite",
    ),
    (lambda: dg.IKOptions(restarts=1.5), dg.OptionsError, "IKOptions.restarts must be a whole number"),
    (lambda: dg.RankingOptions(rule=3), dg.OptionsError, "unknown ranking rule 3"),
    (lambda: dg.load_plan("/tmp"), PlanFileError, "is a folder, not a plan file"),
    (lambda: dg.load_plan(42), PlanFileError, "give a plan file path"),
    (
        lambda: dg.elbow_elevation([np.nan, 0, 0.4], [0.1, -0.1, 0.15], [0.35, 0, 0.1]),
        dg.InvalidPoseError,
        "p_S must be a finite 3-vector",
    ),
    (lambda: dg.elbow_elevation("abc", [0.1, -0.1, 0.15], [0.35, 0, 0.1]), dg.InvalidPoseError, "p_S"),
    (lambda: dg.elbow_elevation([0, 0], [0.1, -0.1, 0.15], [0.35, 0, 0.1]), dg.InvalidPoseError, "p_S"),
    (lambda: dg.SoechtingFlanders().elevation([np.nan, 0.4, -0.2]), dg.InvalidPoseError, "p_BR"),
    (lambda: dg.SoechtingFlanders().elevation("x"), dg.InvalidPoseError, "p_BR"),
    (lambda: dg.analyze_object(42), dg.MeshLoadError, "give a file path"),
    (lambda: dg.analyze_object("/tmp"), dg.MeshLoadError, "is a folder, not a mesh file"),
    (lambda: dg.analyze_object(BOX, pitch="x"), dg.OptionsError, "voxel pitch must be a number"),
    (lambda: dg.analyze_object(mesh="x"), dg.MeshLoadError, "holds no triangles"),
    (lambda: dg.sample_contacts(42), dg.OptionsError, "shape must be a ObjectShape"),
    (lambda: dg.find_couples(42), dg.OptionsError, "contacts must be a ContactSet"),
    (lambda: dg.get_robot(42), dg.ModelError, "got int"),
    (lambda: dg.check_robot(3.5), dg.ModelError, "got float"),
    (lambda: dg.load_scene(42), dg.SceneError, "give a scene file path"),
    (lambda: dg.load_scene("/tmp"), dg.SceneError, "is a folder, not a scene file"),
    (lambda: dg.plan_scene(42), dg.SceneError, "give a Scene or a scene file path"),
    (lambda: dg.human_model(42), dg.OptionsError, "a human model is named by a string"),
    (lambda: dg.load_mesh("/tmp"), dg.MeshLoadError, "is a folder"),
    (lambda: dg.object_pose(None, xyz="abc"), dg.InvalidPoseError, "xyz must be 3 numbers"),
]


@pytest.mark.parametrize("call, error, match", WRONG, ids=range(len(WRONG)))
def test_wrong_types_raise_typed_errors(call, error, match):
    with pytest.raises(error) as e:
        call()
    assert isinstance(e.value, dg.GraspPlanningError)
    assert match in str(e.value), str(e.value)


# -- wider than the hand: from the object's extent, whatever the couples' statuses ------------------
def _cone(radius, height):
    return trimesh.creation.cone(radius, height, sections=64)


@pytest.mark.parametrize("strict", [False, True])
@pytest.mark.parametrize(
    "name, mesh, width",
    [
        # A cone's narrowest width is across its slant: 2 r h / sqrt(r^2 + h^2).
        ("cone", _cone(0.06, 0.12), 2 * 0.06 * 0.12 / np.hypot(0.06, 0.12)),
        ("ball", trimesh.creation.icosphere(3, radius=0.045), 0.09),
        ("cube turned", trimesh.creation.box((0.09, 0.09, 0.09)), 0.09),
    ],
)
def test_an_object_wider_than_the_hand_is_refused(tmp_path, name, mesh, width, strict):
    """Oblique and outside-the-cone couples do not hide it (the strict rule's cone gives only
    oblique couples)."""
    path = tmp_path / f"{name}.obj"
    mesh.export(path)
    opts = dg.PlanOptions(strict=strict, plan_motion=False)
    with pytest.raises(dg.ObjectTooWideError) as e:
        dg.plan_grasp(path, rpy_deg=(30, 20, 10), options=opts)
    got = float(str(e.value).split("at least ")[1].split(" mm")[0]) / 1000
    assert width - 0.0005 <= got <= width * 1.02, (got, width)


def test_a_flat_wide_object_is_not_too_wide(tmp_path):
    """A plate 150 mm across and 20 mm thick fits the hand through its thickness."""
    path = tmp_path / "plate.obj"
    trimesh.creation.box((0.15, 0.15, 0.02)).export(path)
    plan = dg.plan_grasp(path, options=NO_MOTION)
    assert plan.counts["fitting"] > 0


# -- the object or an obstacle inside the robot ------------------------------------------------------
def test_an_object_in_the_torso_names_the_link():
    with pytest.raises(dg.InvalidPoseError, match="the object overlaps the robot's link 'torso' by"):
        dg.plan_grasp(BOX, X_WO=RigidTransform([-0.03, 0.2, 0.25]), options=NO_MOTION)


def test_an_object_where_the_arm_rests_names_the_link():
    X = RigidTransform([0.0, 0.0, 0.3])
    with pytest.raises(
        dg.InvalidPoseError, match="overlaps the robot's link 'upper_arm' at the home posture"
    ):
        dg.plan_grasp(BOX, X_WO=X)
    # Grasp only: the home posture does not matter, and the plan goes on.
    assert dg.plan_grasp(BOX, X_WO=X, options=NO_MOTION).counts["fitting"] > 0


def test_an_obstacle_in_the_torso_names_the_link():
    crate = dg.Obstacle("crate", Box(0.1, 0.1, 0.1), RigidTransform([-0.03, 0.2, 0.25]))
    with pytest.raises(dg.SceneError, match="obstacle 'crate' overlaps the robot's link 'torso'"):
        dg.plan_grasp(OBJECTS / "bottle.obj", obstacles=[crate], options=NO_MOTION)


def test_obstacles_out_of_reach_are_left_out_and_said(tmp_path):
    far = [dg.Obstacle(f"far{k}", Box(0.02, 0.02, 0.02), RigidTransform([1.15, -0.6 + 0.1 * k, 0.01]))
           for k in range(5)]  # fmt: skip
    near = dg.Obstacle("near", Box(0.02, 0.02, 0.02), RigidTransform([0.3, 0.2, 0.01]))
    plan = dg.plan_grasp(OBJECTS / "bottle.obj", obstacles=[*far, near], options=NO_MOTION)
    assert any("5 obstacles beyond the robot's reach" in n for n in plan.notes), plan.notes
    assert [o["name"] for o in plan.scene["obstacles"]] == [*(f"far{k}" for k in range(5)), "near"]


# -- a large mesh: simplified for voxels and collision, the full mesh kept for the contacts ----------
def test_a_large_mesh_is_simplified_and_its_contacts_are_on_the_full_mesh(tmp_path):
    path = tmp_path / "ball.ply"
    trimesh.creation.icosphere(7, radius=0.03).export(path)  # 327 680 faces
    shape = dg.analyze_object(path)
    s = shape.simplification
    assert s is not None and s.faces == 327_680 and s.simplified_faces <= 110_000
    assert s.contacts_on_full_mesh and len(shape.contact_mesh_O.faces) == 327_680
    assert len(shape.mesh_O.faces) == s.simplified_faces
    np.testing.assert_allclose(shape.p_OC, 0.0, atol=shape.pitch)  # a sphere's centre
    contacts = dg.sample_contacts(shape)
    d = contacts.distances[contacts.hit]
    assert np.all(np.abs(d - 0.03) < 2e-5), np.abs(d - 0.03).max()  # on the full sphere, not the copy
    plan = dg.plan_grasp(path, options=NO_MOTION)
    assert plan.object["simplification"]["contacts"] == "full mesh"
