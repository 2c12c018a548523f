"""Command line: ``drake-grasp plan OBJECT`` and ``drake-grasp demo``.

Exit codes: 0 a grasp was found; 3 no candidate is feasible (the plan is still written, with
a reason for every candidate); 2 bad input, with a one-line message naming the problem.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

EXIT_OK, EXIT_INPUT, EXIT_NONE = 0, 2, 3
DEMO_OBJECT = Path(__file__).resolve().parent.parent / "models" / "objects" / "bottle.obj"


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse's own usage errors: exit 2 with one line
        self.print_usage(sys.stderr)
        self.exit(EXIT_INPUT, f"drake-grasp: error: {message}\n")


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="drake-grasp", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)
    plan = sub.add_parser("plan", help="plan a pinch grasp of a mesh")
    plan.add_argument("object", help="mesh file (OBJ, STL, PLY, OFF, GLB)")
    _plan_options(plan)
    demo = sub.add_parser("demo", help="plan a grasp of the shipped bottle")
    _plan_options(demo, default_out="out/demo_bottle.plan.json")
    return p


def _plan_options(p, default_out=None):
    p.add_argument("--xyz", nargs=3, type=float, metavar=("X", "Y", "Z"), help="object position [m]")
    p.add_argument("--rpy", nargs=3, type=float, metavar=("R", "P", "Y"), default=(0.0, 0.0, 0.0),
                   help="object roll, pitch, yaw [deg]")  # fmt: skip
    p.add_argument("--scale", type=float, default=1.0, help="multiplies the mesh coordinates")
    p.add_argument("--out", default=default_out, help="plan JSON to write")
    p.add_argument("--force", action="store_true", help="overwrite --out even if it is not a plan")
    p.add_argument("--robot", default=None, help="shipped robot name (default: humanoid_right)")
    p.add_argument("--pitch", type=float, default=None, help="voxel pitch [m]")
    p.add_argument("--margin", type=float, default=None, help="collision margin [m] (default 0.01)")
    p.add_argument("--rule", choices=("score", "lexicographic"), default="score")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def _check_out(out: Path, inputs: list, force: bool) -> None:
    """Refuse to overwrite an input, or a file that is not one of our plans."""
    from .errors import InputError

    if any(out.resolve() == Path(i).resolve() for i in inputs):
        raise InputError(f"--out {out} is one of the input files; choose another path")
    if out.exists() and not force:
        try:
            ours = json.loads(out.read_text()).get("generator") == "drake-grasp"
        except (ValueError, UnicodeDecodeError, AttributeError):
            ours = False
        if not ours:
            raise InputError(f"--out {out} exists and is not a drake-grasp plan; use --force to replace it")


def _summary(plan, out) -> str:
    c = plan.counts
    t = plan.timings_s
    lines = [
        f"object   {plan.object['path']}  (scale {plan.object['scale']:g}, voxel pitch "
        f"{plan.object['voxel_pitch'] * 1000:.2f} mm, {plan.object['voxels']} voxels)",
        f"rays     {c['rays_hit']}/{c['rays']} hit, {c['perpendicular_rays']} perpendicular",
        f"couples  {c['couples']} found, {c['duplicates']} duplicates, {c['too_wide']} too wide, "
        f"{c['too_narrow']} too narrow, {c['oblique']} oblique, {c['fitting']} fit the hand, "
        f"{c['feasible']} feasible",
    ]
    b = plan.best
    if b is None:
        reasons = {}
        for cand in plan.candidates:
            key = cand.reason.split(":")[0]
            reasons[key] = reasons.get(key, 0) + 1
        lines.append(
            "best     none feasible; reasons: " + "; ".join(f"{k} ({n})" for k, n in reasons.items())
        )
    else:
        lines.append(
            f"best     #{plan.best_index}: theta_6 {b.wrist_joint_angle_deg:.1f} deg, elbow elevation "
            f"{b.elbow_elevation_deg:.1f} deg (signed {b.elbow_elevation_signed_deg:.1f}), human "
            f"{b.human_elbow_elevation_deg:.1f} deg, difference {b.elevation_difference_deg:.1f} deg, "
            f"score {b.score:.4f}"
        )
        centre = ", ".join(f"{v:.3f}" for v in b.grasp_center)
        lines.append(f"         width {b.width * 1000:.1f} mm, centre ({centre}) m, "
                     f"Pareto set {len(plan.pareto)}")  # fmt: skip
    stages = ("shape", "contacts", "couples", "setup", "ik", "ranking")
    lines.append("time     " + ", ".join(f"{s} {t[s] * 1000:.0f} ms" for s in stages if s in t)
                 + f"; total {t['total']:.2f} s")  # fmt: skip
    for n in plan.notes:
        lines.append(f"note     {n}")
    if out is not None:
        lines.append(f"wrote    {out}")
    return "\n".join(lines)


def _run_plan(args, object_path: Path) -> int:
    from . import IKOptions, PlanOptions, RankingOptions, plan_grasp

    ik = IKOptions() if args.margin is None else IKOptions(collision_margin=args.margin)
    options = PlanOptions(
        voxel_pitch=args.pitch,
        ik=ik,
        ranking=RankingOptions(rule=args.rule),
        progress=not args.quiet and sys.stderr.isatty(),
    )
    out = Path(args.out) if args.out else None
    if out is not None:
        _check_out(out, [object_path], args.force)
    plan = plan_grasp(
        object_path,
        X_WO=None if args.xyz is None else _pose(args.xyz, args.rpy),
        rpy_deg=args.rpy,
        scale=args.scale,
        robot=args.robot,
        options=options,
    )
    if out is not None:
        plan.to_json(out)
    print(_summary(plan, out))
    return EXIT_OK if plan.best is not None else EXIT_NONE


def _pose(xyz, rpy):
    from .planner import object_pose

    return object_pose(None, xyz=xyz, rpy_deg=rpy)


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    from .errors import GraspPlanningError

    try:
        if args.command == "demo":
            return _run_plan(args, DEMO_OBJECT)
        return _run_plan(args, Path(args.object))
    except GraspPlanningError as exc:
        print(f"drake-grasp: error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except (RuntimeError, ValueError, OSError) as exc:  # a failure we did not foresee
        print(f"drake-grasp: internal error: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("drake-grasp: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
