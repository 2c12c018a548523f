"""Batches on a local Dask cluster of 2 processes: the table against plans made directly in
this process, resume after a rerun, a kill and a dead worker, and the figures."""

import contextlib
import io
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import pytest
from conftest import OBJECTS

import drake_grasp as dg
from drake_grasp import batch
from drake_grasp.batch import verifier
from drake_grasp.batch_table import NAMES, RUN_COLUMNS, BatchError, Journal
from drake_grasp.cli import main
from drake_grasp.manifest import load_manifest, make_rows

VERIFY = verifier()  # the independent plan checker, or None
REACHED_IK = ("hand_blocked", "no_posture", "unverified", "elbow_undefined", "no_motion")
MANIFEST = """\
defaults: {{motion: false}}
rows:
  - {{id: box, object: {box}, orientations: 3, seed: 0}}
  - {{id: bottle, object: {bottle}, rpy_deg: [0, 0, {yaw}]}}
  - {{id: wide, object: {ball}, scale: 2}}
"""


def _manifest(folder: Path, yaw=30) -> Path:
    p = folder / "m.yaml"
    p.write_text(MANIFEST.format(box=OBJECTS / "box.obj", bottle=OBJECTS / "bottle.obj",
                                 ball=OBJECTS / "ball.obj", yaw=yaw))  # fmt: skip
    return p


def _cli(argv) -> tuple:
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = main(argv)
    return code, out.getvalue()


@pytest.fixture(scope="module")
def client():
    import dask
    from distributed import Client, LocalCluster

    with dask.config.set({"distributed.scheduler.allowed-failures": 1}):  # a crashing row fails fast
        cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)
    with cluster, Client(cluster) as c:
        yield c


@pytest.fixture(scope="module")
def batch_run(tmp_path_factory):
    """The command line on the small manifest, 2 local processes, each grasp checked."""
    folder = tmp_path_factory.mktemp("batch")
    manifest = _manifest(folder)
    env = {batch.VERIFIER_ENV: str(VERIFY)} if VERIFY is not None else {}
    old = {k: os.environ.get(k) for k in env}
    os.environ.update(env)
    try:
        code, text = _cli(["batch", str(manifest), "--out", str(folder / "out"), "--workers", "2", "--quiet",
                           "--verify"])  # fmt: skip
    finally:
        for k, v in old.items():
            os.environ.pop(k) if v is None else os.environ.__setitem__(k, v)
    return code, text, manifest, folder / "out"


def _table(out: Path) -> dict:
    return dict(Journal(out).latest)


def test_table_matches_plans_made_directly(batch_run):
    code, text, manifest, out = batch_run
    assert code == 0, text
    table = _table(out)
    rows = load_manifest(manifest)
    assert sorted(table) == sorted(r.id for r in rows) == ["bottle", "box-000", "box-001", "box-002", "wide"]
    for row in rows:
        rec = table[row.id]
        if row.id == "wide":
            assert (rec["exit"], rec["reason_class"]) == (2, "ObjectTooWideError")
            assert rec["error"].startswith("the object is too wide for the hand: it is at least")
            assert rec["plan_file"] is None and not (out / "plans" / "wide.plan.json").exists()
            continue
        # The same plan in this process, serial, from the file: the executor changes nothing.
        direct = dg.plan_grasp(row.object, rpy_deg=row.rpy_deg, options=dg.PlanOptions(plan_motion=False))
        saved = json.loads((out / rec["plan_file"]).read_text())
        assert saved["candidates"] == json.loads(json.dumps([c.to_dict() for c in direct.candidates]))
        assert rec["best_index"] == direct.best_index == saved["best_index"]
        assert (rec["roll_deg"], rec["pitch_deg"], rec["yaw_deg"]) == row.rpy_deg
        assert rec["candidates"] == len(direct.candidates) and rec["feasible"] == direct.counts["feasible"]
        assert set(saved["timings_s"]) >= {"shape", "couples", "setup", "ik", "ranking", "total"}
        if direct.best is None:
            reached = Counter(c.code for c in direct.candidates if c.code in REACHED_IK)
            assert rec["exit"] == 3 and reached[rec["reason_class"]] == max(reached.values())
            assert rec["verified"] == "-" and rec["best_score"] is None
        else:
            b = direct.best
            assert (rec["exit"], rec["reason_class"]) == (0, "feasible")
            assert rec["best_score"] == pytest.approx(b.score, abs=1e-12)
            assert rec["theta_6_deg"] == pytest.approx(b.wrist_joint_angle_deg, abs=1e-9)
            assert rec["difference_deg"] == pytest.approx(b.elevation_difference_deg, abs=1e-9)
            assert rec["friction_cone_deg"] == pytest.approx(b.friction_cone_max_deg, abs=1e-9)
            assert rec["verified"] == ("yes" if VERIFY is not None else "not checked"), rec["check"]
    assert any(r["exit"] == 0 for r in table.values()), "the manifest should hold a grasp"


def test_parquet_is_the_csv_table(batch_run):
    import pyarrow.parquet as pq

    out = batch_run[3]
    pt = pq.read_table(out / "results.parquet")
    assert tuple(pt.column_names) == NAMES
    assert {r["row"]: r for r in pt.to_pylist()} == _table(out)
    assert (
        str(pt.schema.field("exit").type) == "int64" and str(pt.schema.field("best_score").type) == "double"
    )


