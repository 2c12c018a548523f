import numpy as np
import pytest
import trimesh
from conftest import OBJECTS, SHIPPED

import drake_grasp as dg


def test_ball_com_at_centre_and_volume():
    shape = dg.analyze_object(OBJECTS / "ball.obj")
    assert np.linalg.norm(shape.p_OC - [0, 0, 0.03]) < shape.pitch / 10
    voxel_volume = shape.voxels.count * shape.pitch**3
    assert voxel_volume == pytest.approx(4 / 3 * np.pi * 0.03**3, rel=0.03)
    assert shape.watertight


@pytest.mark.parametrize("pitch", [None, 0.001, 0.002, 0.003])
@pytest.mark.parametrize("name", SHIPPED)
def test_com_agrees_with_trimesh_within_a_pitch(name, pitch):
    shape = dg.analyze_object(OBJECTS / f"{name}.obj", pitch=pitch)
    assert np.linalg.norm(shape.p_OC - shape.mesh_O.center_mass) < 0.5 * shape.pitch
    assert shape.voxels.count * shape.pitch**3 == pytest.approx(shape.mesh_O.volume, rel=0.05)


def test_box_voxels_are_not_biased_by_half_a_pitch():
    box = trimesh.creation.box((0.05, 0.04, 0.10))
    shape = dg.analyze_object(mesh=box, pitch=0.0025)
    # Faces lie on voxel boundaries: the occupied count must be exact.
    assert shape.voxels.count == 20 * 16 * 40
    np.testing.assert_allclose(shape.p_OC, 0, atol=1e-12)


def test_default_pitch_is_clamped():
    big = trimesh.creation.box((1.0, 1.0, 1.0))
    small = trimesh.creation.box((0.01, 0.01, 0.01))
    assert dg.analyze_object(mesh=big, pitch=None).pitch == pytest.approx(0.005)
    assert dg.analyze_object(mesh=small).pitch == pytest.approx(0.001)


def test_open_mesh_still_voxelizes_and_says_so():
    box = trimesh.creation.box((0.04, 0.04, 0.04))
    box.update_faces(np.arange(len(box.faces)) != 0)
    shape = dg.analyze_object(mesh=box)
    assert not shape.watertight
    assert shape.voxels.count > 0


def test_missing_file(tmp_path):
    with pytest.raises(dg.MeshLoadError, match="object file not found"):
        dg.analyze_object(tmp_path / "nope.obj")


def test_not_a_mesh(tmp_path):
    p = tmp_path / "notes.stl"
    p.write_text("this is not a mesh\n")
    with pytest.raises(dg.MeshLoadError, match=r"notes\.stl"):
        dg.analyze_object(p)


def test_empty_mesh(tmp_path):
    p = tmp_path / "empty.obj"
    p.write_text("# nothing\nv 0 0 0\nv 1 0 0\n")
    with pytest.raises(dg.MeshLoadError, match="no triangles"):
        dg.analyze_object(p)


@pytest.mark.parametrize("scale", [0.0, -1.0, float("nan"), float("inf")])
def test_bad_scale(scale):
    with pytest.raises(dg.OptionsError, match="scale must be a positive finite number"):
        dg.load_mesh(OBJECTS / "box.obj", scale=scale)


def test_a_mesh_in_millimetres_gets_a_units_hint():
    box = trimesh.creation.box((40.0, 30.0, 60.0))
    with pytest.raises(dg.OptionsError, match=r"60 m across.*scale 0\.001"):
        dg.analyze_object(mesh=box)


@pytest.mark.parametrize("name", ["bottle", "mug", "box"])  # at 4 mm, a box face lies on centres
def test_occupied_voxels_are_exactly_those_whose_centre_is_inside(name):
    mesh = dg.load_mesh(OBJECTS / f"{name}.obj")
    grid = dg.shape.voxelize(mesh, 0.004)
    idx = np.argwhere(np.ones(grid.occupied.shape, bool))
    inside = mesh.contains(grid.origin_O + (idx + 0.5) * grid.pitch)
    np.testing.assert_array_equal(grid.occupied.ravel(), inside)


def test_a_closed_cavity_stays_empty():
    outer = trimesh.creation.icosphere(subdivisions=4, radius=0.03)
    inner = trimesh.creation.icosphere(subdivisions=4, radius=0.02)
    inner.invert()
    shell = trimesh.util.concatenate([outer, inner])
    assert shell.is_watertight
    shape = dg.analyze_object(mesh=shell, pitch=0.001)
    assert not shape.voxels.contains(np.zeros(3))
    assert shape.voxels.contains(np.array([0.025, 0.0, 0.0]))
    volume = shape.voxels.count * shape.pitch**3
    assert volume == pytest.approx(4 / 3 * np.pi * (0.03**3 - 0.02**3), rel=0.03)
    np.testing.assert_allclose(shape.p_OC, 0, atol=shape.pitch / 10)


def test_closed_shells_that_meet_the_outer_wall_at_a_corner_are_cavities():
    # Eight closed tetrahedra in the corners of a box, each meeting it at the box's corner
    # vertex alone, stored facing outward: each lies inside the box, so each is a cavity,
    # turned to face into it. (A probe at the shared corner would lie on the box's surface,
    # where trimesh's inside test is no answer: it says outside at a box's corners and changes
    # with the hash seed at a sphere's vertices.)
    outer = trimesh.creation.box((0.06, 0.06, 0.06))
    legs = np.array([[0.012, 0.004, 0.004], [0.004, 0.012, 0.004], [0.004, 0.004, 0.012]])
    corners = [
        trimesh.convex.convex_hull(np.vstack([0.03 * s, 0.03 * s - s * legs]))
        for s in np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
    ]
    hollow = 0.06**3 - sum(c.volume for c in corners)
    shape = dg.analyze_object(mesh=trimesh.util.concatenate([outer, *corners]), pitch=0.001)
    assert shape.repairs.inverted_faces == 8 * 4
    assert shape.mesh_O.volume == pytest.approx(hollow, rel=1e-9)


def test_a_column_whose_crossings_do_not_balance_is_counted_again(monkeypatch):
    box = trimesh.creation.box((0.05, 0.04, 0.10))
    expected = dg.shape.voxelize(box, 0.0025).occupied
    real = dg.shape._crossings
    calls = []

    def drop_one_crossing(*args, **kwargs):  # as an edge met edge-on would
        column, height, sign = real(*args, **kwargs)
        calls.append(np.unique(column).size)
        if len(calls) > 1:
            return column, height, sign
        keep = np.arange(column.size) != column.size // 2
        return column[keep], height[keep], sign[keep]

    monkeypatch.setattr(dg.shape, "_crossings", drop_one_crossing)
    np.testing.assert_array_equal(dg.shape.voxelize(box, 0.0025).occupied, expected)
    assert calls[1:] == [1]  # the one column that did not balance, counted again at the next offset


def test_a_column_that_never_balances_is_decided_by_the_winding_number(monkeypatch):
    box = trimesh.creation.box((0.05, 0.04, 0.10))
    expected = dg.shape.voxelize(box, 0.0025).occupied
    real = dg.shape._crossings

    def drop_the_last_crossing_of_the_first_column(*args, **kwargs):
        column, height, sign = real(*args, **kwargs)
        first = np.flatnonzero(column == column.min())
        keep = np.arange(column.size) != first[np.argmax(height[first])]
        return column[keep], height[keep], sign[keep]

    monkeypatch.setattr(dg.shape, "_crossings", drop_the_last_crossing_of_the_first_column)
    np.testing.assert_array_equal(dg.shape.voxelize(box, 0.0025).occupied, expected)
