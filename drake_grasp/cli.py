"""Command line: ``drake-grasp plan OBJECT``, ``drake-grasp plan --scene SCENE.yaml``, ``drake-grasp demo``.

Exit codes: 0 a grasp was found (with its reaching motion, when one was asked for); 3 no
candidate is feasible (the plan is still written, with a reason for every candidate); 4 a grasp
but no reaching motion (the plan is written with the grasp and why); 2 bad input, with a
one-line message naming the problem.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import re
import sys
import time
from pathlib import Path

import numpy as np

EXIT_OK, EXIT_INPUT, EXIT_NONE, EXIT_NO_MOTION = 0, 2, 3, 4
MODELS = Path(__file__).resolve().parent.parent / "models"
DEMO_SCENE = MODELS / "scenes" / "post_blocks_front.yaml"


class _Parser(argparse.ArgumentParser):
    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        # A value such as -1e-05 or -inf is a number, not an option (argparse's own test
        # knows only -1 and -1.5, and would call "--rpy 0 0 -1e-05" two arguments short).
        self._negative_number_matcher = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$|^-(inf|nan)$", re.I)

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
    view.add_argument("--force", action="store_true", help="replace an existing --html that is not ours")
    sub.add_parser("robots", help="list the shipped robots, one per line, name first")
    check = sub.add_parser("check-robot", help="validate a robot file and print its chain, frames and limits")
    check.add_argument("robot", help="robot file (YAML) or a shipped robot's name")
    check.add_argument("--object-margin", type=float, default=0.002,
                       help="object margin the largest radius assumes [m] (default 0.002)")  # fmt: skip
    plot = sub.add_parser("plot", help="write the plan's figures (PNG) to a folder")
    plot.add_argument("plan", help="plan JSON written by 'drake-grasp plan'")
    plot.add_argument("--out", required=True, help="folder for the PNGs")
    plot.add_argument("--force", action="store_true", help="replace existing PNGs there that are not ours")
    from .batch_cli import register

    register(sub)  # batch, sweep: each sets its handler
    fit = sub.add_parser(
        "fit-human", help="fit a human elbow model (Kim, Kim and Park's response surface) to arms"
    )
    fit.add_argument(
        "samples",
        help="CSV: a header naming shoulder_x,shoulder_y,shoulder_z,elbow_x,...,wrist_z, then one arm per "
        "line, in metres in the body frame (x lateral, to the right for a right arm; y forward; z up)",
    )
    fit.add_argument("--out", default=None, help="model file to write, .json (default: SAMPLES.human.json)")
    fit.add_argument(
        "--side", choices=("right", "left"), default="right", help="the recorded arm (default right)"
    )
    fit.add_argument("--force", action="store_true", help="replace --out even if it is not a human model")
    show = sub.add_parser("plot-human", help="plot human models' elbow elevation over the workspace (PNG)")
    show.add_argument(
        "--human",
        action="append",
        default=None,
        help="a model name or fitted file; repeat for more (default: all)",
    )
    show.add_argument("--out", required=True, help="PNG to write")
    show.add_argument("--side", choices=("right", "left"), default="right", help="the arm (default right)")
    show.add_argument("--force", action="store_true", help="replace --out even if it is not a PNG")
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
    p.add_argument("--margin", type=float, default=None,
                   help="collision margin from obstacles and the arm itself [m] (default 0.01)")  # fmt: skip
    p.add_argument("--table-margin", type=float, default=None,
                   help="margin from the table the object rests on [m] (default 0.003)")  # fmt: skip
    p.add_argument("--object-margin", type=float, default=None,
                   help="margin from the grasped object, but for the pads [m] (default 0.002)")  # fmt: skip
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
        help="human model: soechting-dark (default), soechting-accurate, elbow-down, or a FILE.json "
        "written by 'drake-grasp fit-human'",
    )
    p.add_argument("--rule", choices=("score", "lexicographic"), default="score")
    p.add_argument(
        "--gap",
        type=float,
        default=None,
        help="stop when nothing left could beat the best score by more than this, relative and "
        "absolute (default 0.01; 0: the best on the fine grid)",
    )
    p.add_argument(
        "--budget",
        type=_budget,
        default=argparse.SUPPRESS,
        help="fine-grid searches at most, about 0.1 s each (default 32; 'none': no limit)",
    )
    p.add_argument(
        "--certify",
        action="store_true",
        help="search every couple the fast grid declares infeasible on the fine grid too (no budget)",
    )
    p.add_argument(
        "--exhaustive",
        action="store_true",
        help="the reference: --gap 0 --certify (every couple that could win, on the fine grid; minutes)",
    )
    memory_option(p)
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--meshcat", action="store_true", help="show the plan in meshcat and keep serving")
    _view_options(p)


def _budget(text: str) -> int | None:
    """``--budget``: a whole number >= 0, or 'none'."""
    if text.lower() == "none":
        return None
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a whole number or 'none', got {text!r}") from None


def _search_options(args) -> dict:
    """The search's options given on the command line (``--exhaustive``: gap 0, certified)."""
    out = {}
    if args.gap is not None:
        out["gap"] = args.gap
    if "budget" in vars(args):  # given: a number or none
        out["budget"] = args.budget
    if args.certify or args.exhaustive:
        out["certify"] = True
    if args.exhaustive:
        out["gap"] = 0.0
    return out


