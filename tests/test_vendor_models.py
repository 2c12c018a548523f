"""Vendor models without edits: package maps, frozen joints, SRDF pairs, grippers, derived
centres and hands, every refusal of a wrong robot file, and the two zoo arms planning."""

import json
from importlib import metadata

import numpy as np
import pytest
from conftest import OBJECTS, REPO
from pydrake.geometry import Role
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.systems.framework import DiagramBuilder
from test_cli import _verify

import drake_grasp as dg
from drake_grasp.cli import main
from drake_grasp.station import StationSetup, build_station

ROBOTS = REPO / "models" / "robots"
HUMANOID = (ROBOTS / "humanoid_right.yaml").read_text()
HOME_LINE = next(line for line in HUMANOID.splitlines() if line.startswith("home: "))
try:
    metadata.distribution("example-robot-data")
    ZOO = True
except metadata.PackageNotFoundError:
    ZOO = False
zoo = pytest.mark.skipif(not ZOO, reason="example-robot-data is not installed (the dev extra installs it)")


def _robot(tmp_path, text, name="my_robot.yaml"):
    """A robot file in tmp_path whose paths point into the repository's models."""
    p = tmp_path / name
    p.write_text(
        text.replace("../humanoid_arm/", f"{REPO}/models/humanoid_arm/").replace(
            "../package.xml", f"{REPO}/models/package.xml"
        )
    )
    return p


# -- refusals ----------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (
            ("pinch_point: [0.0, 0.0, 0.135]", "pinch_point: [0.0, 0.0, 0.335]"),
            r"hand.pinch_point \[0.0, 0.0, 0.335\] does not lie between the pad faces \(190.0 mm past the "
            r"pads toward the fingertips\); midway between the pads \(pad_b, pad_a\) is \[0.0000, 0.0000, "
            r"0.1125\] in 'hand_frame'",
        ),
        (
            ("pinch_point: [0.0, 0.0, 0.135]", "pinch_point: [0.0, 0.0, 0.120]"),
            r"hand.pinch_point \[0.0, 0.0, 0.12\] is 15.0 mm from the pinch frame 'pinch_frame'",
        ),
        (
            ("approach_axis: [0.0, 0.0, 1.0]", "approach_axis: [0.0, 0.0, -1.0]"),
            r"hand.approach_axis \[0.0, 0.0, -1.0\] points from the fingertips to the palm: the pinch point "
            r"lies 135.0 mm behind the wrist centre along it; use \[0.0, 0.0, 1.0\]",
        ),
        (
            ("wrist: wrist_center", "wrist: torso_frame"),
            r"frames.wrist 'torso_frame' lies \d+\.\d mm from the nearest last three joint axis \(\w+\); a "
            r"wrist centre lies on its joints' axes; derived from the axes: \(0.210, -0.022, 0.288\) m",
        ),
        (
            (HOME_LINE, "home: [0.3, 0.0, 0.0, 0.0873, 0.0, 0.0]"),
            r"the home posture is in collision: forearm/forearm and table at -128.7 mm",
        ),
        (
            (HOME_LINE, "home: [0.0, 0.2, 0.0, 0.0, 0.0, 0.0]"),
            r"the home posture is outside the joint limits: elbow_flexion = 0.0000 not in \[0.0873, 2.5000\]",
        ),
        (
            ("pads: [pad_a, pad_b]", "pads: [pad_x, pad_b]"),
            r"need two finger pads, found 1 collision geometries named like pad_x, pad_b; the model's "
            r"collision geometries by body: forearm: forearm; hand: palm, finger_a, pad_a, finger_b, pad_b; "
            r"torso: torso, stand; upper_arm: upper_arm$",
        ),
    ],
)
def test_check_robot_refuses(tmp_path, edit, message):
    text = HUMANOID.replace(*edit)
    assert text != HUMANOID
    with pytest.raises(dg.ModelError, match=message):
        dg.check_robot(str(_robot(tmp_path, text)))


