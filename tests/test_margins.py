"""The three margins (docs/method.md, "Margins"): the collision margin from obstacles and the
arm's own links, the table margin from the support, the object margin from the grasped object
for every geometry but the pads. One measure serves them (the station's); the optimizations
keep each by a distance constraint of its own; the options, the command line, scene files
and batch rows set them, and the plan records them."""

import json
import textwrap

import numpy as np
import pytest
from conftest import OBJECTS, REPO, assert_best_is_real
from pydrake.math import RigidTransform

import drake_grasp as dg
from drake_grasp.cli import main
from drake_grasp.shape import shape_of_file
from drake_grasp.station import ObjectPlacement, StationSetup, build_station

GRASP = dg.PlanOptions(plan_motion=False)


@pytest.fixture(scope="module")
def bottle():
    """The bottle's plan at the default margins, resting at the arm's spot, and a station of
    the same scene."""
    plan = dg.plan_grasp(OBJECTS / "bottle.obj", options=GRASP)
    X_WO = RigidTransform(np.asarray(plan.object["X_WO"]))
    ik = GRASP.ik
    mesh = shape_of_file(OBJECTS / "bottle.obj").mesh_O
    setup = StationSetup(
        dg.get_robot("humanoid_right"),
        object=ObjectPlacement("bottle", mesh, X_WO, decompose=False),
        support_offset=ik.collision_margin - ik.table_margin,
        object_offset=ik.collision_margin - ik.object_margin,
    )
    return plan, build_station(setup)


def _pairs(st, q_full):
    """Every checked pair's real signed distance within 5 cm, by kind: 'object', 'table' or
    'rest' (straight from Drake's query, classified by geometry name here)."""
    st.set_q(q_full)
    query = st.scene_graph.get_query_output_port().Eval(st.scene_graph.GetMyContextFromRoot(st.context))
    inspector = query.inspector()
    out = {"object": [], "table": [], "rest": []}
    for d in query.ComputeSignedDistancePairwiseClosestPoints(0.06):
        names = {inspector.GetName(g).split("::")[-1] for g in (d.id_A, d.id_B)}
        if any(n.startswith("bottle_piece") for n in names):
            out["object"].append(d.distance)
        elif "table" in names:
            out["table"].append(d.distance - st.support_offset)  # the box sits that far below the top
        else:
            out["rest"].append(d.distance)
    return {k: min(v, default=np.inf) for k, v in out.items()}


def test_the_station_measures_every_pair_against_its_own_margin(bottle):
    plan, st = bottle
    q = st.q_full(np.asarray(plan.best.q))
    pairs = _pairs(st, q)
    ik = GRASP.ik
    # The grasp brings the hand within the collision margin of the object, not the object margin.
    assert ik.object_margin - ik.verify_distance_slack <= pairs["object"] < ik.collision_margin
    measured, pair = st.min_distance(q, max_distance=0.05)
    expect = min(pairs["object"] + st.object_offset, pairs["table"] + st.support_offset, pairs["rest"])
    assert measured == pytest.approx(expect, abs=1e-9)
    real, _ = st.min_distance(q, max_distance=0.05, real=True)
    assert real == pytest.approx(min(pairs.values()), abs=1e-9)
    assert st.real_distance(measured, pair) == pytest.approx(
        {"object": pairs["object"], "table": pairs["table"], "rest": pairs["rest"]}[_kind(pair)], abs=1e-9
    )


def _kind(pair):
    if any("bottle_piece" in n for n in pair):
        return "object"
    return "table" if "table" in pair else "rest"


def test_the_distance_constraints_keep_each_margin(bottle):
    """At the grasp, the object is within the collision margin of the hand: one Drake
    constraint at the collision margin over every pair is violated, the station's pair (every
    pair but the object's at it, the object's at the object margin) is kept; asked for more
    than the object's real distance allows, the object's constraint is violated."""
    from pydrake.multibody.inverse_kinematics import MinimumDistanceLowerBoundConstraint

    plan, st = bottle
    q = st.q_full(np.asarray(plan.best.q))
    ik = GRASP.ik
    one = MinimumDistanceLowerBoundConstraint(st.plant, ik.collision_margin, st.plant_context, None, 0.01)
    assert not one.CheckSatisfied(q, 1e-9)
    scene, obj = st.distance_constraints(ik.collision_margin - ik.verify_distance_slack, 0.01)
    assert scene.CheckSatisfied(q, 1e-9) and obj.CheckSatisfied(q, 1e-9)
    assert obj.distance_bound() == pytest.approx(ik.object_margin - ik.verify_distance_slack)
    d_object = _pairs(st, q)["object"]
    scene, obj = st.distance_constraints(d_object + st.object_offset + 0.001, 0.01)
    assert not obj.CheckSatisfied(q, 1e-9)
    # The object's bound never goes below zero: nothing but the pads may enter the object.
    scene, obj = st.distance_constraints(0.001, 0.01)
    assert (scene.distance_bound(), obj.distance_bound()) == (0.001, 0.0)


