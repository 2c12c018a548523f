"""The grasp IK on every shipped object with every shipped robot and on every shipped scene:
best score against the answers before the closed-form refinement (``grasp_ik_baseline.json``,
with the posture then best: a lower score before whose posture today's verification rejects
is reported as such, not as a loss), feasible candidates, the IK's time per candidate (the
hand check and the solve of each planned couple, wall clock and CPU) and its work per
candidate: counts that do not drift with the machine (closed-form batches and the hand poses
they solved, distance queries of the arm and of the hand alone,
verifications, SNOPT solves); and the bottle grasp after the first plan of a process.

``python -m benchmarks.grasp_ik [--quick] [--robots NAME ...] [--snopt]`` prints the table and
writes ``out/bench/grasp_ik.json``; ``--snopt`` also plans each case with the SNOPT program
alone (closed form off), case by case in turn with the default.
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
METHODS = {"closed form": dg.IKOptions(), "SNOPT": dg.IKOptions(closed_form=False)}
SAME = 1e-4  # best scores this close are the same (solver precision: 0.01 deg of elevation)
BASELINE = Path(__file__).resolve().parent / "grasp_ik_baseline.json"
OUT = Path(__file__).resolve().parent.parent / "out" / "bench"
WORK = ("batches", "poses", "distance_queries", "hand_queries", "verifications", "snopt")


class Timer:
    """Wall and CPU time and the work of each GraspIK.sweep + GraspIK.solve pair, per
    couple the search solves on the fast grid (a couple whose hand is blocked everywhere:
    its sweep alone)."""

    def __init__(self):
        self.rows = []
        self._open = None

    def __enter__(self):
        self._sweep, self._solve = ik_module.GraspIK.sweep, ik_module.GraspIK.solve
        timer = self

        def sweep(gik, g, y):
            before = dict(gik.counts)
            t, c = time.perf_counter(), time.process_time()
            out = timer._sweep(gik, g, y)
            timer._open = (time.perf_counter() - t, time.process_time() - c, before)
            if not out.arcs:
                timer._close(gik, 0.0, 0.0, False)
            return out

        def solve(gik, g, y, **kw):
            t, c = time.perf_counter(), time.process_time()
            sol = timer._solve(gik, g, y, **kw)
            timer._close(gik, time.perf_counter() - t, time.process_time() - c, sol.feasible)
            return sol

        ik_module.GraspIK.sweep, ik_module.GraspIK.solve = sweep, solve
        return self

    def _close(self, gik, wall, cpu, feasible) -> None:
        w, c, before = self._open or (0.0, 0.0, dict(gik.counts))
        row = {"wall": w + wall, "cpu": c + cpu, "feasible": feasible}
        row.update({k: gik.counts[k] - before.get(k, 0) for k in WORK})
        self.rows.append(row)
        self._open = None

    def __exit__(self, *exc):
        ik_module.GraspIK.sweep, ik_module.GraspIK.solve = self._sweep, self._solve


def plan(case: tuple, ik: dg.IKOptions):
    robot, obj, scene = case
    # Every robot at the default margin, the Panda too (its command-line plans take 5 mm for
    # the motion, README): the baseline was measured so, and its answers compare only alike.
    o = dg.PlanOptions(plan_motion=False, ik=ik)
    if scene:
        return dg.plan_scene(MODELS_DIR / "scenes" / scene, options=o)
    return dg.plan_grasp(MODELS_DIR / "objects" / f"{obj}.obj", robot=robot, options=o)


def baseline() -> dict:
    return json.loads(BASELINE.read_text()) if BASELINE.is_file() else {}


def run_case(case: tuple, methods: dict, before: dict) -> list:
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
        key = f"{p.robot['name']} {case[2] or case[1]}"
        was = before.get(name, {}).get(key, {})
        row = {
            "robot": p.robot["name"],
            "case": case[2] or case[1],
            "method": name,
            "couples": len(t),
            "feasible": p.counts["feasible"],
            "best": p.best_index,
            "best_score": None if p.best is None else p.best.score,
            "before": was.get("best_score"),
            "ik_ms_median": 1000 * float(np.median([r["wall"] for r in t])) if t else None,
            "ik_ms_mean": 1000 * float(np.mean([r["wall"] for r in t])) if t else None,
            "cpu_ms_median": 1000 * float(np.median([r["cpu"] for r in t])) if t else None,
            "ik_s": p.timings_s["ik"],
        }
        row.update({k: sum(r[k] for r in t) / n for k in WORK})
        row["vs_before"] = verdict(row["best_score"], row["before"], known=bool(was))
        if row["vs_before"] == "WORSE" and (why := rejected_today(was)):
            row["vs_before"] = f"before rejected: {why}"
        rows.append(row)
    return rows


def rejected_today(was: dict) -> str | None:
    """Why today's verification rejects the posture recorded as the best before (``q`` of
    the couple ``grasp_center``, ``closing_axis``), on the station of the plan just made;
    None when it passes or none was recorded. An answer the checks added since reject is not
    one today's planner should match."""
    if "q" not in was:
        return None
    station, solver = EVALUATOR._idle[2:4]
    check = solver.verify(station.q_full(np.asarray(was["q"], float)), np.asarray(was["grasp_center"], float),
                          np.asarray(was["closing_axis"], float))  # fmt: skip
    return None if check.ok else check.reason


