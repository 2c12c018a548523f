"""The benchmark code runs (tiny sizes); its numbers are not asserted, its judgements are."""

from benchmarks import ik
from benchmarks.__main__ import goals


def test_ik_benchmark_judges_by_forward_kinematics():
    rows = ik.run(n=8, robots=["humanoid_right"], peers=False)
    by = {r["method"]: r for r in rows}
    assert by["drake-grasp (10 seeds)"]["success"] >= by["Drake, one seed"]["success"]
    assert by["drake-grasp (10 seeds)"]["success"] >= 0.75


def test_goal_table_reports_unmet_goals():
    results = {
        "ik": [
            {
                "robot": "r",
                "method": "drake-grasp (10 seeds)",
                "success": 0.99,
                "median_ms": 1.0,
                "p95_ms": 5.0,
            }
        ],
        "candidates": [{"object": "o", "default": True, "total_ms": 60.0}],
        "plans": [],
        "scaling": {"rows": []},
    }
    met = {g["goal"].split(":")[0]: g["met"] for g in goals(results)}
    assert met == {"IK r": "no", "candidates o (default settings) <= 50 ms": "no"}
