"""The hostile corpus, as data: odd or broken meshes, extreme poses and options, malformed
scenes, robot files and plan files, outputs that collide with inputs, and the Python API with
wrong types. Each case says what a careful user should see: the exit codes allowed, a part of
the one-line message, and the files that must come through unchanged.

A case's ``files`` are made in the case's own folder before it runs: text or bytes, a copy of
a repository file (``("copy", path)``), a hard or symbolic link to another file of the case
(``("hardlink", name)``, ``("symlink", name)``), a folder (``("dir",)``), or the base plan of
the run with one key changed (``("plan", key_path, value)``; ``DELETE`` removes the key).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh

REPO = Path(__file__).resolve().parent.parent
OBJECTS = REPO / "models" / "objects"
DELETE = object()

FILES, WRONG, TRACEBACK, API, CHECKS, BOUNDS = (
    "1 a user's file replaced",
    "2 a silently wrong answer",
    "3 a traceback instead of a message",
    "4 wrong types through the API",
    "5 checks that pass what they should refuse",
    "6 a step past its bounds of memory or time",
)


@dataclass(frozen=True)
class Case:
    klass: str
    name: str
    argv: tuple = ()  # command-line arguments; {d} is the case's folder
    files: dict = field(default_factory=dict)
    expect: tuple = (2,)  # exit codes that count as held
    message: str = ""  # a part of the one stderr line (exit 2) that must be there
    call: object = None  # the API: a function of the package, that must raise GraspPlanningError
    process: str | None = None  # a case run by benchmarks.hostile in processes of its own
    fresh: bool = False  # the command in a process of its own: its exit, time and peak memory are the plan's
    faces: int | None = None  # of the mesh planned, where the case knows (the goals' size classes)


def _obj(mesh: trimesh.Trimesh) -> str:
    return trimesh.exchange.obj.export_obj(mesh, include_normals=False, include_texture=False)


BOX_OBJ = (OBJECTS / "box.obj").read_text()
ROBOT_YAML = f"""\
name: my_arm
model: {REPO}/models/humanoid_arm/humanoid_arm_right.urdf
package_xml: {REPO}/models/package.xml
joints: [shoulder_flexion, shoulder_abduction, shoulder_rotation, elbow_flexion, forearm_rotation, wrist_flexion]
wrist_joint: wrist_flexion
frames: {{shoulder: shoulder_center, elbow: elbow_center, wrist: wrist_center, hand: hand_frame,
          pinch: pinch_frame, body: torso_frame}}
hand: {{pinch_point: [0.0, 0.0, 0.135], closing_axis: [0.0, 1.0, 0.0], approach_axis: [0.0, 0.0, 1.0],
        opening: {{min: 0.005, max: 0.080}}, pads: [pad_a, pad_b]}}
