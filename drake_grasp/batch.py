"""Plan a manifest's rows on a Dask cluster into one results table, resumably.

Each row is one task: the worker plans it (:func:`plan_row`) and sends back its table row and
the plan as JSON; this process writes the plan to ``DIR/plans/ROW.plan.json`` (to a temporary
name, then renamed) and appends the row to ``DIR/results.csv``, flushed to disk before the
next, so that an interrupt, a kill or a dead worker loses no finished row. A rerun reads the
table and plans only the rows it does not hold with the same inputs (the row's key).
``DIR/results.parquet`` is the same table, rewritten from the CSV as rows finish and at the
end. Worker processes live for the whole batch: each keeps its plant, scene graph and IK for
the next row of the same setup (the planner's own cache) and the voxelized objects it has
seen, so the rows of one object at many orientations voxelize it once per worker.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

from . import lifetime
from .batch_table import NAMES, STAGES, BatchError, Journal
from .candidates import Code
from .errors import GraspPlanningError
from .manifest import Row
from .paths import REPO_ROOT, relative_to_repo

EXIT_OK, EXIT_INTERNAL, EXIT_INPUT, EXIT_NONE, EXIT_NO_MOTION = 0, 1, 2, 3, 4
VERIFIER_ENV = "DRAKE_GRASP_VERIFIER"
# The codes of candidates that reached the hand sweep or the IK: a failed plan's reason class.
REACHED_IK = (Code.HAND_BLOCKED, Code.NO_POSTURE, Code.UNVERIFIED, Code.ELBOW_UNDEFINED, Code.NO_MOTION)


@dataclass(frozen=True)
class BatchResult:
    """What a batch run did; ``records`` are the table rows of the manifest's rows, in order."""

    out: Path
    records: tuple  # of dict, one per manifest row (keys: NAMES)
    planned: int  # rows planned by this run
    skipped: int  # rows the table already held with the same inputs
    wall_s: float
    workers: int  # worker processes or threads of the cluster (0: nothing to plan)


def verifier() -> Path | None:
    """The independent plan checker: ``$DRAKE_GRASP_VERIFIER``, else
    ``../shared/tools/verify_plan.py`` beside the repository; None when neither is a file."""
    given = os.environ.get(VERIFIER_ENV)
    path = Path(given) if given else REPO_ROOT.parent / "shared" / "tools" / "verify_plan.py"
    return path if path.is_file() else None


# -- in the worker ---------------------------------------------------------------------------
def plan_options(row: Row):
    """The row's PlanOptions, as the command line makes them from the same options."""
    from . import PlanOptions, RankingOptions  # the package's public names

    extra = (("friction_coefficient", row.mu), ("density", row.density))
    return PlanOptions(
        voxel_pitch=row.pitch,
        ranking=RankingOptions(rule=row.rule),
        strict=row.strict,
        plan_motion=row.motion,
        **{k: v for k, v in extra if v is not None},
    ).with_margins(row_margins(row))


def row_margins(row: Row) -> dict:
    """The margins the row sets, by their option names."""
    given = (("collision_margin", row.margin), ("table_margin", row.table_margin),
             ("object_margin", row.object_margin))  # fmt: skip
    return {k: v for k, v in given if v is not None}


def plan(row: Row):
    """The GraspPlan of one row (raises what the planner raises)."""
    import dataclasses

    from . import plan_grasp, plan_scene

    options = plan_options(row)
    if row.scene is not None:
        from . import load_scene

        scene = load_scene(row.scene)
        if row.rpy_deg is not None:
            scene = dataclasses.replace(scene, target=_turned(scene.target, row.rpy_deg))
        if row.robot is not None:
            scene = scene.with_robot(row.robot)
        # The row's margins replace the scene file's, as the command line's flags do.
        scene = dataclasses.replace(scene, margins={**scene.margins, **row_margins(row)})
        return plan_scene(scene, options=options)
    return plan_grasp(
        row.object,
        rpy_deg=(row.rpy_deg or (0.0, 0.0, 0.0)) if row.xyz is None else None,
        X_WO=None if row.xyz is None else _pose(row),
        scale=row.scale,
        robot=row.robot,
        options=options,
        body=row.body,
    )


