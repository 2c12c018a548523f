"""Reliability: the hostile corpus (``benchmarks.hostile_cases``) tried as a careful user
would, and the two scale goals. ``python -m benchmarks.hostile [--quick] [--json FILE]``.

A case holds when its exit code is one it allows, an exit 2 says one line that names the
problem (no traceback, no "internal error"), every file it was given comes through unchanged,
no temporary file is left, and a plan it writes with exit 0 passes the independent checker
(``../shared/tools/verify_plan.py``, or ``$DRAKE_GRASP_VERIFIER``, when it is there).
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import dataclasses
import hashlib
import io
import json
import os
import signal
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

from drake_grasp.batch import verifier

from .common import bound_goals, peak_memory, run_process
from .common import table as _markdown
from .hostile_cases import BOUNDS, DELETE, OBJECTS, REPO, Case, all_cases

VERIFY = verifier()  # the independent plan checker, or None
GOALS = {"mesh_s": 15.0, "mesh_gb": 1.5, "obstacles_s": 10.0}
FRESH_TIMEOUT_S = 600.0  # a plan in a process of its own still running then is a hang


# -- one case ---------------------------------------------------------------------------------------
def _materialize(case: Case, d: Path, base: dict) -> list:
    """Make the case's files; returns the paths of those it must leave unchanged."""
    made = []
    for name, spec in case.files.items():
        p = d / name
        p.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(spec, tuple) and spec[0] == "dir":
            p.mkdir(exist_ok=True)
            continue
        if isinstance(spec, tuple) and spec[0] in ("hardlink", "symlink"):
            (os.link if spec[0] == "hardlink" else os.symlink)(d / spec[1], p)
            continue
        if isinstance(spec, tuple) and spec[0] == "plan":
            data = copy.deepcopy(base)
            if spec[1]:
                node = data
                for key in spec[1][:-1]:
                    node = node[key]
                if spec[2] is DELETE:
                    del node[spec[1][-1]]
                else:
                    node[spec[1][-1]] = spec[2]
            spec = json.dumps(data)
        p.write_bytes(spec.encode() if isinstance(spec, str) else spec)
        made.append(p)
    return made


def _digest(paths) -> dict:
    return {str(p): hashlib.sha256(p.read_bytes()).hexdigest() for p in paths if p.is_file()}


def _cli(argv, d: Path) -> tuple:
    from drake_grasp.cli import main

    out, err = io.StringIO(), io.StringIO()
    cwd = os.getcwd()
    os.chdir(d)
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                code = main([a.replace("{d}", str(d)) for a in argv])
            except SystemExit as exc:  # argparse's own usage errors
                code = exc.code
            except Exception as exc:
                return -1, f"{type(exc).__name__}: {exc}"
    finally:
        os.chdir(cwd)
    return code, err.getvalue()


def _verified(path: Path) -> str | None:
    if not VERIFY is not None:
        return None
    res = subprocess.run([sys.executable, str(VERIFY), str(path), "--repo", str(REPO)], capture_output=True,
                         text=True)  # fmt: skip
    return None if res.returncode == 0 else (res.stdout + res.stderr).strip().splitlines()[-1]


def run_case(case: Case, d: Path, base: dict) -> dict:
    """What a case did: ``held``, ``outcome`` (what happened, or what was wrong), and for a
    command, its ``exit``, ``wall_s`` and ``peak_bytes`` (:func:`measure`)."""
    if case.call is not None:
        import drake_grasp as dg

        try:
            case.call()
        except dg.GraspPlanningError as exc:
            return {"held": "\n" not in str(exc), "outcome": f"{type(exc).__name__}: {exc}"}
        except Exception as exc:
            return {"held": False, "outcome": f"{type(exc).__name__}: {exc}"}
        return {"held": False, "outcome": "no error"}
    if case.process is not None:
        held, what = PROCESSES[case.process](d)
        return {"held": held, "outcome": what}
    given = _materialize(case, d, base)
    before = _digest(given)
    ran = measure(case, d)
    code, lines = ran["exit"], ran["stderr"].strip().splitlines()
    problems = []
    if code not in case.expect:
        problems.append(f"exit {code}, not {case.expect}")
    if code == 2 and (len(lines) != 1 or not lines[0].startswith("drake-grasp: error: ")):
        problems.append("not one error line")
    if case.message and not any(case.message in line for line in lines):
        problems.append(f"no '{case.message}'")
    if any("Traceback" in line or "internal error" in line for line in lines):
        problems.append("a traceback or an internal error")
    if _digest(given) != before:
        problems.append("a given file changed")
    if any(p.name.endswith(".tmp") for p in d.rglob("*")):
        problems.append("a temporary file left")
    if code == 0 and case.argv[0] == "plan":
        out = case.argv[case.argv.index("--out") + 1].replace("{d}", str(d)) if "--out" in case.argv else None
        for plan in [Path(out)] if out else d.glob("*.plan.json"):
            why = _verified(plan) if plan.is_file() else "no plan written"
            if why:
                problems.append(f"the checker: {why}")
    said = lines[-1] if lines else f"exit {code}"
    return {"held": not problems, "outcome": "; ".join(problems) or said,
            **{k: ran[k] for k in ("exit", "wall_s", "peak_bytes")}}  # fmt: skip