def memory_option(p) -> None:
    p.add_argument(
        "--max-memory",
        type=float,
        default=4.0,
        metavar="GB",
        help="the most memory a plan's process may hold; past it the plan stops with exit 2, naming "
        "the step (default 4)",
    )


def max_memory(args) -> float:
    """``--max-memory`` in bytes, checked."""
    from .errors import OptionsError

    gb = args.max_memory
    if not (np.isfinite(gb) and gb > 0):
        raise OptionsError(f"--max-memory must be a positive number of GB, got {gb!r}")
    return gb * 1024**3


def _check_outputs(outputs: list, inputs: list, force: bool) -> None:
    """Every output of the run checked before the work (see drake_grasp.outputs)."""
    from .outputs import check_outputs

    check_outputs(outputs, inputs, force=force)


def _plan_inputs(plan) -> list:
    """The files a written plan reads: its object mesh, mesh obstacles and robot files."""
    from .paths import resolve_path

    named = [plan.object.get("path")]
    named += [ob.get("path") for ob in plan.scene.get("obstacles", ()) if isinstance(ob, dict)]
    named += [plan.robot.get(k) for k in ("model_file", "robot_file", "package_xml", "srdf")]
    return [resolve_path(p) for p in named if isinstance(p, str) and p]


def _margins(plan) -> str:
    """The three margins the plan kept, as its options record them."""
    ik = (plan.options or {}).get("ik") or {}
    kept = [(ik.get(f"{k}_margin"), k) for k in ("collision", "table", "object")]
    return "margins " + ", ".join(f"{k} {v * 1000:g} mm" for v, k in kept if v is not None)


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
            + f"; {_margins(plan)}"
        )
    else:
        fixed = (plan.robot.get("elevation") or {}).get("fixed", False)
        lines.append(
            f"best     #{plan.best_index}: theta_6 {b.wrist_joint_angle_deg:.1f} deg, elbow elevation "
            f"{b.elbow_elevation_deg:.1f} deg (signed {b.elbow_elevation_signed_deg:.1f}), human "
            f"{b.human_elbow_elevation_deg:.1f} deg, "
            + (
                "difference not ranked (the arm's geometry fixes the elevation), "
                if fixed
                else f"difference {b.elevation_difference_deg:.1f} deg, "
            )
            + f"score {b.score:.4f}"
        )
        centre = ", ".join(f"{v:.3f}" for v in b.grasp_center)
        lines.append(
            f"         width {b.width * 1000:.1f} mm, centre ({centre}) m, Pareto set {len(plan.pareto)}; "
            + _margins(plan)
        )
        terms = [
            f"{c['name']} {b.criteria[c['name']]:.{3 if c['unit'] == 'N m' else 1}f} {c['unit']}"
            for c in plan.criteria
            if c["name"] in b.criteria
        ]
        lines.append("criteria " + ", ".join(terms))
        r = plan.elevation_range
        if r is not None:
            lines.append(
                f"reach    elbow elevation {r.lo_deg:.1f} to {r.hi_deg:.1f} deg at this grasp (signed "
                f"{r.signed_lo_deg:.1f} to {r.signed_hi_deg:.1f}), least difference "
                f"{r.best_difference_deg:.1f} deg; {r.postures} collision-free postures over "
                f"{r.hand_poses} hand rotations ({r.method})"
            )
    m = plan.motion
    if m is not None:
        k = m.to_dict()["checks"]
        lines.append(
            f"motion   {m.duration:.2f} s, {len(m.t)} samples (max joint step "
            f"{k['max_joint_step_deg']:.2f} deg, max point step {k['max_point_step'] * 1000:.1f} mm), "
            + (
                f"min clearance {k['min_clearance'] * 1000:.1f} mm"
                + (f" ({m.closest_pair[0]} and {m.closest_pair[1]})" if m.closest_pair else "")
                if np.isfinite(m.min_clearance)
                else "clearance > 50 mm"
            )
        )
    like = None if m is None else m.human_likeness
    if like is not None:
        lines.append(
            f"human    elbow RMS {like.rms_deg:.1f} deg, worst {like.worst_deg:.1f} deg at "
            f"{like.worst_time:.2f} s from the human model's, over {like.samples} samples (transfer "
            f"{like.transfer_rms_deg:.1f}, straight stretch {like.approach_rms_deg:.1f}); start: {m.start}"
        )
        for why in like.reasons:
            lines.append(f"         {why}")
    if m is not None and m.shortened_because:
        lines.append(
            f"         pre-grasp backed off {m.pregrasp_distance * 1000:.0f} mm only: {m.shortened_because}"
        )
    if plan.motion_error:
        lines.append(f"motion   none: {plan.motion_error} (exit {EXIT_NO_MOTION})")
    stages = ("load", "shape", "contacts", "couples", "setup", "ik", "ranking", "motion", "elevation_range")
    lines.append(
        "time     "
        + ", ".join(f"{s.replace('elevation_range', 'reach')} {t[s] * 1000:.0f} ms" for s in stages if s in t)
        + f"; total {t['total']:.2f} s"
    )
    for n in plan.notes:
        lines.append(f"note     {n}")
    for written in (out, plot):
        if written is not None:
            lines.append(f"wrote    {written}")
    return "\n".join(lines)