def _turned(target, rpy_deg):
    """A scene's target turned by ``rpy_deg``: at its own position if it has one, else resting."""
    import dataclasses

    from .scene import pose_from

    if target.X_WO is None:
        return dataclasses.replace(target, rpy_deg=tuple(rpy_deg))
    return dataclasses.replace(
        target, X_WO=pose_from(target.X_WO.translation(), rpy_deg), rpy_deg=tuple(rpy_deg)
    )


def _pose(row: Row):
    from . import object_pose

    return object_pose(None, xyz=row.xyz, rpy_deg=row.rpy_deg or (0.0, 0.0, 0.0))


def reason_class(plan, exit_code: int) -> str:
    """Why a plan ended as it did, as a code: ``feasible`` for a grasp, ``no_motion`` for a
    grasp without a reaching motion; when none is feasible, the commonest code among the
    candidates that reached the hand sweep or the IK (else among all), ties in Code order."""
    if exit_code == EXIT_OK:
        return Code.FEASIBLE
    if exit_code == EXIT_NO_MOTION:
        return Code.NO_MOTION
    codes = Counter(c.code for c in plan.candidates)
    reached = Counter({k: n for k, n in codes.items() if k in REACHED_IK})
    pool = reached or codes
    if not pool:
        return "no_candidates"
    return min(pool, key=lambda k: (-pool[k], Code.ALL.index(k) if k in Code.ALL else len(Code.ALL)))


def _rpy_of(plan) -> tuple:
    import numpy as np
    from pydrake.math import RollPitchYaw, RotationMatrix

    R = RotationMatrix(np.asarray(plan.object["X_WO"], float)[:3, :3])
    return tuple(round(float(a), 2) + 0.0 for a in np.degrees(RollPitchYaw(R).vector()))


def base_record(row: Row) -> dict:
    """The table row's columns known before planning."""
    rec = dict.fromkeys(NAMES)
    rpy = row.rpy_deg or ((0.0, 0.0, 0.0) if row.object is not None else (None, None, None))
    rec.update(
        row=row.id,
        object=relative_to_repo(row.object) if row.object is not None else None,
        scene=relative_to_repo(row.scene) if row.scene is not None else None,
        scale=row.scale if row.object is not None else None,
        orientation=row.orientation,
        roll_deg=rpy[0],
        pitch_deg=rpy[1],
        yaw_deg=rpy[2],
        robot=row.robot_name,
        motion=row.motion,
        key=row.key(),
        verified="-",
    )
    return rec


def plan_row(
    row: Row, *, verify: bool = False, checker: str | None = None, keep: bool = True, max_memory=None
) -> tuple:
    """Plan one row: ``(record, plan_json)``, the table row and the plan as JSON text (None
    when the row raised before a plan was made, or ``keep`` is False). Never raises for a
    row that fails: the record holds its exit code (as the command line's), the error and
    its class. ``max_memory``: the worker process's ceiling while it plans [bytes]
    (:func:`drake_grasp.bounds.memory_ceiling`)."""
    from threadpoolctl import threadpool_limits

    from .bounds import memory_ceiling

    t0, cpu0 = time.perf_counter(), time.process_time()
    rec = base_record(row)
    rec.update(worker=f"{socket.gethostname()}:{os.getpid()}", started=time.time())
    text = None
    try:
        with (
            threadpool_limits(1),
            memory_ceiling(max_memory),
        ):  # one row per core: numpy's threads only compete
            p = plan(row)
    except GraspPlanningError as exc:
        rec.update(exit=EXIT_INPUT, reason_class=type(exc).__name__, error=str(exc))
    except Exception as exc:  # a failure nobody foresaw: recorded, the batch goes on
        rec.update(exit=EXIT_INTERNAL, reason_class=type(exc).__name__, error=f"{type(exc).__name__}: {exc}")
    else:
        text = json.dumps(p.to_dict(), separators=(",", ":"))  # a third of the time of indented JSON
        rec.update(_plan_columns(p))
        if rec["roll_deg"] is None:  # a scene's own target rotation
            rec["roll_deg"], rec["pitch_deg"], rec["yaw_deg"] = _rpy_of(p)
        if row.robot is None and row.scene is not None:  # a scene's own robot
            rec["robot"] = p.robot["name"]
        if rec["best_index"] is not None:
            rec["verified"] = "not checked"
            if verify and checker:
                t = time.perf_counter()
                rec["verified"], rec["check"] = _check(checker, text, row.id)
                rec["verify_s"] = time.perf_counter() - t
    if not keep:
        text = None
    rec["wall_s"] = time.perf_counter() - t0
    rec["cpu_s"] = time.process_time() - cpu0  # this process's CPU time: the row's cost on any machine
    return rec, text