def measure(case: Case, d: Path) -> dict:
    """The case's command: in a process of its own when ``case.fresh`` (its exit, even a
    signal's, time and peak memory are the process's), else in this one (the peak is this
    process's high-water mark while it ran, reset before: an upper bound of the command's). A
    fresh process has a cache of its own, empty: its time is a first run's."""
    argv = [a.replace("{d}", str(d)) for a in case.argv]
    if case.fresh:  # a first run: nothing of the case's in the cache (its decomposition, say)
        env = {**os.environ, "DRAKE_GRASP_CACHE": str(d / "cache")}
        return run_process(
            [sys.executable, "-m", "drake_grasp.cli", *argv], d, timeout=FRESH_TIMEOUT_S, env=env
        )
    with peak_memory() as used:
        code, err = _cli(case.argv, d)
    return {"exit": code, "stderr": err, **used}


# -- cases in processes of their own ------------------------------------------------------------------
LONG_RUN = """
import pathlib, sys, time
from drake_grasp import grasp_branches, ik
def slowed(step):  # a run long enough to be signalled mid-IK on any machine
    def slow(self, *args, **kwargs):
        pathlib.Path("ik-started").touch()
        time.sleep(2.0)
        return step(self, *args, **kwargs)
    return slow
ik.GraspIK.solve = slowed(ik.GraspIK.solve)
grasp_branches.GraspBranches.cost_bounds = slowed(grasp_branches.GraspBranches.cost_bounds)
from drake_grasp.cli import main
from drake_grasp.batch import verifier
sys.exit(main())
"""


def _children(pid: int) -> list:
    out = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            with contextlib.suppress(OSError):
                fields = Path(f"/proc/{entry}/stat").read_text().rsplit(")", 1)[1].split()
                if int(fields[1]) == pid and fields[0] != "Z":
                    out.append(int(entry))
    return out


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@dataclasses.dataclass
class SignalRun:
    """What a signal did to a run: its exit code, what it said, and what it left."""

    returncode: int
    said: list  # the lines on stderr
    workers: list  # pids of its child processes when the signal came
    survivors: list  # those still alive 20 s after it ended
    leftovers: list  # temporary files, or a plan written, in its folder
    rows: int  # complete rows of a batch's table


def signal_run(d: Path, sig, *, group: bool, batch: bool) -> SignalRun:
    """Start a long run in ``d`` (a plan of the ball with its grasp IK slowed, or a batch of 400 box
    placements on 2 workers, once a row is done), send it ``sig`` (to its whole process
    group, as a terminal's Ctrl-C does, when ``group``), and see what it leaves."""
    err = open(d / "stderr.txt", "w+")  # read back below
    if batch:
        (d / "m.yaml").write_text(
            f"- {{object: {OBJECTS / 'box.obj'}, orientations: 400, seed: 3, motion: false}}\n"
        )
        cli = ["batch", str(d / "m.yaml"), "--out", str(d / "out"), "--workers", "2", "--quiet"]
    else:
        cli = ["plan", str(OBJECTS / "ball.obj"), "--no-motion", "--quiet", "--out", str(d / "p.json")]
    proc = subprocess.Popen([sys.executable, "-c", LONG_RUN, *cli], stdout=subprocess.DEVNULL, stderr=err,
                            start_new_session=True, cwd=d)  # fmt: skip
    deadline = time.monotonic() + 180
    if batch:  # the cluster started and a row finished
        while proc.poll() is None and time.monotonic() < deadline and _rows(d / "out") < 1:
            time.sleep(0.05)
    else:  # in the IK stage (each of its steps slowed by 2 s: the run takes several seconds)
        while proc.poll() is None and time.monotonic() < deadline and not (d / "ik-started").exists():
            time.sleep(0.05)
        time.sleep(0.5)
    workers = _children(proc.pid)
    if proc.poll() is None:
        (os.killpg if group else os.kill)(proc.pid, sig)
    try:
        proc.wait(timeout=120)
    except subprocess.TimeoutExpired:  # it did not stop: a failure, and nothing left running
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        err.write("drake-grasp: the run did not end within 120 s of the signal\n")
    end = time.monotonic() + 20
    while any(_alive(p) for p in workers) and time.monotonic() < end:
        time.sleep(0.05)
    err.seek(0)
    left = [p for p in d.rglob("*") if p.name.endswith(".tmp") or p.name == "p.json"]
    return SignalRun(proc.returncode, err.read().strip().splitlines(), workers,
                     [p for p in workers if _alive(p)], left, _rows(d / "out"))  # fmt: skip


