"""Objects in the wild: every corpus placement (:mod:`benchmarks.corpus`) planned through the
command line as a user would (default robot, grasp only), each plan checked by the
independent plan checker; counts, rejection reasons and plan times per object and overall.

Every placement where some couple fits the hand and no grasp was verified is planned again by
the exhaustive reference (``--exhaustive``: every fitting couple on the fine grid, every
branch) and checked too: a failure the reference cannot grasp either is a limit of the hand
and arm at these margins, one it grasps is a miss of the fast planner (``--no-reference``:
skipped).

``python -m benchmarks.wild [--quick] [--limit N] [--no-reference]`` (``--limit``: N placements
spread over the corpus) writes ``out/bench/wild.json`` (raw rows) and ``out/bench/wild.md`` (the report), and
keeps the plans in ``out/bench/wild/``. The checker is ``../shared/tools/verify_plan.py``
beside the repository, or ``$DRAKE_GRASP_VERIFIER``; without it, plans are reported "not
checked".
"""

from __future__ import annotations

import argparse
import functools
import io
import json
import re
import subprocess
import sys
import time
from collections import Counter
from concurrent.futures import ThreadPoolExecutor
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import numpy as np

from drake_grasp.batch import verifier
from drake_grasp.cli import EXIT_NONE

from . import corpus
from .common import bound_goals, machine, peak_memory, table, update_readme

REPO = Path(__file__).resolve().parent.parent
OUT = REPO / "out" / "bench"
VERIFIER_ENV = "DRAKE_GRASP_VERIFIER"
CHECKS_AT_ONCE = 2
SIZE_BINS_MM = ((40, 60), (60, 90), (90, 120))
GOAL_SUCCESS, GOAL_MEDIAN_S = 0.95, 0.3


# The couple filter's reasons; every other reason comes from the hand sweep or the IK.
COUPLE_FILTER = ("too wide", "too narrow", "oblique", "not planned (max_candidates)")
# The codes of couples that do not fit the hand.
UNFIT_CODES = ("too_wide", "too_narrow", "oblique", "outside_cone")


@functools.lru_cache(maxsize=4)
def pad_reach(robot: str) -> float:
    """How far from the grasp centre a couple's line runs through the lower pad [m]: half the
    gap between the pads' faces and the pad's thickness behind its face (the hand's own
    geometry, whatever the rotation about the closing axis or the point of the pad face)."""
    import drake_grasp as dg
    from drake_grasp.hand import HandSweep
    from drake_grasp.station import StationSetup, build_station

    face = HandSweep(build_station(StationSetup(dg.get_robot(robot))), margin=0.0).pad_face
    return 0.5 * face.gap + face.depth


def pad_under_table(plan: dict, reach: float | None = None) -> bool:
    """Whether every couple that fits the hand puts a pad into the table: its line runs
    through the lower pad down to ``reach`` [m] from the grasp centre along the closing axis
    (default :func:`pad_reach` of the plan's robot), and there it is below the table top, so
    no pinch of this hand holds the object so placed (it lies on the only sides that fit
    between the fingers). False when no couple fits."""
    reach = pad_reach(plan["robot"]["name"]) if reach is None else reach
    table = (plan.get("scene") or {}).get("table") or {}
    top = float(table.get("top_z", 0.0))
    fits = [c for c in plan["candidates"] if c["code"] not in UNFIT_CODES]
    return bool(fits) and all(c["grasp_center"][2] - reach * abs(c["closing_axis"][2]) < top for c in fits)


def reason_class(reason: str, name: str = "") -> str:
    """The class of a rejection reason or error message: its text before the first ':',
    the object's own ``name`` as OBJECT and numbers as N (the one place that reads reason
    text)."""
    head = reason.split(":", 1)[0].strip()
    if name:
        head = re.sub(re.escape(name) + r"(?=_piece)", "OBJECT", head)
    head = re.sub(r"\d+(\.\d+)?", "N", head)
    return re.sub(r"(OBJECT_pieceN and )+", "OBJECT_pieceN and ", head) or "(empty)"


