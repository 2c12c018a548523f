"""The mesh defects, freeform shapes and small parts of real files, each on a mesh that shows
it: the repair says what it did, and the plan is a grasp that an independent plant checks."""

import dataclasses
import json

import numpy as np
import pytest
import trimesh
from conftest import OBJECTS, REPO, pads_hold

import drake_grasp as dg
from drake_grasp import couples as C
from drake_grasp.cli import main

GRASP = dg.PlanOptions(plan_motion=False)


def _box(size=(0.05, 0.04, 0.08)):
    return trimesh.creation.box(size)


def _verified(plan):
    """The best posture holds the couple between its pads (an independent plant)."""
    assert plan.best is not None, [c.reason for c in plan.candidates if c.code != "not_planned"][:5]
    assert not pads_hold(plan, plan.best)
    return plan.best


def test_an_inside_out_mesh_is_turned_outward(tmp_path):
    box = _box()
    box.invert()
    assert box.volume < 0
    path = tmp_path / "inside_out.stl"
    box.export(path)
    plan = dg.plan_grasp(path, options=GRASP)
    assert plan.object["repairs"]["inverted_faces"] == 12
    best = _verified(plan)
    # The axis-aligned couples are met head-on: the normals point out, not 180 deg off.
    assert max(best.friction_cone_deg) < 1.0


def test_outward_normals_do_not_depend_on_the_winding():
    # Without the repair (a mesh given in memory keeps its triangles' order in contacts), the
    # exit of a ray still has its normal along the ray.
    box = _box()
    shape = dg.analyze_object(mesh=box)
    flipped = box.copy()
    flipped.invert()
    contacts = dg.sample_contacts(shape)
    d = contacts.directions_O[contacts.hit]
    n = contacts.normals_O[contacts.hit]
    assert np.all(np.einsum("ij,ij->i", d, n) > 0)


def test_an_inconsistently_wound_mesh_is_made_consistent(tmp_path):
    box = trimesh.creation.icosphere(subdivisions=3, radius=0.03)
    faces = box.faces.copy()
    flip = np.random.default_rng(0).random(len(faces)) < 0.25
    faces[flip] = faces[flip][:, ::-1]
    path = tmp_path / "mixed.obj"
    trimesh.Trimesh(box.vertices, faces, process=False).export(path)
    shape = dg.analyze_object(path)
    assert shape.repairs.flipped_faces + shape.repairs.inverted_faces >= flip.sum() - 1
    assert shape.mesh_O.is_winding_consistent and shape.mesh_O.volume > 0


def test_a_small_hole_is_filled_and_the_com_stays(tmp_path):
    box = _box().subdivide().subdivide().subdivide()  # triangles of about 6 mm
    centre = box.triangles_center
    gone = np.argsort(np.linalg.norm(centre - [0.0, 0.0, 0.04], axis=1))[:4]  # 4 faces at the top's middle
    holed = trimesh.Trimesh(box.vertices, np.delete(box.faces, gone, axis=0), process=False)
    assert not holed.is_watertight
    path = tmp_path / "holed.stl"
    holed.export(path)
    shape = dg.analyze_object(path)
    assert shape.repairs.holes_filled >= 1 and shape.watertight
    np.testing.assert_allclose(shape.p_OC, 0.0, atol=shape.pitch / 2)
    # A large opening is a shape, not a defect: a box without its top stays open.
    top = np.flatnonzero(centre[:, 2] > 0.0399)
    open_box = trimesh.Trimesh(box.vertices, np.delete(box.faces, top, axis=0), process=False)
    assert dg.repair.repair_mesh(open_box).report.holes_filled == 0


def test_unmerged_vertices_and_duplicate_faces(tmp_path):
    box = _box()
    soup = box.vertices[box.faces].reshape(-1, 3)
    faces = np.arange(len(soup)).reshape(-1, 3)
    faces = np.vstack([faces, faces[:4]])  # four faces twice
    path = tmp_path / "soup.obj"
    path.write_text(
        "".join(f"v {x} {y} {z}\n" for x, y, z in soup)
        + "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in faces)
    )
    shape = dg.analyze_object(path)
    assert shape.repairs.merged_vertices == len(soup) - 8
    assert shape.repairs.duplicate_faces == 4
    assert shape.watertight and len(shape.mesh_O.faces) == 12


def test_a_mesh_in_millimetres_asks_for_the_scale(tmp_path):
    path = tmp_path / "part_mm.stl"
    _box((50.0, 40.0, 80.0)).export(path)
    with pytest.raises(dg.OptionsError, match=r"did you mean --scale 0\.001"):
        dg.analyze_object(path)
    plan = dg.plan_grasp(path, scale=0.001, options=GRASP)
    assert plan.object["scale"] == 0.001
    _verified(plan)