def test_a_pinch_point_past_the_pads_fails_the_cli_too(tmp_path, capsys):
    bad = _robot(
        tmp_path, HUMANOID.replace("pinch_point: [0.0, 0.0, 0.135]", "pinch_point: [0.0, 0.0, 0.335]")
    )
    assert main(["check-robot", str(bad)]) == 2
    assert "does not lie between the pad faces" in capsys.readouterr().err
    assert main(["plan", str(OBJECTS / "box.obj"), "--robot", str(bad), "--quiet", "--no-motion"]) == 2


def test_check_robot_reports_the_hand_geometry(capsys):
    report = dg.check_robot("humanoid_right")
    # Pads 80 mm apart, the palm face 55 mm behind the pinch point: an object of radius
    # (80 - 5) / 2 = 37.5 mm fits the gap, and 55 - 2 = 53 mm the palm at the 2 mm object margin.
    assert report.pad_gap == pytest.approx(0.080, abs=1e-9)
    assert report.palm == pytest.approx(0.055, abs=1e-6) and report.palm_geometry == "hand/palm"
    assert report.largest_radius == pytest.approx(0.0375, abs=1e-9)
    assert main(["check-robot", "humanoid_right"]) == 0
    assert "pinch point to palm 55.0 mm (hand/palm); largest object radius at the pinch point 37.5 mm" in (
        capsys.readouterr().out
    )
    # At a 3 cm object margin the palm, not the gap, bounds it: 55 - 30 = 25 mm.
    assert dg.check_robot("humanoid_right", margin=0.03).largest_radius == pytest.approx(0.025, abs=1e-6)
    assert main(["check-robot", "humanoid_right", "--object-margin", "0.03"]) == 0
    assert "largest object radius at the pinch point 25.0 mm" in capsys.readouterr().out
    assert main(["check-robot", "humanoid_right", "--object-margin", "-0.01"]) == 2


# -- derived centres and hands ----------------------------------------------------------------
@pytest.mark.parametrize("name", ["humanoid_right", "humanoid7_right"])
def test_derived_centres_equal_the_known_ones(tmp_path, name):
    """The humanoid arms' centres are known (their frames); left out, they are derived from the
    joint axes, and follow the same points at any posture."""
    text = (ROBOTS / f"{name}.yaml").read_text()
    for line in ("  shoulder: shoulder_center\n", "  elbow: elbow_center\n", "  wrist: wrist_center\n"):
        text = text.replace(line, "")
    spec = dg.load_robot_file(_robot(tmp_path, text))
    assert {"shoulder", "elbow", "wrist"} <= set(spec.derived)
    st = build_station(StationSetup(spec))
    rng = np.random.default_rng(1)
    for q in rng.uniform(st.q_lower, st.q_upper, (10, len(st.q_lower))):
        st.set_q(q)
        for derived, known in zip(
            (spec.shoulder_frame, spec.elbow_frame, spec.wrist_frame),
            ("shoulder_center", "elbow_center", "wrist_center"),
            strict=True,
        ):
            np.testing.assert_allclose(
                st.pose(derived).translation(), st.pose(known).translation(), atol=1e-9
            )


def test_the_parallel_gripper_pinch_point_is_derived_from_its_pads(tmp_path):
    """Pads at the fingertips, 25 mm long from 125 to 150 mm and 85 mm apart: the pinch point
    is midway between their faces at 137.5 mm, the closing axis along y, the approach along z."""
    text = (
        HUMANOID.replace(
            "hand:\n  pinch_point: [0.0, 0.0, 0.135]\n  closing_axis: [0.0, 1.0, 0.0]\n", "hand:\n"
        )
        .replace(
            "  approach_axis: [0.0, 0.0, 1.0]\n  opening: {min: 0.005, max: 0.080}\n  pads: [pad_a, pad_b]\n",
            "",
        )
        .replace("hand:\n", "")
        .replace("  hand: hand_frame\n  pinch: pinch_frame\n", "")
    )
    text += "gripper: {hand: parallel_gripper, parent: hand, xyz: [0, 0, -0.03], rpy_deg: [180, 0, 0]}\n"
    spec = dg.load_robot_file(_robot(tmp_path, text))
    np.testing.assert_allclose(spec.p_HP, [0, 0, 0.1375], atol=1e-9)
    assert abs(spec.closing_axis_H[1]) == pytest.approx(1.0)
    np.testing.assert_allclose(spec.approach_axis_H, [0, 0, 1], atol=1e-9)
    assert spec.opening_max == pytest.approx(0.085)
    assert {"pinch_point", "closing_axis", "approach_axis", "opening"} <= set(spec.derived)


