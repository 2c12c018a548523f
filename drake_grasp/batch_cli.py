"""The ``batch`` and ``sweep`` sub-commands of ``drake-grasp``.

``drake-grasp batch MANIFEST --out DIR`` plans every row of a manifest (CSV or YAML, see
:mod:`~drake_grasp.manifest`) on a Dask cluster; ``drake-grasp sweep OBJECT --orientations
N`` plans one object at N seeded random orientations the same way. Both write
``DIR/plans/ROW.plan.json``, ``DIR/results.csv`` and ``DIR/results.parquet``, a summary
(``DIR/summary.md``, also printed) and figures; a rerun plans only the rows not yet
finished. Exit 0 once every row has a record (whatever each row's own exit), 2 for a bad
manifest or option, 130 when interrupted (the finished rows stay).
"""

from __future__ import annotations

import sys
from pathlib import Path


def register(sub) -> None:
    """Add ``batch`` and ``sweep`` to the command line's sub-parsers."""
    batch = sub.add_parser("batch", help="plan every row of a manifest (CSV or YAML) on a Dask cluster")
    batch.add_argument("manifest", help="manifest file (.csv or .yaml)")
    batch.add_argument("--out", required=True, help="output folder (plans, results table, figures)")
    batch.add_argument("--no-motion", action="store_true", help="grasp only, for rows that do not say")
    _run_options(batch)
    batch.set_defaults(handler=run_batch_command)
    sweep = sub.add_parser("sweep", help="plan one object at N seeded random orientations")
    sweep.add_argument("object", help="mesh file (OBJ, STL, PLY, OFF, GLB)")
    sweep.add_argument("--orientations", type=int, required=True, help="how many orientations")
    sweep.add_argument("--seed", type=int, default=0, help="seed of the orientations (default 0)")
    sweep.add_argument("--out", default=None, help="output folder (default: sweep-NAME here)")
    sweep.add_argument("--no-motion", action="store_true", help="plan the grasp only")
    sweep.add_argument("--robot", default=None, help="shipped robot name or ROBOT.yaml")
    sweep.add_argument("--scale", type=float, default=None, help="multiplies the mesh coordinates")
    for flag, what in (("--margin", "collision margin [m]"), ("--table-margin", "table margin [m]"),
                       ("--object-margin", "margin from the grasped object [m]"),
                       ("--pitch", "voxel pitch [m]"), ("--mu", "friction coefficient"),
                       ("--density", "object density [kg/m^3]")):  # fmt: skip
        sweep.add_argument(flag, type=float, default=None, help=what)
    sweep.add_argument("--rule", choices=("score", "lexicographic"), default=None)
    sweep.add_argument("--strict", action="store_true", help="the paper's rule")
    _run_options(sweep)
    sweep.set_defaults(handler=run_sweep_command)


def _run_options(p) -> None:
    p.add_argument("--workers", type=int, default=None, help="local cluster processes (default: 1 per core)")
    p.add_argument("--scheduler", default=None, help="address of an existing Dask scheduler instead")
    p.add_argument("--verify", action="store_true", help="run the independent plan checker on each grasp")
    p.add_argument("--retry-failed", action="store_true", help="plan again rows that failed with exit 1")
    p.add_argument("--no-plans", action="store_true", help="write the table only, no plan files")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    from .cli import memory_option

    memory_option(p)


def run_batch_command(args) -> int:
    from .manifest import load_manifest

    rows = load_manifest(args.manifest, defaults={"motion": False} if args.no_motion else None)
    return _run(args, rows, Path(args.out), sweep=False)


def run_sweep_command(args) -> int:
    from .manifest import make_rows

    values = {"object": args.object, "orientations": args.orientations, "seed": args.seed}
    for key in (
        "robot",
        "scale",
        "margin",
        "table_margin",
        "object_margin",
        "pitch",
        "mu",
        "density",
        "rule",
    ):
        if getattr(args, key) is not None:
            values[key] = getattr(args, key)
    if args.strict:
        values["strict"] = True
    if args.no_motion:
        values["motion"] = False
    rows = make_rows(values)
    return _run(args, rows, Path(args.out or f"sweep-{Path(args.object).stem}"), sweep=True)


def _run(args, rows, out: Path, *, sweep: bool) -> int:
    from . import batch, batch_report
    from .cli import max_memory

    if args.workers is not None and args.workers < 1:
        raise batch.BatchError(f"--workers must be at least 1, got {args.workers}")
    if args.verify and batch.verifier() is None:
        print(f"note     no plan checker (${batch.VERIFIER_ENV}, or ../shared/tools/verify_plan.py beside "
              "the repository): every grasp is 'not checked'")  # fmt: skip
    from .lifetime import Terminated

    try:
        res = batch.run_batch(
            rows,
            out,
            workers=args.workers,
            scheduler=args.scheduler,
            verify=args.verify,
            keep_plans=not args.no_plans,
            retry_failed=args.retry_failed,
            progress=not args.quiet and sys.stderr.isatty(),
            max_memory=max_memory(args),
        )
    except (KeyboardInterrupt, Terminated) as exc:  # the table and the cluster are closed
        what, code = ("terminated", 143) if isinstance(exc, Terminated) else ("interrupted", 130)
        print(
            f"drake-grasp: {what}; the finished rows are in {out / 'results.csv'}: run the same "
            "command again to plan the rest",
            file=sys.stderr,
        )
        return code
    records = list(res.records)
    where = f"scheduler {args.scheduler}" if args.scheduler else "local cluster"
    if res.planned:
        rate = 60 * res.planned / res.wall_s
        print(
            f"batch    {len(rows)} rows: {res.planned} planned on {res.workers} "
            f"worker{'s' if res.workers != 1 else ''} ({where}) in "
            f"{res.wall_s:.1f} s, {rate:.1f} plans/min; {res.skipped} finished before"
        )
    else:
        print(f"batch    {len(rows)} rows, all finished before: nothing to plan")
    text = batch_report.summary_text(records)
    print(text)
    (out / "summary.md").write_text(text + "\n")
    made = [out / "results.csv", out / "results.parquet", out / "summary.md"]
    made.append(batch_report.plot_success_map(records, out / "success_map.png"))
    made.append(batch_report.plot_histograms(records, out / "histograms.png"))
    if sweep:
        made.append(batch_report.plot_sphere(records, out / "sphere.png"))
    for path in made:
        print(f"wrote    {path}")
    return 0
