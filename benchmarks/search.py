"""The search's speed and certificate (docs/method.md, "The search"): each case planned twice
in one process, grasp only, the second plan timed (the station and its IK programs are built
by the first), with what the search did: the nodes it expanded at each depth, how many it
pruned, why it stopped, the best score, the least bound left open and the gap.

Cases: the bottle with every shipped robot, and every shipped scene with the default arm.
Goals (issue "One search with a certificate"): the bottle at most 0.1 s, every shipped
scene at most 1 s, a plan that finds nothing at most 2 s, no plan of any arm above 5 s.
The node counts do not move with the machine's load; the times do.

``python -m benchmarks.search [--update-readme]`` prints the table and the goals (and writes
them into the README's ``search`` block).
"""

from __future__ import annotations

import argparse
import time

import drake_grasp as dg
from drake_grasp.paths import MODELS_DIR

from .common import table, update_readme

ROBOTS = ("humanoid_right", "humanoid_left", "humanoid7_right", "ur5e", "ur5_pinch", "panda")
COLUMNS = ["robot", "case", "seconds", "ik_s", "couple", "grid", "fine", "pruned", "stop", "best", "bound",
           "gap"]  # fmt: skip


def _plan(robot: str, case: str):
    o = dg.PlanOptions(plan_motion=False, elevation_range=False)
    if case.endswith(".yaml"):
        return dg.plan_scene(MODELS_DIR / "scenes" / case, options=o)
    return dg.plan_grasp(MODELS_DIR / "objects" / f"{case}.obj", robot=robot, options=o)


def cases() -> list:
    scenes = sorted(p.name for p in (MODELS_DIR / "scenes").glob("*.yaml"))
    return [(r, "bottle") for r in ROBOTS] + [("humanoid_right", s) for s in scenes]


def row(robot: str, case: str) -> dict:
    _plan(robot, case)  # builds the station
    t = time.perf_counter()
    plan = _plan(robot, case)
    seconds = time.perf_counter() - t
    s = plan.search
    return {"robot": robot, "case": case, "seconds": seconds, "ik_s": plan.timings_s.get("ik"),
            **s["expanded"], "pruned": s["pruned"], "stop": s["stop"], "best": s["incumbent"],
            "bound": s["bound"], "gap": s["gap"]}  # fmt: skip


def goals(rows: list) -> list:
    def worst(rs):
        return max(rs, key=lambda r: r["seconds"])

    bottle = [r for r in rows if r["case"] == "bottle" and r["robot"] == "humanoid_right"]
    scenes = [r for r in rows if r["case"].endswith(".yaml") and r["best"] is not None]
    none = [r for r in rows if r["best"] is None]
    out = []
    for goal, rs, limit in (
        ("the bottle, after the first plan of a process, at most 0.1 s", bottle, 0.1),
        ("every shipped scene with a grasp at most 1.0 s", scenes, 1.0),
        ("a plan that finds nothing at most 2 s", none, 2.0),
        ("no plan of any arm above 5 s", rows, 5.0),
    ):
        if rs:
            w = worst(rs)
            out.append({"goal": goal, "measured": f"worst {w['robot']} {w['case']}: {w['seconds']:.2f} s",
                        "met": "yes" if w["seconds"] <= limit else "no"})  # fmt: skip
    return out


def run() -> list:
    rows = []
    for robot, case in cases():
        r = row(robot, case)
        print(f"  {robot:16s} {case:24s} {r['seconds']:6.2f} s  {r['stop']}", flush=True)
        rows.append(r)
    return rows


def report(rows: list) -> str:
    return "\n".join([table(goals(rows), ["goal", "measured", "met"]), "", table(rows, COLUMNS)])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.search", description=__doc__)
    ap.add_argument("--update-readme", action="store_true", help="write the tables into README.md")
    a = ap.parse_args(argv)
    text = report(run())
    print(text)
    if a.update_readme:
        update_readme("search", f"Measured by `python -m benchmarks.search` on {_machine()}.\n\n{text}")
    return 0


def _machine() -> str:
    from .common import machine

    m = machine()
    return f"{m.get('cpu', 'this machine')}, {m.get('cpu_count', '?')} cores"


if __name__ == "__main__":
    raise SystemExit(main())
