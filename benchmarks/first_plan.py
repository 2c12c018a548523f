"""Time to the first plan of a fresh process: a new Python process imports drake_grasp and
plans the bottle (with its reaching motion, as the command line does), then plans it again,
grasp only and with the motion, as a loop of plans in one process would."""

from __future__ import annotations

import json
import subprocess
import sys
import time

from drake_grasp.paths import MODELS_DIR

CHILD = r"""
import json, sys, time
t0 = time.time()
import drake_grasp as dg
t1 = time.time()
path = sys.argv[1]
first = dg.plan_grasp(path)
t2 = time.time()
grasp = dg.plan_grasp(path, options=dg.PlanOptions(plan_motion=False))
t3 = time.time()
motion = dg.plan_grasp(path)
t4 = time.time()
print(json.dumps({"start": t0, "imports_s": t1 - t0, "first_plan_s": t2 - t1,
                  "first_setup_s": first.timings_s.get("setup"), "first_ik_s": first.timings_s.get("ik"),
                  "second_grasp_s": t3 - t2, "second_motion_s": t4 - t3,
                  "same": first.best.index == grasp.best.index == motion.best.index}))
"""


def _once(path) -> dict:
    t = time.time()
    out = subprocess.run([sys.executable, "-c", CHILD, str(path)], capture_output=True, text=True, check=True)
    wall = time.time() - t
    child = json.loads(out.stdout.strip().splitlines()[-1])
    child["python_start_s"] = child.pop("start") - t
    child["process_s"] = wall
    return child


def run(repeat: int = 3, probe=None) -> list:
    """The run whose first plan is the median of ``repeat`` fresh processes."""
    path = MODELS_DIR / "objects" / "bottle.obj"
    at = probe.read("first plan") if probe else None
    runs = sorted((_once(path) for _ in range(repeat)), key=lambda r: r["first_plan_s"])
    row = {"case": "objects/bottle.obj", "runs": repeat, **runs[len(runs) // 2], "probe": at}
    print(
        f"  first plan: imports {row['imports_s']:.2f} s, first plan {row['first_plan_s']:.2f} s, "
        f"then {row['second_grasp_s']:.2f} s (grasp) and {row['second_motion_s']:.2f} s (motion)",
        flush=True,
    )
    return [row]