# -- the zoo -------------------------------------------------------------------------------------
@zoo
def test_robots_lists_the_zoo(capsys):
    assert main(["robots"]) == 0
    names = [line.split("\t")[0] for line in capsys.readouterr().out.splitlines()]
    assert {"panda", "ur5_pinch"} <= set(names)


@zoo
def test_gripper_composition_puts_the_pinch_point_at_flange_times_pose(tmp_path):
    """The composed model's pinch point by forward kinematics equals the arm's flange pose
    (from the vendor's model alone) times the gripper pose times the hand's pinch point."""
    text = (ROBOTS / "ur5_pinch.yaml").read_text()
    text = text.replace(
        "gripper: {hand: pinch, parent: tool0}",
        "gripper: {hand: pinch, parent: tool0, xyz: [0.01, -0.02, 0.03], rpy_deg: [0, 0, 30]}",
    )
    spec = dg.load_robot_file(_robot(tmp_path, text))
    st = build_station(StationSetup(spec))
    arm = MultibodyPlant(0.0)
    parser = Parser(arm)
    for name, folder in spec.packages:
        parser.package_map().Add(name, str(folder))
    vendor = dict(spec.packages)["example-robot-data"] / "robots/ur_description/urdf/ur5_robot.urdf"
    parser.AddModels(str(vendor))  # welds base_link to the world at the origin
    arm.Finalize()
    ctx = arm.CreateDefaultContext()
    X_WB = RigidTransform([-0.10, 0, 0])
    X_PG = RigidTransform(RollPitchYaw(0, 0, np.radians(30)), [0.01, -0.02, 0.03])
    rng = np.random.default_rng(2)
    for q in rng.uniform(-3, 3, (5, 6)):
        arm.SetPositions(ctx, q)
        st.set_q(st.q_full(q))
        p = (
            X_WB.multiply(arm.GetFrameByName("tool0").CalcPoseInWorld(ctx))
            .multiply(X_PG)
            .multiply([0, 0, 0.115])
        )
        X_WH = st.pose(spec.hand_frame)
        np.testing.assert_allclose(X_WH.multiply(np.array(spec.p_HP)), p, atol=1e-9)


@zoo
def test_panda_as_shipped_prepared_frozen_and_filtered(capfd):
    spec = dg.get_robot("panda")
    st = build_station(StationSetup(spec))
    # The finger joints are frozen open: 7 positions, the rubber tips 80 mm apart less their
    # 0.02 mm inset, found by link and named in the prepared copy.
    assert st.plant.num_positions() == 7
    assert dict(spec.fixed_joints) == {"panda_finger_joint1": 0.04, "panda_finger_joint2": 0.04}
    assert st.pad_gap == pytest.approx(0.08 - 2 * 0.00002, abs=1e-9)
    assert spec.pad_geometries == ("panda_leftfinger_collision_3", "panda_rightfinger_collision_3")
    # Its STL collision meshes are converted to OBJ, its DAE visuals kept for meshcat.
    text = open(spec.model_file).read()
    urdf = text.split("file://")[1].split("'")[0].split('"')[0].split("}")[0].strip()
    prepared = open(urdf).read()
    assert ".stl" not in prepared and ".obj" in prepared and ".dae" in prepared
    # Every disabled pair of its SRDF is filtered, e.g. link5 and link7 ("Default").
    assert len(spec.disabled_pairs) == 35
    inspector = st.scene_graph.model_inspector()
    g5, g7 = (
        inspector.GetGeometries(
            st.plant.GetBodyFrameIdOrThrow(st.plant.GetBodyByName(n).index()), Role.kProximity
        )[0]
        for n in ("panda_link5", "panda_link7")
    )
    assert inspector.CollisionFiltered(g5, g7)
    # Drake's parser warnings are one line, and none reach the terminal.
    assert st.parser_warnings == "Drake's parser: 7 warnings: <safety_controller> ignored (7)"
    assert "safety_controller" not in capfd.readouterr().err


