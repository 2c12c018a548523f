"""Run every benchmark: ``python -m benchmarks [--quick] [--update-readme]``."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from . import batch, candidates, first_plan, grasp_ik, hostile, ik, plans, reference, wild
from . import search as search_bench
from .common import Probe, machine, table, update_readme

REPO = Path(__file__).resolve().parent.parent


def goals(results: dict) -> list:
    rows = []
    readings = [r["probe_ms"] for r in results.get("probe", [])]

    def drift(*indices):
        """The slower of the probe readings just before and just after the measurements."""
        ms = [readings[j] for i in indices if i is not None for j in (i, i + 1) if j < len(readings)]
        return f"{max(ms) / min(readings):.2f}" if ms else "-"

    rows += ik_goals(results["ik"], drift)
    for r in results["candidates"]:
        if r["default"]:
            rows.append(
                {
                    "goal": f"candidates {r['object']} (default settings) <= 50 ms",
                    "measured": f"{r['total_ms']:.1f} ms",
                    "drift": drift(r.get("probe")),
                    "met": "yes" if r["total_ms"] <= 50 else "no",
                }
            )
    for r in results["plans"]:
        if r["case"] == "objects/bottle.obj":
            limit = 3.0 if r["motion"] else 0.5
            what = "with the reaching motion" if r["motion"] else "grasp only"
            rows.append(
                {
                    "goal": f"bottle, {what} <= {limit:g} s",
                    "measured": f"{r['total_s']:.2f} s",
                    "drift": drift(r.get("probe")),
                    "met": "yes" if r["total_s"] <= limit else "no",
                }
            )
    if "grasp_ik" in results:
        rows += grasp_ik.goal_rows(results["grasp_ik"], drift)
    for r in results.get("first_plan", []):
        rows.append(
            {
                "goal": "time to the first plan of a fresh process (reported, no goal)",
                "measured": f"Python start {r['python_start_s']:.2f} s, imports {r['imports_s']:.2f} s, "
                f"first plan {r['first_plan_s']:.2f} s (set-up {r['first_setup_s']:.2f} s, IK "
                f"{r['first_ik_s']:.2f} s)",
                "drift": drift(r.get("probe")),
                "met": "-",
            }
        )
        for key, limit, what in (
            ("second_grasp_s", 0.1, "grasp only"),
            ("second_motion_s", 0.5, "with the motion"),
        ):
            rows.append(
                {
                    "goal": f"bottle after the first plan of a process, {what} <= {limit:g} s",
                    "measured": f"{r[key]:.2f} s (first plan {r['first_plan_s']:.2f} s, "
                    f"imports {r['imports_s']:.2f} s)",
                    "drift": drift(r.get("probe")),
                    "met": "yes" if r[key] <= limit else "no",
                }
            )
    sc = results["scaling"]["rows"]
    if sc:
        per = [r["ik_ms_per_candidate"] for r in sc]
        rows.append(
            {
                "goal": "plan time at most linear in the number of candidates "
                "(IK time per candidate at the largest N within 15 % of the least)",
                "measured": f"{per[0]:.1f} ms per candidate at N = {sc[0]['candidates']}, "
                f"{per[-1]:.1f} ms at N = {sc[-1]['candidates']} (least {min(per):.1f} ms)",
                "drift": drift(*(r.get("probe") for r in sc)),
                "met": "yes" if per[-1] <= 1.15 * min(per) else "no",
            }
        )
        rows.append(
            {
                "goal": "identical answers from run to run",
                "measured": ", ".join(str(r["identical"]) for r in sc),
                "met": "yes" if all(r["identical"] for r in sc) else "no",
            }
        )
    return rows


MIN_SUCCESS = 0.999
PEER = "TRAC-IK"


def ik_goals(ik_rows: list, drift) -> list:
    """Per robot: our pose IK against TRAC-IK measured in the same run (success at least
    TRAC-IK's and at least 99.9 %, median and p95 no slower), and the numeric path alone."""
    by = {(r["robot"], r["method"]): r for r in ik_rows}
    rows = []
    for robot in sorted({r["robot"] for r in ik_rows}):
        ours, peer = by.get((robot, "drake-grasp")), by.get((robot, PEER))
        if ours is not None and ours.get("success") is not None:
            goal = f"IK {robot}: success >= max({PEER}'s, 99.9 %), median and p95 <= {PEER}'s"
            mine = f"{100 * ours['success']:.1f} %, {ours['median_ms']:.2f} ms, {ours['p95_ms']:.2f} ms"
            if peer is not None and peer.get("note") == ik.NO_URDF:
                goal = f"IK {robot} (model directives: no URDF for {PEER}): success >= 99.9 %"
                measured, met = mine, ours["success"] >= MIN_SUCCESS
            elif peer is None or peer.get("success") is None:
                measured, met = f"{mine} ({PEER} not measured)", False
            else:
                med, p95 = ours["median_ms"] / peer["median_ms"], ours["p95_ms"] / peer["p95_ms"]
                measured = (
                    f"{100 * ours['success']:.1f} % vs {100 * peer['success']:.1f} %; "
                    f"median {ours['median_ms']:.2f} vs {peer['median_ms']:.2f} ms ({med:.2f}x); "
                    f"p95 {ours['p95_ms']:.2f} vs {peer['p95_ms']:.2f} ms ({p95:.2f}x)"
                )
                met = ours["success"] >= max(peer["success"], MIN_SUCCESS) and med <= 1.0 and p95 <= 1.0
            rows.append(
                {
                    "goal": goal,
                    "measured": measured,
                    "drift": drift(ours.get("probe")),
                    "met": "yes" if met else "no",
                }
            )
        numeric = by.get((robot, "drake-grasp, numeric only"))
        if numeric is not None and numeric.get("success") is not None:
            rows.append(
                {
                    "goal": f"IK {robot}, numeric only (closed form off): success >= 99.9 %",
                    "measured": f"{100 * numeric['success']:.1f} %, {numeric['median_ms']:.2f} ms, "
                    f"{numeric['p95_ms']:.2f} ms",
                    "drift": drift(numeric.get("probe")),
                    "met": "yes" if numeric["success"] >= MIN_SUCCESS else "no",
                }
            )
    return rows


def probe_line(readings: list) -> str:
    """How fast the machine itself was through the run: every time above moves with it."""
    if not readings:
        return ""
    fast = min(readings, key=lambda r: r["probe_ms"])
    slow = max(readings, key=lambda r: r["probe_ms"])
    return (
        f"Machine drift: one fixed IK solve (median of 100) is timed between measurements; "
        f"it took {fast['probe_ms']:.3f} ms at the fastest ({fast['at']}) and {slow['probe_ms']:.3f} ms "
        f"at the slowest ({slow['at']}). The drift column is the slower of the times just before "
        "and just after a goal's measurements over the fastest of the run: 1.00 is the machine at "
        "its best, 2.00 twice as slow. Goals are judged on the times as measured."
    )


def _batch_goals(results: dict) -> list:
    readings = [r["probe_ms"] for r in results.get("probe", [])]
    res = results["batch"]

    def drift(i):
        ms = [readings[j] for j in (i, i + 1) if i is not None and j < len(readings)]
        return f"{max(ms) / min(readings):.2f}" if ms else "-"

    return batch.goal_rows(res, drift)


def grasp_ik_part(results: dict) -> list:
    """The grasp IK's table, when it was measured (the reference's has its own block)."""
    parts = []
    g = results.get("grasp_ik")
    if g:
        parts += [
            "",
            "**Grasp IK per candidate** (every planned couple: the hand check and the solve; wall clock "
            "and CPU, median; the work per candidate, counts that do not drift with the machine: "
            "closed-form batches, hand poses they solved, distance queries of the arm and of the hand "
            "alone, verifications, SNOPT solves; `before`: the best score of the recorded baseline "
            "(`benchmarks/grasp_ik_baseline.json`), the closed form "
            "with its SNOPT polish; `before rejected`: today's verification rejects the posture then "
            "best, for the reason given)",
            "",
            table([r for r in g["rows"] if "error" not in r], grasp_ik.COLUMNS),
        ]
    return parts


def hostile_part(h: dict) -> str:
    """The hostile corpus by class, and the plans of its bounds class, one by one."""
    return "\n".join([
        f"**The hostile corpus** (`python -m benchmarks.hostile`: {len(h['cases'])} cases in "
        f"{h['corpus_s']:.0f} s; held: the exit a careful user should get, one line naming the problem, "
        "no file given changed, no temporary file left, an exit-0 plan through the checker)",
        "",
        table(h["classes"], ["class", "tried", "held"]),
        "",
        "**Plans past the native steps' bounds** (each in a process of its own: its exit, wall-clock "
        "time and peak resident memory, the kernel's accounting)",
        "",
        table(hostile.bounds_table(h), ["case", "faces", "exit", "wall_s", "peak_gb", "held", "outcome"]),
    ])  # fmt: skip


def report(results: dict) -> str:
    m = results["machine"]
    parts = [
        f"Measured by `make bench` on {m.get('cpu', '?')}, {m['cpu_count']} cores, Python {m['python']}, "
        f"Drake {m.get('drake', '?')} ({results['ik_targets']} IK targets per robot from seeds "
        f"{', '.join(str(x) for x in results.get('ik_seeds', ()))}).",
        "",
        probe_line(results.get("probe", [])),
        "",
        "**Goals**",
        "",
        table(results["goals"], ["goal", "measured", "drift", "met"]),
        "",
        "**IK on reachable pose targets** (success: 1 mm and 1 deg by forward kinematics, within the "
        f"limits; the methods take turns in blocks of {ik.BLOCK} targets)",
        "",
        table(
            results["ik"],
            [
                "robot",
                "method",
                "success",
                "median_ms",
                "p95_ms",
                "fk_per_target",
                "snopt_per_target",
                "note",
            ],
        ),
        "",
        "fk_per_target and snopt_per_target: forward-kinematics evaluations (Newton steps and "
        "checks) and SNOPT solves per target, on average: counts of the work that do not move with "
        "the machine's load.",
        *grasp_ik_part(results),
        "",
        "**Candidate generation** (shape + contacts + couples, median of 5)",
        "",
        table(
            results["candidates"],
            ["object", "pitch_mm", "rays", "shape_ms", "contacts_ms", "couples_ms", "total_ms", "fitting"],
        ),
        "",
        "**Whole plans** (seconds per stage, the median of 5 runs, each building its station "
        "anew as one command-line run does; imports and process start not included)",
        "",
        table(
            results["plans"],
            [
                "case",
                "motion",
                "fitting",
                "feasible",
                "shape_s",
                "couples_s",
                "setup_s",
                "ik_s",
                "motion_s",
                "total_s",
                "solves_per_candidate",
            ],
        ),
        "",
        "**Time to the first plan of a fresh process** (the bottle with its motion, then again "
        "grasp only and with the motion in the same process; the median of "
        f"{results['first_plan'][0]['runs'] if results.get('first_plan') else 0} processes)",
        "",
        table(
            results.get("first_plan", []),
            [
                "case",
                "python_start_s",
                "imports_s",
                "first_plan_s",
                "first_setup_s",
                "first_ik_s",
                "second_grasp_s",
                "second_motion_s",
                "process_s",
            ],
        ),
        "",
        "**Scaling** (the ball, N of its axis groups spread evenly, median of 5)",
        "",
        table(
            results["scaling"]["rows"],
            [
                "candidates",
                "plan_s",
                "ik_ms_per_candidate",
                "solves_per_candidate",
                "identical",
            ],
        ),
        "",
        "ik_ms_per_candidate: the serial IK stage (hand sweeps and solves) over N; the rest of a "
        "plan, shape to set-up, does not depend on N. Planning worse than linear would show as "
        "this growing with N. solves_per_candidate (here and in the plans): the grasp IK's SNOPT "
        "solves over the candidates, a count of its work that does not drift with the machine.",
    ]
    if "batch" in results:
        b = results["batch"]
        parts += [
            "",
            f"**Batches** (`python -m benchmarks.batch`: the box and the bottle at seeded orientations, "
            f"{b['rows'][0]['rows']} rows, grasp only; every process warmed by one plan first, cluster "
            f"start-up in start_s; the executors take turns in {b.get('blocks', 1)} blocks of rows; load: "
            "the machine's 1-minute load average, this run included)",
            "",
            table(b["rows"], batch.COLUMNS),
            "",
            f"Mean plan {1000 * b['mean_plan_s']:.0f} ms in the loop; per row outside the worker's task "
            f"(scheduling, sending the row and its plan, writing both) {1000 * b['overhead_s']:.1f} ms.",
        ]
    return "\n".join(parts)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__)
    ap.add_argument("--quick", action="store_true", help="small sizes, to check that it runs")
    ap.add_argument("--ik-targets", type=int, default=None, help="IK targets per robot (default 1000)")
    ap.add_argument("--no-peers", action="store_true", help="skip TRAC-IK, ikpy and pybullet")
    ap.add_argument(
        "--ik-seeds", type=int, nargs="+", default=list(ik.SEEDS), help="seeds of the IK targets (shared out)"
    )
    ap.add_argument(
        "--out", default=str(REPO / "out" / "bench"), help="folder for results.json and report.md"
    )
    ap.add_argument("--update-readme", action="store_true", help="write the report into README.md")
    ap.add_argument("--no-wild", action="store_true", help="skip the objects-in-the-wild benchmark")
    ap.add_argument("--no-reference", action="store_true", help="skip the fast planner against the reference")
    a = ap.parse_args(argv)
    n = a.ik_targets or (20 if a.quick else 1000)
    results = {"machine": machine(), "ik_targets": n, "ik_seeds": a.ik_seeds}
    probe = Probe()
    print("IK", flush=True)
    results["ik"] = ik.run(n=n, peers=not a.no_peers, probe=probe, seeds=tuple(a.ik_seeds))
    print("candidate generation", flush=True)
    results["candidates"] = candidates.run(repeat=1 if a.quick else 5, probe=probe)
    print("grasp IK", flush=True)
    results["grasp_ik"] = grasp_ik.run(
        robots=("humanoid_right",) if a.quick else grasp_ik.ROBOTS,
        objects=("bottle",) if a.quick else grasp_ik.OBJECTS,
        scenes=not a.quick,
        repeat=1 if a.quick else 5,
        probe=probe,
    )
    print("plans", flush=True)
    results["plans"] = plans.run_plans(repeat=1 if a.quick else 5, probe=probe)
    print("first plan of a fresh process", flush=True)
    results["first_plan"] = first_plan.run(repeat=1 if a.quick else 3, probe=probe)
    print("the search", flush=True)
    results["search"] = search_bench.run()
    print("scaling", flush=True)
    results["scaling"] = plans.run_scaling(
        counts=(16, 32) if a.quick else (25, 50, 100, 200, 321), repeat=1 if a.quick else 5, probe=probe
    )
    print("batch", flush=True)
    results["batch"] = batch.run(n=10 if a.quick else 100, probe=probe)
    probe.read("end")
    results["probe"] = probe.readings
    if not (a.no_reference or a.quick):  # reference plans: minutes each, so a slice
        print("the default search against the reference", flush=True)
        results["reference"] = reference.run(quick=True, out=Path(a.out))
    if not a.no_wild:  # its own plans, checks, goals and report (the README's wild section)
        print("objects in the wild", flush=True)
        results["wild"] = wild.run(quick=a.quick, out=Path(a.out))
    print("the hostile corpus", flush=True)
    results["hostile"] = hostile.run(quick=a.quick)
    results["goals"] = goals(results)  # the wild benchmark's are in its own report
    h = results["hostile"]
    results["goals"] += [{k: g[k] for k in ("goal", "measured", "met")} | {"drift": "-"}
                         for g in h["bounds"] + h["scale"]]  # fmt: skip
    results["goals"] += _batch_goals(results)
    results["goals"] += [dict(g, drift="-") for g in reference.goal_rows(results.get("reference", []))]
    results["goals"] += [dict(g, drift="-") for g in search_bench.goals(results["search"])]
    text = report(results) + "\n\n" + hostile_part(results["hostile"])
    wild_text = wild.report(results["wild"], full=False) if "wild" in results else None
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "results.json").write_text(json.dumps(results, indent=1, default=float))
    (out / "report.md").write_text(text + "\n" + (f"\n{wild_text}\n" if wild_text else ""))
    print()
    print(text)
    if wild_text:
        print()
        print(wild_text)
    if a.update_readme:
        readme = update_readme("performance", text)
        print(f"\nupdated the performance section of {readme}")
        update_readme("search", search_bench.report(results["search"]))
        if results.get("reference"):
            update_readme("reference", reference.report(results["reference"]))
        if wild_text:
            update_readme("wild", wild_text)
            print(f"updated the objects-in-the-wild section of {readme}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
