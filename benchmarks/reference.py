"""The default search against the reference (``--exhaustive``: ``gap=0, certify=True``).

For each case the default planner and the reference plan the same couples (grasp only). The
reference searches every couple that could beat its best on the fine grid, and every couple
the fast grid declares infeasible too (``drake_grasp.search``); its best score is the truth
the default is held against:

- the best score's gap, absolute and relative (goal: within 1 %, or 0.01, of the
  reference's; a default score below the reference's counts as met);
- whether the default's certificate holds: its reported bound at most the reference's best
  (``bound_ok``);
- whether the best couple agrees;
- couples the default declared infeasible that the reference solves (goal: none), with
  examples: ``missed``, those it declared on the fine grid (``search`` "reference");
  ``fast_only``, those whose infeasibility rests on the fast grid alone (the plan says so),
  and ``fast_only_solved``, how many of them the reference solves; then the default once
  more with ``certify`` (every such couple searched on the fine grid): ``proved_missed``
  (goal: none), its score and time (none for an arm without a closed form, which has no
  fine grid).

Cases: every shipped object with every shipped robot, every shipped scene, and a grid of 36
bottle positions for the default arm (x 0.25, 0.35, 0.45 m; y -0.25, -0.10, 0.05, 0.20 m;
z 0, 0.175, 0.35 m). Off the table (z > 0) the bottle stands on a support, a 5 x 5 cm box
from the table up to 1 mm below its base, an obstacle like any other.

``python -m benchmarks.reference [--quick] [--only TEXT ...] [--reuse] [--update-readme]``
prints this run's table (and writes it into the README's ``reference`` block) and keeps its
rows in ``out/bench/reference.json`` (a case this run did not plan keeps the row of the run
that did); ``--quick`` is a slice (the bottle with the two 6-joint humanoid arms, two
scenes, six grid cells).
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

import numpy as np

from .common import table, update_readme

ROBOTS = ("humanoid_right", "humanoid_left", "humanoid7_right", "ur5e", "ur5_pinch", "panda")
OBJECTS = ("bottle", "box", "ball", "mug")
GRID_X = (0.25, 0.35, 0.45)
GRID_Y = (-0.25, -0.10, 0.05, 0.20)
GRID_Z = (0.0, 0.175, 0.35)
SUPPORT = 0.05  # [m] side of the support box under a raised bottle
REL, ABS = 0.01, 0.01  # the goal: within 1 % or 0.01 of the reference's best score
INFEASIBLE = ("no_posture", "unverified", "hand_blocked", "elbow_undefined")
OUT = Path(__file__).resolve().parent.parent / "out" / "bench"


@dataclass(frozen=True)
class Case:
    robot: str
    object: str | None = None
    scene: str | None = None
    xyz: tuple | None = None

    @property
    def name(self) -> str:
        if self.scene:
            return self.scene
        if self.xyz is not None:
            return f"{self.object} at ({self.xyz[0]:.2f}, {self.xyz[1]:.2f}, {self.xyz[2]:.3g})"
        return self.object

    def plan(self, options):
        import drake_grasp as dg
        from drake_grasp.paths import MODELS_DIR

        if self.robot == "panda":  # its short fingers need the smaller margin (README)
            options = _with_margin(options, 0.005)
        if self.scene:
            return dg.plan_scene(MODELS_DIR / "scenes" / self.scene, options=options)
        path = MODELS_DIR / "objects" / f"{self.object}.obj"
        if self.xyz is None:
            return dg.plan_grasp(path, robot=self.robot, options=options)
        from pydrake.geometry import Box
        from pydrake.math import RigidTransform

        from drake_grasp.scene import Obstacle

        x, y, z = self.xyz
        obstacles = ()
        if z > 0:
            top = z - 0.001
            obstacles = (Obstacle("support", Box(SUPPORT, SUPPORT, top), RigidTransform([x, y, top / 2])),)
        return dg.plan_grasp(path, robot=self.robot, X_WO=RigidTransform([x, y, z]), obstacles=obstacles,
                             options=options)  # fmt: skip


def _with_margin(options, margin: float):
    import dataclasses

    return dataclasses.replace(options, ik=dataclasses.replace(options.ik, collision_margin=margin))


def installed(robot: str) -> bool:
    if robot not in ("panda", "ur5_pinch"):
        return True
    try:
        metadata.distribution("example-robot-data")
        return True
    except metadata.PackageNotFoundError:
        return False


def cases(*, quick: bool = False) -> list:
    robots = [r for r in ROBOTS if installed(r)]
    from drake_grasp.paths import MODELS_DIR

    scenes = [p.name for p in sorted((MODELS_DIR / "scenes").glob("*.yaml"))]
    grid = [(x, y, z) for z in GRID_Z for x in GRID_X for y in GRID_Y]
    if quick:  # the humanoid arms (minutes each); the others' references take far longer
        return (
            [Case(r, "bottle") for r in ("humanoid_right", "humanoid_left")]
            + [Case("humanoid_right", scene=s) for s in scenes[:2]]
            + [Case("humanoid_right", "bottle", xyz=grid[k]) for k in (0, 7, 14, 21, 28, 35)]
        )
    return (
        [Case(r, o) for r in robots for o in OBJECTS]
        + [Case("humanoid_right", scene=s) for s in scenes]
        + [Case("humanoid_right", "bottle", xyz=p) for p in grid]
    )


def _slug(case: Case) -> str:
    return "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in f"{case.robot}-{case.name}")


def compare(case: Case, *, reuse: bool = False, out: Path = OUT) -> dict:
    """Plan the case fast and exhaustively and compare them. The reference plan is kept in
    ``out/reference/`` (``reuse``: taken from there when it is, as the fast planner changes
    and the reference does not)."""
    import drake_grasp as dg
    from drake_grasp.evaluate import EVALUATOR

    row = {"robot": case.robot, "case": case.name}
    plans, seconds = {}, {}
    kept = out / "reference" / f"{_slug(case)}.plan.json"
    settings = {"fast": {}, "proved": {"certify": True}, "reference": {"gap": 0.0, "certify": True}}
    for kind, exhaustive in (("fast", False), ("proved", False), ("reference", True)):
        if exhaustive and reuse and kept.is_file():
            plans[kind] = dg.load_plan(kept)
            seconds[kind] = float(json.loads(kept.read_text()).get("timings_s", {}).get("total", np.nan))
            continue
        EVALUATOR._idle = None  # each plan builds its station, as a command-line run does
        t = time.perf_counter()
        try:
            plans[kind] = case.plan(dg.PlanOptions(plan_motion=False, **settings[kind]))
        except dg.GraspPlanningError as exc:
            row["error"] = f"{type(exc).__name__}: {exc}"
            return row
        seconds[kind] = time.perf_counter() - t
        if exhaustive:
            kept.parent.mkdir(parents=True, exist_ok=True)
            plans[kind].to_json(kept)
    fast, proved, ref = plans["fast"], plans["proved"], plans["reference"]
    if fast.search and fast.search["bound_kind"] == "known":  # no closed form: nothing to certify on
        proved = None
    a = None if fast.best is None else fast.best.score
    b = None if ref.best is None else ref.best.score

    def solved(plan, search):  # its infeasible couples (by that search) the reference solves
        infeasible = (c for c in plan.candidates if c.code in INFEASIBLE and c.search in search)
        return [c.index for c in infeasible if ref.candidates[c.index].feasible]

    missed = solved(fast, ("reference", None))
    fast_only = sum(c.code in INFEASIBLE and c.search == "fast" for c in fast.candidates)
    proved_missed = None if proved is None else solved(proved, ("fast", "reference", None))
    row.update(
        fast_best=fast.best_index,
        fast_score=a,
        reference_best=ref.best_index,
        reference_score=b,
        gap=None if a is None or b is None else a - b,
        bound=(fast.search or {}).get("bound"),
        bound_ok=b is None or (fast.search or {}).get("bound") is None or fast.search["bound"] <= b + 1e-9,
        nodes=sum((fast.search or {}).get("expanded", {}).values()),
        gap_rel=None if a is None or b is None or b == 0 else (a - b) / b,
        same_couple=fast.best_index == ref.best_index,
        fast_feasible=fast.counts["feasible"],
        reference_feasible=ref.counts["feasible"],
        declared_infeasible=sum(c.code in INFEASIBLE for c in fast.candidates),
        missed=len(missed),
        missed_examples=[
            f"#{i}: fast '{fast.candidates[i].reason[:80]}', reference score {ref.candidates[i].score:.4g}"
            for i in missed[:3]
        ],
        fast_only=fast_only,
        fast_only_solved=len(solved(fast, ("fast",))),
        proved_missed=None if proved is None else len(proved_missed),
        proved_score=None if proved is None or proved.best is None else proved.best.score,
        fast_s=seconds["fast"],
        proved_s=seconds["proved"],
        reference_s=seconds["reference"],
    )
    row["within"] = within(a, b)
    row["proved_within"] = None if proved is None else within(row["proved_score"], b)
    return row


def within(fast_score, reference_score) -> bool:
    """The goal: the fast best score within 1 % or 0.01 of the reference's (or below it);
    no grasp where the reference has none."""
    if reference_score is None:
        return True
    if fast_score is None:
        return False
    return fast_score <= reference_score + max(ABS, REL * reference_score)


def goal_rows(rows: list) -> list:
    """The two goals of the reference, over every case compared."""
    done = [r for r in rows if "error" not in r]
    if not done:
        return []
    off = [r for r in done if not r["within"]]
    scored = [r for r in done if r["gap"] is not None] or done  # both without a grasp: no gap
    worst = max(off or scored, key=lambda r: r["gap_rel"] or 0.0)  # a case off the goal, if any
    missed = [r for r in done if r["missed"] or r.get("proved_missed")]
    fast_only = [r for r in done if r.get("fast_only_solved")]
    return [
        {
            "goal": f"default best score within {REL:.0%} or {ABS:g} of the reference ({len(done)} cases)",
            "measured": f"{len(done) - len(off)} of {len(done)} within; worst {worst['robot']} "
            f"{worst['case']}: {_score(worst['fast_score'])} vs {_score(worst['reference_score'])}",
            "met": "yes" if not off else "no",
        },
        {
            "goal": "no couple declared infeasible that the reference solves",
            "measured": f"{sum(r['missed'] for r in done)} couples in default plans (on the reference's "
            f"search), {sum(r.get('proved_missed') or 0 for r in done)} with certify, in "
            f"{len(missed)} cases; default plans leave {sum(r.get('fast_only', 0) for r in done)} "
            f"to the fast search alone, saying so, of which the reference solves "
            f"{sum(r.get('fast_only_solved', 0) for r in done)} (in {len(fast_only)} cases)"
            + (
                f" (e.g. {missed[0]['robot']} {missed[0]['case']} {missed[0]['missed_examples'][0]})"
                if missed and missed[0]["missed_examples"]
                else ""
            ),
            "met": "yes" if not missed else "no",
        },
        {
            "goal": "the default's reported bound at most the reference's best (a valid certificate)",
            "measured": f"{sum(bool(r.get('bound_ok', True)) for r in done)} of {len(done)}",
            "met": "yes" if all(r.get("bound_ok", True) for r in done) else "no",
        },
    ]


def _seconds(v) -> str:
    return "n/a" if v is None else f"{v:.1f} s"


def _score(v) -> str:
    return "none" if v is None else f"{v:.4g}"


COLUMNS = [
    "robot", "case", "fast_score", "reference_score", "gap", "gap_rel", "within", "bound", "bound_ok",
    "nodes", "same_couple", "fast_feasible", "reference_feasible", "declared_infeasible", "missed",
    "fast_only", "fast_only_solved", "proved_missed", "proved_within", "fast_s", "proved_s", "reference_s",
]  # fmt: skip


def run(*, quick: bool = False, only=(), reuse: bool = False, out: Path = OUT) -> list:
    rows = []
    for case in cases(quick=quick):
        if only and not any(t in f"{case.robot} {case.name}" for t in only):
            continue
        row = compare(case, reuse=reuse, out=out)
        rows.append(row)
        if "error" in row:
            print(f"  {case.robot} {case.name}: {row['error']}", flush=True)
        else:
            print(
                f"  {case.robot:16s} {case.name:30s} fast {_score(row['fast_score']):>8s} reference "
                f"{_score(row['reference_score']):>8s} missed {row['missed']} fast only {row['fast_only']} "
                f"({row['fast_only_solved']} solved) proved missed {row['proved_missed']} "
                f"({_seconds(row['proved_s'])}, reference {_seconds(row['reference_s'])})",
                flush=True,
            )
    keep(out / "reference.json", rows)
    return rows


def keep(path: Path, rows: list) -> list:
    """This run's rows into the table kept at ``path``, each with the commit it was measured
    at; a case of an earlier run that this one did not plan keeps its row (an ``--only``
    slice does not drop the rest). Returns the kept table, in the order of :func:`cases`."""
    from .common import commit

    at = commit()
    kept = json.loads(path.read_text()) if path.is_file() else []
    new = {(r["robot"], r["case"]): dict(r, commit=at) for r in rows}
    table_rows = {(r["robot"], r["case"]): r for r in kept} | new
    order = {(c.robot, c.name): k for k, c in enumerate(cases())}
    out = sorted(table_rows.values(), key=lambda r: order.get((r["robot"], r["case"]), len(order)))
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(out, indent=1, default=str))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.reference", description=__doc__)
    ap.add_argument(
        "--quick", action="store_true", help="a slice: the bottle with each robot, two scenes, six cells"
    )
    ap.add_argument("--only", nargs="+", default=(), help="cases whose robot or name contains one of these")
    ap.add_argument("--reuse", action="store_true", help="reference plans kept from an earlier run")
    ap.add_argument("--update-readme", action="store_true", help="write the tables into README.md")
    a = ap.parse_args(argv)
    rows = run(quick=a.quick, only=a.only, reuse=a.reuse)
    for r in rows:
        for e in r.get("missed_examples", []):
            print(f"  missed, {r['robot']} {r['case']} {e}")
    text = report(rows)
    print(text)
    if a.update_readme:
        update_readme("reference", text)
    return 0


def report(rows: list) -> str:
    """The goals, then the table of the cases compared (a run's own rows)."""
    done = [r for r in rows if "error" not in r]
    return "\n".join([table(goal_rows(rows), ["goal", "measured", "met"]), "", table(done, COLUMNS)])


if __name__ == "__main__":
    raise SystemExit(main())
