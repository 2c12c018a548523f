"""Command line: ``drake-grasp plan OBJECT``, ``drake-grasp plan --scene SCENE.yaml``, ``drake-grasp demo``.

Exit codes: 0 a grasp was found (with its reaching motion, when one was asked for); 3 no
candidate is feasible (the plan is still written, with a reason for every candidate); 4 a grasp
but no reaching motion (the plan is written with the grasp and why); 2 bad input, with a
one-line message naming the problem.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

EXIT_OK, EXIT_INPUT, EXIT_NONE, EXIT_NO_MOTION = 0, 2, 3, 4
MODELS = Path(__file__).resolve().parent.parent / "models"
DEMO_SCENE = MODELS / "scenes" / "post_blocks_front.yaml"


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse's own usage errors: exit 2 with one line
        self.print_usage(sys.stderr)
        self.exit(EXIT_INPUT, f"drake-grasp: error: {message}\n")


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="drake-grasp", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)
    plan = sub.add_parser("plan", help="plan a pinch grasp of a mesh, or of the target of a scene")
    plan.add_argument("object", nargs="?", help="mesh file (OBJ, STL, PLY, OFF, GLB)")
    plan.add_argument("--scene", help="scene file (YAML): target, obstacles, table, robot")
    _plan_options(plan)
    demo = sub.add_parser("demo", help="plan the grasp and motion of a shipped scene with an obstacle")
    _plan_options(demo, default_out="out/demo.plan.json", default_plot="out/demo_elbow.png")
    view = sub.add_parser("view", help="show a plan in meshcat (live), or write it as a static HTML page")
    view.add_argument("plan", help="plan JSON written by 'drake-grasp plan'")
    _view_options(view)
    view.add_argument("--wait", action="store_true", help="keep serving after writing --html")
    sub.add_parser("robots", help="list the shipped robots, one per line, name first")
    check = sub.add_parser("check-robot", help="validate a robot file and print its chain, frames and limits")
    check.add_argument("robot", help="robot file (YAML) or a shipped robot's name")
    plot = sub.add_parser("plot", help="write the plan's figures (PNG) to a folder")
    plot.add_argument("plan", help="plan JSON written by 'drake-grasp plan'")
    plot.add_argument("--out", required=True, help="folder for the PNGs")
    return p


def _view_options(p):
    p.add_argument("--html", help="write a self-contained HTML replay (no server, no network)")
    p.add_argument(
        "--section", type=int, default=None, help="section whose rays to draw (default: the best's)"
    )
    p.add_argument("--voxels", action="store_true", help="show the voxels at first (toggle in meshcat)")


def _plan_options(p, default_out=None, default_plot=None):
    p.add_argument("--xyz", nargs=3, type=float, metavar=("X", "Y", "Z"), help="object position [m]")
    p.add_argument("--rpy", nargs=3, type=float, metavar=("R", "P", "Y"), default=None,
                   help="object roll, pitch, yaw [deg] (default 0 0 0)")  # fmt: skip
    p.add_argument("--scale", type=float, default=None, help="multiplies the mesh coordinates (default 1)")
    p.add_argument("--out", default=default_out, help="plan JSON to write (default: NAME.plan.json here)")
    p.add_argument("--plot", default=default_plot, help="PNG of the elbow elevation over the motion")
    p.add_argument("--no-motion", action="store_true", help="plan the grasp only, not the reaching motion")
    p.add_argument("--force", action="store_true", help="replace --out/--plot even if not ours")
    p.add_argument("--robot", default=None, help="shipped robot name or ROBOT.yaml (default: humanoid_right)")
    p.add_argument("--pitch", type=float, default=None, help="voxel pitch [m]")
    p.add_argument("--margin", type=float, default=None, help="collision margin [m] (default 0.01)")
    p.add_argument(
        "--table-margin",
        type=float,
        default=None,
        help="margin from the table the object rests on [m] (default 0.003)",
    )
    p.add_argument("--strict", action="store_true",
                   help="the paper's rule: perpendicular COM rays; theta_6 and elevation only")  # fmt: skip
    p.add_argument(
        "--mu", type=float, default=None, help="friction coefficient of the antipodal rule (default 0.5)"
    )
    p.add_argument("--density", type=float, default=None, help="object density [kg/m^3] (default 500)")
    p.add_argument("--body", type=int, default=None, help="which body to grasp when the mesh holds several")
    p.add_argument(
        "--human",
        default=None,
        help="human model: soechting-dark (default), soechting-accurate, elbow-down, FILE",
    )
    p.add_argument("--rule", choices=("score", "lexicographic"), default="score")
    p.add_argument(
        "--exhaustive", action="store_true", help="the reference: every fitting couple, finely (minutes)"
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--workers", type=int, default=1, help="processes planning candidates in parallel")
    p.add_argument("--meshcat", action="store_true", help="show the plan in meshcat and keep serving")
    _view_options(p)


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


def _check_png(path: Path, inputs: list, force: bool) -> None:
    from .errors import InputError

    if any(path.resolve() == Path(i).resolve() for i in inputs):
        raise InputError(f"--plot {path} is one of the input files; choose another path")
    if path.suffix.lower() != ".png":
        raise InputError(f"--plot {path} must end in .png")
    if path.exists() and not force and path.read_bytes()[:8] != b"\x89PNG\r\n\x1a\n":
        raise InputError(f"--plot {path} exists and is not a PNG; use --force to replace it")


def _summary(plan, out, plot=None) -> str:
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
    if plan.scene.get("obstacles"):
        names = ", ".join(o["name"] for o in plan.scene["obstacles"])
        lines.insert(1, f"scene    {plan.scene.get('source') or ''}  obstacles: {names}")
    b = plan.best
    if b is None:
        reasons = {}
        for cand in plan.candidates:
            reasons[cand.code] = reasons.get(cand.code, 0) + 1
        lines.append(
            "best     none feasible; reasons: "
            + "; ".join(
                f"{k.replace('_', ' ')} ({n})" for k, n in sorted(reasons.items(), key=lambda kv: -kv[1])
            )
        )
    else:
        lines.append(
            f"best     #{plan.best_index}: theta_6 {b.wrist_joint_angle_deg:.1f} deg, elbow elevation "
            f"{b.elbow_elevation_deg:.1f} deg (signed {b.elbow_elevation_signed_deg:.1f}), human "
            f"{b.human_elbow_elevation_deg:.1f} deg, difference {b.elevation_difference_deg:.1f} deg, "
            f"score {b.score:.4f}"
        )
        centre = ", ".join(f"{v:.3f}" for v in b.grasp_center)
        lines.append(
            f"         width {b.width * 1000:.1f} mm, centre ({centre}) m, Pareto set {len(plan.pareto)}"
        )
        terms = [
            f"{c['name']} {b.criteria[c['name']]:.{3 if c['unit'] == 'N m' else 1}f} {c['unit']}"
            for c in plan.criteria
            if c["name"] in b.criteria
        ]
        lines.append("criteria " + ", ".join(terms))
    m = plan.motion
    if m is not None:
        k = m.to_dict()["checks"]
        lines.append(
            f"motion   {m.duration:.2f} s, {len(m.t)} samples (max joint step "
            f"{k['max_joint_step_deg']:.2f} deg, max point step {k['max_point_step'] * 1000:.1f} mm), "
            + (
                f"min clearance {k['min_clearance'] * 1000:.1f} mm"
                if np.isfinite(m.min_clearance)
                else "clearance > 50 mm"
            )
        )
    if m is not None and m.shortened_because:
        lines.append(
            f"         pre-grasp backed off {m.pregrasp_distance * 1000:.0f} mm only: {m.shortened_because}"
        )
    if plan.motion_error:
        lines.append(f"motion   none: {plan.motion_error} (exit {EXIT_NO_MOTION})")
    stages = ("shape", "contacts", "couples", "setup", "ik", "ranking", "motion")
    lines.append(
        "time     "
        + ", ".join(f"{s} {t[s] * 1000:.0f} ms" for s in stages if s in t)
        + f"; total {t['total']:.2f} s"
    )
    for n in plan.notes:
        lines.append(f"note     {n}")
    for written in (out, plot):
        if written is not None:
            lines.append(f"wrote    {written}")
    return "\n".join(lines)


def _run_plan(args, object_path: Path | None, scene_path: Path | None) -> int:
    from . import IKOptions, InputError, MotionOptions, PlanOptions, RankingOptions
    from .planner import plan_grasp, plan_scene

    if (object_path is None) == (scene_path is None):
        raise InputError("give either an OBJECT mesh or --scene SCENE.yaml")
    margins = {}
    if args.margin is not None:
        margins["collision_margin"] = args.margin
    if args.table_margin is not None:
        margins["table_margin"] = args.table_margin
    extra = {}
    if args.mu is not None:
        extra["friction_coefficient"] = args.mu
    if args.density is not None:
        extra["density"] = args.density
    if args.human is not None:
        extra["human"] = args.human
    options = PlanOptions(
        voxel_pitch=args.pitch,
        ik=IKOptions(**margins),
        motion=MotionOptions() if args.margin is None else MotionOptions(margin=args.margin),
        ranking=RankingOptions(rule=args.rule),
        strict=args.strict,
        exhaustive=args.exhaustive,
        **extra,
        plan_motion=not args.no_motion,
        workers=args.workers,
        progress=not args.quiet and sys.stderr.isatty(),
    )
    # Without --out the plan is written beside the caller, named after the input.
    out = Path(args.out) if args.out else Path(f"{(object_path or scene_path).stem}.plan.json")
    plot = Path(args.plot) if args.plot else None
    inputs = [p for p in (object_path, scene_path) if p is not None]
    if out is not None:
        _check_out(out, inputs, args.force)
    if plot is not None:
        _check_png(plot, inputs, args.force)
    if scene_path is not None:
        given = {"--xyz": (args.xyz, "xyz"), "--rpy": (args.rpy, "rpy_deg"), "--scale": (args.scale, "scale"),
                 "--body": (args.body, "body")}  # fmt: skip
        for flag, (value, key) in given.items():
            if value is not None:
                raise InputError(f"{flag} does not apply with --scene; set target.{key} in the scene file")
        from .scene import load_scene

        scene = load_scene(scene_path)
        if args.robot is not None:
            scene = scene.with_robot(args.robot)
        plan = plan_scene(scene, options=options)
    else:
        rpy = tuple(args.rpy) if args.rpy is not None else None
        plan = plan_grasp(
            object_path,
            X_WO=None if args.xyz is None else _pose(args.xyz, rpy or (0.0, 0.0, 0.0)),
            rpy_deg=rpy if args.xyz is None else None,
            scale=1.0 if args.scale is None else args.scale,
            robot=args.robot,
            options=options,
            body=args.body,
        )
    if out is not None:
        plan.to_json(out)
    if plot is not None and plan.motion is not None:
        from .plots import plot_elbow_response

        plot_elbow_response(plan, plot)
    else:
        plot = None
    print(_summary(plan, out, plot))
    if args.meshcat or args.html:
        _run_view(plan, args, inputs, wait=args.meshcat)
    if plan.best is None:
        return EXIT_NONE
    return EXIT_NO_MOTION if plan.options.get("plan_motion") and plan.motion is None else EXIT_OK


def _run_view(plan, args, inputs, *, wait: bool) -> None:
    from .errors import InputError
    from .viz import show_plan

    html = Path(args.html) if args.html else None
    if html is not None:
        if any(html.resolve() == Path(i).resolve() for i in inputs):
            raise InputError(f"--html {html} is one of the input files; choose another path")
        if html.exists() and not args.force and b"meshcat" not in html.read_bytes()[:200000]:
            raise InputError(f"--html {html} exists and is not a meshcat page; use --force to replace it")
    view = show_plan(plan, section=args.section, voxels=args.voxels)
    if html is not None:
        view.static_html(html)
        print(f"wrote    {html}")
    if wait:
        print(f"meshcat  {view.url}  (Ctrl-C to stop)", flush=True)
        import time

        try:
            while True:
                time.sleep(1.0)
        except KeyboardInterrupt:
            pass


def _load(path: str):
    from .plan import load_plan

    return load_plan(path)


def _pose(xyz, rpy):
    from .planner import object_pose

    return object_pose(None, xyz=xyz, rpy_deg=rpy)


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    from .errors import GraspPlanningError

    try:
        if args.command == "demo":
            return _run_plan(args, None, DEMO_SCENE)
        if args.command == "view":
            plan = _load(args.plan)
            _run_view(plan, args, [args.plan], wait=args.wait or not args.html)
            return EXIT_OK
        if args.command == "robots":
            from .robots import get_robot, shipped_robots

            for name in shipped_robots():
                spec = get_robot(name)
                print(f"{name}\t{len(spec.joint_names)}-DOF {spec.side} arm\t{spec.model_file.name}")
            return EXIT_OK
        if args.command == "check-robot":
            from .robots import check_robot

            print("\n".join(check_robot(args.robot).lines()))
            print("ok       the robot file is valid")
            return EXIT_OK
        if args.command == "plot":
            from .plots import plot_all

            for made in plot_all(_load(args.plan), args.out):
                print(f"wrote    {made}")
            return EXIT_OK
        obj = Path(args.object) if args.object else None
        return _run_plan(args, obj, Path(args.scene) if args.scene else None)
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
