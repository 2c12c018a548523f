"""Property-based tests (hypothesis) over meshes, poses and options: every outcome is exit
0, 2, 3 or 4 from the command line, or a GraspPlanningError from Python, never another
exception; a message is one line; and every plan that exits 0 passes the independent checker.

Bounded for CI: derandomized (the same examples every run), few examples, no deadline."""

import dataclasses
import json
import subprocess
import sys

import numpy as np
import pytest
import trimesh
from conftest import OBJECTS, REPO
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import drake_grasp as dg
from drake_grasp.batch import verifier
from drake_grasp.cli import main

VERIFY = verifier()  # the independent plan checker, or None
PLANS = settings(max_examples=10, deadline=None, derandomize=True, suppress_health_check=list(HealthCheck))
CHEAP = settings(max_examples=150, deadline=None, derandomize=True, suppress_health_check=list(HealthCheck))


def _run(argv, capsys):
    """The command line's exit code and its stderr lines; no traceback, no internal error."""
    code = main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert code in (0, 2, 3, 4), (code, err)
    if code == 2:
        assert len(err) == 1 and err[0].startswith("drake-grasp: error: "), err
    return code, err


def _verified(path):
    if not VERIFY is not None:
        return
    out = subprocess.run([sys.executable, str(VERIFY), str(path), "--repo", str(REPO)], capture_output=True,
                         text=True)  # fmt: skip
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-2000:]


# -- meshes -------------------------------------------------------------------------------------------
sizes = st.floats(0.004, 0.16)
point_clouds = st.lists(st.tuples(sizes, sizes, sizes), min_size=4, max_size=24)


@st.composite
def meshes(draw):
    kind = draw(st.sampled_from(["hull", "box", "ellipsoid", "two_boxes", "open_box"]))
    if kind == "hull":
        pts = np.array(draw(point_clouds))
        m = trimesh.convex.convex_hull(pts - pts.mean(axis=0), qhull_options="QbB Pp QJ")
    elif kind == "box":
        m = trimesh.creation.box(draw(st.tuples(sizes, sizes, sizes)))
    elif kind == "ellipsoid":
        m = trimesh.creation.icosphere(2, radius=1.0)
        m.apply_scale(np.array(draw(st.tuples(sizes, sizes, sizes))) / 2)
    elif kind == "two_boxes":
        a, b = trimesh.creation.box((0.03, 0.03, 0.03)), trimesh.creation.box((0.03, 0.03, 0.03))
        b.apply_translation((draw(st.floats(0.0, 0.12)), 0, 0))
        m = trimesh.util.concatenate([a, b])
    else:
        m = trimesh.creation.box(draw(st.tuples(sizes, sizes, sizes)))
        m.update_faces(np.arange(len(m.faces)) >= draw(st.integers(0, 4)))
    if draw(st.booleans()):
        m.invert()
    return m


@PLANS
@given(mesh=meshes(), rpy=st.tuples(*[st.floats(-180, 180)] * 3), motion=st.booleans())
def test_any_mesh_any_turn(tmp_path_factory, capsys, mesh, rpy, motion):
    d = tmp_path_factory.mktemp("mesh")
    path = d / "object.obj"
    mesh.export(path)
    out = d / "p.json"
    argv = ["plan", str(path), "--rpy", *map(str, rpy), "--quiet", "--out", str(out)]
    code, _ = _run([*argv, *([] if motion else ["--no-motion"])], capsys)
    if code in (0, 3, 4):
        assert json.loads(out.read_text())["generator"] == "drake-grasp"
    if code == 0:
        _verified(out)


# -- poses --------------------------------------------------------------------------------------------
coordinate = st.one_of(st.floats(-2, 2), st.sampled_from(["nan", "inf", "-inf", "1e308", "0"]))


@PLANS
@given(
    xyz=st.tuples(coordinate, coordinate, st.one_of(st.floats(-0.1, 0.6), st.just("nan"))),
    rpy=st.tuples(*[st.floats(-1e4, 1e4)] * 3),
    scale=st.sampled_from(["1", "0.5", "1.5", "0", "-1", "1e6", "-1e-3"]),
)
def test_any_pose(tmp_path_factory, capsys, xyz, rpy, scale):
    out = tmp_path_factory.mktemp("pose") / "p.json"
    where = ["--xyz", *map(str, xyz), "--rpy", *map(str, rpy), "--scale", scale]
    argv = ["plan", str(OBJECTS / "box.obj"), *where, "--no-motion", "--quiet", "--out", str(out)]
    code, _ = _run(argv, capsys)
    if code == 0:
        _verified(out)


# -- options ------------------------------------------------------------------------------------------
odd_values = st.one_of(
    st.none(), st.booleans(), st.integers(-5, 50), st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=5), st.lists(st.integers(), max_size=2), st.just(np.float64(0.01)),
)  # fmt: skip
FIELDS = [f.name for f in dataclasses.fields(dg.PlanOptions) if f.name not in ("ik", "motion", "ranking")]


@CHEAP
@given(values=st.dictionaries(st.sampled_from(FIELDS), odd_values, min_size=1, max_size=3))
def test_options_of_any_value(values):
    try:
        dg.PlanOptions(**values)
    except dg.GraspPlanningError as exc:
        assert "\n" not in str(exc)


@CHEAP
@given(name=st.sampled_from(["ik", "motion", "ranking"]), value=odd_values)
def test_nested_options_of_any_value(name, value):
    with pytest.raises(dg.OptionsError):
        dg.PlanOptions(**{name: value})


# -- files that are no mesh -----------------------------------------------------------------------
@CHEAP
@given(data=st.binary(max_size=400), suffix=st.sampled_from([".obj", ".stl", ".ply", ".off", ".glb"]))
def test_any_bytes_as_a_mesh(tmp_path_factory, data, suffix):
    path = tmp_path_factory.mktemp("bytes") / f"x{suffix}"
    path.write_bytes(data)
    try:
        dg.analyze_object(path)
    except dg.GraspPlanningError as exc:
        assert "\n" not in str(exc)


@settings(max_examples=60, deadline=None, derandomize=True, suppress_health_check=list(HealthCheck))
@given(lines=st.lists(st.one_of(
    st.builds("v {} {} {}".format, *[st.sampled_from(["0", "0.05", "nan", "1e9", "x", "-0.05"])] * 3),
    st.builds("f {} {} {}".format, *[st.integers(-3, 9)] * 3),
    st.text(alphabet="vf #é\t0123456789./", max_size=12)), max_size=20))  # fmt: skip
def test_any_obj_text(tmp_path_factory, lines):
    path = tmp_path_factory.mktemp("obj") / "x.obj"
    path.write_text("\n".join(lines), encoding="latin-1", errors="replace")
    try:
        dg.analyze_object(path)
    except dg.GraspPlanningError as exc:
        assert "\n" not in str(exc)
