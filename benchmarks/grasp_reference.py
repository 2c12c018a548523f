"""What the arm can really do at the couples the grasp IK gave up on: an exhaustive
closed-form reference on the "objects in the wild" placements.

Each placement of the wild corpus (``--quick``: its short form) is planned as the wild
benchmark plans it, with the IK path chosen (``--ik snopt`` or ``closed-form``); every planned
couple that ends without a posture (or with the hand blocked at every rotation) is then
searched again on a fine grid: rotations every ``--psi-step`` degrees, both signs, a 5 x 5
grid of the pad face, every branch of the closed form, every posture within the limits
checked (up to ``--checks``). Each failure is classed:

- ``unreachable``: no arm posture puts the hand at the couple;
- ``joint limits``: some do, none within the limits;
- ``hand blocked``: within the limits, but the hand alone meets the scene at each of them;
- ``collision``: within the limits, the hand clear somewhere, every posture collides;
- ``missed``: a verified posture exists (the planner's IK missed it).

``python -m benchmarks.grasp_reference [--quick] [--ik snopt|closed-form]`` prints, per
failure class of the planner's reasons, how the reference classes them.
"""

from __future__ import annotations

import argparse
import io
import json
from collections import Counter, defaultdict
from contextlib import redirect_stderr, redirect_stdout

import numpy as np

from drake_grasp import ik as ik_module
from drake_grasp.grasp_branches import GraspBranches, Grid

from . import corpus
from .common import table
from .wild import OUT, reason_class


def reference(gik, g, y, *, psi_step_deg: float = 3.0, checks: int = 400) -> str:
    """The class of the couple (g, y) on the fine grid (see the module's docstring)."""
    B = gik.branches or GraspBranches.build(gik)
    if B is None:
        return "no closed form"
    face = gik.pad_face
    a = np.linspace(*face.approach, 5)
    t = np.linspace(*face.third, 5)
    slides = np.array([(x, z) for x in a for z in t])
    psi = np.radians(np.arange(0.0, 360.0, psi_step_deg))
    exact = within = 0
    hand_free = False
    margin = gik.options.collision_margin
    for sign in (1, -1):
        for chunk in np.array_split(np.arange(len(psi)), 6):
            grid = Grid.product((sign,), psi[chunk], slides)
            br = B.branches(g, y, grid)
            exact += br.exact
            within += len(br.q)
            if not len(br.q):
                continue
            clear = B.table_gaps(br.R, br.p) >= margin
            tried_hand = set()
            for i in np.argsort(br.cost, kind="stable")[:checks]:
                k = int(br.pose[i])
                if not clear[k] or k in tried_hand:
                    continue
                short, hand, _ = B._shortfall(gik.station.q_full(br.q[i]))
                if short <= 0 and gik.verify(gik.station.q_full(br.q[i]), g, y).ok:
                    return "missed"
                if hand:
                    tried_hand.add(k)
                else:
                    hand_free = True
    if not exact:
        return "unreachable"
    if not within:
        return "joint limits"
    return "collision" if hand_free else "hand blocked"


def run(*, quick: bool, ik: str, limit: int | None) -> dict:
    from drake_grasp import cli

    items = corpus.build(quick=quick)
    todo = corpus.placements(items, 2 if quick else corpus.ORIENTATIONS)
    if limit is not None and limit < len(todo):
        todo = [todo[k] for k in np.unique(np.linspace(0, len(todo) - 1, limit).round().astype(int))]
    failures = []  # (planner's reason class, gik, g, y)
    solve, sweep = ik_module.GraspIK.solve, ik_module.GraspIK.sweep
    seen = {"placements": 0, "couples": 0, "verified": 0}

    def traced_sweep(gik, g, y):
        out = sweep(gik, g, y)
        if not out.arcs:
            failures.append(("the hand meets the scene at every rotation", gik, np.array(g), np.array(y)))
        return out

    def traced_solve(gik, g, y, **kw):
        sol = solve(gik, g, y, **kw)
        seen["couples"] += 1
        seen["verified"] += sol.feasible
        if not sol.feasible:
            failures.append((reason_class(sol.reason), gik, np.array(g), np.array(y)))
        return sol

    ik_module.GraspIK.solve, ik_module.GraspIK.sweep = traced_solve, traced_sweep
    classes = defaultdict(Counter)
    folder = OUT / "reference"
    folder.mkdir(parents=True, exist_ok=True)
    try:
        for p in todo:
            failures.clear()
            out = folder / f"{p.item.name}-{p.index}.plan.json"
            try:
                with redirect_stdout(io.StringIO()), redirect_stderr(io.StringIO()):
                    _plan(cli, p, out, closed_form=ik != "snopt")
            except SystemExit:
                pass
            seen["placements"] += 1
            for why, gik, g, y in failures:
                classes[why][reference(gik, g, y)] += 1
    finally:
        ik_module.GraspIK.solve, ik_module.GraspIK.sweep = solve, sweep
    return {"ik": ik, "quick": quick, "seen": seen, "classes": {k: dict(v) for k, v in classes.items()}}


def _plan(cli, p, out, *, closed_form: bool) -> None:
    """One placement as the command line plans it, with the IK path chosen."""
    import drake_grasp as dg

    o = dg.PlanOptions(plan_motion=False, ik=dg.IKOptions(closed_form=closed_form))
    try:
        dg.plan_grasp(p.item.path, scale=p.item.scale, rpy_deg=p.rpy_deg, options=o).to_json(out)
    except dg.GraspPlanningError:
        pass


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.grasp_reference", description=__doc__)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--ik", choices=("snopt", "closed-form"), default="closed-form")
    ap.add_argument("--limit", type=int, default=None, help="N placements spread over the corpus")
    a = ap.parse_args(argv)
    res = run(quick=a.quick, ik=a.ik, limit=a.limit)
    kinds = ("missed", "collision", "hand blocked", "joint limits", "unreachable")
    rows = [{"planner's reason": k, **v, "total": sum(v.values())} for k, v in res["classes"].items()]
    print(json.dumps(res["seen"]))
    print(table(sorted(rows, key=lambda r: -r["total"]), ["planner's reason", *kinds, "total"]))
    (OUT / f"reference-{a.ik}.json").write_text(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
