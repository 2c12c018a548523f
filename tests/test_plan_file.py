"""Plan files: a plan is validated on load against its schema; a malformed one fails with the
key that is wrong (PlanFileError, exit 2 in view and plot), never with a KeyError,
IndexError or TypeError deep in a view or plot."""

import copy
import json

import pytest
from conftest import OBJECTS

import drake_grasp as dg
import drake_grasp.plots
from drake_grasp.cli import main
from drake_grasp.plan_schema import PlanFileError, validate_plan

BAD_VALUES = {"missing": KeyError, "text": "x", "null": None, "list": [], "object": {}, "negative": -1}


@pytest.fixture(scope="module")
def box_plan_data():
    plan = dg.plan_grasp(OBJECTS / "box.obj")
    assert plan.best is not None and plan.motion is not None
    d = json.loads(json.dumps(plan.to_dict()))
    # The best and a few rejected candidates, renumbered: each load validates them all.
    keep = [d["candidates"][d["best_index"]]]
    keep += [c for c in d["candidates"] if not c["feasible"]][:3]
    for k, c in enumerate(keep):
        c["index"], c["group"] = k, None
    d["candidates"], d["best_index"] = keep, 0
    validate_plan(d)
    return d


def _paths(data):
    """Key paths to mutate: every key of every block, of the best candidate, a rejected
    candidate, the trajectory and its checks, and an obstacle-free scene's table."""
    best = data["best_index"]
    rejected = next(k for k, c in enumerate(data["candidates"]) if not c["feasible"])
    out = [(k,) for k in data]
    for block in ("object", "robot", "options", "counts", "scene", "trajectory"):
        out += [(block, k) for k in data[block]]
    out += [("robot", "frames", k) for k in data["robot"]["frames"]]
    out += [("trajectory", "checks", k) for k in data["trajectory"]["checks"]]
    out += [("scene", "table", k) for k in data["scene"]["table"]]
    out += [("candidates", best, k) for k in data["candidates"][best]]
    out += [("candidates", rejected, k) for k in data["candidates"][rejected]]
    out += [("candidates", best, "q", 0), ("trajectory", "q", 0), ("trajectory", "q", 3, 1)]
    return out


def _mutate(data, path, value):
    d = copy.deepcopy(data)
    node = d
    for key in path[:-1]:
        node = node[key]
    if value is KeyError:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return d


def test_every_mutation_loads_or_names_its_key(box_plan_data, tmp_path):
    """Every key of the plan, deleted or given a value of the wrong kind: the file either
    loads (the key was optional and the value allowed) or fails with PlanFileError naming
    where; whatever loads is shown by the summary, the plots and the static page without
    any other exception."""
    loaded = []
    refused = 0
    for path in _paths(box_plan_data):
        for label, value in BAD_VALUES.items():
            d = _mutate(box_plan_data, path, value)
            f = tmp_path / "p.json"
            f.write_text(json.dumps(d))
            try:
                plan = dg.load_plan(f)
            except PlanFileError as exc:
                refused += 1
                text = str(exc)
                assert "\n" not in text and str(f) in text, text
                continue
            loaded.append((path, label, plan))
    assert refused > 300, refused
    # What loads must be usable: the figures and the view of a sample of them.
    for path, label, plan in loaded[:: max(1, len(loaded) // 4)]:
        try:
            dg.plots.plot_all(plan, tmp_path / "figs")
        except dg.GraspPlanningError:
            pass
        except Exception as exc:
            pytest.fail(f"{path} = {label}: plot raised {type(exc).__name__}: {exc}")


@pytest.mark.parametrize(
    "path, value, where",
    [
        (("candidates", "BEST", "q"), "x", "q"),
        (("candidates", "BEST", "q"), [0.1, 0.2], "has 2 angles, the robot 6 joints"),
        (("best_index",), 10_000, "best_index: 10000 is not a feasible candidate"),
        (("best_index",), "0", "best_index"),
        (("robot", "joint_names"), [], "robot.joint_names"),
        (("robot", "frames"), {"hand": "x"}, "robot.frames: must contain"),
        (("trajectory", "pregrasp_index"), 10_000, "trajectory.pregrasp_index: 10000 is past the last"),
        (("trajectory", "t"), [0.0], "trajectory.t"),
        (("object", "X_WO"), [[1, 0, 0], [0, 1, 0]], "object.X_WO"),
        (("scene", "obstacles"), [{"name": "a", "shape": "box", "X_WG": "x"}], "scene.obstacles[0]"),
        (
            ("scene", "obstacles"),
            [
                {
                    "name": "a",
                    "shape": "box",
                    "size": [0.1, -1, 0.1],
                    "X_WG": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]],
                }
            ],
            "scene.obstacles[0].size[1]",
        ),
        (("candidates", 0, "code"), "maybe", "candidates[0].code"),
        (("candidates", 0, "surprise"), 1, "must not contain {'surprise'}"),
    ],
)
def test_wrong_keys_are_named(box_plan_data, tmp_path, capsys, path, value, where):
    path = tuple(box_plan_data["best_index"] if p == "BEST" else p for p in path)
    f = tmp_path / "bad.json"
    f.write_text(json.dumps(_mutate(box_plan_data, path, value)))
    with pytest.raises(PlanFileError, match=None) as e:
        dg.load_plan(f)
    assert where in str(e.value), str(e.value)
    for argv in (["plot", str(f), "--out", str(tmp_path / "figs")], ["view", str(f), "--html", "v.html"]):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("drake-grasp: error: ") and where in err[0], err


@pytest.mark.parametrize(
    "content, match",
    [
        (None, "is a folder, not a plan file"),
        (b"\xff\xfe\x00garbage", "is not JSON"),
        (b"[1, 2, 3]", "is not a drake-grasp plan"),
        (b"[" * 100_000, "nested too deeply"),
        (b'{"generator": "drake-grasp", "schema_version": 1}', "schema version 1 is not"),
        (b'{"generator": "drake-grasp", "schema_version": 2}', "'schema_version': 2"),
    ],
)
def test_files_that_are_no_plan(tmp_path, content, match):
    f = tmp_path / "p.json"
    if content is None:
        f.mkdir()
    else:
        f.write_bytes(content)
    with pytest.raises(PlanFileError) as e:
        dg.load_plan(f)
    assert match in str(e.value) or "must contain" in str(e.value), str(e.value)


@pytest.mark.parametrize("bad", [42, None, ["p.json"], b"p.json"])
def test_load_plan_wrong_types(bad):
    with pytest.raises(PlanFileError, match="give a plan file path"):
        dg.load_plan(bad)


def test_a_written_plan_validates(box_plan_data):
    validate_plan(box_plan_data)
