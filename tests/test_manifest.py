"""Manifests: CSV and YAML rows, seeded orientations in Drake's convention, errors that name
the file, line and key."""

import numpy as np
import pytest
from conftest import OBJECTS, REPO
from pydrake.math import RollPitchYaw, RotationMatrix

from drake_grasp.batch_report import up_direction
from drake_grasp.manifest import ManifestError, Row, load_manifest, make_rows, orientations

BOX, BOTTLE = OBJECTS / "box.obj", OBJECTS / "bottle.obj"


def _yaml(tmp_path, text, name="m.yaml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_yaml_rows_defaults_and_orientations(tmp_path):
    p = _yaml(
        tmp_path,
        f"defaults: {{motion: false, robot: panda}}\n"
        f"rows:\n"
        f"  - {{id: box, object: {BOX}, orientations: 3, seed: 7}}\n"
        f"  - {{object: {BOTTLE}, rpy_deg: [0, 90, 0], robot: humanoid_right, margin: 0.005}}\n"
        f"  - {{scene: {REPO / 'models/scenes/shelf.yaml'}, motion: true}}\n",
    )
    rows = load_manifest(p)
    assert [r.id for r in rows] == ["box-000", "box-001", "box-002", "bottle-humanoid_right", "shelf-panda"]
    box = rows[:3]
    assert all(r.robot == "panda" and r.motion is False and r.object == BOX for r in box)
    assert [r.orientation for r in box] == [0, 1, 2]
    assert [r.rpy_deg for r in box] == orientations(3, 7)
    assert rows[3].rpy_deg == (0.0, 90.0, 0.0) and rows[3].margin == 0.005 and rows[3].orientation is None
    assert rows[4].scene.name == "shelf.yaml" and rows[4].motion is True and rows[4].object is None
    assert [r.line for r in rows] == [3, 3, 3, 4, 5]


def test_same_seed_same_orientations_for_every_robot(tmp_path):
    p = _yaml(
        tmp_path,
        f"- {{object: {BOX}, orientations: 4, robot: panda}}\n"
        f"- {{object: {BOX}, orientations: 4, robot: ur5e}}\n",
    )
    rows = load_manifest(p)
    assert [r.id for r in rows][:2] == ["box-panda-000", "box-panda-001"]
    assert [r.rpy_deg for r in rows[:4]] == [r.rpy_deg for r in rows[4:]]


def test_orientations_are_drakes_roll_pitch_yaw_of_uniform_rotations():
    from scipy.spatial.transform import Rotation

    R = Rotation.random(50, np.random.default_rng(3)).as_matrix()
    for rpy, R_ref in zip(orientations(50, 3), R, strict=True):
        R_drake = RotationMatrix(RollPitchYaw(np.radians(rpy))).matrix()
        assert np.allclose(R_drake, R_ref, atol=1e-3)  # 0.01 deg rounding
    # Uniform on SO(3): the rotated z axis is uniform on the sphere, its z component U[-1, 1].
    z = np.array([RotationMatrix(RollPitchYaw(np.radians(a))).matrix()[2, 2] for a in orientations(4000, 1)])
    assert abs(z.mean()) < 0.05 and abs((z**2).mean() - 1 / 3) < 0.03


def test_up_direction_is_world_z_in_the_object_frame():
    for rpy in [(0, 0, 0), (0, 90, 0), (90, 0, 0), (30, -40, 170), (-120, 10, 5)]:
        R_WO = RotationMatrix(RollPitchYaw(np.radians(rpy))).matrix()
        assert np.allclose(up_direction(*rpy), R_WO.T @ [0, 0, 1], atol=1e-12)


def test_csv_rows(tmp_path):
    p = tmp_path / "m.csv"
    p.write_text(
        "id,object,scale,xyz,rpy_deg,orientations,seed,robot,motion,strict,body\n"
        f"a,{BOX},0.5,0.35 0.05 0,,,,,no,yes,\n"
        f",{BOTTLE},,,0 0 45,,,,,,0\n"
        "\n"
        f"c,{BOX},,,,2,5,ur5e,,,\n"
    )
    a, b, *c = load_manifest(p)
    assert (a.id, a.scale, a.xyz, a.rpy_deg, a.motion, a.strict) == (
        "a",
        0.5,
        (0.35, 0.05, 0.0),
        None,
        False,
        True,
    )
    assert (b.id, b.rpy_deg, b.body, b.motion, b.line) == ("bottle", (0.0, 0.0, 45.0), 0, True, 3)
    assert [r.id for r in c] == ["c-000", "c-001"] and c[0].rpy_deg == orientations(2, 5)[0]
    assert c[0].robot == "ur5e" and c[0].line == 5


def test_command_line_defaults_sit_under_the_manifest(tmp_path):
    p = _yaml(tmp_path, f"- {{object: {BOX}}}\n- {{object: {BOTTLE}, motion: true}}\n")
    box, bottle = load_manifest(p, defaults={"motion": False})
    assert box.motion is False and bottle.motion is True


def test_key_follows_inputs_not_lines(tmp_path):
    mesh = tmp_path / "box.obj"
    mesh.write_bytes(BOX.read_bytes())
    (row,) = make_rows({"object": str(mesh)})
    before = row.key()
    assert Row(**{**row.__dict__, "line": 99}).key() == before
    assert Row(**{**row.__dict__, "margin": 0.02}).key() != before
    mesh.write_bytes(BOX.read_bytes() + b"\n# edited\n")  # the same row, its mesh edited
    assert row.key() != before


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (f"- {{object: {BOX}, colour: red}}\n", "m.yaml:1: colour: unknown key; allowed: id, object"),
        ("- {object: nope.obj}\n", "m.yaml:1: object: file not found:"),
        (f"- {{object: {BOX}, scene: {BOX}}}\n", "give exactly one of 'object' (a mesh) and 'scene'"),
        ("- {id: a}\n", "m.yaml:1: give exactly one of 'object'"),
        (
            f"- {{object: {BOX}, orientations: 3, rpy_deg: [0, 0, 1]}}\n",
            "give either rpy_deg or orientations",
        ),
        (
            f"- {{object: {BOX}, orientations: 0}}\n",
            "orientations: must be a whole number of at least 1, got 0",
        ),
        (f"- {{object: {BOX}, orientations: 2.5}}\n", "orientations: must be a whole number"),
        (f"- {{object: {BOX}, seed: 3}}\n", "seed: applies only with 'orientations'"),
        (f"- {{object: {BOX}, scale: -1}}\n", "scale: must be a positive finite number, got -1"),
        (f"- {{object: {BOX}, xyz: [0, 1]}}\n", "xyz: must be 3 numbers, got [0, 1]"),
        (f"- {{object: {BOX}, rpy_deg: [0, .nan, 0]}}\n", "rpy_deg: has NaN or infinite values"),
        (f"- {{object: {BOX}, motion: maybe}}\n", "motion: must be true or false, got 'maybe'"),
        (f"- {{object: {BOX}, rule: best}}\n", "rule: must be one of score, lexicographic"),
        (f"- {{object: {BOX}, id: 'a b'}}\n", "id: may hold only letters, digits"),
        (
            f"- {{scene: {REPO / 'models/scenes/shelf.yaml'}, xyz: [0, 0, 0]}}\n",
            "xyz: does not apply to a scene row",
        ),
        (
            f"- {{object: {BOX}}}\n- {{object: {BOX}}}\n",
            "m.yaml:2: row id 'box' is also the id of the row on line 1",
        ),
        ("rows: []\n", "must be a non-empty list of rows"),
        (f"defaults: {{id: x}}\nrows: [{{object: {BOX}}}]\n", "defaults may not hold 'id'"),
        ("- [1, 2]\n", "rows[0] must be a mapping"),
        ("- {object: [\n", "not valid YAML"),
    ],
)
def test_yaml_errors_name_file_line_and_key(tmp_path, text, message):
    with pytest.raises(ManifestError) as e:
        load_manifest(_yaml(tmp_path, text))
    assert message in str(e.value)


def test_csv_errors(tmp_path):
    p = tmp_path / "m.csv"
    p.write_text(f"object,colour\n{BOX},red\n")
    with pytest.raises(ManifestError, match=r"m.csv:1: unknown column 'colour'"):
        load_manifest(p)
    p.write_text(f"object,scale\n{BOX},1\n{BOX},big\n")
    with pytest.raises(ManifestError, match=r"m.csv:3: scale: must be a number, got 'big'"):
        load_manifest(p)
    p.write_text(f"object\n{BOX},2\n")
    with pytest.raises(ManifestError, match=r"m.csv:2: more cells than the header's 1"):
        load_manifest(p)
    p.write_text("object\n")
    with pytest.raises(ManifestError, match="holds no rows"):
        load_manifest(p)
    with pytest.raises(ManifestError, match=r"a manifest is a .csv or .yaml file, got '.txt'"):
        load_manifest(_yaml(tmp_path, "x", name="m.txt"))
    with pytest.raises(ManifestError, match=r"manifest not found: nope\.csv"):
        load_manifest("nope.csv")