def _rows(out: Path) -> int:
    """Complete rows of a batch table (the CSV's lines after the header, each ending in its key)."""
    try:
        lines = (out / "results.csv").read_text().splitlines()[1:]
    except OSError:
        return 0
    return sum(1 for line in lines if line and not line.endswith(","))


def _signal(d: Path, sig, group: bool, code: int, line: str | None, batch: bool) -> tuple:
    run = signal_run(d, sig, group=group, batch=batch)
    problems = []
    if batch and not run.workers:
        problems.append("no worker was running")
    if run.survivors:
        problems.append("a worker outlived its parent")
    said_ok = len(run.said) == 1 and run.said[0].startswith(line) if line is not None else True
    if line is not None and (run.returncode != code or not said_ok):
        problems.append(f"exit {run.returncode}, said {run.said[-3:]}")
    if run.leftovers:
        problems.append(f"left {', '.join(p.name for p in run.leftovers)}")
    if batch and run.rows < 1:
        problems.append("the finished rows were lost")
    return not problems, "; ".join(problems) or (run.said[-1] if run.said else "killed; workers gone")


def _two_runs(d: Path) -> tuple:
    out = d / "p.json"
    plan = ["plan", str(OBJECTS / "box.obj"), "--no-motion", "--quiet", "--out", str(out)]
    args = [sys.executable, "-m", "drake_grasp.cli", *plan]
    procs = [subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE) for _ in range(2)]
    torn = 0
    while any(p.poll() is None for p in procs):
        if out.exists():
            try:
                json.loads(out.read_text())
            except ValueError:
                torn += 1
    codes = [p.wait() for p in procs]
    ok = (
        codes == [0, 0]
        and torn == 0
        and not _verified(out)
        and sorted(x.name for x in d.iterdir()) == ["p.json"]
    )
    return ok, f"exits {codes}, {torn} torn reads"


def _kill_mid_write(d: Path) -> tuple:
    target = d / "p.json"
    target.write_text('{"generator": "drake-grasp", "old": true}')
    code = textwrap.dedent(f"""
        import os, signal
        from drake_grasp.outputs import atomic_write
        def write(tmp):
            tmp.write_text('{{"generator": "drake-gr')
            os.kill(os.getpid(), signal.SIGKILL)
        atomic_write({str(target)!r}, write)
    """)
    subprocess.run([sys.executable, "-c", code], capture_output=True)
    ok = json.loads(target.read_text()).get("old") is True
    return ok, "the old plan whole" if ok else "the plan is torn"


def _missing_module(d: Path) -> tuple:
    """A package trimesh needs for a mesh with holes, gone: one line naming it."""
    (d / "m.obj").write_text("v 0 0 0\nv 0.05 0 0\nv 0 0.05 0\nv 0 0 0.05\nf 1 2 3\nf 1 2 4\nf 1 3 4\n")
    code = "import sys; sys.modules['networkx'] = None\nfrom drake_grasp.cli import main\nsys.exit(main())"
    res = subprocess.run([sys.executable, "-c", code, "plan", str(d / "m.obj"), "--quiet", "--no-motion"],
                         capture_output=True, text=True, cwd=d)  # fmt: skip
    lines = res.stderr.strip().splitlines()
    ok = res.returncode == 1 and len(lines) == 1 and "networkx" in lines[0] and "Traceback" not in res.stderr
    return ok, lines[-1] if lines else f"exit {res.returncode}"