def _run_plan(args, object_path: Path | None, scene_path: Path | None) -> int:
    from . import InputError, PlanOptions, RankingOptions
    from .bounds import memory_ceiling, step
    from .planner import plan_grasp, plan_scene
    from .robots import get_robot

    if (object_path is None) == (scene_path is None):
        raise InputError("give either an OBJECT mesh or --scene SCENE.yaml")
    given = (("collision_margin", args.margin), ("table_margin", args.table_margin),
             ("object_margin", args.object_margin))  # fmt: skip
    margins = {k: v for k, v in given if v is not None}
    extra = {}
    if args.mu is not None:
        extra["friction_coefficient"] = args.mu
    if args.density is not None:
        extra["density"] = args.density
    if args.human is not None:
        extra["human"] = args.human
    options = PlanOptions(
        voxel_pitch=args.pitch,
        ranking=RankingOptions(rule=args.rule),
        strict=args.strict,
        **_search_options(args),
        **extra,
        plan_motion=not args.no_motion,
        progress=not args.quiet and sys.stderr.isatty(),
    ).with_margins(margins)
    from .outputs import Output

    # Without --out the plan is written beside the caller, named after the input.
    out = Path(args.out) if args.out else Path(f"{(object_path or scene_path).stem}.plan.json")
    plot = Path(args.plot) if args.plot else None
    outputs = [Output(out, "--out", "plan")]
    outputs += [Output(plot, "--plot", "png")] if plot is not None else []
    outputs += [Output(Path(args.html), "--html", "html")] if args.html else []
    inputs = [p for p in (object_path, scene_path) if p is not None]
    if args.human is not None and Path(args.human).is_file():
        inputs.append(Path(args.human))
    if scene_path is not None:
        given = {"--xyz": (args.xyz, "xyz"), "--rpy": (args.rpy, "rpy_deg"), "--scale": (args.scale, "scale"),
                 "--body": (args.body, "body")}  # fmt: skip
        for flag, (value, key) in given.items():
            if value is not None:
                raise InputError(f"{flag} does not apply with --scene; set target.{key} in the scene file")
    with memory_ceiling(max_memory(args)):
        if scene_path is not None:
            from .scene import load_scene

            scene = load_scene(scene_path)
            if args.robot is not None:
                scene = scene.with_robot(args.robot)
            # The flags' margins replace the scene file's (which replace the options').
            scene = dataclasses.replace(scene, margins={**scene.margins, **margins})
            scene = dataclasses.replace(scene, robot=get_robot(scene.robot))
            _check_outputs(outputs, [*inputs, *scene.files()], args.force)
            plan = plan_scene(scene, options=options, started=args.started)
        else:
            spec = get_robot(args.robot)
            _check_outputs(outputs, [*inputs, *spec.files()], args.force)
            rpy = tuple(args.rpy) if args.rpy is not None else None
            plan = plan_grasp(
                object_path,
                X_WO=None if args.xyz is None else _pose(args.xyz, rpy or (0.0, 0.0, 0.0)),
                rpy_deg=rpy if args.xyz is None else None,
                scale=1.0 if args.scale is None else args.scale,
                robot=spec,
                options=options,
                body=args.body,
                started=args.started,
            )
        with step("writing the plan"):
            plan.to_json(out)
        if plot is not None and plan.motion is not None:
            from .plots import plot_elbow_response

            with step("plotting the elbow elevation"):
                plot_elbow_response(plan, plot)
        else:
            plot = None
    print(_summary(plan, out, plot))
    if args.meshcat or args.html:
        _run_view(plan, args, wait=args.meshcat)
    if plan.best is None:
        return EXIT_NONE
    return EXIT_NO_MOTION if plan.options.get("plan_motion") and plan.motion is None else EXIT_OK