# -- running ---------------------------------------------------------------------------------
def _cli(argv: list) -> tuple:
    """``drake-grasp argv`` in this process: (exit code, error line, wall time [s])."""
    from drake_grasp import cli

    stdout, stderr = io.StringIO(), io.StringIO()
    error = ""
    t = time.perf_counter()
    try:
        with redirect_stdout(stdout), redirect_stderr(stderr):
            code = cli.main(argv)
    except SystemExit as exc:  # argparse's own errors
        code = exc.code if isinstance(exc.code, int) else 1
    except Exception as exc:  # a user would see a traceback, and Python exits 1
        code, error = 1, f"uncaught {type(exc).__name__}: {exc}"
    wall = time.perf_counter() - t
    if not error and code not in (0, 3):
        lines = stderr.getvalue().strip().splitlines()
        error = (lines[-1] if lines else "").removeprefix("drake-grasp: ")
        error = error.removeprefix("error: ")
    return code, error, wall


def plan_one(p: corpus.Placement, folder: Path) -> dict:
    """Plan one placement with the command line, in this process; the row of its results."""
    out = folder / f"{p.item.name}-{p.index}.plan.json"
    out.unlink(missing_ok=True)
    with peak_memory() as used:
        code, error, wall = _cli(p.argv(out))
    row = {
        "object": p.item.name,
        "group": p.item.group,
        "kind": p.item.kind,
        "family": p.item.family,
        "index": p.index,
        "rpy_deg": list(p.rpy_deg),
        "scale": p.item.scale,
        "extent_mm": round(p.item.extent_m * 1000, 1),
        "exit": code,
        "error": error,
        "candidates": None,
        "fitting": None,
        "feasible": None,
        "reasons": {},
        "notes": [],
        "plan_s": None,
        "wall_s": wall,
        "peak_bytes": used["peak_bytes"],  # this process's while it planned (an upper bound of the plan's)
        "faces": _faces(p.item.path),
        "plan": None,
        "pad_under_table": None,  # every fitting couple has a pad under the table (no pinch holds it)
        "verified": None,  # True / False once checked; None: not checked or nothing to check
        "check": "",
        "command": p.command(),
        "reference": None,  # the exhaustive reference's plan of a fitting placement not verified
    }
    if out.is_file():
        plan = json.loads(out.read_text())
        rejected = [c["reason"] for c in plan["candidates"] if not c["feasible"]]
        row.update(
            candidates=len(plan["candidates"]),
            fitting=plan["counts"]["fitting"],
            feasible=plan["counts"]["feasible"],
            reasons=dict(Counter(reason_class(r, p.item.path.stem) for r in rejected).most_common()),
            plan_s=plan["timings_s"]["total"],
            notes=plan["notes"],
            plan=str(out),
            pad_under_table=pad_under_table(plan),
        )
    return row


@functools.cache
def _faces(path: Path) -> int:
    import trimesh

    return len(trimesh.load(path, force="mesh", process=False).faces)


def _check(checker: Path, plan: str) -> tuple:
    res = subprocess.run(
        [sys.executable, str(checker), plan, "--repo", str(REPO)], capture_output=True, text=True
    )
    lines = (res.stdout + res.stderr).strip().splitlines()
    last = lines[-1] if lines else f"no output (exit {res.returncode})"
    return res.returncode == 0 and last.startswith("verified:"), last


def check_all(rows: list, checker: Path | None) -> None:
    """Run the checker on every plan that claims a grasp, ``CHECKS_AT_ONCE`` at a time."""
    todo = [r for r in rows if r["exit"] == 0 and r["plan"]]
    if checker is None:
        for r in todo:
            r["check"] = "not checked"
        return
    with ThreadPoolExecutor(CHECKS_AT_ONCE) as pool:
        for r, (ok, last) in zip(todo, pool.map(lambda r: _check(checker, r["plan"]), todo), strict=True):
            r["verified"], r["check"] = ok, last