def test_summary_and_figures(batch_run):
    _, text, _, out = batch_run
    assert (
        "| box.obj | humanoid_right | 3 |" in text
        and "| ball.obj | humanoid_right | 1 | 0 | 0 | 0 | 1 |" in text
    )
    assert "| all |  | 5 |" in text and "ObjectTooWideError 1" in text
    assert (out / "summary.md").read_text().strip() in text
    for name in ("success_map.png", "histograms.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert f"wrote    {out / name}" in text


def test_rerun_skips_finished_rows_and_replans_changed_ones(batch_run, client, tmp_path):
    _, _, manifest, first = batch_run
    out = tmp_path / "out"
    shutil.copytree(first, out)
    before = _table(out)
    code, text = _cli(["batch", str(manifest), "--out", str(out), "--quiet"])
    assert code == 0 and "5 rows, all finished before: nothing to plan" in text
    assert _table(out) == before
    # The bottle turned: only its row is planned again, on the running cluster's scheduler.
    changed = _manifest(tmp_path, yaw=60)
    code, text = _cli(
        ["batch", str(changed), "--out", str(out), "--quiet", "--scheduler", client.scheduler.address]
    )
    assert code == 0 and "1 planned on 2 workers" in text and "4 finished before" in text, text
    after = _table(out)
    assert after["bottle"]["yaw_deg"] == 60.0 and after["bottle"]["started"] != before["bottle"]["started"]
    assert {k: v for k, v in after.items() if k != "bottle"} == {
        k: v for k, v in before.items() if k != "bottle"
    }
    saved = json.loads((out / "plans" / "bottle.plan.json").read_text())
    assert (
        saved["object"]["X_WO"]
        != json.loads((first / "plans" / "bottle.plan.json").read_text())["object"]["X_WO"]
    )
    assert len((out / "results.csv").read_text().strip().splitlines()) == 1 + 5  # superseded record dropped


def test_answers_do_not_depend_on_the_number_of_workers(batch_run, client, tmp_path):
    """The same rows on one worker of the running cluster (warm from the rows before) give
    the same table but for times; without plan files, as --no-plans."""
    _, _, manifest, first = batch_run
    rows = load_manifest(manifest)
    one = next(iter(client.scheduler_info()["workers"]))
    res = batch.run_batch(rows, tmp_path / "one", client=_pinned(client, one), keep_plans=False)
    assert res.planned == 5
    assert not list((tmp_path / "one" / "plans").iterdir())  # the table only
    assert all(r["plan_file"] is None for r in _table(tmp_path / "one").values())
    # The first run checked its grasps and wrote plans; this one does neither.
    skip = (*RUN_COLUMNS, "verified", "check", "plan_file")

    def answers(table):
        return {k: {c: v for c, v in r.items() if c not in skip} for k, r in table.items()}

    assert answers(_table(tmp_path / "one")) == answers(_table(first))


class _pinned:
    """A client whose submissions all go to one worker."""

    def __init__(self, client, worker):
        self._client, self._worker = client, worker

    def submit(self, *args, **kwargs):
        return self._client.submit(*args, workers=[self._worker], allow_other_workers=False, **kwargs)

    def __getattr__(self, name):
        return getattr(self._client, name)


def test_a_kill_loses_no_finished_row(client, tmp_path):
    rows = make_rows({"object": str(OBJECTS / "box.obj"), "orientations": 8, "seed": 3, "motion": False})
    manifest = tmp_path / "m.yaml"
    manifest.write_text(f"- {{object: {OBJECTS / 'box.obj'}, orientations: 8, seed: 3, motion: false}}\n")
    out = tmp_path / "out"
    exe = Path(sys.executable).parent / "drake-grasp"
    argv = [str(exe), "batch", str(manifest), "--out", str(out), "--workers", "1", "--quiet"]
    proc = subprocess.Popen(
        argv, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and len(Journal(out).latest if out.exists() else {}) < 2:
            assert proc.poll() is None, "the batch ended before it was killed"
            time.sleep(0.05)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    finished = _table(out)
    assert 2 <= len(finished) < 8
    with (out / "results.csv").open("a") as f:
        f.write("box-007,models/objects/box.obj,,1.0,7,12.5")  # a row torn by the kill
    res = batch.run_batch(rows, out, client=client)
    assert res.planned == 8 - len(finished) and res.skipped == len(finished)
    table = _table(out)
    assert sorted(table) == [r.id for r in rows]
    assert all(table[k] == rec for k, rec in finished.items())  # not planned again


def test_foreign_results_file_is_refused(tmp_path):
    (tmp_path / "results.csv").write_text("name,value\na,1\n")
    with pytest.raises(BatchError, match=r"results.csv is not a results table of this version"):
        batch.run_batch(make_rows({"object": str(OBJECTS / "box.obj")}), tmp_path)


def _crash_or_plan(row, **kwargs):
    if row.id == "crash":
        os._exit(1)  # the worker process dies, as it would in a crash of native code
    from drake_grasp.batch import plan_row

    return plan_row(row, **kwargs)


def test_a_row_that_kills_its_worker_is_recorded_and_the_batch_goes_on(batch_run, client, tmp_path):
    import cloudpickle

    from drake_grasp.progress import Hidden

    cloudpickle.register_pickle_by_value(sys.modules[__name__])
    rows = [*make_rows({"object": str(OBJECTS / "box.obj"), "orientations": 2, "motion": False, "id": "box"}),
            *make_rows({"object": str(OBJECTS / "box.obj"), "id": "crash", "motion": False})]  # fmt: skip
    (tmp_path / "plans").mkdir()
    journal = Journal(tmp_path)
    batch._execute(client, rows, journal, Hidden(), verify=False, checker=None, task=_crash_or_plan)
    journal.close()
    table = _table(tmp_path)
    assert table["crash"]["exit"] == 1 and table["crash"]["reason_class"] == "KilledWorker"
    assert "KilledWorker" in table["crash"]["error"]
    first = _table(batch_run[3])
    for rid in ("box-000", "box-001"):
        assert (
            table[rid]["best_index"] == first[rid]["best_index"] and table[rid]["exit"] == first[rid]["exit"]
        )
