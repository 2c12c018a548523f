"""The exported HTML replay, opened in headless Chromium with no network, shows the scene.

An empty meshcat page already draws a grid and a gradient, so the screenshot of the plan is
compared with one of an empty page from the same camera: the robot's orange and the object's
red must be there. Screenshots are kept in out/test-artifacts/.
"""

import shutil
import subprocess

import numpy as np
import pytest
from conftest import REPO
from pydrake.geometry import Meshcat

import drake_grasp as dg
from drake_grasp.viz import CAMERA, show_plan

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
ARTIFACTS = REPO / "out" / "test-artifacts"

pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (tools/ensure-chromium)")


def screenshot(html, png, profile):
    cmd = [
        CHROMIUM,
        "--headless=new",
        "--no-sandbox",
        "--use-angle=swiftshader",
        "--enable-unsafe-swiftshader",
        "--ignore-gpu-blocklist",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--disable-quic",
        "--proxy-server=127.0.0.1:9",
        "--host-resolver-rules=MAP * ~NOTFOUND",
        f"--user-data-dir={profile}",
        "--window-size=1280,800",
        "--virtual-time-budget=15000",
        f"--screenshot={png}",
        html.as_uri(),
    ]
    subprocess.run(cmd, check=True, capture_output=True, timeout=180)
    from PIL import Image

    return np.asarray(Image.open(png).convert("RGB")).astype(int)


def _orange(img):
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return (r > 150) & (g > 80) & (g < 200) & (b < 120) & (r - g > 40) & (g - b > 30)


def _red(img):
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return (r > 110) & (g < 70) & (b < 70)


def test_html_replay_draws_the_robot_and_the_object(tmp_path):
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    plan = dg.plan_grasp(REPO / "models" / "objects" / "bottle.obj")
    view = show_plan(plan)
    html = view.static_html(tmp_path / "plan.html")
    assert html.stat().st_size > 100_000

    empty = Meshcat()
    empty.SetCameraPose(*CAMERA)
    empty_html = tmp_path / "empty.html"
    empty_html.write_text(empty.StaticHtml())

    shot = screenshot(html, ARTIFACTS / "plan.png", tmp_path / "profile1")
    blank = screenshot(empty_html, ARTIFACTS / "empty.png", tmp_path / "profile2")
    assert shot.shape == blank.shape
    changed = (np.abs(shot - blank).sum(axis=-1) > 60).mean()
    assert changed > 0.05, f"only {changed:.1%} of the pixels differ from an empty page"
    # The empty page's axes triad has a few orange and red pixels: count only new ones.
    arm = _orange(shot) & ~_orange(blank)
    bottle = _red(shot) & ~_red(blank)
    assert arm.sum() > 2000, f"{arm.sum()} arm pixels"
    assert bottle.sum() > 300, f"{bottle.sum()} bottle pixels"