def test_the_object_margin_admits_a_grasp_one_centimetre_refuses(bottle, tmp_path):
    """The bottle's best grasp at the default 2 mm object margin holds the palm or a finger
    within a centimetre of the bottle; it passes the independent checker at its margins.
    With the object kept at the collision margin, no posture of the plan comes that near."""
    plan, st = bottle
    assert plan.options["ik"]["object_margin"] == 0.002
    assert_best_is_real(plan, tmp_path)
    near = _pairs(st, st.q_full(np.asarray(plan.best.q)))["object"]
    far = dg.plan_grasp(OBJECTS / "bottle.obj", options=GRASP.with_margins({"object_margin": 0.01}))
    assert far.object["X_WO"] == plan.object["X_WO"]
    assert far.options["ik"]["object_margin"] == 0.01
    for c in far.feasible:
        assert _pairs(st, st.q_full(np.asarray(c.q)))["object"] >= 0.01 - GRASP.ik.verify_distance_slack
    assert near < 0.01 - GRASP.ik.verify_distance_slack
    assert plan.best.score <= far.best.score + 1e-9


def _scene(tmp_path, margins=""):
    (tmp_path / "bottle.obj").write_bytes((OBJECTS / "bottle.obj").read_bytes())
    p = tmp_path / "scene.yaml"
    p.write_text(
        textwrap.dedent(f"""\
        target: {{mesh: bottle.obj, xyz: [0.38, 0.0, 0.0]}}
        {margins}
        """)
    )
    return p


def test_a_scene_sets_its_margins_and_the_flags_replace_them(tmp_path, capsys):
    scene = _scene(tmp_path, "margins: {object: 0.004, table: 0.005}")
    loaded = dg.load_scene(scene)
    assert loaded.margins == {"object_margin": 0.004, "table_margin": 0.005}
    out = tmp_path / "a.plan.json"
    assert main(["plan", "--scene", str(scene), "--no-motion", "--quiet", "--out", str(out)]) == 0
    ik = json.loads(out.read_text())["options"]["ik"]
    assert (ik["object_margin"], ik["table_margin"], ik["collision_margin"]) == (0.004, 0.005, 0.01)
    argv = ["plan", "--scene", str(scene), "--no-motion", "--quiet", "--out", str(out), "--force"]
    capsys.readouterr()
    assert main([*argv, "--object-margin", "0.003"]) == 0
    ik = json.loads(out.read_text())["options"]["ik"]
    assert (ik["object_margin"], ik["table_margin"]) == (0.003, 0.005)
    # The summary states the margins the plan kept (the --quiet summary still prints).
    assert "margins collision 10 mm, table 5 mm, object 3 mm" in capsys.readouterr().out


@pytest.mark.parametrize(
    "margins",
    [
        "margins: {object: -0.001}",
        "margins: {elbow: 0.01}",
        "margins: {object: 0.5}",
        "margins: 3",
        "margins: {object: true}",
    ],
)
def test_a_bad_scene_margin_is_a_scene_error(tmp_path, margins):
    with pytest.raises(dg.SceneError):
        dg.load_scene(_scene(tmp_path, margins))


def test_bad_margins_are_option_errors_and_exit_2(tmp_path, capsys):
    with pytest.raises(dg.OptionsError):
        dg.PlanOptions().with_margins({"object_margin": -0.001})
    with pytest.raises(dg.OptionsError):
        dg.PlanOptions().with_margins({"elbow_margin": 0.01})
    out = tmp_path / "x.plan.json"
    code = main(["plan", str(OBJECTS / "box.obj"), "--object-margin", "-1", "--quiet", "--out", str(out)])
    assert code == 2 and not out.exists()
    capsys.readouterr()


def test_a_batch_row_sets_the_object_margin(tmp_path):
    from drake_grasp.batch import plan_options
    from drake_grasp.manifest import load_manifest

    m = tmp_path / "rows.yaml"
    m.write_text(
        f"- {{object: {REPO / 'models' / 'objects' / 'box.obj'}, object_margin: 0.004, margin: 0.02}}\n"
    )
    (row,) = load_manifest(m)
    o = plan_options(row)
    assert (o.ik.object_margin, o.ik.collision_margin, o.motion.margin) == (0.004, 0.02, 0.02)


@pytest.mark.parametrize("value", ["0.3", "0.2", "-0.001", "true", "abc"])
def test_a_bad_batch_row_margin_is_refused_before_planning(tmp_path, value):
    from drake_grasp.manifest import ManifestError, load_manifest

    m = tmp_path / "rows.yaml"
    m.write_text(f"- {{object: {REPO / 'models' / 'objects' / 'box.obj'}, object_margin: {value}}}\n")
    with pytest.raises(ManifestError):
        load_manifest(m)


def test_an_out_of_range_margin_names_its_range():
    with pytest.raises(dg.OptionsError) as e:
        dg.PlanOptions().with_margins({"object_margin": 0.3})
    assert "object_margin=0.3" in str(e.value) and f"[0, {dg.settings.MARGIN_MAX:g})" in str(e.value)