def reference_all(rows: list, todo: list, folder: Path, checker: Path | None) -> None:
    """The exhaustive reference of every placement where some couple fits and no grasp was
    verified, planned and checked: ``row["reference"]`` = {exit, feasible, verified, check,
    wall_s, command}."""
    if checker is None:  # unchecked, nothing is verified: every fitting placement would be planned again
        return
    again = [(r, p) for r, p in zip(rows, todo, strict=True) if (r["fitting"] or 0) > 0 and not r["verified"]]
    for k, (r, p) in enumerate(again):
        out = folder / f"{p.item.name}-{p.index}.reference.plan.json"
        out.unlink(missing_ok=True)
        code, error, wall = _cli([*p.argv(out), "--exhaustive"])
        ref = {"exit": code, "error": error, "feasible": None, "verified": None, "check": "", "wall_s": wall,
               "command": p.command() + " --exhaustive"}  # fmt: skip
        if out.is_file():
            ref["feasible"] = json.loads(out.read_text())["counts"]["feasible"]
            if code == 0:
                ref["verified"], ref["check"] = _check(checker, str(out))
        r["reference"] = ref
        print(f"  reference [{k + 1:>3}/{len(again)}] {p.label:<22} exit {code}  feasible "
              f"{ref['feasible']!s:>4}  {wall:6.2f} s  {ref['check'][:50]}", flush=True)  # fmt: skip


def run(*, quick: bool = False, limit: int | None = None, out: Path = OUT, reference: bool = True) -> dict:
    """Plan every placement (``limit`` of them spread evenly, if given), then check the plans; the
    results, also written to ``out/wild.json`` and the report to ``out/wild.md``."""
    import drake_grasp as dg
    from drake_grasp.paths import MODELS_DIR

    items = corpus.build(quick=quick)
    todo = corpus.placements(items, 2 if quick else corpus.ORIENTATIONS)
    if limit is not None and limit < len(todo):  # spread over the corpus, not its first objects
        todo = [todo[k] for k in np.unique(np.linspace(0, len(todo) - 1, max(limit, 1)).round().astype(int))]
    folder = out / "wild"
    folder.mkdir(parents=True, exist_ok=True)
    dg.plan_grasp(MODELS_DIR / "objects" / "box.obj", options=dg.PlanOptions(plan_motion=False))  # warm up
    rows = []
    t0 = time.perf_counter()
    for k, p in enumerate(todo):
        r = plan_one(p, folder)
        rows.append(r)
        print(
            f"  [{k + 1:>3}/{len(todo)}] {p.label:<22} exit {r['exit']}  fitting {r['fitting']!s:>4}  "
            f"feasible {r['feasible']!s:>4}  {r['wall_s']:6.2f} s  {r['error'][:60]}",
            flush=True,
        )
    planning = time.perf_counter() - t0
    checker = verifier()
    claims = sum(r["exit"] == 0 for r in rows)
    if checker is None:
        print(f"  {claims} plans claim a grasp: not checked, no plan checker (${VERIFIER_ENV})", flush=True)
    else:
        print(f"  checking the {claims} plans that claim a grasp with {checker}", flush=True)
    t1 = time.perf_counter()
    check_all(rows, checker)
    checking = time.perf_counter() - t1
    t2 = time.perf_counter()
    if reference:
        reference_all(rows, todo, folder, checker)
    res = {
        "machine": machine(),
        "seed": corpus.SEED,
        "quick": quick,
        "corpus": str(corpus.corpus_dir()),
        "verifier": str(checker) if checker else None,
        "planning_s": planning,
        "checking_s": checking,
        "reference_s": time.perf_counter() - t2 if reference else None,
        "rows": rows,
    }
    (out / "wild.json").write_text(json.dumps(res, indent=1))
    (out / "wild.md").write_text(report(res) + "\n")
    return res


# -- the report ------------------------------------------------------------------------------
def _median(values) -> float | None:
    values = [v for v in values if v is not None]
    return float(np.median(values)) if values else None


def _exits(rows) -> str:
    return " ".join(f"{code}:{n}" for code, n in sorted(Counter(r["exit"] for r in rows).items()))


def _top(counter: Counter) -> str:
    """The commonest reason of the couple filter and the commonest of the later stages."""
    filtered = Counter({k: v for k, v in counter.items() if k in COUPLE_FILTER})
    later = Counter({k: v for k, v in counter.items() if k not in COUPLE_FILTER})
    return "; ".join(f"{k} ({v})" for c in (filtered, later) for k, v in c.most_common(1))