home: HOME
"""
SCENE = "robot: {name: arm.yaml}\ntarget: {mesh: box.obj}\nobstacles:\n  - {name: wall, mesh: wall.obj, xyz: [0.36, 0.3, 0.0]}\n"
SCENE_FILES = {"box.obj": BOX_OBJ, "wall.obj": BOX_OBJ, "scene.yaml": SCENE,
               "arm.yaml": ROBOT_YAML.replace("HOME", "[0.0, 0.2, 0.0, 2.3, 0.0, 0.0]")}  # fmt: skip
PLAN = ("plan", "{d}/box.obj", "--quiet")


def files_cases() -> list:
    out = []
    for victim in ("box.obj", "wall.obj", "arm.yaml", "scene.yaml"):
        for link in ("same", "hardlink", "symlink"):
            for flag in ("--out", "--plot", "--html"):
                alias = victim if link == "same" else f"alias.{'png' if flag == '--plot' else 'x'}"
                files = dict(SCENE_FILES)
                if link != "same":
                    files[alias] = (link, victim)
                argv = ("plan", "--scene", "{d}/scene.yaml", "--quiet", "--force", "--no-motion")
                if flag != "--out":
                    argv += ("--out", "{d}/p.json")
                out.append(Case(FILES, f"--force {flag} onto the scene's {victim} ({link})",
                                (*argv, flag, f"{{d}}/{alias}"), files, message="is an input of this run"))  # fmt: skip
    foreign = {
        "box.obj": BOX_OBJ,
        "p.json": '{"mine": 1}',
        "e.png": b"\x89PNG\r\n\x1a\nmine",
        "v.html": "<html>",
    }
    out += [
        Case(FILES, "--out onto a JSON file not ours", (*PLAN, "--out", "{d}/p.json"), foreign,
             message="is not a drake-grasp plan"),
        Case(FILES, "--plot onto a PNG not ours", (*PLAN, "--out", "{d}/n.json", "--plot", "{d}/e.png"), foreign,
             message="is not a drake-grasp figure"),
        Case(FILES, "--html onto a page not ours", (*PLAN, "--out", "{d}/n.json", "--html", "{d}/v.html"), foreign,
             message="is not a drake-grasp page"),
        Case(FILES, "--out and --plot on one file", (*PLAN, "--out", "{d}/x.png", "--plot", "{d}/x.png")),
        Case(FILES, "--plot and --html on one file", (*PLAN, "--out", "{d}/n.json", "--plot", "{d}/x.png",
             "--html", "{d}/x.png")),
        Case(FILES, "--out onto the mesh itself", (*PLAN, "--out", "{d}/box.obj", "--force"), foreign),
        Case(FILES, "--out a folder", (*PLAN, "--out", "{d}/sub"), {**foreign, "sub": ("dir",)}, message="folder"),
        Case(FILES, "--out in /proc", (*PLAN, "--out", "/proc/x.json"), foreign, message="cannot write"),
        Case(FILES, "--plot a folder", (*PLAN, "--out", "{d}/n.json", "--plot", "{d}/f.png"),
             {**foreign, "f.png": ("dir",)}, message="folder"),
        Case(FILES, "--html a folder", (*PLAN, "--out", "{d}/n.json", "--html", "{d}/sub"),
             {**foreign, "sub": ("dir",)}, message="folder"),
        Case(FILES, "--out under a file", (*PLAN, "--out", "{d}/p.json/q.json"), foreign, message="cannot make"),
        Case(FILES, "plot into a folder holding a PNG not ours", ("plot", "{d}/base.json", "--out", "{d}/figs"),
             {"base.json": ("plan", (), None), "figs/sections.png": b"\x89PNG\r\n\x1a\nmine"},
             message="is not a drake-grasp figure"),
        Case(FILES, "plot --out a file", ("plot", "{d}/base.json", "--out", "{d}/base.json"),
             {"base.json": ("plan", (), None)}, message="is a file"),
        Case(FILES, "view --html onto the plan", ("view", "{d}/base.json", "--html", "{d}/base.json", "--force"),
             {"base.json": ("plan", (), None)}, message="is an input"),
        Case(FILES, "view --html onto a page not ours", ("view", "{d}/base.json", "--html", "{d}/v.html"),
             {"base.json": ("plan", (), None), "v.html": "<html>mine"}, message="not a drake-grasp page"),
        Case(FILES, "two runs at once on one plan", process="two_runs"),
        Case(FILES, "a kill while the plan is written", process="kill_mid_write"),
    ]  # fmt: skip
    return out


def _mesh_case(name, mesh, *extra, expect=(2,), message="", klass=WRONG):
    return Case(klass, name, ("plan", "{d}/m.obj", "--quiet", "--no-motion", *extra), {"m.obj": _obj(mesh)},
                expect=expect, message=message)  # fmt: skip


def wrong_cases() -> list:
    nan = "v nan 0 0\nv 0.05 0 0\nv 0 0.05 0\nv 0 0 0.05\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n"
    wide = {
        "cone": trimesh.creation.cone(0.06, 0.12, sections=64),
        "ball 100 mm": trimesh.creation.icosphere(3, radius=0.05),
        "cube 90 mm": trimesh.creation.box((0.09, 0.09, 0.09)),
        "icosahedron": trimesh.creation.icosphere(0, radius=0.05),
        "ellipsoid": trimesh.creation.icosphere(3, radius=1.0).apply_scale((0.06, 0.05, 0.045)),
        "hexagonal prism": trimesh.creation.cylinder(0.045, 0.1, sections=6),
    }
    out = [
        Case(WRONG, "a NaN vertex", ("plan", "{d}/m.obj", "--quiet"), {"m.obj": nan}, message="NaN or infinite"),
        Case(WRONG, "an inf vertex", ("plan", "{d}/m.obj", "--quiet"), {"m.obj": nan.replace("nan", "inf")},
             message="NaN or infinite"),
        Case(WRONG, "a NaN vertex among many", ("plan", "{d}/m.obj", "--quiet"),
             {"m.obj": BOX_OBJ.replace("v ", "v nan ", 1)}, message="NaN or infinite"),
    ]  # fmt: skip
    for flag, value in (("--rpy", ("0", "0", "45")), ("--scale", ("0.5",)), ("--xyz", ("0.3", "0", "0")),
                        ("--body", ("0",))):  # fmt: skip
        out.append(Case(WRONG, f"{flag} with --scene", ("plan", "--scene", "{d}/scene.yaml", "--quiet", flag, *value),
                        SCENE_FILES, message="does not apply with --scene"))  # fmt: skip
    for name, mesh in wide.items():
        for strict in ((), ("--strict",)):
            for rpy in (("0", "0", "0"), ("30", "20", "10")):
                out.append(_mesh_case(f"{name} wider than the hand {' '.join(strict)} rpy {' '.join(rpy)}", mesh,
                                      *strict, "--rpy", *rpy, message="too wide for the hand"))  # fmt: skip
    for xyz in (("-0.03", "0.2", "0.25"), ("-0.05", "0.15", "0.35"), ("0.0", "0.25", "0.2")):
        out.append(Case(WRONG, f"the object in the torso at {' '.join(xyz)}",
                        ("plan", "{d}/box.obj", "--quiet", "--xyz", *xyz), {"box.obj": BOX_OBJ},
                        message="overlaps the robot's link 'torso'"))  # fmt: skip
    out.append(Case(WRONG, "the object where the arm rests", ("plan", "{d}/box.obj", "--quiet", "--xyz", "0", "0", "0.3"),
                    {"box.obj": BOX_OBJ}, message="at the home posture"))  # fmt: skip
    out.append(Case(WRONG, "the object below the table", ("plan", "{d}/box.obj", "--quiet", "--xyz", "0.36", "0", "-0.05"),
                    {"box.obj": BOX_OBJ}, message="below the table"))  # fmt: skip
    sunk = {
        "box": "{name: s, box: [0.05, 0.05, 0.05], xyz: [0.5, 0.3, 0.0]}",
        "cylinder": "{name: s, cylinder: {radius: 0.02, length: 0.1}, xyz: [0.5, 0.3, 0.02]}",
        "sphere": "{name: s, sphere: {radius: 0.03}, xyz: [0.5, 0.3, 0.01]}",
        "turned box": "{name: s, box: [0.05, 0.05, 0.05], xyz: [0.5, 0.3, 0.026], rpy_deg: [45, 0, 0]}",
        "mesh": "{name: s, mesh: box.obj, xyz: [0.5, 0.3, -0.01]}",
    }
    for name, ob in sunk.items():
        scene = f"target: {{mesh: box.obj}}\nobstacles:\n  - {ob}\n"
        out.append(Case(WRONG, f"an obstacle ({name}) sunk into the table", ("plan", "--scene", "{d}/s.yaml", "--quiet"),
                        {"box.obj": BOX_OBJ, "s.yaml": scene}, message="into the table"))  # fmt: skip
    for name, ob in (("overlapping the target", "{name: o, box: [0.05, 0.05, 0.05], xyz: [0.37, 0.0, 0.025]}"),
                     ("in the torso", "{name: o, box: [0.1, 0.1, 0.1], xyz: [-0.03, 0.2, 0.25]}")):  # fmt: skip
        scene = f"target: {{mesh: box.obj}}\nobstacles:\n  - {ob}\n"
        out.append(Case(WRONG, f"an obstacle {name}", ("plan", "--scene", "{d}/s.yaml", "--quiet"),
                        {"box.obj": BOX_OBJ, "s.yaml": scene}, message="obstacle 'o' overlaps"))  # fmt: skip
    return out


def traceback_cases() -> list:
    flat = trimesh.creation.box((0.05, 0.05, 0.05))
    flat.vertices[:, 2] = 0.0
    tri = "v 0 0 0\nv 0.05 0 0\nv 0 0.05 0\nf 1 2 3\n"
    out = [
        _mesh_case("a flat mesh", flat, message="no volume", klass=TRACEBACK),
        Case(TRACEBACK, "a single triangle", ("plan", "{d}/m.obj", "--quiet"), {"m.obj": tri}, message="no volume"),
        Case(TRACEBACK, "a line", ("plan", "{d}/m.obj", "--quiet"), {"m.obj": "v 0 0 0\nv 0.1 0 0\nv 0.2 0 0\nf 1 2 3\n"}),
        Case(TRACEBACK, "a flat obstacle", ("plan", "--scene", "{d}/s.yaml", "--quiet"),
             {"box.obj": BOX_OBJ, "flat.obj": _obj(flat),
              "s.yaml": "target: {mesh: box.obj}\nobstacles:\n  - {name: f, mesh: flat.obj, xyz: [0.5, 0.3, 0]}\n"},
             message="obstacle 'f'"),
        Case(TRACEBACK, "a Latin-1 comment", ("plan", "{d}/m.obj", "--quiet", "--no-motion"),
             {"m.obj": b"# caf\xe9 cr\xe8me\n" + BOX_OBJ.encode()}, expect=(0,)),
        Case(TRACEBACK, "a mesh in millimetres", ("plan", "{d}/m.obj", "--quiet"),
             {"m.obj": _obj(trimesh.creation.box((50, 40, 100)))}, message="--scale 0.001"),
        Case(TRACEBACK, "coordinates of 1e30", ("plan", "{d}/m.obj", "--quiet"),
             {"m.obj": _obj(trimesh.creation.box((1e30, 1e30, 1e30)))}, message="check its units"),
        Case(TRACEBACK, "a folder as the object", ("plan", "{d}/sub", "--quiet"), {"sub": ("dir",)}, message="folder"),
        Case(TRACEBACK, "a missing object", ("plan", "{d}/none.obj", "--quiet"), message="not found"),
        Case(TRACEBACK, "a mesh with holes (needs networkx)", ("plan", "{d}/m.obj", "--quiet", "--no-motion"),
             {"m.obj": _obj(trimesh.Trimesh(trimesh.creation.box((0.05, 0.04, 0.1)).vertices,
                                            trimesh.creation.box((0.05, 0.04, 0.1)).faces[2:]))}, expect=(0, 3)),
    ]  # fmt: skip
    rng = np.random.default_rng(0)
    for suffix in (".obj", ".stl", ".ply", ".off", ".glb"):
        out.append(Case(TRACEBACK, f"random bytes as {suffix}", ("plan", f"{{d}}/m{suffix}", "--quiet"),
                        {f"m{suffix}": rng.bytes(3000)}))  # fmt: skip
        out.append(
            Case(
                TRACEBACK, f"an empty {suffix}", ("plan", f"{{d}}/m{suffix}", "--quiet"), {f"m{suffix}": b""}
            )
        )
    scenes = {
        "not YAML": "target: {mesh: [",
        "not UTF-8": b"target: {mesh: caf\xe9.obj}\n",
        "empty": "",
        "a list": "- 1\n- 2\n",
        "an unknown key": "target: {mesh: box.obj}\ncolour: red\n",
        "no target": "obstacles: []\n",
        "a missing mesh": "target: {mesh: none.obj}\n",
        "a negative size": "target: {mesh: box.obj}\nobstacles:\n  - {name: a, box: [0.1, -0.1, 0.1], xyz: [0.5, 0.3, 0.05]}\n",
        "a name twice": "target: {mesh: box.obj}\nobstacles:\n  - {name: a, sphere: {radius: 0.01}, xyz: [0.5, 0.3, 0.01]}\n"
        "  - {name: a, sphere: {radius: 0.01}, xyz: [0.5, -0.3, 0.01]}\n",
        "a text for a number": "target: {mesh: box.obj, scale: big}\n",
        "a NaN position": "target: {mesh: box.obj, xyz: [.nan, 0, 0]}\n",
        "two shapes": "target: {mesh: box.obj}\nobstacles:\n  - {name: a, box: [1, 1, 1], sphere: {radius: 1}}\n",
        "home too short": "robot: {name: humanoid_right, home: [0, 0]}\ntarget: {mesh: box.obj}\n",
        "a folder as the mesh": "target: {mesh: sub}\n",
    }
    for name, text in scenes.items():
        out.append(Case(TRACEBACK, f"a scene with {name}", ("plan", "--scene", "{d}/s.yaml", "--quiet"),
                        {"box.obj": BOX_OBJ, "s.yaml": text, "sub": ("dir",)}))  # fmt: skip
    robots = {
        "an unknown joint": ROBOT_YAML.replace("wrist_joint: wrist_flexion", "wrist_joint: nope"),
        "a missing model": ROBOT_YAML.replace("humanoid_arm_right.urdf", "none.urdf"),
        "broken YAML": ROBOT_YAML[:40] + "{[",
        "a short home": ROBOT_YAML.replace("HOME", "[0, 0]"),
        "not UTF-8": ROBOT_YAML.encode().replace(b"my_arm", b"caf\xe9"),
    }
    for name, text in robots.items():
        text = text.replace("HOME", "[0.0, 0.2, 0.0, 2.3, 0.0, 0.0]") if isinstance(text, str) else text
        for command in (("check-robot", "{d}/arm.yaml"), (*PLAN, "--robot", "{d}/arm.yaml")):
            out.append(Case(TRACEBACK, f"{command[0]} of a robot file with {name}", command,
                            {"box.obj": BOX_OBJ, "arm.yaml": text}))  # fmt: skip
    mutations = [
        (("candidates", 0, "q"), "x"), (("candidates", 0), DELETE), (("best_index",), 99), (("best_index",), "0"),
        (("robot", "joint_names"), []), (("robot", "frames"), {}), (("robot",), DELETE), (("object", "X_WO"), [[1]]),
        (("object", "path"), 3), (("trajectory", "t"), [0.0]), (("trajectory", "pregrasp_index"), 10**6),
        (("trajectory", "q", 0), [0.0]), (("scene", "obstacles"), [{"name": "a", "shape": "box"}]),
        (("scene", "obstacles"), [{"name": "a", "shape": "cone", "X_WG": np.eye(4).tolist()}]),
        (("candidates", 0, "code"), "maybe"), (("options", "voxel_pitch"), -1), (("counts",), DELETE),
        (("schema_version",), 1), (("generator",), "other"), (("candidates",), {}),
    ]  # fmt: skip
    for path, value in mutations:
        label = "deleted" if value is DELETE else repr(value)[:24]
        for command in (
            ("plot", "{d}/p.json", "--out", "{d}/figs"),
            ("view", "{d}/p.json", "--html", "{d}/v.html"),
        ):
            out.append(Case(TRACEBACK, f"{command[0]} of a plan with {'.'.join(map(str, path))} {label}", command,
                            {"p.json": ("plan", path, value)}))  # fmt: skip
    for name, text in (
        ("not JSON", "{"),
        ("a folder", ("dir",)),
        ("a list", "[]"),
        ("deep nesting", "[" * 100000),
    ):
        out.append(Case(TRACEBACK, f"plot of a plan file that is {name}", ("plot", "{d}/p.json", "--out", "{d}/f"),
                        {"p.json": text}))  # fmt: skip
    out += [
        Case(TRACEBACK, "Ctrl-C mid-plan", process="sigint"),
        Case(TRACEBACK, "SIGTERM mid-plan", process="sigterm"),
        Case(TRACEBACK, "Ctrl-C mid-batch with two workers", process="sigint_batch"),
        Case(TRACEBACK, "SIGTERM mid-batch with two workers", process="sigterm_batch"),
        Case(TRACEBACK, "SIGKILL of a batch's parent with two workers", process="sigkill_batch"),
        Case(TRACEBACK, "a package missing (networkx)", process="missing_module"),
    ]
    return out


def api_cases() -> list:
    from pydrake.geometry import Box
    from pydrake.math import RigidTransform

    import drake_grasp as dg

    box = str(OBJECTS / "box.obj")
    calls = {
        "plan_grasp(42)": lambda: dg.plan_grasp(42),
        "plan_grasp([path])": lambda: dg.plan_grasp([box]),
        "options as a dict": lambda: dg.plan_grasp(box, options={"block_size": 8}),
        "scale as text": lambda: dg.plan_grasp(box, scale="0.001"),
        "rpy_deg as text": lambda: dg.plan_grasp(box, rpy_deg="0 0 45"),
        "X_WO as text": lambda: dg.plan_grasp(box, X_WO="eye"),
        "X_WO 3x3": lambda: dg.plan_grasp(box, X_WO=np.eye(3)),
        "X_WO not rigid": lambda: dg.plan_grasp(box, X_WO=2 * np.eye(4)),
        "body as text": lambda: dg.plan_grasp(box, body="0"),
        "robot 42": lambda: dg.plan_grasp(box, robot=42),
        "obstacles as text": lambda: dg.plan_grasp(box, obstacles="wall"),
        "obstacles [1]": lambda: dg.plan_grasp(box, obstacles=[1]),
        "table as text": lambda: dg.plan_grasp(box, table="big"),
        "home_q as text": lambda: dg.plan_grasp(box, home_q="up"),
        "home_q NaN": lambda: dg.plan_grasp(box, home_q=[np.nan] * 6),
        "Table(size=text)": lambda: dg.Table(size="big"),
        "Table(size negative)": lambda: dg.Table(size=(1, -1, 0.04)),
        "Obstacle(shape=text)": lambda: dg.Obstacle("a", "box", RigidTransform()),
        "Obstacle(X_WK=array)": lambda: dg.Obstacle("a", Box(1, 1, 1), np.eye(4)),
        "PlanOptions(voxel_pitch=text)": lambda: dg.PlanOptions(voxel_pitch="x"),
        "PlanOptions(block_size=2.5)": lambda: dg.PlanOptions(block_size=2.5),
        "PlanOptions(plan_motion=text)": lambda: dg.PlanOptions(plan_motion="no"),
        "PlanOptions(ik=text)": lambda: dg.PlanOptions(ik="x"),
        "IKOptions(collision_margin=text)": lambda: dg.IKOptions(collision_margin="x"),
        "load_plan(folder)": lambda: dg.load_plan("/tmp"),
        "load_plan(42)": lambda: dg.load_plan(42),
        "elbow_elevation NaN": lambda: dg.elbow_elevation(
            [np.nan, 0, 0.4], [0.1, -0.1, 0.15], [0.35, 0, 0.1]
        ),
        "elbow_elevation text": lambda: dg.elbow_elevation("abc", [0.1, -0.1, 0.15], [0.35, 0, 0.1]),
        "human elevation NaN": lambda: dg.SoechtingFlanders().elevation([np.nan, 0.4, -0.2]),
        "analyze_object(42)": lambda: dg.analyze_object(42),
        "analyze_object(pitch=text)": lambda: dg.analyze_object(box, pitch="x"),
        "sample_contacts(42)": lambda: dg.sample_contacts(42),
        "find_couples(42)": lambda: dg.find_couples(42),
        "get_robot([name])": lambda: dg.get_robot(["ur5e"]),
        "load_scene(42)": lambda: dg.load_scene(42),
        "plan_scene(42)": lambda: dg.plan_scene(42),
        "human_model(42)": lambda: dg.human_model(42),
        "object_pose(xyz=text)": lambda: dg.object_pose(None, xyz="abc"),
    }
    return [Case(API, name, call=f) for name, f in calls.items()]


def checks_cases() -> list:
    bad = {
        "a home posture 54 mm into the table": "[-0.6, 0.2, 0.0, 1.6, 0.0, 0.0]",
        "a home posture outside the joint limits": "[0.0, 0.2, 0.0, 9.0, 0.0, 0.0]",
        "a home posture with NaN": "[.nan, 0.2, 0.0, 2.3, 0.0, 0.0]",
    }
    out = []
    for name, home in bad.items():
        files = {"box.obj": BOX_OBJ, "arm.yaml": ROBOT_YAML.replace("HOME", home)}
        out.append(Case(CHECKS, f"check-robot of {name}", ("check-robot", "{d}/arm.yaml"), files))
        out.append(Case(CHECKS, f"plan with {name}", (*PLAN, "--robot", "{d}/arm.yaml"), files))
    good = {"box.obj": BOX_OBJ, "arm.yaml": ROBOT_YAML.replace("HOME", "[0.0, 0.2, 0.0, 2.3, 0.0, 0.0]")}
    out.append(
        Case(CHECKS, "check-robot of a valid robot file", ("check-robot", "{d}/arm.yaml"), good, expect=(0,))
    )
    out.append(
        Case(CHECKS, "plan with a valid robot file", (*PLAN, "--robot", "{d}/arm.yaml"), good, expect=(0,))
    )
    return out


def _fresh(name, mesh, *extra, scale=None, expect=(0, 3), message="") -> Case:
    """A plan of ``mesh`` (a Trimesh, or a file's bytes and its suffix) in a process of its own."""
    data, suffix = (_obj(mesh), ".obj") if isinstance(mesh, trimesh.Trimesh) else mesh
    faces = len(mesh.faces) if isinstance(mesh, trimesh.Trimesh) else len(trimesh.load(
        trimesh.util.wrap_as_stream(data), file_type=suffix[1:], force="mesh", process=False).faces)  # fmt: skip
    argv = ("plan", f"{{d}}/m{suffix}", "--quiet", "--out", "{d}/m.plan.json", *extra)
    if scale is not None:
        argv += ("--scale", f"{scale:g}")
    return Case(
        BOUNDS, name, argv, {f"m{suffix}": data}, expect=expect, message=message, fresh=True, faces=faces
    )


def _sized(mesh: trimesh.Trimesh, extent: float) -> trimesh.Trimesh:
    mesh = mesh.copy()
    mesh.apply_translation(-mesh.bounds.mean(axis=0))
    mesh.apply_scale(extent / float(mesh.extents.max()))
    return mesh


def bounds_cases() -> list:
    """Meshes whose native steps took a machine down, or could: convex decompositions saved as
    one file (pybullet's; its wheel is fetched like the wild corpus's), meshes with no volume,
    meshes the convex decomposition cannot finish in its time (self-intersecting, spiky), many
    bodies, many layers, a triangle soup, 100 k faces. Each is planned in a process of its own,
    whose exit, time and peak memory are the plan's."""
    from . import corpus

    rng = np.random.default_rng(31)
    out = []
    for name, path in corpus.decomposition_meshes().items():
        mesh = trimesh.load(path, force="mesh", process=False)
        scale = (0.064 if name == "teddy" else 0.06) / float(mesh.extents.max())
        motion = () if name == "teddy" else ("--no-motion",)
        what = "with its motion" if not motion else "grasp only"
        out.append(_fresh(f"pybullet's {name} (a convex decomposition as one OBJ), {what}", (path.read_bytes(), ".obj"),
                          *motion, scale=scale, expect=(0, 3, 4)))  # fmt: skip
    sphere = trimesh.creation.icosphere(4, 1.0)
    crumpled = trimesh.Trimesh(
        sphere.vertices * rng.uniform(0.4, 1.6, (len(sphere.vertices), 1)), sphere.faces
    )
    spikes = trimesh.creation.icosphere(3, 1.0)
    spikes = trimesh.Trimesh(spikes.vertices * np.where(rng.random((len(spikes.vertices), 1)) < 0.3, 2.5, 1.0),
                             spikes.faces)  # fmt: skip
    out += [
        _fresh("a crumpled sphere passing through itself (the decomposition's time bound)", _sized(crumpled, 0.06),
               "--no-motion"),
        _fresh("a sphere of spikes (the decomposition's time bound)", _sized(spikes, 0.06), "--no-motion"),
    ]  # fmt: skip
    star = trimesh.creation.icosphere(6, 1.0)
    u = star.vertices
    r = 1 + 0.25 * np.sin(5 * u[:, 0]) * np.cos(4 * u[:, 1]) + 0.002 * rng.normal(size=len(u))
    out.append(_fresh("a dented 82 k-face solid (decomposed from a simplified copy)",
                      _sized(trimesh.Trimesh(u * r[:, None], star.faces), 0.06), "--no-motion"))  # fmt: skip
    cubes = [trimesh.creation.box([0.008] * 3, transform=trimesh.transformations.translation_matrix(c))
             for c in rng.uniform(0, 0.05, (2000, 3))]  # fmt: skip
    out.append(_fresh("2000 overlapping cubes, one body", trimesh.util.concatenate(cubes), "--no-motion"))
    apart = [trimesh.creation.box([0.002] * 3, transform=trimesh.transformations.translation_matrix(
             [(k % 13) * 0.006, (k // 13 % 13) * 0.006, (k // 169) * 0.006])) for k in range(2000)]  # fmt: skip
    out.append(_fresh("2000 cubes apart", trimesh.util.concatenate(apart), "--no-motion", expect=(2,),
                      message="separate bodies"))  # fmt: skip
    layers = [trimesh.creation.box([0.06, 0.06, 0.002], transform=trimesh.transformations.translation_matrix(
              [0, 0, k * 0.0002])) for k in range(300)]  # fmt: skip
    out.append(_fresh("300 overlapping layers at a 0.25 mm pitch", trimesh.util.concatenate(layers), "--no-motion",
                      "--pitch", "0.00025"))  # fmt: skip
    corners = rng.uniform(0, 0.06, (20000, 1, 3)) + rng.normal(scale=0.002, size=(20000, 3, 3))
    out.append(_fresh("a soup of 20 000 separate triangles",
                      trimesh.Trimesh(corners.reshape(-1, 3), np.arange(60000).reshape(-1, 3), process=False),
                      "--no-motion", expect=(2,), message="no volume"))  # fmt: skip
    square = trimesh.Trimesh([[0, 0, 0], [0.05, 0, 0], [0.05, 0.05, 0], [0, 0.05, 0]], [[0, 1, 2], [0, 2, 3]])
    disc = trimesh.creation.cylinder(0.03, 0.01, sections=64)
    disc.vertices[:, 2] = 0.0
    disc.apply_transform(trimesh.transformations.random_rotation_matrix(rng.random(3)))
    fold = trimesh.creation.box([0.05, 0.05, 0.02]).subdivide().subdivide().subdivide()
    v = fold.vertices.copy()
    v[:, 2] = 0.02 * np.sin(v[:, 0] * 60) * np.cos(v[:, 1] * 40)
    out += [
        _fresh("a square of two triangles", square, "--no-motion", expect=(2,), message="no volume"),
        _fresh("a flat disc, turned", disc, "--no-motion", expect=(2,), message="no volume"),
        _fresh("a closed box folded flat onto a curved sheet", trimesh.Trimesh(v, fold.faces, process=False),
               "--no-motion", expect=(2,), message="no volume"),
    ]  # fmt: skip
    return out


def all_cases() -> list:
    return [
        *files_cases(),
        *wrong_cases(),
        *traceback_cases(),
        *api_cases(),
        *checks_cases(),
        *bounds_cases(),
    ]
