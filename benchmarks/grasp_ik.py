"""The grasp IK, closed-form branches against the SNOPT program, on every shipped object with
every shipped robot and on every shipped scene: best score, feasible candidates, the IK's
time per candidate (the hand check and the solve of each planned couple) and its work per
candidate (verifications, closed-form batches, SNOPT solves: counts that do not drift with
the machine), and the bottle grasp after the first plan of a process.

``python -m benchmarks.grasp_ik [--quick] [--robots NAME ...]`` prints the table and writes
``out/bench/grasp_ik.json``. The methods take turns case by case, so that the machine's
drift hits both alike.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

import drake_grasp as dg
from drake_grasp import ik as ik_module
from drake_grasp.evaluate import EVALUATOR
from drake_grasp.paths import MODELS_DIR

from .common import table

ROBOTS = ("humanoid_right", "humanoid_left", "humanoid7_right", "ur5e", "ur5_pinch", "panda")
OBJECTS = ("bottle", "box", "ball", "mug")
METHODS = {
    "SNOPT": dg.IKOptions(closed_form=False),
    "closed form": dg.IKOptions(),
    "closed form, no polish": dg.IKOptions(polish=False),
}
SAME = 1e-4  # best scores this close are the same (solver precision: 0.01 deg of elevation)
OUT = Path(__file__).resolve().parent.parent / "out" / "bench"


class Timer:
    """Wall time and work of each GraspIK.sweep + GraspIK.solve pair, per planned couple."""

    def __init__(self):
        self.rows = []
        self._sweep_s = 0.0

    def __enter__(self):
        self._sweep, self._solve = ik_module.GraspIK.sweep, ik_module.GraspIK.solve
        timer = self

        def sweep(gik, g, y):
            t = time.perf_counter()
            out = timer._sweep(gik, g, y)
            timer._sweep_s = time.perf_counter() - t
            if not out.arcs:
                timer.rows.append({"s": timer._sweep_s, "fk": 0, "batches": 0, "snopt": 0})
            return out

        def solve(gik, g, y, **kw):
            t = time.perf_counter()
            sol = timer._solve(gik, g, y, **kw)
            timer.rows.append(
                {
                    "s": timer._sweep_s + time.perf_counter() - t,
                    "fk": sol.fk_evaluations,
                    "batches": sol.closed_form_batches,
                    "snopt": sol.solves,
                }
            )
            return sol

        ik_module.GraspIK.sweep, ik_module.GraspIK.solve = sweep, solve
        return self

    def __exit__(self, *exc):
        ik_module.GraspIK.sweep, ik_module.GraspIK.solve = self._sweep, self._solve


def plan(case: tuple, ik: dg.IKOptions):
    robot, obj, scene = case
    o = dg.PlanOptions(plan_motion=False, ik=ik)
    if scene:
        return dg.plan_scene(MODELS_DIR / "scenes" / scene, options=o)
    return dg.plan_grasp(MODELS_DIR / "objects" / f"{obj}.obj", robot=robot, options=o)


def run_case(case: tuple, methods: dict) -> list:
    rows = []
    for name, ik in methods.items():
        EVALUATOR._idle = None  # each case builds its station, as a command-line run does
        with Timer() as timer:
            try:
                p = plan(case, ik)
            except dg.GraspPlanningError as exc:
                rows.append({"case": case, "method": name, "error": str(exc)})
                continue
        t = timer.rows
        n = max(len(t), 1)
        rows.append(
            {
                "robot": p.robot["name"],
                "case": case[2] or case[1],
                "method": name,
                "couples": len(t),
                "feasible": p.counts["feasible"],
                "best": p.best_index,
                "best_score": None if p.best is None else p.best.score,
                "ik_ms_median": 1000 * float(np.median([r["s"] for r in t])) if t else None,
                "ik_ms_mean": 1000 * float(np.mean([r["s"] for r in t])) if t else None,
                "verifications": sum(r["fk"] for r in t) / n,
                "batches": sum(r["batches"] for r in t) / n,
                "snopt": sum(r["snopt"] for r in t) / n,
                "ik_s": p.timings_s["ik"],
            }
        )
    ref = next((r for r in rows if r.get("method") == "SNOPT" and "error" not in r), None)
    for r in rows:
        if ref is None or "error" in r or r is ref:
            continue
        a, b = ref["best_score"], r["best_score"]
        if b is None:
            r["vs_snopt"] = "none" if a is None else "WORSE (none)"
        elif a is None:
            r["vs_snopt"] = "better (SNOPT none)"
        else:
            r["vs_snopt"] = "same" if abs(b - a) <= SAME else ("better" if b < a else "WORSE")
    return rows


def bottle_after_first(methods: dict, repeat: int = 5) -> list:
    """The bottle grasp (no motion) in a process that has planned it once: median of runs."""
    out = []
    for name, ik in methods.items():
        o = dg.PlanOptions(plan_motion=False, ik=ik)
        path = MODELS_DIR / "objects" / "bottle.obj"
        dg.plan_grasp(path, options=o)
        times, stages = [], []
        for _ in range(repeat):
            t = time.perf_counter()
            p = dg.plan_grasp(path, options=o)
            times.append(time.perf_counter() - t)
            stages.append(p.timings_s)
        k = int(np.argsort(times)[len(times) // 2])
        out.append({"method": name, "grasp_s": times[k], **{f"{s}_s": v for s, v in stages[k].items()}})
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.grasp_ik", description=__doc__)
    ap.add_argument("--quick", action="store_true", help="the humanoid and the bottle only")
    ap.add_argument("--robots", nargs="+", default=list(ROBOTS))
    a = ap.parse_args(argv)
    robots, objects = (("humanoid_right",), ("bottle",)) if a.quick else (a.robots, OBJECTS)
    cases = [(r, o, None) for r in robots for o in objects]
    if not a.quick:
        cases += [(None, None, p.name) for p in sorted((MODELS_DIR / "scenes").glob("*.yaml"))]
    dg.plan_grasp(MODELS_DIR / "objects" / "box.obj")  # warm up: solver libraries, Embree
    rows = []
    for case in cases:
        rows += run_case(case, METHODS)
        print(f"  {case[0] or ''} {case[1] or case[2]}", flush=True)
    first = bottle_after_first(METHODS, repeat=3 if a.quick else 5)
    cols = ["robot", "case", "method", "couples", "feasible", "best", "best_score", "vs_snopt"]
    cols += ["ik_ms_median", "verifications", "batches", "snopt"]
    print(table([r for r in rows if "error" not in r], cols))
    print()
    print(table(first, ["method", "grasp_s", "shape_s", "couples_s", "ik_s", "total_s"]))
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "grasp_ik.json").write_text(json.dumps({"rows": rows, "bottle": first}, indent=1, default=str))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
