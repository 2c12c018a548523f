"""Batches: throughput (plans per minute) of ``drake-grasp batch`` on a local Dask cluster of
1 and 2 worker processes, against a plain Python loop over ``plan_grasp``; the scheduler's
overhead per row and
the memory of each worker.

The rows: the box and the bottle at 50 seeded random orientations each, grasp only. Every
configuration plans the same rows, in processes warmed by one plan first (imports, solver
libraries), so that the times compare the planning, not the start-up, which is reported
apart; they take turns in blocks of rows, the order turning per block, since the machine
is shared and its speed drifts. ``python -m benchmarks.batch [--rows N] [--blocks K]``.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

import drake_grasp as dg
from drake_grasp import batch
from drake_grasp.manifest import make_rows
from drake_grasp.paths import MODELS_DIR

OBJECTS = ("box", "bottle")
GOAL_SPEEDUP, GOAL_OVERHEAD = 1.8, 0.05


def rows_for(n: int) -> tuple:
    """``n`` rows: the shipped objects in turn, each at its share of seeded orientations."""
    per = [n // len(OBJECTS) + (k < n % len(OBJECTS)) for k in range(len(OBJECTS))]
    out = []
    for name, count in zip(OBJECTS, per, strict=True):
        if count:
            out += make_rows({"object": str(MODELS_DIR / "objects" / f"{name}.obj"), "orientations": count,
                              "motion": False})  # fmt: skip
    return tuple(out)


def _warm() -> int:
    """One plan in this process (imports, solver libraries, Embree); its process id."""
    dg.plan_grasp(MODELS_DIR / "objects" / "box.obj", options=dg.PlanOptions(plan_motion=False))
    return os.getpid()


def _rss_mb() -> float:
    import psutil

    return psutil.Process().memory_info().rss / 2**20


def plain_loop(rows, folder: Path) -> dict:
    """What a user would write: plan_grasp over the rows, each plan saved."""
    folder.mkdir(parents=True, exist_ok=True)
    best, plan_s = {}, []
    t, cpu = time.perf_counter(), time.process_time()
    for row in rows:
        p = dg.plan_grasp(row.object, rpy_deg=row.rpy_deg, options=dg.PlanOptions(plan_motion=False))
        p.to_json(folder / f"{row.id}.plan.json")
        best[row.id] = p.best_index
        plan_s.append(p.timings_s["total"])
    cpu = time.process_time() - cpu
    return {"wall_s": time.perf_counter() - t, "best": best, "plan_s": plan_s, "cpu_s": cpu}


def dask_batch(client, rows, folder: Path) -> dict:
    """The rows as one batch on a running cluster (as the command line runs them)."""
    res = batch.run_batch(rows, folder, client=client)
    recs = [r for r in res.records if r["row"] in {row.id for row in rows}]
    return {
        "wall_s": res.wall_s,
        "best": {r["row"]: r["best_index"] for r in recs},
        "task_s": float(np.sum([r["wall_s"] for r in recs])),  # inside the workers' tasks
        "plan_s": [r["plan_s"] for r in recs],
        "cpu_s": float(np.sum([r["cpu_s"] for r in recs])),
    }


def _cluster(workers: int) -> tuple:
    """A local cluster as the command line makes it, warmed by one plan in each worker; the
    context, its client and the seconds it took to start and to warm."""
    t = time.perf_counter()
    ctx = batch.cluster_client(workers=workers)
    client = ctx.__enter__()
    start_s = time.perf_counter() - t
    t = time.perf_counter()
    client.run(_warm)
    return ctx, client, start_s, time.perf_counter() - t


def _add(total: dict, part: dict) -> None:
    for k, v in part.items():
        if isinstance(v, dict):
            total.setdefault(k, {}).update(v)
        elif isinstance(v, list):
            total.setdefault(k, []).extend(v)
        elif v is None or total.get(k, 0) is None:
            total[k] = None
        else:
            total[k] = total.get(k, 0) + v


def run(*, n: int = 100, blocks: int = 2, probe=None) -> dict:
    """Every configuration on the same ``n`` rows, taking turns in ``blocks`` blocks of rows
    (the order turning per block) so that the shared machine's drift hits all alike; both
    clusters are started first and live through the run. Result rows and judged numbers."""
    rows = rows_for(n)
    tmp = Path(tempfile.mkdtemp(prefix="bench-batch-"))
    clusters = {}
    totals = {name: {} for name in ("loop", "dask1", "dask2")}
    loads = {name: [] for name in totals}
    try:
        _warm()
        for w in (1, 2):
            clusters[w] = _cluster(w)
        at = probe.read("batch") if probe else None
        runs = {
            "loop": lambda b, k: plain_loop(b, tmp / f"loop{k}"),
            "dask1": lambda b, k: dask_batch(clusters[1][1], b, tmp / "dask1"),
            "dask2": lambda b, k: dask_batch(clusters[2][1], b, tmp / "dask2"),
        }
        size = -(-len(rows) // blocks)
        for k in range(blocks):
            block = rows[k * size : (k + 1) * size]
            order = list(runs) if k % 2 == 0 else list(reversed(runs))
            for name in order:
                _add(totals[name], runs[name](block, k))
                loads[name].append(os.getloadavg()[0])
            print(f"  batch: block {k + 1}/{blocks}: " + ", ".join(
                f"{name} {totals[name]['wall_s']:.1f} s" for name in runs), flush=True)  # fmt: skip
        rss = {w: list(c[1].run(_rss_mb).values()) for w, c in clusters.items()}
        after = probe.read("batch end") if probe else None
    finally:
        for c in clusters.values():
            c[0].__exit__(None, None, None)
        shutil.rmtree(tmp, ignore_errors=True)
    n = len(rows)
    loop, one, two = (totals[k] for k in ("loop", "dask1", "dask2"))

    def row(name, key, workers, note):
        r = totals[key]
        w = {"dask1": 1, "dask2": 2}.get(key)
        return {
            "executor": name,
            "workers": workers,
            "rows": n,
            "wall_s": r["wall_s"],
            "plans_per_min": 60 * n / r["wall_s"],
            "speedup": loop["wall_s"] / r["wall_s"],
            "cpu_s_per_row": r["cpu_s"] / n if r.get("cpu_s") is not None else None,
            "load": round(float(np.mean(loads[key])), 2),
            "start_s": clusters[w][2] + clusters[w][3] if w else None,
            "rss_mb_per_worker": float(np.mean(rss[w])) if w else None,
            "identical": r["best"] == loop["best"],
            "note": note,
        }

    table = [
        row("plain loop over plan_grasp", "loop", 1, "one process, each plan saved"),
        row("drake-grasp batch (Dask)", "dask1", 1, "local cluster, 1 process"),
        row("drake-grasp batch (Dask)", "dask2", 2, "local cluster, 2 processes"),
    ]
    return {
        "rows": table,
        "blocks": blocks,
        "speedup_2_vs_1": one["wall_s"] / two["wall_s"],
        "overhead_s": (one["wall_s"] - one["task_s"]) / n,  # per row, outside the worker's task
        "overhead_vs_loop_s": (one["wall_s"] - loop["wall_s"]) / n,
        "mean_plan_s": float(np.mean(loop["plan_s"])),
        "mean_task_s": one["task_s"] / n,
        "probe": at,
        "probe_after": after,
    }


def goal_rows(res: dict, drift=lambda *_: "-") -> list:
    n = res["rows"][0]["rows"]
    s, o = res["speedup_2_vs_1"], res["overhead_s"] / res["mean_task_s"]
    same = all(r["identical"] for r in res["rows"])
    return [
        {
            "goal": f"batch: >= {GOAL_SPEEDUP}x on 2 workers over 1 ({n} rows)",
            "measured": f"{s:.2f}x ({60 * n / (res['rows'][1]['wall_s']):.0f} -> "
            f"{res['rows'][2]['plans_per_min']:.0f} plans/min)",
            "drift": drift(res.get("probe")),
            "met": "yes" if s >= GOAL_SPEEDUP else "no",
        },
        {
            "goal": "batch: scheduler overhead <= 5 % of a plan (1 worker, per row outside its task)",
            "measured": f"{1000 * res['overhead_s']:.1f} ms per row, {100 * o:.1f} % of "
            f"{1000 * res['mean_task_s']:.0f} ms",
            "drift": drift(res.get("probe")),
            "met": "yes" if o <= GOAL_OVERHEAD else "no",
        },
        {
            "goal": "batch: the same best grasps from every executor and worker count",
            "measured": ", ".join(str(r["identical"]) for r in res["rows"]),
            "met": "yes" if same else "no",
        },
    ]


COLUMNS = ["executor", "workers", "rows", "wall_s", "plans_per_min", "speedup", "cpu_s_per_row", "load",
           "start_s", "rss_mb_per_worker", "identical", "note"]  # fmt: skip


def main(argv=None) -> int:
    from .common import table

    ap = argparse.ArgumentParser(prog="python -m benchmarks.batch", description=__doc__.splitlines()[0])
    ap.add_argument("--rows", type=int, default=100, help="rows per configuration (default 100)")
    ap.add_argument("--blocks", type=int, default=2, help="blocks the configurations take turns in")
    ap.add_argument("--json", default=None, help="also write the results to this JSON file")
    a = ap.parse_args(argv)
    res = run(n=a.rows, blocks=a.blocks)
    print()
    print(table(res["rows"], COLUMNS))
    print()
    print(table(goal_rows(res), ["goal", "measured", "met"]))
    print(
        f"\nmean plan {1000 * res['mean_plan_s']:.0f} ms (loop), task {1000 * res['mean_task_s']:.0f} ms "
        f"(1 worker); 1 worker against the loop: {1000 * res['overhead_vs_loop_s']:+.1f} ms per row"
    )
    if a.json:
        Path(a.json).write_text(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