@zoo
def test_extra_positions_and_pads_are_named(tmp_path):
    text = (ROBOTS / "panda.yaml").read_text()
    no_freeze = text.replace("fixed_joints: {panda_finger_joint1: 0.04, panda_finger_joint2: 0.04}\n", "")
    with pytest.raises(
        dg.ModelError,
        match=r"the model has 9 positions but the robot lists 7 joints; not "
        r"listed: panda_finger_joint1, panda_finger_joint2 \(list them under joints, or freeze "
        r"them with fixed_joints",
    ):
        dg.load_robot_file(_robot(tmp_path, no_freeze))
    wide = text.replace("panda_finger_joint1: 0.04,", "panda_finger_joint1: 0.05,")
    with pytest.raises(
        dg.ModelError, match=r"fixed_joints: panda_finger_joint1 = 0.05 is outside its limits \[0, 0.04\]"
    ):
        dg.load_robot_file(_robot(tmp_path, wide))
    bad_pad = text.replace("right: panda_rightfinger", "right: panda_thumb")
    with pytest.raises(
        dg.ModelError,
        match=r"hand.pads names links with no collision geometry: panda_thumb; the "
        r"model's collision geometries by body: .*panda_leftfinger: panda_leftfinger_collision_0, "
        r"panda_leftfinger_collision_1",
    ):
        dg.load_robot_file(_robot(tmp_path, bad_pad))
    gone = text.replace("distribution: example-robot-data,", "distribution: no-such-robot-data,")
    with pytest.raises(
        dg.RobotFileError,
        match=r"package 'example-robot-data' comes from the Python distribution "
        r"'no-such-robot-data', which is not installed \(pip install no-such-robot-data\)",
    ):
        dg.load_robot_file(_robot(tmp_path, gone))


def _zoo_plan(tmp_path, robot, margin):
    out = tmp_path / f"{robot}.plan.json"
    argv = ["plan", str(OBJECTS / "bottle.obj"), "--robot", robot, "--out", str(out), "--quiet"]
    assert main([*argv, "--margin", str(margin)]) == 0
    data = json.loads(out.read_text())
    return out, data


@zoo
def test_panda_with_its_own_hand_plans_a_verified_bottle_grasp(tmp_path, capsys):
    # check-robot: the Panda's palm is 37.7 mm behind its pinch point, so at the 2 mm object
    # margin the largest object radius is 35.7 mm (27.7 mm at 1 cm); the 32 mm bottle fits.
    assert dg.check_robot("panda").largest_radius == pytest.approx(0.0357, abs=5e-4)
    assert dg.check_robot("panda", margin=0.01).largest_radius == pytest.approx(0.0277, abs=5e-4)
    out, data = _zoo_plan(tmp_path, "panda", 0.005)
    r = data["robot"]
    assert r["packages"]["example-robot-data"].endswith("cmeel.prefix/share/example-robot-data")
    assert r["pads"] == ["panda_leftfinger_collision_3", "panda_rightfinger_collision_3"]
    assert r["base_link"] == "panda_link0" and r["source_model"].endswith("panda.urdf")
    assert data["trajectory"] is not None
    _check_pinch(data)
    _verify(out)


@zoo
def test_ur5_with_the_pinch_hand_plans_a_verified_bottle_grasp(tmp_path):
    out, data = _zoo_plan(tmp_path, "ur5_pinch", 0.01)
    assert data["robot"]["gripper"]["parent"] == "tool0"
    assert data["trajectory"] is not None
    _check_pinch(data)
    _verify(out)


def _check_pinch(data):
    """The best posture holds the couple midway between the pads, by forward kinematics of
    the plan's own model file (that the contacts lie on the pad faces, the checker checks)."""
    r = data["robot"]
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(builder, 0.0)
    parser = Parser(plant)
    for name, folder in r["packages"].items():
        parser.package_map().Add(name, folder)
    parser.AddModels(r["model_file"])
    plant.Finalize()
    ctx = plant.CreateDefaultContext()
    best = data["candidates"][data["best_index"]]
    q = plant.GetPositions(ctx)
    for n, v in zip(r["joint_names"], best["q"], strict=True):
        q[plant.GetJointByName(n).position_start()] = v
    plant.SetPositions(ctx, q)
    X = plant.GetFrameByName(r["frames"]["hand"]).CalcPoseInWorld(ctx)
    a_H = np.asarray(r["closing_axis_in_hand"])
    assert abs((X.inverse().multiply(np.asarray(best["grasp_center"])) - r["pinch_point"]) @ a_H) < 0.001