def summary(rows: list, key) -> list:
    """One row per value of ``key(row)``, and the overall row last."""
    groups: dict = {}
    for r in rows:
        groups.setdefault(key(r), []).append(r)
    out = []
    for name, rs in [*groups.items(), ("all", rows)]:
        fits = [r for r in rs if (r["fitting"] or 0) > 0]
        pinch = pinchable(rs)
        good = [r for r in fits if r["verified"]]
        reasons = Counter()
        for r in rs:
            reasons.update(r["reasons"])
        errors = Counter(reason_class(r["error"]) for r in rs if r["error"])
        out.append(
            {
                "name": name,
                "placements": len(rs),
                "exits": _exits(rs),
                "fit": len(fits),
                "verified": len(good),
                "success": f"{100 * sum(bool(r['verified']) for r in pinch) / len(pinch):.0f} %"
                if pinch
                else "-",
                "unverified": sum(r["verified"] is False for r in rs),
                "pad under": sum(bool(r.get("pad_under_table")) for r in rs),
                "candidates": _median(r["candidates"] for r in rs),
                "fitting": _median(r["fitting"] for r in rs),
                "feasible": _median(r["feasible"] for r in rs),
                "plan_s": _median(r["plan_s"] for r in rs),
                "wall_s": _median(r["wall_s"] for r in rs),
                "top reasons": _top(reasons) or "; ".join(f"{k} ({v})" for k, v in errors.most_common(2)),
            }
        )
    return out


def pinchable(rows: list) -> list:
    """The placements where some couple fits the hand and not every one of them needs a pad
    under the table: those a pinch of this hand might hold (the first goal's)."""
    return [r for r in rows if (r["fitting"] or 0) > 0 and not r.get("pad_under_table")]


def goal_rows(res: dict) -> list:
    """The goals with the measured values."""
    rows = res["rows"]
    checked = res["verifier"] is not None
    fits = pinchable(rows)
    good = [r for r in fits if r["verified"]]
    claimed = [r for r in rows if r["verified"] is False]
    claims = sum(r["exit"] == 0 for r in rows)
    times = [r["plan_s"] for r in rows if r["plan_s"] is not None]
    share = len(good) / len(fits) if fits else 1.0
    median = _median(times)
    failed = [r for r in rows if (r["fitting"] or 0) > 0 and not r["verified"]]
    ran = checked and all(r.get("reference") is not None for r in failed)
    missed = [r for r in failed if ran and r["reference"]["verified"]]
    return [
        {
            "goal": f"wild: >= {100 * GOAL_SUCCESS:.0f} % of the placements where some couple fits get a "
            "verified grasp (those whose every fitting couple needs a pad under the table aside)",
            "measured": f"{100 * share:.1f} % ({len(good)} of {len(fits)})" if checked else "not checked",
            "met": ("yes" if share >= GOAL_SUCCESS else "no") if checked else "not checked",
        },
        {
            "goal": "wild: no grasp claimed unverified (exit 0 but the checker fails)",
            "measured": f"{len(claimed)} of {claims}" if checked else "not checked",
            "met": ("yes" if not claimed else "no") if checked else "not checked",
        },
        {
            "goal": f"wild: median plan time <= {GOAL_MEDIAN_S:g} s",
            "measured": f"{median:.2f} s (p90 {np.percentile(times, 90):.2f} s, max {max(times):.2f} s)"
            if times
            else "-",
            "met": "yes" if median is not None and median <= GOAL_MEDIAN_S else "no",
        },
        {
            "goal": "wild: every placement the exhaustive reference grasps is grasped",
            "measured": (
                f"{len(missed)} of the {len(failed)} failures grasped by the reference"
                + (" (" + ", ".join(f"{r['object']}#{r['index']}" for r in missed) + ")" if missed else "")
            )
            if ran
            else "reference not run",
            "met": ("yes" if not missed else "no") if ran else "not run",
        },
        *bound_goals([_bounded(r) for r in rows], "wild"),
    ]


def _bounded(row: dict) -> dict:
    """A row as :func:`benchmarks.hostile.bound_goals` reads a plan."""
    checked = None if row["verified"] is None else "verified" if row["verified"] else row["check"]
    return {"case": f"{row['object']}#{row['index']}", "exit": row["exit"], "wall_s": row["wall_s"],
            "peak_bytes": row.get("peak_bytes", 0), "faces": row.get("faces"),
            "checked": checked}  # fmt: skip


