"""Whole plans, time per stage, for every shipped object and scene; and the scaling of plan
time with the number of candidates, and whether two runs give identical answers."""

from __future__ import annotations

import json
import time

import drake_grasp as dg
from drake_grasp.paths import MODELS_DIR

from .common import SolveCount

STAGES = ("shape", "contacts", "couples", "setup", "ik", "ranking", "motion", "total")


def _median_plan(make, repeat: int):
    """The plan whose total time is the median of ``repeat`` runs (this VM's timing is noisy),
    each building its station anew, as one command-line run does; and its SNOPT solves."""
    from drake_grasp.evaluate import EVALUATOR

    count = SolveCount()

    def cold():
        EVALUATOR._idle = None  # the kept station: each run builds its own
        with count.counting():
            plan = make()
        return plan, count.solves

    plans = sorted((cold() for _ in range(repeat)), key=lambda p: p[0].timings_s["total"])
    return plans[len(plans) // 2]


def run_plans(repeat: int = 5, probe=None) -> list:
    dg.plan_grasp(MODELS_DIR / "objects" / "box.obj")  # warm up: solver libraries, Embree
    rows = []
    cases = [(f"objects/{n}.obj", None) for n in ("bottle", "box", "ball", "mug")]
    cases += [(None, p.name) for p in sorted((MODELS_DIR / "scenes").glob("*.yaml"))]
    for obj, scene in cases:
        at = probe.read(f"plan {scene or obj}") if probe else None
        for motion in (False, True):
            o = dg.PlanOptions(plan_motion=motion)
            if scene:
                plan, solves = _median_plan(
                    lambda s=scene, o=o: dg.plan_scene(MODELS_DIR / "scenes" / s, options=o), repeat
                )
            else:
                plan, solves = _median_plan(
                    lambda p=obj, o=o: dg.plan_grasp(MODELS_DIR / p, options=o), repeat
                )
            row = {
                "case": scene or obj,
                "motion": motion,
                "fitting": plan.counts["fitting"],
                "feasible": plan.counts["feasible"],
                "ik_solves": solves,
                "solves_per_candidate": solves / max(plan.counts["fitting"], 1),
                "probe": at,
            }
            row.update({f"{s}_s": plan.timings_s.get(s) for s in STAGES})
            rows.append(row)
            print(
                f"  plan {row['case']:<28} motion={motion!s:<5} total {plan.timings_s['total']:.2f} s",
                flush=True,
            )
    return rows


def _fingerprint(plan) -> str:
    return json.dumps([c.to_dict() for c in plan.candidates], sort_keys=True)


def run_scaling(counts=(25, 50, 100, 200, 321), repeat: int = 5, probe=None) -> dict:
    """Plan time against the number of axis groups planned (N of the ball's, spread
    evenly), median of ``repeat``; and whether two runs give identical answers."""
    path = MODELS_DIR / "objects" / "ball.obj"
    rows = []
    for n in counts:
        at = probe.read(f"scaling {n}") if probe else None
        runs, prints, ik = [], set(), []
        count = SolveCount()
        for _ in range(repeat):
            t = time.perf_counter()
            with count.counting():
                plan = dg.plan_grasp(path, options=dg.PlanOptions(plan_motion=False, max_candidates=n))
            runs.append(time.perf_counter() - t)
            solves = count.solves
            prints.add(_fingerprint(plan))
            ik.append(plan.timings_s["ik"])
        rows.append(
            {
                "candidates": n,
                "plan_s": sorted(runs)[len(runs) // 2],
                "ik_ms_per_candidate": 1000 * sorted(ik)[len(ik) // 2] / n,
                "solves_per_candidate": solves / n,
                "identical": len(prints) == 1,
                "probe": at,
            }
        )
        print(f"  scaling {n:>4} candidates: {rows[-1]['plan_s']:.2f} s", flush=True)
    return {"rows": rows}