def _run_view(plan, args, *, wait: bool) -> None:
    """Show a plan (its outputs were checked before)."""
    from .viz import show_plan

    html = Path(args.html) if args.html else None
    view = show_plan(plan, section=args.section, voxels=args.voxels)
    if html is not None:
        view.static_html(html)
        print(f"wrote    {html}")
    if wait:
        print(f"meshcat  {view.url}  (Ctrl-C to stop)", flush=True)
        try:
            while True:
                time.sleep(1.0)
        except KeyboardInterrupt:
            pass


def _run_fit_human(args) -> int:
    from .humans.response_surface import ResponseSurface
    from .humans.samples import read_samples
    from .outputs import Output

    samples = Path(args.samples)
    out = Path(args.out) if args.out else samples.with_name(f"{samples.stem}.human.json")
    _check_outputs([Output(out, "--out", "human")], [samples], args.force)
    arms = read_samples(samples)
    model = ResponseSurface.fit(arms.p_BS, arms.p_BE, arms.p_BR, side=args.side)
    model.save(out)
    span = ", ".join(f"{a} {lo:.2f} to {hi:.2f}" for a, lo, hi in zip("xyz", model.lo, model.hi, strict=True))
    print(
        f"samples  {arms.count} {args.side} arms from {samples} (lines {arms.lines[0]} to {arms.lines[-1]}); "
        f"upper arm {arms.upper_arm:.3f} m, forearm {arms.forearm:.3f} m (medians)"
    )
    print(f"fit      second-order response surface, residual RMS {model.rms_deg:.2f} deg; wrist {span} m")
    print(f"wrote    {out}")
    print(f"use      drake-grasp plan OBJECT --human {out}")
    return EXIT_OK


def _run_plot_human(args) -> int:
    from .humans import names
    from .outputs import Output
    from .plots import plot_human_models

    out = Path(args.out)
    models = args.human or list(names())
    _check_outputs([Output(out, "--out", "png")], [m for m in models if Path(m).is_file()], args.force)
    print(f"wrote    {plot_human_models(models, out, side=args.side)}")
    return EXIT_OK


