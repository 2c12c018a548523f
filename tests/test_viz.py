import subprocess
import sys
import time

import pytest
from conftest import OBJECTS, REPO

import drake_grasp as dg
from drake_grasp.cli import main
from drake_grasp.viz import ROOT, show_plan


@pytest.fixture(scope="module")
def plan_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("viz") / "box.plan.json"
    dg.plan_grasp(OBJECTS / "box.obj").to_json(path)
    return path


def test_view_draws_every_part(plan_file):
    plan = dg.load_plan(plan_file)
    view = show_plan(plan)
    mc = view.meshcat
    for part in ("table", "object", "voxels", "rays", "couples/best", "couples/rejected"):
        assert mc.HasPath(f"{ROOT}/{part}"), part
    assert any(mc.HasPath(f"{ROOT}/couples/feasible/{c.index}") for c in plan.feasible)
    assert view.url.startswith("http://")
    with pytest.raises(dg.OptionsError, match=r"section must be in \[0, 17\]"):
        view.draw_rays(99)


def test_cli_view_html_and_plot(plan_file, tmp_path, capsys):
    html = tmp_path / "box.html"
    assert main(["view", str(plan_file), "--html", str(html), "--section", "9"]) == 0
    assert html.stat().st_size > 100_000 and b"meshcat" in html.read_bytes()[:100_000].lower()
    assert main(["plot", str(plan_file), "--out", str(tmp_path / "figs")]) == 0
    pngs = sorted(p.name for p in (tmp_path / "figs").glob("*.png"))
    assert pngs == ["candidates.png", "elbow_response.png", "sections.png"]
    for p in (tmp_path / "figs").glob("*.png"):
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    capsys.readouterr()


def test_plan_writes_html_and_a_default_plan(tmp_path, capsys):
    html = tmp_path / "p.html"
    code = main(["plan", str(OBJECTS / "box.obj"), "--no-motion", "--html", str(html), "--quiet"])
    assert code == 0 and html.is_file()
    out = capsys.readouterr().out
    assert f"wrote    {html}" in out and "wrote    box.plan.json" in out
    assert dg.load_plan(tmp_path / "box.plan.json").best is not None


def test_live_view_prints_its_url(plan_file):
    exe = REPO / ".venv" / "bin" / "drake-grasp"
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "drake_grasp.cli"]
    proc = subprocess.Popen(
        [*cmd, "view", str(plan_file)], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True
    )
    try:
        deadline = time.time() + 120
        line = ""
        while time.time() < deadline:
            line = proc.stdout.readline()
            if line.startswith("meshcat") or not line:
                break
        assert line.startswith("meshcat  http://localhost:"), line
        assert proc.poll() is None  # still serving
    finally:
        proc.terminate()
        proc.wait(timeout=30)