def pad_under_class(res: dict) -> str:
    """The placements no pinch of this hand can hold, counted and named apart from the
    misses: every couple that fits the hand needs a pad below the table's surface."""
    rows = [r for r in res["rows"] if (r["fitting"] or 0) > 0]
    under = [r for r in rows if r.get("pad_under_table")]
    held = sum(bool(r["verified"]) for r in under)
    names = ", ".join(f"{r['object']}#{r['index']}" for r in under)
    return (
        f"**A pad under the table**: {len(under)} of the {len(rows)} placements where some couple fits "
        f"have every fitting couple with a pad below the table's surface (no pinch of this hand holds "
        f"them so placed; {held} verified)" + (f": {names}." if under else ".")
    )


def reference_share(res: dict) -> str | None:
    """What the exhaustive reference made of the fitting placements with no verified grasp
    (None when it was not run): how many it verifies a grasp for (misses of the fast
    planner) and how many it finds none for either (limits of the hand and arm), and the
    first goal's share among the placements that some planner grasps."""
    fits = [r for r in res["rows"] if (r["fitting"] or 0) > 0]
    failed = [r for r in fits if not r["verified"]]
    if any(r.get("reference") is None for r in failed) or res["verifier"] is None:
        return None
    missed = [r for r in failed if r["reference"]["verified"]]
    claimed = [r for r in failed if r["reference"]["exit"] == 0 and not r["reference"]["verified"]]
    none = [r for r in failed if r["reference"]["exit"] == EXIT_NONE]
    other = len(failed) - len(missed) - len(claimed) - len(none)
    good = len(fits) - len(failed)
    graspable = good + len(missed)  # some planner's grasp is verified
    share = f"{100 * good / graspable:.1f} % ({good} of {graspable})" if graspable else "-"
    text = (
        f"The exhaustive reference (`--exhaustive`: every fitting couple every 1 deg, every branch) "
        f"planned each of the {len(failed)} placements where some couple fits and no grasp was verified: it "
        f"finds no posture for {len(none)} of them either (at these margins no fitting couple can be held "
        f"by this hand and arm), and a verified grasp for {len(missed)}"
    )
    if missed:
        text += " (" + ", ".join(f"{r['object']}#{r['index']}" for r in missed) + ")"
    if claimed:
        text += f"; {len(claimed)} of its grasps fail the checker"
    if other:
        text += f"; {other} of its runs ended otherwise (exit 1, 2 or 4: see wild.json)"
    return text + f". Among the placements some planner grasps, {share} get a verified grasp."


def _size_bin(r) -> str:
    for lo, hi in SIZE_BINS_MM:
        if r["extent_mm"] <= hi:
            return f"{lo}-{hi} mm"
    return f"> {SIZE_BINS_MM[-1][1]} mm"


def _failures(rows: list) -> tuple:
    """The worst placement of each kind (table rows, result rows): a grasp claimed
    unverified, else a crash, else the most couples fitting the hand (then the most
    candidates) with no verified grasp."""

    def badness(r):
        return (r["verified"] is not False, r["exit"] != 1, -(r["fitting"] or 0), -(r["candidates"] or 0))

    worst: dict = {}
    for r in sorted((r for r in rows if not r["verified"]), key=badness):
        worst.setdefault(r["kind"], r)
    picked = sorted(worst.values(), key=badness)
    table_rows = [
        {
            "kind": r["kind"],
            "placement": f"{r['object']}#{r['index']}",
            "size_mm": r["extent_mm"],
            "rpy_deg": " ".join(f"{a:g}" for a in r["rpy_deg"]),
            "exit": r["exit"],
            "candidates": r["candidates"],
            "fitting": r["fitting"],
            "feasible": r["feasible"],
            "top reasons": _top(Counter(r["reasons"])) or r["error"],
            "check": r["check"] if r["verified"] is False else "",
        }
        for r in picked
    ]
    return table_rows, picked