def _load(path: str):
    from .plan import load_plan

    return load_plan(path)


def _pose(xyz, rpy):
    from .poses import object_pose

    return object_pose(None, xyz=xyz, rpy_deg=rpy)


def main(argv=None) -> int:
    from . import IMPORT_STARTED
    from .errors import GraspPlanningError
    from .lifetime import Terminated, sigterm_unwinds

    args = _parser().parse_args(argv)
    # A process's run counts from its imports; a call from Python, from the call.
    args.started = IMPORT_STARTED if argv is None else time.perf_counter()
    try:
        with sigterm_unwinds():
            return _dispatch(args)
    except GraspPlanningError as exc:
        return _say("error", exc, EXIT_INPUT)
    except ModuleNotFoundError as exc:
        why = f"a package drake-grasp needs is not installed ({exc}); reinstall drake-grasp with pip"
        return _say("error", why, 1)
    except MemoryError:  # outside every step of a plan (drake_grasp.bounds names those)
        return _say("error", "out of memory (--max-memory sets the ceiling of a plan)", EXIT_INPUT)
    except KeyboardInterrupt:
        return _say("interrupted", None, 130)
    except Terminated:
        return _say("terminated", None, 143)
    except Exception as exc:  # a failure we did not foresee: one line, not a traceback
        if os.environ.get("DRAKE_GRASP_DEBUG"):
            raise
        why = f"{type(exc).__name__}: {exc} (DRAKE_GRASP_DEBUG=1 shows where)"
        return _say("internal error", why, 1)


def _dispatch(args) -> int:
    from .errors import InputError

    if hasattr(args, "handler"):
        return args.handler(args)
    if args.command == "demo":
        return _run_plan(args, None, DEMO_SCENE)
    if args.command == "view":
        from .outputs import Output

        plan = _load(args.plan)
        if args.html:
            outputs = [Output(Path(args.html), "--html", "html")]
            _check_outputs(outputs, [Path(args.plan), *_plan_inputs(plan)], args.force)
        _run_view(plan, args, wait=args.wait or not args.html)
        return EXIT_OK
    if args.command == "robots":
        from .robots import get_robot, shipped_robots

        for name in shipped_robots():
            spec = get_robot(name)
            print(f"{name}\t{len(spec.joint_names)}-DOF {spec.side} arm\t{spec.model_file.name}")
        return EXIT_OK
    if args.command == "check-robot":
        from .errors import OptionsError
        from .robots import check_robot
        from .settings import MARGIN_MAX

        if not 0 <= args.object_margin < MARGIN_MAX:
            raise OptionsError(
                f"--object-margin must be in [0, {MARGIN_MAX:g}) m, got {args.object_margin:g}"
            )
        print("\n".join(check_robot(args.robot, margin=args.object_margin).lines()))
        print("ok       the robot file is valid")
        return EXIT_OK
    if args.command == "fit-human":
        return _run_fit_human(args)
    if args.command == "plot-human":
        return _run_plot_human(args)
    if args.command == "plot":
        from .outputs import Output
        from .plots import figures, plot_all

        plan = _load(args.plan)
        folder = Path(args.out)
        if folder.exists() and not folder.is_dir():
            raise InputError(f"--out {folder} is a file; plot writes its figures into a folder")
        outputs = [Output(folder / name, "--out", "png") for name in figures(plan)]
        _check_outputs(outputs, [Path(args.plan), *_plan_inputs(plan)], args.force)
        for made in plot_all(plan, folder):
            print(f"wrote    {made}")
        return EXIT_OK
    obj = Path(args.object) if args.object else None
    return _run_plan(args, obj, Path(args.scene) if args.scene else None)


def _say(what: str, why, code: int) -> int:
    """One line on stderr, whatever the message holds."""
    text = f"drake-grasp: {what}" if why is None else f"drake-grasp: {what}: {why}"
    print(" ".join(text.split()), file=sys.stderr)
    return code


if __name__ == "__main__":
    sys.exit(main())
