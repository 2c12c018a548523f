"""The benchmark code runs (tiny sizes); its numbers are not asserted, its judgements are."""

import json

from benchmarks import ik
from benchmarks.__main__ import goals


def test_ik_benchmark_judges_by_forward_kinematics():
    rows = ik.run(n=8, robots=["humanoid_right"], peers=False, seeds=(0, 1))
    by = {r["method"]: r for r in rows}
    assert set(by) == {"drake-grasp", "drake-grasp, numeric only", "SNOPT alone"}
    for r in rows:
        assert r["success"] >= 0.75 and r["targets"] == 8
        assert r["fk_per_target"] >= 1  # every answer is checked by forward kinematics
    assert by["SNOPT alone"]["snopt_per_target"] >= 1
    assert by["drake-grasp"]["note"] == "closed form: spherical shoulder"


def test_missing_peers_skip_cleanly(monkeypatch):
    import sys

    for module in ("trac_ik", "ikpy", "ikpy.chain", "pybullet"):
        monkeypatch.setitem(sys.modules, module, None)  # import fails as if not installed
    rows = ik.run(n=3, robots=["ur5e"], peers=True, seeds=(0,))
    peers = {r["method"]: r for r in rows if r["method"] in ("TRAC-IK", "ikpy", "pybullet")}
    assert set(peers) == {"TRAC-IK", "ikpy", "pybullet"}
    for r in peers.values():
        assert "not installed" in r["note"] and "success" not in r


def _ik_row(method, success, median, p95):
    return {"robot": "r", "method": method, "success": success, "median_ms": median, "p95_ms": p95}


def test_goal_table_reports_unmet_goals():
    results = {
        "ik": [_ik_row("drake-grasp", 0.99, 1.0, 5.0), _ik_row("drake-grasp, numeric only", 0.998, 2.0, 9.0)],
        "candidates": [{"object": "o", "default": True, "total_ms": 60.0}],
        "plans": [],
        "scaling": {"rows": []},
    }
    met = {g["goal"].split(":")[0]: g["met"] for g in goals(results)}
    assert met == {"IK r": "no", "IK r, numeric only (closed form off)": "no",
                   "candidates o (default settings) <= 50 ms": "no"}  # fmt: skip


def test_ik_goals_are_ratios_to_tracik():
    def judged(ours, peer):
        rows = [_ik_row("drake-grasp", *ours), _ik_row("TRAC-IK", *peer)]
        (goal,) = [g for g in goals({"ik": rows, "candidates": [], "plans": [], "scaling": {"rows": []}})]
        return goal["met"]

    assert judged((1.0, 0.1, 0.2), (0.995, 0.3, 0.8)) == "yes"
    assert judged((0.998, 0.1, 0.2), (0.995, 0.3, 0.8)) == "no"  # below 99.9 %
    assert judged((0.9995, 0.1, 0.2), (1.0, 0.3, 0.8)) == "no"  # below TRAC-IK's success
    assert judged((1.0, 0.31, 0.2), (1.0, 0.3, 0.8)) == "no"  # slower median
    assert judged((1.0, 0.1, 0.9), (1.0, 0.3, 0.8)) == "no"  # slower p95


def _scaling(per_candidate_ms):
    rows = [
        {
            "candidates": n,
            "plan_s": 0.1 + ms * n / 1000,
            "ik_ms_per_candidate": ms,
            "identical": True,
        }
        for n, ms in per_candidate_ms
    ]
    return {"ik": [], "candidates": [], "plans": [], "scaling": {"rows": rows}}


def test_scaling_goals():
    def judged(rows):
        return {g["goal"].split(" (")[0]: g["met"] for g in goals(_scaling(rows))}

    falling = judged([(25, 7.0), (100, 6.5), (321, 5.0)])
    assert falling["plan time at most linear in the number of candidates"] == "yes"
    growing = judged([(25, 5.0), (100, 5.5), (321, 6.0)])  # superlinear: each costs more
    assert growing["plan time at most linear in the number of candidates"] == "no"


def _batch(speedup, overhead_ms, task_ms=800.0, same=True):
    rows = [
        {"rows": 100, "wall_s": w, "plans_per_min": 6000 / w, "identical": same}
        for w in (100.0, 100.0, 100.0 / speedup)
    ]
    return {"rows": rows, "speedup_2_vs_1": speedup, "overhead_s": overhead_ms / 1000,
            "mean_task_s": task_ms / 1000}  # fmt: skip


def test_batch_goals():
    from benchmarks import batch

    def met(res):
        return [g["met"] for g in batch.goal_rows(res)]

    assert met(_batch(1.85, 20.0)) == ["yes", "yes", "yes"]
    assert met(_batch(1.7, 20.0)) == ["no", "yes", "yes"]
    assert met(_batch(1.9, 48.0)) == ["yes", "no", "yes"]  # 6 % of an 800 ms row
    assert met(_batch(1.9, 20.0, same=False)) == ["yes", "yes", "no"]


