"""Proving infeasible: every couple the fast search declared infeasible searched again as the
reference does (``--prove-infeasible``), so that the plan's every "infeasible" rests on the
reference's own search; the plan says which search each answer rests on."""

import json
import re
import subprocess
import sys

import pytest
from conftest import OBJECTS, REPO, pads_hold, tilted_robot

import drake_grasp as dg
from drake_grasp.batch import verifier
from drake_grasp.candidates import Code
from drake_grasp.cli import main


def test_the_command_line_proves_and_the_plan_says_so(tmp_path):
    out = tmp_path / "bottle.plan.json"
    args = [
        "plan",
        str(OBJECTS / "bottle.obj"),
        "--no-motion",
        "--quiet",
        "--prove-infeasible",
        "--out",
        str(out),
    ]
    assert main(args) == 0
    raw = json.loads(out.read_text())
    assert raw["options"]["prove_infeasible"] is True
    plan = dg.load_plan(out)
    planned = [c for c in plan.candidates if c.code in Code.NO_IK]
    assert planned, "the bottle has couples the fast grid finds no posture for"
    assert all(c.search == "reference" for c in planned)
    assert all("every 1 deg" in c.reason or "1 deg apart" in c.reason for c in planned), [
        c.reason for c in planned
    ][:3]
    assert all(c.search in ("fast", "reference") for c in plan.feasible)
    (note,) = [n for n in plan.notes if n.startswith("proved:")]
    declared, found, other = map(
        int,
        re.search(
            r"the (\d+) couples .*; (\d+) found .*; the other (\d+) are infeasible there too", note
        ).groups(),
    )
    assert other == len(planned) and declared == found + other
    # An open table, and the best's score all criteria known before the IK: no closer look.
    assert sum(c.search == "reference" for c in plan.feasible) == found
    for c in plan.feasible:
        assert not pads_hold(plan, c)
    checker = verifier()
    if checker is not None:
        run = subprocess.run(
            [sys.executable, str(checker), str(out), "--repo", str(REPO)], capture_output=True, text=True
        )
        assert run.returncode == 0, run.stdout + run.stderr


def test_an_arm_without_a_closed_form_is_refused(tmp_path):
    with pytest.raises(
        dg.OptionsError, match=r"prove_infeasible needs an arm with a closed form.*--exhaustive"
    ):
        dg.plan_grasp(
            OBJECTS / "bottle.obj",
            robot=tilted_robot(tmp_path),
            options=dg.PlanOptions(plan_motion=False, prove_infeasible=True),
        )


def test_a_plan_from_before_the_search_field_loads(tmp_path):
    plan = dg.plan_grasp(OBJECTS / "box.obj", options=dg.PlanOptions(plan_motion=False))
    path = tmp_path / "box.plan.json"
    plan.to_json(path)
    raw = json.loads(path.read_text())
    for c in raw["candidates"]:
        c.pop("search")
    path.write_text(json.dumps(raw))
    back = dg.load_plan(path)
    assert back.best_index == plan.best_index and all(c.search is None for c in back.candidates)