PROCESSES = {
    "sigint": lambda d: _signal(d, signal.SIGINT, True, 130, "drake-grasp: interrupted", False),
    "sigterm": lambda d: _signal(d, signal.SIGTERM, False, 143, "drake-grasp: terminated", False),
    "sigint_batch": lambda d: _signal(
        d, signal.SIGINT, True, 130, "drake-grasp: interrupted; the finished", True
    ),
    "sigterm_batch": lambda d: _signal(
        d, signal.SIGTERM, False, 143, "drake-grasp: terminated; the finished", True
    ),
    "sigkill_batch": lambda d: _signal(d, signal.SIGKILL, False, -9, None, True),
    "two_runs": _two_runs,
    "kill_mid_write": _kill_mid_write,
    "missing_module": _missing_module,
}


# -- scale ------------------------------------------------------------------------------------------
def _timed(args, cwd) -> tuple:
    """Wall-clock seconds, CPU seconds and peak memory [GB] of one command's process."""
    ran = run_process(args, cwd)
    return ran["exit"], ran["wall_s"], ran["cpu_s"], ran["peak_bytes"] / 1024**3, ran["stdout"]


def scale(root: Path) -> tuple:
    """The two scale goals' rows, and their plans as :func:`bound_goals` reads them."""
    import numpy as np
    import trimesh

    rows, plans = [], []
    m = trimesh.creation.icosphere(8, radius=1.0)  # 1 310 720 faces: a superquadric "scan" with noise
    v = np.sign(m.vertices) * np.abs(m.vertices) ** 0.6 * [0.03, 0.025, 0.045]
    v += np.random.default_rng(0).normal(scale=0.0002, size=v.shape)
    trimesh.Trimesh(v, m.faces, process=False).export(root / "scan.ply")
    code, wall, cpu, gb, out = _timed([sys.executable, "-m", "drake_grasp.cli", "plan", "scan.ply", "--quiet",
                                       "--out", "scan.plan.json"], root)  # fmt: skip
    plans.append({"case": "a 1.31 M-face scan", "exit": code, "wall_s": wall, "peak_bytes": gb * 1024**3,
                  "faces": len(m.faces), "plan": True})  # fmt: skip
    rows.append(
        {
            "goal": f"a {len(m.faces) / 1e6:.2f} M-face mesh planned (grasp and motion) in <= "
            f"{GOALS['mesh_s']:g} s and <= {GOALS['mesh_gb']:g} GB",
            "measured": f"exit {code}, {wall:.1f} s ({cpu:.1f} s CPU), {gb:.2f} GB",
            "met": "yes" if code == 0 and wall <= GOALS["mesh_s"] and gb <= GOALS["mesh_gb"] else "no",
        }
    )
    rng = np.random.default_rng(0)
    lines = [f"target: {{mesh: {OBJECTS / 'bottle.obj'}}}", "obstacles:"]
    while len(lines) < 1002:
        x, y = rng.uniform(0.12, 1.2), rng.uniform(-0.65, 0.65)
        if np.hypot(x - 0.36, y) > 0.15 and not (x < 0.3 and abs(y) < 0.3):
            shape = ["box: [0.012, 0.012, 0.012]", "cylinder: {radius: 0.006, length: 0.012}",
                     "sphere: {radius: 0.006}"][len(lines) % 3]  # fmt: skip
            lines.append(f"  - {{name: p{len(lines)}, {shape}, xyz: [{x:.4f}, {y:.4f}, 0.006]}}")
    (root / "pebbles.yaml").write_text("\n".join(lines) + "\n")
    plan = ["plan", "--scene", "pebbles.yaml", "--quiet", "--out", "pebbles.plan.json"]
    code, wall, cpu, gb, out = _timed([sys.executable, "-m", "drake_grasp.cli", *plan], root)
    plans.append(
        {"case": "1000 pebbles", "exit": code, "wall_s": wall, "peak_bytes": gb * 1024**3, "plan": True}
    )
    near = next((ln for ln in out.splitlines() if "beyond the robot's reach" in ln), "")
    rows.append({"goal": f"1000 obstacles (pebbles on the table) planned in <= {GOALS['obstacles_s']:g} s",
                 "measured": f"exit {code}, {wall:.1f} s ({cpu:.1f} s CPU), {gb:.2f} GB; "
                             f"{near.split('note')[-1].strip().split(' obstacles')[0] or 0} beyond reach",
                 "met": "yes" if code == 0 and wall <= GOALS["obstacles_s"] else "no"})  # fmt: skip
    for name in ("scan.plan.json", "pebbles.plan.json"):
        why = _verified(root / name) if (root / name).is_file() else "no plan"
        rows[-2 if name.startswith("scan") else -1]["checker"] = why or (
            "verified" if VERIFY is not None else "-"
        )
    for plan, row in zip(plans, rows, strict=True):
        plan["checked"] = row["checker"]
    return rows, plans


