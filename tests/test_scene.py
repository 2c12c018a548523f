import textwrap

import numpy as np
import pytest
from conftest import REPO

import drake_grasp as dg

SCENES = sorted((REPO / "models" / "scenes").glob("*.yaml"))


def _write(tmp_path, text, name="scene.yaml"):
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    (tmp_path / "bottle.obj").write_bytes((REPO / "models" / "objects" / "bottle.obj").read_bytes())
    return p


def test_at_least_three_scenes_ship_and_load():
    assert len(SCENES) >= 3
    for path in SCENES:
        scene = dg.load_scene(path)
        assert scene.target.mesh.is_file()
    shapes = {ob.kind for p in SCENES for ob in dg.load_scene(p).obstacles}
    assert {"box", "cylinder", "sphere", "mesh"} <= shapes


def test_scene_fields(tmp_path):
    p = _write(
        tmp_path,
        """\
        robot: {name: humanoid_right, home: [0.0, 0.2, 0.0, 2.3, 0.0, 0.0]}
        table: {size: [1.0, 1.0, 0.05], center_xy: [0.6, 0.0]}
        target: {mesh: bottle.obj, scale: 1.0, xyz: [0.4, 0.0, 0.0], rpy_deg: [0, 0, 30]}
        obstacles:
          - {name: block, box: [0.1, 0.1, 0.1], xyz: [0.2, 0.3, 0.05], rpy_deg: [0, 0, 45]}
          - {name: can, cylinder: {radius: 0.03, length: 0.1}, xyz: [0.5, 0.3, 0.05]}
        """,
    )
    s = dg.load_scene(p)
    assert s.home_q == (0.0, 0.2, 0.0, 2.3, 0.0, 0.0)
    assert s.table.size == (1.0, 1.0, 0.05)
    np.testing.assert_allclose(s.target.X_WO.translation(), [0.4, 0.0, 0.0])
    assert s.target.rpy_deg == (0.0, 0.0, 30.0)
    block, can = s.obstacles
    assert (
        block.kind == "box" and (block.shape.width(), block.shape.depth(), block.shape.height()) == (0.1,) * 3
    )
    np.testing.assert_allclose(block.X_WK.translation(), [0.2, 0.3, 0.05])
    assert can.kind == "cylinder" and (can.shape.radius(), can.shape.length()) == (0.03, 0.1)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            "target: {mesh: bottle.obj}\ncolour: red\n",
            r"scene.yaml:2: unknown key 'colour' in the scene; allowed: robot",
        ),
        (
            "target: {mesh: bottle.obj}\nobstacles:\n  - {name: b, box: [0.1, 0.1]}\n",
            r"scene.yaml:3: obstacles\[0\].box must be a list of 3 numbers",
        ),
        ("target: {mesh: nothere.obj}\n", r"scene.yaml:1: target.mesh: file not found: .*nothere.obj"),
        (
            "target: {mesh: bottle.obj}\nobstacles:\n  - {sphere: {radius: -1}}\n",
            r"scene.yaml:3: obstacles\[0\].sphere.radius must be a positive finite number, got -1",
        ),
        (
            "target: {mesh: bottle.obj}\nobstacles:\n  - {name: a, box: [1, 1, 1], sphere: {radius: 1}}\n",
            r"scene.yaml:3: obstacles\[0\] needs exactly one shape key of: box, cylinder, sphere, mesh",
        ),
        (
            "target: {mesh: bottle.obj, xyz: [0, zero, 0]}\n",
            r"scene.yaml:1: target.xyz\[1\] must be a number",
        ),
        ("obstacles: []\n", r"scene.yaml:1: the scene needs the key 'target'"),
        ("target: {mesh: bottle.obj\n", r"scene.yaml:2: not valid YAML"),
        (
            "target: {mesh: bottle.obj}\nobstacles:\n"
            "  - {name: a, sphere: {radius: 1}}\n  - {name: a, sphere: {radius: 1}}\n",
            r"scene.yaml:4: obstacle name 'a' is used twice",
        ),
        ("", r"scene.yaml: the scene file is empty"),
    ],
)
def test_malformed_scenes_name_the_line_and_key(tmp_path, text, message):
    p = _write(tmp_path, text)
    with pytest.raises(dg.SceneError, match=message):
        dg.load_scene(p)


def test_missing_scene_file(tmp_path):
    with pytest.raises(dg.SceneError, match="scene file not found"):
        dg.load_scene(tmp_path / "none.yaml")


def test_obstacle_overlapping_the_target(tmp_path):
    p = _write(
        tmp_path,
        """\
        target: {mesh: bottle.obj, xyz: [0.38, 0.0, 0.0]}
        obstacles:
          - {name: clear, sphere: {radius: 0.02}, xyz: [0.2, 0.2, 0.02]}
          - {name: stuck, box: [0.05, 0.05, 0.05], xyz: [0.40, 0.0, 0.05]}
        """,
    )
    with pytest.raises(dg.SceneError, match=r"scene.yaml:4: obstacle 'stuck' overlaps the target object"):
        dg.plan_scene(p)


def test_home_in_collision_is_bad_input(tmp_path):
    p = _write(
        tmp_path,
        """\
        target: {mesh: bottle.obj, xyz: [0.38, 0.0, 0.0]}
        obstacles:
          - {name: slab, box: [0.2, 0.08, 0.05], xyz: [0.15, -0.05, 0.25]}  # the forearm, not the torso
        """,
    )
    with pytest.raises(dg.InvalidPoseError, match=r"home posture is in collision: .*slab"):
        dg.plan_scene(p)
