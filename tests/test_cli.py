import json
import shutil
import subprocess
import sys

import pytest
from conftest import OBJECTS, REPO, SHIPPED

from drake_grasp.batch import verifier
from drake_grasp.cli import main

# The independent checker beside the repository (as CI lays it), or where DRAKE_GRASP_VERIFIER says.
VERIFY = verifier()  # the independent plan checker, or None


def _verify(path):
    """The independent checker, when the shared tools are beside the repository."""
    if not VERIFY is not None:
        pytest.skip("shared/tools/verify_plan.py is not beside the repository")
    out = subprocess.run(
        [sys.executable, str(VERIFY), str(path), "--repo", str(REPO)], capture_output=True, text=True
    )
    assert out.returncode == 0, out.stdout + out.stderr
    assert "verified:" in out.stdout.splitlines()[-1]


@pytest.mark.parametrize("name", SHIPPED)
def test_plan_each_shipped_object(name, tmp_path, capsys):
    out = tmp_path / f"{name}.json"
    code = main(["plan", str(OBJECTS / f"{name}.obj"), "--out", str(out), "--quiet"])
    text = capsys.readouterr().out
    assert code == 0, text
    for word in (
        "couples",
        "feasible",
        "theta_6",
        "elbow elevation",
        "human",
        "difference",
        "score",
        "total",
    ):
        assert word in text
    data = json.loads(out.read_text())
    assert data["best_index"] is not None
    _verify(out)


def test_console_script_and_demo(tmp_path):
    exe = shutil.which("drake-grasp", path=str(REPO / ".venv" / "bin")) or shutil.which("drake-grasp")
    out = tmp_path / "demo.json"
    res = subprocess.run([exe, "demo", "--out", str(out), "--quiet"], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert "best     #" in res.stdout
    _verify(out)


def _fails(argv, capsys, match, code=2):
    assert main(argv) == code
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) >= 1 and match in err[-1], err


def test_missing_file(capsys):
    _fails(["plan", "nope.obj", "--quiet"], capsys, "object file not found: nope.obj")


def test_not_a_mesh(tmp_path, capsys):
    p = tmp_path / "readme.obj"
    p.write_text("hello\n")
    _fails(["plan", str(p), "--quiet"], capsys, "holds no triangles")


def test_empty_mesh(tmp_path, capsys):
    p = tmp_path / "empty.stl"
    p.write_bytes(b"")
    _fails(["plan", str(p), "--quiet"], capsys, "empty.stl")


@pytest.mark.parametrize("value", ["nan", "inf"])
def test_nan_or_inf_pose(value, capsys):
    _fails(["plan", str(OBJECTS / "box.obj"), "--xyz", value, "0", "0", "--quiet"], capsys, "NaN or infinite")


def test_too_wide(capsys):
    _fails(["plan", str(OBJECTS / "ball.obj"), "--scale", "2", "--quiet"], capsys, "too wide for the hand")


def test_out_of_reach(capsys):
    _fails(["plan", str(OBJECTS / "box.obj"), "--xyz", "1.5", "0", "0", "--quiet"], capsys, "out of reach")


def test_unknown_robot(capsys):
    _fails(["plan", str(OBJECTS / "box.obj"), "--robot", "r2d2", "--quiet"], capsys, "unknown robot 'r2d2'")


def test_bad_argument_is_exit_2():
    with pytest.raises(SystemExit) as e:
        main(["plan", str(OBJECTS / "box.obj"), "--scale", "big"])
    assert e.value.code == 2


def test_never_overwrites_inputs_or_foreign_files(tmp_path, capsys):
    mesh = tmp_path / "box.obj"
    mesh.write_bytes((OBJECTS / "box.obj").read_bytes())
    before = mesh.read_bytes()
    _fails(["plan", str(mesh), "--out", str(mesh), "--quiet"], capsys, "is an input of this run")
    assert mesh.read_bytes() == before
    notes = tmp_path / "notes.json"
    notes.write_text('{"mine": true}')
    _fails(
        ["plan", str(mesh), "--out", str(notes), "--quiet"], capsys, "exists and is not a drake-grasp plan"
    )
    assert notes.read_text() == '{"mine": true}'


def test_no_feasible_grasp_exits_3_and_writes_reasons(tmp_path, capsys):
    # A 30 mm ball: its centre is 15 mm above the table, too low for the fingers to keep a
    # 2 cm margin from the table at any rotation.
    out = tmp_path / "low.json"
    args = ["plan", str(OBJECTS / "ball.obj"), "--scale", "0.5", "--table-margin", "0.02", "--no-motion"]
    code = main([*args, "--out", str(out), "--quiet"])
    text = capsys.readouterr().out
    data = json.loads(out.read_text())
    assert code == 3, text
    assert data["best_index"] is None
    assert all(c["reason"] for c in data["candidates"])
    assert "none feasible" in text