def test_separate_bodies_are_named_and_one_can_be_picked(tmp_path, capsys):
    big, small = _box(), _box((0.03, 0.03, 0.03))
    small.apply_translation((0.0, 0.15, -0.025))
    path = tmp_path / "two.stl"
    trimesh.util.concatenate([big, small]).export(path)
    message = (
        r"holds 2 separate bodies: body 0: 12 faces, 50 x 40 x 80 mm .*body 1: 12 faces, 30 x 30 x 30 mm"
    )
    with pytest.raises(dg.MeshLoadError, match=message):
        dg.plan_grasp(path, options=GRASP)
    assert main(["plan", str(path), "--no-motion", "--quiet", "--out", str(tmp_path / "x.json")]) == 2
    assert "--body K" in capsys.readouterr().err
    plan = dg.plan_grasp(path, body=1, options=GRASP)
    assert plan.object["body"] == 1 and plan.object["repairs"]["bodies"] == 2
    # The body not grasped stays in the scene as an obstacle.
    assert [o["name"] for o in plan.scene["obstacles"]] == ["other_bodies"]
    assert abs(plan.best.width - 0.03) < 0.002
    with pytest.raises(dg.OptionsError, match="body 2 does not exist"):
        dg.plan_grasp(path, body=2, options=GRASP)


def _star(seed=2, extent=0.06):
    """A star-shaped freeform solid: a sphere with its radius modulated (bumps and dents)."""
    m = trimesh.creation.icosphere(subdivisions=4, radius=1.0)
    rng = np.random.default_rng(seed)
    k = rng.normal(size=(5, 3))
    r = 1.0 + 0.25 * np.sin(m.vertices @ k.T * 2.0).sum(axis=1) / 5
    m.vertices = m.vertices * r[:, None]
    m.apply_scale(extent / m.extents.max())
    return m


def test_a_freeform_object_gets_dozens_of_candidates_where_the_paper_finds_few(tmp_path):
    path = tmp_path / "star.obj"
    _star().export(path)
    strict = dg.plan_grasp(path, options=dg.PlanOptions(plan_motion=False, strict=True))
    plan = dg.plan_grasp(path, options=GRASP)
    assert plan.counts["fitting"] >= 24 and plan.counts["fitting"] > 3 * strict.counts["fitting"]
    best = _verified(plan)
    # Antipodal within the friction cone, and the criteria reported.
    assert max(best.friction_cone_deg) <= np.degrees(np.arctan(0.5)) + 1e-6
    assert set(best.criteria) == {"theta_6", "elevation_difference", "friction_cone", "gravity_torque"}


def test_a_small_part_on_the_table_is_held_near_the_fingertips():
    # A 30 mm ball rests with its centre 15 mm above the table: the fingers reach past the
    # pads' centre, so the contact line crosses the pads near their tips or edge.
    plan = dg.plan_grasp(OBJECTS / "ball.obj", scale=0.5, options=GRASP)
    best = _verified(plan)
    assert best.grasp_center[2] < 0.02
    assert np.linalg.norm(best.pad_point) > 0.003  # not at the pinch point
    assert plan.options["ik"]["table_margin"] == 0.003


def test_gravity_torque_is_zero_through_the_com_and_grows_with_the_offset():
    m = 0.3
    g = np.array([0.0, 0.0, 0.05])
    y = np.array([0.0, 1.0, 0.0])
    assert dg.candidates.gravity_torque(g, g, y, m) == pytest.approx(0.0)
    # 1 cm beside the COM along x, closing axis along y: |tau| = m g 0.01.
    tau = dg.candidates.gravity_torque(g + np.array([0.01, 0, 0]), g, y, m)
    assert abs(tau) == pytest.approx(m * 9.81 * 0.01)
    # Offset along gravity (straight above the COM): no torque about a horizontal axis.
    assert dg.candidates.gravity_torque(g + np.array([0, 0, 0.01]), g, y, m) == pytest.approx(0.0)


def test_offset_lines_on_a_ball_meet_the_normals_at_asin_s_over_r():
    shape = dg.analyze_object(OBJECTS / "ball.obj", pitch=0.0015)
    lines = dg.contacts.sample_lines(shape, offsets=(0.0, 0.006, -0.012))
    search = dg.couples.find_antipodal_couples(lines, opening_max=0.08, merge_angle_deg=0.0)
    for c in search.couples:
        if c.status in (C.OK, C.DUPLICATE):
            expected = np.degrees(np.arcsin(abs(c.offset) / 0.03))
            assert max(c.cone_angles_deg) == pytest.approx(expected, abs=3.0)  # facets of the mesh


STRICT_REFERENCE = REPO / "tests" / "data" / "strict_couples.json"


@pytest.mark.parametrize("name", ["bottle", "box", "ball", "mug"])
def test_the_strict_rule_finds_the_papers_couples(name):
    """The couples of the strict rule are those of the paper's rule as first implemented
    (section, ray, width and status of every couple, recorded before the antipodal rule).

    The rays start at the COM it was recorded with, the mean of the voxel centres: the couples
    change at ties (the ball's equal couples, the rays through the box's edges) with a COM
    that differs by 1e-18 m, as the COM from the grid's sums does."""
    reference = json.loads(STRICT_REFERENCE.read_text())[name]
    shape = dg.analyze_object(OBJECTS / f"{name}.obj")
    p_OC = shape.voxels.centers_O().mean(axis=0)
    np.testing.assert_allclose(shape.p_OC, p_OC, rtol=0, atol=1e-12)
    contacts = dg.sample_contacts(dataclasses.replace(shape, p_OC=p_OC))
    search = dg.find_couples(contacts, max_cone_deg=5.0, opening_max=0.08)
    got = [[c.section, c.ray, round(c.width, 9), c.status] for c in search.couples]
    assert got == reference