# -- the report -------------------------------------------------------------------------------------
def table(rows: list) -> str:
    columns = list(dict.fromkeys(k for r in rows for k in r))
    return _markdown(rows, columns)


def _base_plan() -> dict:
    """The plan that plan-file cases change: the box's, with its motion."""
    import drake_grasp as dg

    return json.loads(json.dumps(dg.plan_grasp(OBJECTS / "box.obj").to_dict()))


def run(*, quick: bool = False) -> dict:
    """Every case of the corpus (and, unless ``quick``, the scale goals): the cases' outcomes,
    the table by class, the scale goals and the bounds goals."""
    results = []
    with tempfile.TemporaryDirectory(prefix="drake-grasp-hostile-") as tmp:
        root = Path(tmp)
        base = _base_plan()
        t0 = time.perf_counter()
        for k, case in enumerate(all_cases()):
            d = root / f"case{k:03d}"
            d.mkdir()
            done = run_case(case, d, base)
            results.append({"class": case.klass, "case": case.name, "faces": case.faces,
                            "plan": case.argv[:1] == ("plan",), **done})  # fmt: skip
        corpus_s = time.perf_counter() - t0
        goals, scaled = ([], []) if quick else scale(root)
    classes = sorted({r["class"] for r in results})
    rows = [{"class": c, "tried": sum(r["class"] == c for r in results),
             "held": sum(r["held"] for r in results if r["class"] == c)} for c in classes]  # fmt: skip
    rows.append({"class": "all", "tried": len(results), "held": sum(r["held"] for r in results)})
    plans = [dict(r, checked=_checked(r)) for r in results if r.get("plan") and "exit" in r] + scaled
    return {"cases": results, "classes": rows, "scale": goals, "corpus_s": corpus_s,
            "bounds": bound_goals(plans, "hostile corpus")}  # fmt: skip


def _checked(r: dict) -> str | None:
    """A case's plan as the checker saw it (its outcome names the checker when it failed)."""
    if r["exit"] != 0 or VERIFY is None:
        return None
    return "the checker failed" if "the checker:" in r["outcome"] else "verified"


def bounds_table(res: dict) -> list:
    """The cases of the bounds class: exit, time, peak, what happened."""
    return [{"case": r["case"], "faces": r["faces"], "exit": r.get("exit"),
             "wall_s": round(r.get("wall_s", 0), 1), "peak_gb": round(r.get("peak_bytes", 0) / 1024**3, 2),
             "held": "yes" if r["held"] else "NO", "outcome": r["outcome"][:100]}
            for r in res["cases"] if r["class"] == BOUNDS]  # fmt: skip


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="the corpus only, not the scale goals")
    p.add_argument("--json", help="write every case's outcome here")
    p.add_argument("--show", choices=("failed", "all"), default="failed", help="which cases to list")
    args = p.parse_args(argv)
    res = run(quick=args.quick)
    results = res["cases"]
    print(f"hostile corpus: {len(results)} cases in {res['corpus_s']:.0f} s"
          + ("" if VERIFY is not None else " (no plan checker: exit-0 plans not verified)"))  # fmt: skip
    print(table(res["classes"]))
    listed = [r for r in results if args.show == "all" or not r["held"]]
    if listed:
        print(table([{"held": "yes" if r["held"] else "NO", "case": r["case"], "outcome": r["outcome"][:120]}
                     for r in listed]))  # fmt: skip
    print(table(bounds_table(res)))
    print(table(res["bounds"] + res["scale"]))
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=1))
    return 0 if all(r["held"] for r in results) else 1


if __name__ == "__main__":
    sys.exit(main())
