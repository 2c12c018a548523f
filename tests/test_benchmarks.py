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


def _scaling(times):
    rows = []
    for n, t in times:
        rows.append(
            {
                "candidates": n,
                "serial_s": t,
                "parallel_s": t / 1.8,
                "workers": 2,
                "speedup": 1.8,
                "ms_per_candidate": 1000 * t / n,
                "identical": True,
            }
        )
    return {"ik": [], "candidates": [], "plans": [], "scaling": {"rows": rows}}


def test_linear_goal_is_judged_by_a_fit_with_a_fixed_part():
    linear = goals(_scaling([(25, 0.3 + 0.025 * 6), (100, 0.3 + 0.6), (322, 0.3 + 0.322 * 6)]))
    quadratic = goals(_scaling([(25, 0.3), (100, 0.3 + 0.2), (200, 1.1), (322, 2.9)]))
    judge = {g["goal"].split(" (")[0]: g for g in linear}
    assert judge["plan time linear in the number of candidates"]["met"] == "yes"
    assert "0.30 s + 6.00 ms x N" in judge["plan time linear in the number of candidates"]["measured"]
    judge = {g["goal"].split(" (")[0]: g for g in quadratic}
    assert judge["plan time linear in the number of candidates"]["met"] == "no"
    assert judge["parallel >= 1.7x faster for >= 100 candidates"]["met"] == "yes"
