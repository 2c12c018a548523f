"""Outputs: never over an input of the run (by inode, whatever the name or --force), never
over a file that is not ours without --force, checked before the work, written atomically."""

import json
import os
import signal
import subprocess
import sys
import textwrap

import pytest
from conftest import OBJECTS, REPO

from drake_grasp.cli import main
from drake_grasp.outputs import Output, OutputError, atomic_write, check_outputs, is_ours, write_text

ROBOT_YAML = textwrap.dedent(
    f"""\
    name: my_arm
    model: {REPO}/models/humanoid_arm/humanoid_arm_right.urdf
    package_xml: {REPO}/models/package.xml
    joints: [shoulder_flexion, shoulder_abduction, shoulder_rotation, elbow_flexion, forearm_rotation,
             wrist_flexion]
    wrist_joint: wrist_flexion
    frames: {{shoulder: shoulder_center, elbow: elbow_center, wrist: wrist_center, hand: hand_frame,
              pinch: pinch_frame, body: torso_frame}}
    hand: {{pinch_point: [0.0, 0.0, 0.135], closing_axis: [0.0, 1.0, 0.0], approach_axis: [0.0, 0.0, 1.0],
            opening: {{min: 0.005, max: 0.080}}, pads: [pad_a, pad_b]}}
    home: [0.0, 0.2, 0.0, 2.3, 0.0, 0.0]
    """
)


def _fails(argv, capsys, match):
    code = main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2, err
    assert len(err) == 1 and match in err[0], err
    return err[0]


@pytest.fixture
def files(tmp_path):
    """A scene in tmp_path with a target mesh, an obstacle mesh and its own robot file."""
    (tmp_path / "box.obj").write_bytes((OBJECTS / "box.obj").read_bytes())
    (tmp_path / "wall.obj").write_bytes((OBJECTS / "box.obj").read_bytes())
    (tmp_path / "arm.yaml").write_text(ROBOT_YAML)
    scene = tmp_path / "scene.yaml"
    scene.write_text(
        "robot: {name: arm.yaml}\n"
        "target: {mesh: box.obj}\n"
        "obstacles:\n  - {name: wall, mesh: wall.obj, xyz: [0.36, 0.3, 0.0]}\n"
    )
    return {p.name: p for p in tmp_path.iterdir()}


def _snapshot(paths):
    return {p: p.read_bytes() for p in paths}


@pytest.mark.parametrize("victim", ["box.obj", "wall.obj", "arm.yaml", "scene.yaml"])
@pytest.mark.parametrize("link", ["hard", "symbolic", "same"])
@pytest.mark.parametrize("flag", ["--out", "--plot", "--html"])
def test_force_never_replaces_an_input_of_a_scene(files, tmp_path, capsys, victim, link, flag):
    before = _snapshot(files.values())
    target = tmp_path / f"alias_of_{victim}.png"
    if link == "hard":
        os.link(files[victim], target)
    elif link == "symbolic":
        target.symlink_to(files[victim])
    else:
        target = files[victim]
    argv = ["plan", "--scene", str(files["scene.yaml"]), "--quiet", "--force", "--no-motion"]
    if flag != "--out":
        argv += ["--out", str(tmp_path / "p.plan.json")]
    _fails([*argv, flag, str(target)], capsys, "is an input of this run")
    assert _snapshot(files.values()) == before
    assert not (tmp_path / "p.plan.json").exists()  # refused before the work


def test_force_never_replaces_the_object_through_a_hard_link(tmp_path, capsys):
    mesh = tmp_path / "box.obj"
    mesh.write_bytes((OBJECTS / "box.obj").read_bytes())
    os.link(mesh, tmp_path / "other_name.json")
    _fails(["plan", str(mesh), "--out", str(tmp_path / "other_name.json"), "--force", "--quiet"], capsys,
           "is an input of this run")  # fmt: skip
    assert mesh.read_bytes() == (OBJECTS / "box.obj").read_bytes()


@pytest.mark.parametrize(
    "extra, match",
    [
        (["--out", "same.png", "--plot", "same.png"], "are the same file"),
        (["--out", "p.json", "--plot", "fig.png", "--html", "fig.png"], "are the same file"),
        (["--out", "folder"], "is a folder"),
        (["--out", "p.json", "--plot", "folder.png"], "is a folder"),
        (["--out", "p.json", "--html", "folder"], "is a folder"),
        (["--out", "/proc/drake-grasp-test.json"], "cannot write in /proc"),
        (["--out", "p.json", "--plot", "/proc/x.png"], "cannot write in /proc"),
        (["--out", "p.json", "--plot", "p.json"], "must end in .png"),
        (["--out", "notes.txt/p.json"], "cannot make the folder"),
    ],
)
def test_bad_outputs_are_refused_before_the_work(tmp_path, capsys, extra, match):
    (tmp_path / "folder").mkdir()
    (tmp_path / "folder.png").mkdir()
    (tmp_path / "notes.txt").write_text("mine")
    _fails(["plan", str(OBJECTS / "box.obj"), "--quiet", *extra], capsys, match)
    # Nothing was planned: no summary was printed, and no plan written.
    assert capsys.readouterr().out == ""
    assert not (tmp_path / "p.json").exists() and not (tmp_path / "same.png").exists()
    assert (tmp_path / "notes.txt").read_text() == "mine"


