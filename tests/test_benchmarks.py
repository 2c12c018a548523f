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


def _scaling(per_candidate_ms):
    rows = [
        {
            "candidates": n,
            "serial_s": 0.1 + ms * n / 1000,
            "parallel_s": (0.1 + ms * n / 1000) / 1.8,
            "workers": 2,
            "speedup": 1.8,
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
    assert falling["parallel >= 1.7x faster for >= 100 candidates"] == "yes"
    growing = judged([(25, 5.0), (100, 5.5), (321, 6.0)])  # superlinear: each costs more
    assert growing["plan time at most linear in the number of candidates"] == "no"
