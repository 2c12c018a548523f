"""Robot files: the shipped arms, user files, and every validation error with its message."""

import re
import shutil
import textwrap

import numpy as np
import pytest
from conftest import OBJECTS, REPO, grasp_planned, independent_plant, pads_hold, plant_positions
from pydrake.math import RigidTransform
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant

import drake_grasp as dg
from drake_grasp.cli import main

ROBOTS = REPO / "models" / "robots"
HUMANOID = (ROBOTS / "humanoid_right.yaml").read_text()
HOME_LINE = next(line for line in HUMANOID.splitlines() if line.startswith("home: "))


def test_shipped_robots_load_and_validate():
    names = list(dg.shipped_robots())
    assert {"humanoid_right", "humanoid_left", "humanoid7_right", "ur5e"} <= set(names)
    for name in names:
        report = dg.check_robot(name)
        # Our hands' pads are 80 mm apart; the Panda's rubber tips 79.96 mm at 40 mm a finger.
        assert report.pad_gap == pytest.approx(0.080, abs=1e-4)
        assert report.home_clearance > 0.01
        assert [c[0] for c in report.chain] == list(report.spec.joint_names)


def test_cli_lists_robots_name_first(capsys):
    assert main(["robots"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert [line.split("\t")[0] for line in lines] == list(dg.shipped_robots())


def test_ur5e_follows_the_published_dh_parameters():
    # Forward kinematics of the standard DH chain, written out, against the model.
    d = [0.1625, 0, 0, 0.1333, 0.0997, 0.0996]
    a = [0, -0.425, -0.3922, 0, 0, 0]
    alpha = [np.pi / 2, 0, 0, np.pi / 2, -np.pi / 2, 0]
    plant = MultibodyPlant(0.0)
    Parser(plant).AddModels(str(REPO / "models" / "ur5e" / "ur5e_pinch.urdf"))
    plant.Finalize()
    ctx = plant.CreateDefaultContext()
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = rng.uniform(-3, 3, 6)
        T = RigidTransform([-0.10, 0, 0]).GetAsMatrix4()  # the pedestal's place
        for i in range(6):
            c, s, ca, sa = np.cos(q[i]), np.sin(q[i]), np.cos(alpha[i]), np.sin(alpha[i])
            T = T @ np.array(
                [
                    [c, -s * ca, s * sa, a[i] * c],
                    [s, c * ca, -c * sa, a[i] * s],
                    [0, sa, ca, d[i]],
                    [0, 0, 0, 1],
                ]
            )
        plant.SetPositions(ctx, q)
        X = plant.GetBodyByName("link6").EvalPoseInWorld(ctx).GetAsMatrix4()
        flange = X @ RigidTransform([0, 0, d[5]]).GetAsMatrix4()
        np.testing.assert_allclose(flange[:3, 3], T[:3, 3], atol=1e-9)


@pytest.mark.parametrize("name", ["humanoid_right", "humanoid_left", "humanoid7_right", "ur5e"])
def test_each_robot_grasps_the_bottle(name):
    plan = grasp_planned(name)[0]
    best = plan.best
    assert best is not None, name
    plant, ctx = independent_plant(plan)
    q = plant_positions(plant, plan, best.q)
    plant.SetPositions(ctx, q)
    X = plant.GetFrameByName(plan.robot["frames"]["hand"]).CalcPoseInWorld(ctx)
    a_H = np.array(plan.robot["closing_axis_in_hand"])
    # Midway between the pads, and the contacts on both pad faces (an independent plant).
    assert abs((X.inverse().multiply(best.grasp_center) - plan.robot["pinch_point"]) @ a_H) < 0.001
    assert not pads_hold(plan, best)
    axis = X.rotation().multiply(a_H)
    assert abs(axis @ best.closing_axis) > np.cos(np.radians(1.0))


def test_left_and_right_arms_mirror_each_other():
    from drake_grasp.evaluate import PlanSetup, build
    from drake_grasp.station import ObjectPlacement, StationSetup, build_station

    mirror = np.array([1.0, -1.0, 1.0])
    specs = [dg.get_robot(n) for n in ("humanoid_right", "humanoid_left")]
    stations = [build_station(StationSetup(s)) for s in specs]
    # Mirrored joint axes: the same joint angles give the mirror posture.
    rng = np.random.default_rng(3)
    for q in rng.uniform(stations[0].q_lower, stations[0].q_upper, (20, 6)):
        for p_R, p_L in zip(stations[0].arm_points(q), stations[1].arm_points(q), strict=True):
            np.testing.assert_allclose(p_L, p_R * mirror, atol=1e-9)

    # Mirrored placements: both arms find a grasp, equally human-like.
    o = dg.PlanOptions(plan_motion=False)
    right = dg.plan_grasp(
        OBJECTS / "bottle.obj", X_WO=RigidTransform([0.36, 0.06, 0]), robot="humanoid_right", options=o
    )
    left = dg.plan_grasp(
        OBJECTS / "bottle.obj", X_WO=RigidTransform([0.36, -0.06, 0]), robot="humanoid_left", options=o
    )
    assert right.best is not None and left.best is not None
    assert abs(right.best.score - left.best.score) < 0.1

    # The mirror of a grasp is solved by the mirror posture, with the elevations negated.
    r = right.best
    mesh = dg.load_mesh(OBJECTS / "bottle.obj")
    answers = []
    for spec, side in zip(specs, (1.0, -1.0), strict=True):
        g, y = r.grasp_center, r.closing_axis
        if side < 0:
            g, y = g * mirror, y * mirror
        bottle = ObjectPlacement("bottle", mesh, RigidTransform([0.36, 0.06 * side, 0]))
        st, solver = build(PlanSetup(StationSetup(spec, object=bottle), o.ik, o.human))
        sol = solver.solve(g, y, index=r.index)
        assert sol.feasible, sol.reason
        p_S, p_E, p_W = st.arm_points(st.q_full(sol.q))
        answers.append((sol.q, dg.elbow_elevation(p_S, p_E, p_W).signed_deg, solver.human_elevation(p_W)))
    np.testing.assert_allclose(answers[1][0], answers[0][0], atol=np.radians(2))
    assert answers[1][1] == pytest.approx(-answers[0][1], abs=1.0)
    assert answers[1][2] == pytest.approx(-answers[0][2], abs=np.radians(0.5))


def test_the_seven_dof_arm_uses_its_redundancy():
    o = dg.PlanOptions(plan_motion=False)
    six = dg.plan_grasp(OBJECTS / "bottle.obj", robot="humanoid_right", options=o)
    seven = dg.plan_grasp(OBJECTS / "bottle.obj", robot="humanoid7_right", options=o)
    assert seven.best.score <= six.best.score + 1e-9
    assert len(seven.best.q) == 7


# -- validation ---------------------------------------------------------------------------------
def _robot(tmp_path, text):
    (tmp_path / "models").mkdir(exist_ok=True)
    for f in ("humanoid_arm_right.urdf",):
        shutil.copy(REPO / "models" / "humanoid_arm" / f, tmp_path / "models" / f)
    shutil.copy(REPO / "models" / "package.xml", tmp_path / "models" / "package.xml")
    p = tmp_path / "my_robot.yaml"
    p.write_text(text.replace("../humanoid_arm/", "models/").replace("../package.xml", "models/package.xml"))
    return p


@pytest.mark.parametrize(
    ("edit", "error", "message"),
    [
        (
            ("wrist_flexion]", "wrist_flex]"),
            dg.ModelError,
            r"unknown joint 'wrist_flex'; joints are: elbow_flexion, forearm_rotation, shoulder_abduction",
        ),
        (
            ("hand: hand_frame", "hand: palm"),
            dg.UnknownFrameError,
            r"unknown frame 'palm'; frames are: .*hand_frame",
        ),
        (
            ("closing_axis: [0.0, 1.0, 0.0]", "closing_axis: [0.0, 2.0, 0.0]"),
            dg.RobotFileError,
            r"my_robot.yaml:\d+: hand.closing_axis must be a unit vector, got \[0.0, 2.0, 0.0\] \(norm 2\)",
        ),
        (
            ("approach_axis: [0.0, 0.0, 1.0]", "approach_axis: [0.0, 0.6, 0.8]"),
            dg.RobotFileError,
            r"hand.closing_axis and hand.approach_axis must be perpendicular, are 53.13 deg apart",
        ),
        (
            ("max: 0.080", "max: 0.100"),
            dg.ModelError,
            r"hand opening max 100.0 mm does not fit the fingers: the pads in the model are 80.0 mm apart",
        ),
        (
            ("name: humanoid_right", "name: x\ncolour: red"),
            dg.RobotFileError,
            r"my_robot.yaml:\d+: unknown key 'colour'",
        ),
        (
            (HOME_LINE, "home: [0.0, 0.2]"),
            dg.RobotFileError,
            r"home must list 6 joint angles \[rad\], one per joint",
        ),
        (
            ("model: ../humanoid_arm/humanoid_arm_right.urdf", "model: ../humanoid_arm/none.urdf"),
            dg.RobotFileError,
            r"model: file not found: .*none.urdf",
        ),
        (
            ("body: torso_frame", "body: elbow_center"),
            dg.ModelError,
            r"joint 'shoulder_flexion' moves the body frame",
        ),
    ],
)
def test_validation_errors(tmp_path, edit, error, message):
    text = HUMANOID.replace(*edit)
    assert text != HUMANOID
    with pytest.raises(error, match=message):
        dg.check_robot(str(_robot(tmp_path, text)))


def test_a_model_drake_cannot_parse(tmp_path):
    p = _robot(tmp_path, HUMANOID)
    (tmp_path / "models" / "humanoid_arm_right.urdf").write_text("<robot name='x'><link name='a'></robot>")
    with pytest.raises(dg.ModelError, match=r"Drake cannot parse .*humanoid_arm_right.urdf: .*"):
        dg.check_robot(str(p))


def test_a_chain_that_does_not_reach_the_hand(tmp_path):
    p = _robot(tmp_path, HUMANOID)
    urdf = tmp_path / "models" / "humanoid_arm_right.urdf"
    text = urdf.read_text().replace(
        "</robot>",
        '<link name="head"><inertial><mass value="1"/>'
        '<inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>'
        '<joint name="head_pan" type="revolute"><parent link="torso"/><child link="head"/>'
        '<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>',
    )
    urdf.write_text(text)
    p.write_text(
        p.read_text()
        .replace("wrist_flexion]", "wrist_flexion, head_pan]")
        .replace(HOME_LINE, "home: [0.0, 0.2, 0.0, 2.3, 0.0, 0.0, 0.0]")
    )
    with pytest.raises(dg.ModelError, match=r"joint 'head_pan' does not move the hand frame 'hand_frame'"):
        dg.check_robot(str(p))


def test_check_robot_cli(tmp_path, capsys):
    assert main(["check-robot", str(ROBOTS / "ur5e.yaml")]) == 0
    out = capsys.readouterr().out
    for word in ("chain", "shoulder_pan", "theta_6", "frames", "pinch_frame", "limits", "valid"):
        assert word in out
    bad = _robot(tmp_path, HUMANOID.replace("hand: hand_frame", "hand: palm"))
    assert main(["check-robot", str(bad)]) == 2
    assert "unknown frame 'palm'" in capsys.readouterr().err
    assert main(["plan", str(OBJECTS / "box.obj"), "--robot", str(bad), "--quiet"]) == 2


def test_readme_example_robot_file(tmp_path, capsys):
    """The README's 'Your own robot' walk-through, run as written: a vendor arm from the
    example-robot-data package, no file edited, to a plan with its motion that the
    independent checker verifies."""
    from importlib import metadata

    from test_cli import _verify

    try:
        metadata.distribution("example-robot-data")
    except metadata.PackageNotFoundError:
        pytest.skip("example-robot-data is not installed (the dev extra installs it)")
    readme = (REPO / "README.md").read_text()
    section = readme[readme.index("## Your own robot") :]
    block = re.search(r"```yaml\n(.*?)```", section, re.S).group(1)
    path = tmp_path / "my_ur5.yaml"
    path.write_text(textwrap.dedent(block))
    assert main(["check-robot", str(path)]) == 0
    assert "derived  shoulder, elbow, wrist, body, workspace_xy" in capsys.readouterr().out
    out = tmp_path / "ur5.plan.json"
    assert (
        main(["plan", str(OBJECTS / "bottle.obj"), "--robot", str(path), "--out", str(out), "--quiet"]) == 0
    )
    assert "motion   " in capsys.readouterr().out
    _verify(out)