def test_hostile_runner_judges_cases(tmp_path):
    """The reliability benchmark's judge: a case that holds, and ones that must not."""
    from benchmarks.hostile import run_case
    from benchmarks.hostile_cases import API, FILES, Case, files_cases

    first = files_cases()[0]  # --force --out onto the scene's own target mesh
    (tmp_path / "a").mkdir()
    done = run_case(first, tmp_path / "a", {})
    assert done["held"] and "is an input of this run" in done["outcome"], done
    assert done["exit"] == 2 and done["wall_s"] > 0 and done["peak_bytes"] > 0
    wrong = Case(FILES, "expects a refusal that does not come", ("robots",), expect=(2,))
    (tmp_path / "b").mkdir()
    done = run_case(wrong, tmp_path / "b", {})
    assert not done["held"] and "exit 0, not (2,)" in done["outcome"]
    assert run_case(Case(API, "a plain error", call=lambda: int("x")), tmp_path, {})["held"] is False
    fresh = Case(FILES, "in a process of its own", ("robots",), expect=(0,), fresh=True)
    (tmp_path / "c").mkdir()
    done = run_case(fresh, tmp_path / "c", {})
    assert done["held"] and done["exit"] == 0 and done["peak_bytes"] > 50 * 2**20  # a Python with Drake


def test_the_bounds_goals_judge_time_memory_exits_and_the_checker():
    from benchmarks.common import bound_goals

    def plan(case, exit=0, s=1.0, gb=0.5, faces=1000, checked="verified"):
        return {
            "case": case,
            "exit": exit,
            "wall_s": s,
            "peak_bytes": gb * 2**30,
            "faces": faces,
            "checked": checked,
        }

    good = [plan("a"), plan("b", exit=2, checked=None), plan("big", s=100.0, gb=3.0, faces=10**6)]
    assert [g["met"] for g in bound_goals(good, "x")] == ["yes", "yes", "yes", "yes"]
    each = [(plan("slow", s=61.0), 0), (plan("fat", gb=2.1), 0), (plan("huge", gb=4.1, faces=10**6), 1),
            (plan("killed", exit=-9, checked=None), 2), (plan("wrong", checked="FAIL: x"), 3)]  # fmt: skip
    for bad, which in each:
        met = [g["met"] for g in bound_goals([*good, bad], "x")]
        assert met[which] == "no" and met.count("no") == 1, (bad["case"], met)


def test_a_lower_score_before_whose_posture_todays_checks_reject_is_not_a_loss():
    """The baseline's best in front of the post scored lower, with a palm that cannot back off
    past the post (a check added since): the benchmark says so instead of counting a loss."""
    import drake_grasp as dg
    from benchmarks import grasp_ik

    was = grasp_ik.baseline()["closed form"]["humanoid_right post_blocks_front.yaml"]
    plan = grasp_ik.plan(("humanoid_right", None, "post_blocks_front.yaml"), dg.IKOptions())
    why = grasp_ik.rejected_today(was)
    assert why is not None and "cannot back off" in why
    best = plan.best
    now = {"q": best.q, "grasp_center": best.grasp_center, "closing_axis": best.closing_axis}
    assert grasp_ik.rejected_today(now) is None  # today's own answer passes the same check


def test_the_grasp_ik_timer_counts_every_couple_of_the_fast_grid():
    """One row per couple the search solves on the fast grid: with no fine search (budget
    0), the rows' closed-form batches are the plan's own."""
    import dataclasses

    import drake_grasp as dg
    from benchmarks import grasp_ik
    from drake_grasp.evaluate import EVALUATOR
    from drake_grasp.paths import MODELS_DIR

    o = dataclasses.replace(dg.PlanOptions(plan_motion=False), budget=0)
    EVALUATOR._idle = None
    with grasp_ik.Timer() as timer:
        plan = dg.plan_grasp(MODELS_DIR / "objects" / "box.obj", robot="ur5_pinch", options=o)
    solver = EVALUATOR._idle[3]
    assert len(timer.rows) == plan.search["expanded"]["grid"]  # each couple searched on the grid
    assert sum(r["batches"] for r in timer.rows) == solver.counts["batches"]
    assert all(r["wall"] > 0 for r in timer.rows)


def test_a_reference_slice_keeps_the_rest_of_the_table(tmp_path, monkeypatch):
    # An --only slice replaces its own cases' rows and keeps the others, in the cases' order,
    # each row with the commit it was measured at.
    from benchmarks import common, reference

    path = tmp_path / "reference.json"
    monkeypatch.setattr(common, "commit", lambda: "aaaaaaa")
    rows = [{"robot": "humanoid_right", "case": c, "fast_score": 1.0} for c in ("mug", "bottle", "box")]
    reference.keep(path, rows)
    monkeypatch.setattr(common, "commit", lambda: "bbbbbbb")
    kept = reference.keep(path, [{"robot": "humanoid_right", "case": "box", "fast_score": 0.5}])
    assert kept == json.loads(path.read_text())
    assert [(r["case"], r["fast_score"], r["commit"]) for r in kept] == [
        ("bottle", 1.0, "aaaaaaa"),
        ("box", 0.5, "bbbbbbb"),
        ("mug", 1.0, "aaaaaaa"),
    ]