def report(res: dict, *, full: bool = True) -> str:
    """The markdown report, goals first; ``full``: with the table per object and the commands
    reproducing the worst failures (the short form goes into the README)."""
    rows = res["rows"]
    cols = ["name", "placements", "exits", "fit", "verified", "success", "unverified", "pad under"]
    cols += ["candidates", "fitting", "feasible", "plan_s", "wall_s", "top reasons"]
    reasons, where = Counter(), Counter()
    for r in rows:
        reasons.update(r["reasons"])
        where.update(r["reasons"].keys())
    total = sum(reasons.values()) or 1
    hist = [
        {
            "reason": k,
            "stage": "couple filter" if k in COUPLE_FILTER else "hand sweep, IK",
            "candidates": v,
            "share": f"{100 * v / total:.1f} %",
            "placements": where[k],
        }
        for k, v in reasons.most_common()
    ]
    errors = Counter(reason_class(r["error"]) for r in rows if r["error"])
    worst, worst_rows = _failures(rows)
    parts = [
        f"**Objects in the wild**: {len(rows)} placements ({corpus.ROBOSUITE} meshes, "
        f"defective copies, superquadrics; largest extent U[40, 120] mm, orientations uniform, "
        f"seed {res['seed']}), planned by the command line with the default robot, grasp only. "
        "fit: placements where some couple fits the hand; verified: the independent checker "
        "passes the plan; success: verified of those that fit, the pad-under ones aside; "
        "unverified: exit 0 but the checker fails; counts and times are "
        "medians over the placements; plan_s is the plan's own total time; pad under: every "
        "fitting couple has a pad under the table. "
        f"Checker: {'present' if res['verifier'] else 'absent (not checked)'}.",
        "",
    ]
    parts += [table(goal_rows(res), ["goal", "measured", "met"]), ""]
    if res["verifier"] is not None:
        parts += [pad_under_class(res), ""]
    if (line := reference_share(res)) is not None:
        parts += [line, ""]
    parts += ["**By kind**", "", table(summary(rows, lambda r: r["kind"]), cols), ""]
    by_size = sorted(rows, key=lambda r: r["extent_mm"])
    parts += ["**By size** (largest extent)", "", table(summary(by_size, _size_bin), cols), ""]
    if full:
        parts += ["**By object**", "", table(summary(rows, lambda r: r["object"]), cols), ""]
    parts += [
        "**Rejection reasons** (every rejected candidate of every plan)",
        "",
        table(hist, ["reason", "stage", "candidates", "share", "placements"]),
        "",
    ]
    if errors:
        parts += [
            "**No plan written** (exit 1 or 2, by message)",
            "",
            table(
                [{"message": k, "placements": n} for k, n in errors.most_common()], ["message", "placements"]
            ),
            "",
        ]
    if worst:
        parts += [
            "**Worst failures** (one per kind: the most couples fitting the hand, then the most "
            "candidates, and no verified grasp)",
            "",
            table(worst, [*worst[0]]),
            "",
        ]
    if not full:
        parts += ["Per object, and the commands reproducing these: `out/bench/wild.md`."]
    elif worst:
        parts += [
            "Reproduce (from the repository, after `python -m benchmarks.corpus`):",
            "",
            "```sh",
            *(r["command"] for r in worst_rows),
            "```",
        ]
    return "\n".join(parts).rstrip()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.wild", description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a few objects, 2 orientations each (~1 min)")
    ap.add_argument(
        "--limit", type=int, default=None, help="plan only N placements, spread evenly over the corpus"
    )
    ap.add_argument("--out", default=str(OUT), help="folder for wild.json, wild.md and the plans")
    ap.add_argument(
        "--no-reference", action="store_true", help="skip the exhaustive reference of the failures (minutes)"
    )
    ap.add_argument("--update-readme", action="store_true", help="write the short report into README.md")
    a = ap.parse_args(argv)
    out = Path(a.out)
    try:
        res = run(quick=a.quick, limit=a.limit, out=out, reference=not a.no_reference)
    except corpus.CorpusError as exc:
        print(f"wild: error: {exc}", file=sys.stderr)
        return 2
    print()
    print(report(res))
    if a.update_readme:
        print(
            f"\nupdated the objects-in-the-wild section of {update_readme('wild', report(res, full=False))}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