def test_foreign_files_need_force_and_ours_do_not(tmp_path, capsys):
    out, plot, html = tmp_path / "p.json", tmp_path / "e.png", tmp_path / "v.html"
    for p in (out, plot, html):
        p.write_bytes(b"\x89PNG\r\n\x1a\nnot ours" if p.suffix == ".png" else b"<html>meshcat, not ours")
    base = ["plan", str(OBJECTS / "box.obj"), "--quiet", "--out", str(out)]
    _fails(base, capsys, "exists and is not a drake-grasp plan")
    other = ["plan", str(OBJECTS / "box.obj"), "--quiet", "--out", str(tmp_path / "new.json")]
    _fails([*other, "--plot", str(plot)], capsys, "--plot")
    _fails([*other, "--html", str(html)], capsys, "not a drake-grasp page")
    assert plot.read_bytes().endswith(b"not ours") and html.read_bytes().endswith(b"not ours")
    assert main([*base, "--force", "--plot", str(plot), "--html", str(html)]) == 0
    assert is_ours(out, "plan") and is_ours(plot, "png") and is_ours(html, "html")
    assert main([*base, "--plot", str(plot), "--html", str(html)]) == 0  # ours: replaced freely


def test_plot_keeps_foreign_figures(tmp_path, capsys, bottle_plan):
    plan = bottle_plan.to_json(tmp_path / "b.json")
    figs = tmp_path / "figs"
    figs.mkdir()
    (figs / "sections.png").write_bytes(b"\x89PNG\r\n\x1a\nsomeone's figure")
    _fails(
        ["plot", str(plan), "--out", str(figs)], capsys, "sections.png exists and is not a drake-grasp figure"
    )
    assert (figs / "sections.png").read_bytes().endswith(b"someone's figure")
    assert not (figs / "candidates.png").exists()  # checked before any figure was made
    assert main(["plot", str(plan), "--out", str(figs), "--force"]) == 0
    assert all(is_ours(figs / n, "png") for n in ("sections.png", "candidates.png"))
    _fails(
        ["plot", str(plan), "--out", str(plan)], capsys, "is a file; plot writes its figures into a folder"
    )


def test_view_html_onto_an_existing_file(tmp_path, capsys, bottle_plan):
    plan = bottle_plan.to_json(tmp_path / "b.json")
    page = tmp_path / "page.html"
    page.write_text("<html>mine</html>")
    _fails(["view", str(plan), "--html", str(page)], capsys, "not a drake-grasp page; use --force")
    assert page.read_text() == "<html>mine</html>"
    _fails(["view", str(plan), "--html", str(plan), "--force"], capsys, "is an input of this run")
    mesh_link = tmp_path / "mesh.html"
    os.link(OBJECTS / "bottle.obj", mesh_link)
    _fails(["view", str(plan), "--html", str(mesh_link), "--force"], capsys, "is an input of this run")


def test_check_outputs_unit(tmp_path):
    a = tmp_path / "a.json"
    a.write_text("{}")
    os.link(a, tmp_path / "b.json")
    with pytest.raises(OutputError, match="are the same file"):
        check_outputs(
            [Output(a, "--out", "plan"), Output(tmp_path / "b.json", "--plot", "plan")], [], force=True
        )
    with pytest.raises(OutputError, match="is an input"):
        check_outputs([Output(tmp_path / "b.json", "--out", "plan")], [a], force=True)
    check_outputs([Output(tmp_path / "new.json", "--out", "plan")], [a, tmp_path / "missing"])


def test_atomic_write_keeps_the_old_file_when_writing_fails(tmp_path):
    target = tmp_path / "plan.json"
    target.write_text("old")

    def half(tmp):
        tmp.write_text("half a pl")
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError):
        atomic_write(target, half)
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["plan.json"]  # no temporary left
    write_text(target, "new")
    assert target.read_text() == "new"


def test_a_kill_mid_write_leaves_the_old_file(tmp_path):
    target = tmp_path / "plan.json"
    target.write_text(json.dumps({"generator": "drake-grasp", "v": "old"}))
    code = textwrap.dedent(
        f"""
        import os, signal
        from drake_grasp.outputs import atomic_write
        def write(tmp):
            tmp.write_text('{{"generator": "drake-gr')
            os.kill(os.getpid(), signal.SIGKILL)
        atomic_write({str(target)!r}, write)
        """
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True)
    assert res.returncode == -signal.SIGKILL
    assert json.loads(target.read_text())["v"] == "old"


def test_two_runs_at_once_leave_a_whole_plan(tmp_path):
    """Two processes writing the same plan: whichever renames last wins, and the file is
    whole at every moment a reader looks."""
    out = tmp_path / "p.json"
    args = [sys.executable, "-m", "drake_grasp.cli", "plan", str(OBJECTS / "box.obj"), "--no-motion",
            "--quiet", "--out", str(out)]  # fmt: skip
    procs = [subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE) for _ in range(2)]
    seen = 0
    while any(p.poll() is None for p in procs):
        if out.exists():
            data = json.loads(out.read_text())  # never a half-written file
            assert data["generator"] == "drake-grasp"
            seen += 1
    assert [p.wait() for p in procs] == [0, 0], [p.stderr.read() for p in procs]
    assert json.loads(out.read_text())["best_index"] is not None
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p.json"]