def verdict(score, before, *, known: bool = True) -> str:
    """The best score against the one before: same (to ``SAME``), better or WORSE."""
    if not known:
        return "-"
    if score is None:
        return "same" if before is None else "WORSE (none)"
    if before is None:
        return "better (none before)"
    if abs(score - before) <= SAME * max(1.0, abs(before)):
        return "same"
    return "better" if score < before else "WORSE"


def bottle_after_first(methods: dict, repeat: int = 5) -> list:
    """The bottle grasp (no motion) in a process that has planned it once: median of runs."""
    out = []
    for name, ik in methods.items():
        o = dg.PlanOptions(plan_motion=False, ik=ik)
        path = MODELS_DIR / "objects" / "bottle.obj"
        dg.plan_grasp(path, options=o)
        times, cpus, stages = [], [], []
        for _ in range(repeat):
            t, c = time.perf_counter(), time.process_time()
            p = dg.plan_grasp(path, options=o)
            times.append(time.perf_counter() - t)
            cpus.append(time.process_time() - c)
            stages.append(p.timings_s)
        k = int(np.argsort(times)[len(times) // 2])
        out.append(
            {
                "method": name,
                "grasp_s": times[k],
                "cpu_s": cpus[k],
                **{f"{s}_s": v for s, v in stages[k].items()},
            }
        )
    return out


COLUMNS = ["robot", "case", "method", "couples", "feasible", "best", "best_score", "before", "vs_before",
           "ik_ms_median", "cpu_ms_median", *WORK]  # fmt: skip


def run(
    *, robots=ROBOTS, objects=OBJECTS, scenes: bool = True, snopt: bool = False, repeat: int = 5, probe=None
) -> dict:
    methods = METHODS if snopt else {"closed form": METHODS["closed form"]}
    from .reference import installed

    cases = [(r, o, None) for r in robots if installed(r) for o in objects]
    if scenes:
        cases += [(None, None, p.name) for p in sorted((MODELS_DIR / "scenes").glob("*.yaml"))]
    dg.plan_grasp(MODELS_DIR / "objects" / "box.obj")  # warm up: solver libraries, Embree
    before = baseline()
    rows = []
    for case in cases:
        at = probe.read(f"grasp IK {case[0] or ''} {case[1] or case[2]}") if probe else None
        for row in run_case(case, methods, before):
            row["probe"] = at
            rows.append(row)
        print(f"  grasp IK {case[0] or ''} {case[1] or case[2]}", flush=True)
    return {"rows": rows, "bottle": bottle_after_first(methods, repeat=repeat)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.grasp_ik", description=__doc__)
    ap.add_argument("--quick", action="store_true", help="the humanoid and the bottle only")
    ap.add_argument("--robots", nargs="+", default=list(ROBOTS))
    ap.add_argument("--snopt", action="store_true", help="also the SNOPT program alone")
    a = ap.parse_args(argv)
    robots, objects = (("humanoid_right",), ("bottle",)) if a.quick else (a.robots, OBJECTS)
    res = run(robots=robots, objects=objects, scenes=not a.quick, snopt=a.snopt, repeat=3 if a.quick else 5)
    print(table([r for r in res["rows"] if "error" not in r], COLUMNS))
    print()
    print(
        table(
            res["bottle"],
            ["method", "grasp_s", "cpu_s", "shape_s", "couples_s", "setup_s", "ik_s", "total_s"],
        )
    )
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "grasp_ik.json").write_text(json.dumps(res, indent=1, default=str))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())


MEDIAN_MS = 1.0  # issue's goal: the grasp IK's median per candidate on the bottle


def goal_rows(res: dict, drift=lambda *a: "-") -> list:
    """The grasp IK's goals: the median per candidate on the bottle, and answers at least as
    good as before on every case measured."""
    rows = []
    done = [r for r in res["rows"] if "error" not in r and r["method"] == "closed form"]
    bottle = next((r for r in done if r["robot"] == "humanoid_right" and r["case"] == "bottle"), None)
    if bottle is not None:
        work = ", ".join(f"{bottle[k]:.3g} {k.replace('_', ' ')}" for k in WORK)
        rows.append(
            {
                "goal": f"grasp IK, bottle: median <= {MEDIAN_MS:g} ms per candidate",
                "measured": f"{bottle['ik_ms_median']:.2f} ms wall, {bottle['cpu_ms_median']:.2f} ms CPU; "
                f"per candidate: {work}",
                "drift": drift(bottle.get("probe")),
                "met": "yes" if bottle["ik_ms_median"] <= MEDIAN_MS else "no",
            }
        )
    judged = [r for r in done if r["vs_before"] != "-"]
    if judged:
        worse = [r for r in judged if r["vs_before"].startswith("WORSE")]
        better = sum(r["vs_before"].startswith("better") for r in judged)
        gone = [r for r in judged if r["vs_before"].startswith("before rejected")]
        same = len(judged) - better - len(worse) - len(gone)
        rows.append(
            {
                "goal": "grasp IK: the same or a better best score than the recorded baseline on every case",
                "measured": f"{same} same, {better} better, {len(worse)} worse"
                + (f" ({', '.join(r['robot'] + ' ' + r['case'] for r in worse)})" if worse else "")
                + (
                    f"; {len(gone)} lower before, with a posture today's checks reject "
                    f"({', '.join(r['robot'] + ' ' + r['case'] for r in gone)})"
                    if gone
                    else ""
                ),
                "drift": "-",
                "met": "yes" if not worse else "no",
            }
        )
    return rows