def test_a_plan_with_a_grasp_but_no_motion_exits_4(tmp_path, capsys, monkeypatch):
    from drake_grasp import motion

    def refuse(self, q_home, q_grasp):
        raise motion.MotionPlanningError(
            "the hand cannot back off 3 cm along its approach axis: 5 mm out, "
            "a collision stops it (hand/palm and table at 2.0 mm)",
            motion.MotionPlanningError.COLLISION,
            stretch=motion.MotionPlanningError.APPROACH,
        )

    monkeypatch.setattr(motion.MotionPlanner, "plan", refuse)
    out = tmp_path / "bottle.plan.json"
    assert main(["plan", str(OBJECTS / "bottle.obj"), "--out", str(out), "--quiet"]) == 4
    text = capsys.readouterr().out
    assert "motion   none: no reaching motion for the 8 best candidates (8 collision) (exit 4)" in text
    data = json.loads(out.read_text())
    assert data["trajectory"] is None and data["motion_error"].startswith("no reaching motion for")


def test_shipped_hands_ship_on_their_own():
    hands = dg.robots.shipped_hands()
    assert {"pinch", "parallel_gripper"} <= set(hands)
    for path in hands.values():
        info = dg.robots.load_hand_file(path)
        assert info["model"].is_file()


@zoo
def test_the_pandas_closed_form_gives_its_last_joint_and_solves_the_rest():
    """The Panda's wrist is offset (no SRS form), but with panda_joint7's angle given its first
    six joints are a spherical shoulder with two meeting wrist axes: every branch, checked on a
    plant of the vendor's URDF built here, puts the hand at the target with the given angle."""
    from drake_grasp.analytic_ik import AnalyticIK, Chain, ClosedForm

    spec = dg.get_robot("panda")
    st = build_station(StationSetup(spec))
    chain = Chain.from_station(st, spec.hand_frame)
    idx = st.q_index
    lo, hi = st.q_lower[idx], st.q_upper[idx]
    ik = AnalyticIK(chain, lo, hi)
    assert ik.form is ClosedForm.GIVEN_JOINT and ik.form.free
    assert ik._solver.form is ClosedForm.SPHERICAL_SHOULDER and not ik._solver.first
    plant = MultibodyPlant(0.0)
    parser = Parser(plant)
    for name, path in spec.packages:
        parser.package_map().Add(name, str(path))
    urdf = dict(spec.packages)["example-robot-data"] / "robots/panda_description/urdf/panda.urdf"
    parser.AddModels(str(urdf))
    plant.Finalize()
    ctx = plant.CreateDefaultContext()
    joints = [plant.GetJointByName(n) for n in spec.joint_names]
    hand = plant.GetFrameByName(spec.hand_frame)

    def fk(q):
        for j, v in zip(joints, q, strict=True):
            j.set_angle(ctx, float(v))
        return hand.CalcPoseInWorld(ctx).GetAsMatrix4()

    rng = np.random.default_rng(8)
    q = rng.uniform(lo, hi, (30, 7))
    X = np.array([fk(qk) for qk in q])  # the vendor's base at the origin: the plant's own frame
    X_base = st.plant.GetFrameByName(spec.base_link).CalcPoseInWorld(st.plant_context).GetAsMatrix4()
    given = np.radians([-100.0, 0.0, 40.0])
    b = ik.solve(X_base @ X, swivel=np.column_stack([q[:, 6], np.broadcast_to(given, (30, 3))]))
    assert b.q.shape == (30, 32, 7)
    found = 0
    for n in range(30):
        for k in np.flatnonzero(b.valid[n]):
            qk = b.q[n, k]
            assert np.all(qk >= lo) and np.all(qk <= hi)
            assert qk[6] == pytest.approx(b.swivel[n, k])  # the angle given
            assert np.abs(fk(qk) - X[n]).max() < 1e-9
        found += np.abs(b.q[n, :8] - q[n]).max(-1).min() < 1e-9  # the posture itself, at its own q7
    assert found == 30