def _plan_columns(p) -> dict:
    b = p.best
    if b is None:
        code = EXIT_NONE
    elif p.options.get("plan_motion") and p.motion is None:
        code = EXIT_NO_MOTION
    else:
        code = EXIT_OK
    t = p.timings_s
    out = {
        "exit": code,
        "reason_class": reason_class(p, code),
        "error": p.motion_error if code == EXIT_NO_MOTION else None,
        "best_index": p.best_index,
        "candidates": len(p.candidates),
        "fitting": p.counts["fitting"],
        "feasible": p.counts["feasible"],
        "plan_s": t["total"],
        **{f"{s}_s": t.get(s) for s in STAGES},
    }
    if b is not None:
        out.update(
            best_score=b.score,
            theta_6_deg=b.wrist_joint_angle_deg,
            difference_deg=b.elevation_difference_deg,
            friction_cone_deg=b.friction_cone_max_deg,
        )
    return out


def _check(checker: str, text: str, name: str) -> tuple:
    """The independent checker on a plan: ``("yes" | "no", its last line)``."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"{name}.plan.json"
        path.write_text(text)
        res = subprocess.run(
            [sys.executable, checker, str(path), "--repo", str(REPO_ROOT)], capture_output=True, text=True
        )
    # Its verdict is its last line of output; Drake's parser warnings go to stderr.
    lines = res.stdout.strip().splitlines() or res.stderr.strip().splitlines()
    last = lines[-1] if lines else f"no output (exit {res.returncode})"
    return ("yes" if res.returncode == 0 and last.startswith("verified:") else "no"), last


# -- the client ------------------------------------------------------------------------------
@contextlib.contextmanager
def cluster_client(*, workers: int | None = None, scheduler: str | None = None):
    """A Dask client: of the cluster at ``scheduler``, else of a local cluster of ``workers``
    processes (default: one per core), one thread each. Closed on exit."""
    from distributed import Client, LocalCluster

    if scheduler is not None:
        try:
            client = Client(scheduler, timeout="20s")
        except (OSError, TimeoutError) as exc:
            raise BatchError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from exc
        with client:
            yield client
        return
    n = workers or os.cpu_count() or 1
    if n < 1:
        raise BatchError(f"--workers must be at least 1, got {n}")
    # Ctrl-C is this process's to handle (it closes the table and the cluster): the worker
    # processes start with SIGINT ignored, else each prints its own traceback.
    main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
    try:
        cluster = LocalCluster(
            n_workers=n,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            # A worker outliving the scheduler on Ctrl-C logs heartbeat failures at ERROR;
            # a row's own failure comes back as its exception, so only CRITICAL is shown.
            silence_logs=logging.CRITICAL,
        )
    finally:
        if main:
            signal.signal(signal.SIGINT, previous)
    with cluster, Client(cluster) as client:
        yield client


def _threads(client) -> int:
    return sum(w.get("nthreads", 1) for w in client.scheduler_info()["workers"].values())


def _failed_task(row: Row, exc: BaseException) -> dict:
    """The record of a row whose task itself failed (its worker died more than Dask allows)."""
    rec = base_record(row)
    rec.update(exit=EXIT_INTERNAL, reason_class=type(exc).__name__, error=f"{type(exc).__name__}: {exc}")
    return rec


def run_batch(
    rows,
    out,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    client=None,
    verify: bool = False,
    retry_failed: bool = False,
    keep_plans: bool = True,
    progress: bool = False,
    max_memory: float | None = None,
) -> BatchResult:
    """Plan every row not yet in ``out``'s table, on a Dask cluster; the table rows of all.

    Args:
        rows: :class:`~drake_grasp.manifest.Row` s (ids unique), e.g. from ``load_manifest``.
        out: the output folder (plans in ``plans/``, ``results.csv``, ``results.parquet``).
        workers: processes of the local cluster (default: one per core).
        scheduler: address of an existing Dask scheduler instead (its workers must read the
            rows' input files and import drake_grasp).
        client: an existing ``distributed.Client`` instead of either.
        verify: run the independent plan checker on each plan with a grasp, in the worker.
        retry_failed: plan again rows recorded with exit 1 (a failure nobody foresaw).
        keep_plans: write each plan to ``plans/ROW.plan.json`` (False: the table only; a
            plan of the box is 2.5 MB, most of it the rejected candidates).
        progress: a progress bar with rate and ETA.
        max_memory: each worker process's ceiling while it plans a row [bytes]; past it the
            row is recorded with exit 2, naming the step (None: none).
    """
    from .progress import progress_bar

    t0 = time.perf_counter()
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise BatchError(f"--out {out} is a file; give a folder")
    (out / "plans").mkdir(parents=True, exist_ok=True)
    journal = Journal(out)

    def done(row):
        rec = journal.latest.get(row.id)
        return rec is not None and rec["key"] == row.key() and not (retry_failed and rec["exit"] == 1)

    todo = [r for r in rows if not done(r)]
    checker = str(verifier()) if verify and verifier() else None
    bar = progress_bar(progress, total=len(rows), initial=len(rows) - len(todo), unit="row", desc="plans")
    n_workers = 0
    try:
        if todo:
            with contextlib.ExitStack() as stack:
                if client is None:
                    client = stack.enter_context(cluster_client(workers=workers, scheduler=scheduler))
                n_workers = _threads(client)
                _execute(client, todo, journal, bar, verify=verify, checker=checker, keep=keep_plans,
                         max_memory=max_memory)  # fmt: skip
    finally:
        bar.close()
        journal.close()
    return BatchResult(
        out=out,
        records=tuple(journal.latest[r.id] for r in rows if r.id in journal.latest),
        planned=len(todo),
        skipped=len(rows) - len(todo),
        wall_s=time.perf_counter() - t0,
        workers=n_workers,
    )


def _execute(client, todo, journal, bar, *, verify, checker, keep=True, task=None, max_memory=None) -> None:
    """Plan every row (``task``: what a worker runs on one, :func:`plan_row`) and record each
    as it finishes, whatever order they finish in.

    Rows go out in manifest order (a worker sees the rows of one setup in a run), no more at
    a time than the cluster has threads: a worker holds only the row it plans, so a worker
    that dies takes no other row's attempt with it, and the scheduler holds no thousands of
    tasks for a long manifest."""
    import uuid

    from distributed import as_completed

    run = uuid.uuid4().hex[:8]
    rows = iter(todo)
    by_key = {}
    done = as_completed()

    def submit() -> None:
        row = next(rows, None)
        if row is not None:
            f = client.submit(task or plan_row, row, verify=verify, checker=checker, keep=keep,
                              max_memory=max_memory, pure=False,
                              key=f"plan-{row.id}-{run}")  # fmt: skip
            by_key[f.key] = (row, f)
            done.add(f)

    for _ in range(max(1, _threads(client))):
        submit()
    ok = 0
    try:
        for f in done:
            lifetime.check()  # a signal that a callback of Dask's swallowed
            row, _ = by_key.pop(f.key)
            submit()  # the next row, before this one's plan is written
            try:
                rec, text = f.result()
            except Exception as exc:  # a KilledWorker: the row is recorded, the batch goes on
                rec, text = _failed_task(row, exc), None
            path = journal.out / "plans" / f"{row.id}.plan.json"
            if text is not None:
                tmp = path.with_suffix(".json.tmp")
                tmp.write_text(text)
                os.replace(tmp, path)
                rec["plan_file"] = f"plans/{path.name}"
            else:
                path.unlink(missing_ok=True)  # an earlier run's plan of a row that now fails
            journal.append(rec)
            f.release()
            ok += rec["exit"] == EXIT_OK
            bar.update(1)
            bar.set_postfix_str(f"grasp {ok}", refresh=False)
    except BaseException:
        client.cancel([f for _, f in by_key.values()])
        raise
