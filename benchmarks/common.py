"""Timing helpers and the machine description printed with every report."""

from __future__ import annotations

import contextlib
import os
import platform
import re
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np


def machine() -> dict:
    info = {"python": platform.python_version(), "cpu_count": os.cpu_count(), "platform": platform.platform()}
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    info["cpu"] = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    from importlib.metadata import PackageNotFoundError, version

    for pkg in ("drake", "numpy", "ikpy", "pybullet", "pytracik"):
        try:
            info[pkg] = version(pkg)
        except PackageNotFoundError:
            pass
    return info


def commit() -> str | None:
    """The repository's commit, short, with "+changes" when the work tree differs from it;
    None outside a git checkout."""
    import subprocess

    here = os.path.dirname(os.path.abspath(__file__))
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=here, capture_output=True,
                              text=True, check=True).stdout.strip()  # fmt: skip
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=here,
                               capture_output=True, text=True, check=True).stdout.strip()  # fmt: skip
    except (OSError, subprocess.CalledProcessError):
        return None
    return head + ("+changes" if dirty else "")


@contextmanager
def peak_memory():
    """Yields a dict that holds, on exit, ``peak_bytes``: the most this process held resident
    while inside (the kernel's high-water mark, reset on entry through /proc/self/clear_refs)
    plus the largest isolated step it ran (drake_grasp.bounds), and ``wall_s``. Where the
    mark cannot be reset (not Linux), the process's peak since it started."""
    from drake_grasp import bounds

    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
    except OSError:
        pass
    bounds.reset_child_peak()
    out = {}
    t = time.perf_counter()
    try:
        yield out
    finally:
        out["wall_s"] = time.perf_counter() - t
        out["peak_bytes"] = _high_water() + bounds.child_peak()


def _high_water() -> int:
    from drake_grasp.bounds import resident_peak

    own = resident_peak(os.getpid())
    if own is not None:
        return own
    import resource
    import sys

    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return int(peak) * (1 if sys.platform == "darwin" else 1024)


def run_process(args, cwd, timeout: float | None = None, env: dict | None = None) -> dict:
    """A command in a process of its own: ``exit`` (negative: the signal that ended it),
    ``wall_s``, ``cpu_s``, ``peak_bytes``, ``stdout`` and ``stderr``; past ``timeout`` it is
    killed and ``timed_out`` is True.

    ``peak_bytes`` is the most the process and its children held resident at once, watched
    every 20 ms, and at least the process's own high-water mark: the kernel's ``ru_maxrss``
    of a child counts the resident memory of the parent that forked it (this benchmark's)."""
    import subprocess
    import tempfile

    import psutil

    from drake_grasp.bounds import resident_peak

    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
        t = time.perf_counter()
        proc = subprocess.Popen(args, cwd=cwd, stdout=out, stderr=err, stdin=subprocess.DEVNULL, env=env)
        watch = psutil.Process(proc.pid)
        timed_out, peak, own = False, 0, 0
        while True:
            with contextlib.suppress(psutil.Error, OSError):
                tree = [watch, *watch.children(recursive=True)]
                held = 0
                for p in tree:
                    with contextlib.suppress(psutil.Error):
                        held += p.memory_info().rss
                peak = max(peak, held)
                own = max(own, resident_peak(proc.pid) or 0)
            pid, status, usage = os.wait4(proc.pid, os.WNOHANG)
            if pid:
                break
            if timeout is not None and time.perf_counter() - t > timeout:
                proc.kill()
                _, status, usage = os.wait4(proc.pid, 0)
                timed_out = True
                break
            time.sleep(0.02)
        wall = time.perf_counter() - t
        proc.returncode = os.waitstatus_to_exitcode(status)
        out.seek(0)
        err.seek(0)
        return {
            "exit": proc.returncode,
            "wall_s": wall,
            "cpu_s": usage.ru_utime + usage.ru_stime,
            "peak_bytes": max(peak, own),
            "stdout": out.read().decode(errors="replace"),
            "stderr": err.read().decode(errors="replace"),
            "timed_out": timed_out,
        }


# Every plan: of a mesh up to SMALL_FACES faces at most SMALL_GB and SMALL_S, of any mesh at most
# ANY_GB; an exit among EXITS only (130 and 143: a signal).
SMALL_FACES, SMALL_GB, SMALL_S, ANY_GB = 100_000, 2.0, 60.0, 4.0
EXITS = (0, 2, 3, 4, 130, 143)


def bound_goals(plans: list, what: str) -> list:
    """The goals every plan is held to (``plans``: dicts with ``exit``, ``wall_s``,
    ``peak_bytes``, ``faces`` or None, and ``checked``: None, "verified" or why not): of a mesh
    up to ``SMALL_FACES`` faces at most ``SMALL_GB`` and ``SMALL_S``; of any mesh at most
    ``ANY_GB``; exits among ``EXITS`` only; every exit-0 plan through the checker."""
    small = [p for p in plans if p.get("faces") is None or p["faces"] <= SMALL_FACES]

    def worst(rows, key):
        return max(rows, key=lambda p: p[key]) if rows else None

    rows = []
    if small:
        gb, s = worst(small, "peak_bytes"), worst(small, "wall_s")
        over = [p for p in small if p["peak_bytes"] > SMALL_GB * 1024**3 or p["wall_s"] > SMALL_S]
        rows.append({"goal": f"{what}: every plan of a mesh up to {SMALL_FACES // 1000} k faces at most "
                             f"{SMALL_GB:g} GB and {SMALL_S:g} s ({len(small)} plans)",
                     "measured": f"peak {gb['peak_bytes'] / 1024**3:.2f} GB ({gb['case']}), longest "
                                 f"{s['wall_s']:.1f} s ({s['case']}); {len(over)} over",
                     "met": "yes" if not over else "no"})  # fmt: skip
    if plans:
        gb = worst(plans, "peak_bytes")
        rows.append({"goal": f"{what}: every plan of any mesh at most {ANY_GB:g} GB ({len(plans)} plans)",
                     "measured": f"peak {gb['peak_bytes'] / 1024**3:.2f} GB ({gb['case']})",
                     "met": "yes" if gb["peak_bytes"] <= ANY_GB * 1024**3 else "no"})  # fmt: skip
    other = [p for p in plans if p["exit"] not in EXITS]
    rows.append({"goal": f"{what}: no exit but {', '.join(map(str, EXITS))}",
                 "measured": f"{len(other)} other" + (": " + "; ".join(f"{p['case']} exit {p['exit']}"
                                                                      for p in other[:3]) if other else ""),
                 "met": "yes" if not other else "no"})  # fmt: skip
    zero = [p for p in plans if p["exit"] == 0]
    unchecked = [p for p in zero if p.get("checked") is None]
    failed = [p for p in zero if p.get("checked") not in (None, "verified")]
    rows.append({"goal": f"{what}: every exit-0 plan passes the independent checker",
                 "measured": f"{len(zero) - len(failed) - len(unchecked)} of {len(zero)} verified"
                             + (f", {len(unchecked)} not checked (no checker)" if unchecked else "")
                             + (f"; failed: {failed[0]['case']}" if failed else ""),
                 "met": "yes" if not failed and not unchecked else "no"})  # fmt: skip
    return rows


def stats_ms(times_s) -> dict:
    a = np.asarray(times_s, float) * 1000.0
    if a.size == 0:
        return {"median_ms": None, "p95_ms": None}
    return {"median_ms": float(np.median(a)), "p95_ms": float(np.percentile(a, 95))}


def table(rows: list, columns: list) -> str:
    """A markdown table of dict rows."""

    def fmt(v):
        if v is None:
            return "-"
        if isinstance(v, float):
            return f"{v:.3g}" if abs(v) < 100 else f"{v:.0f}"
        return str(v)

    out = ["| " + " | ".join(columns) + " |", "|" + "|".join("---" for _ in columns) + "|"]
    out += ["| " + " | ".join(fmt(r.get(c)) for c in columns) + " |" for r in rows]
    return "\n".join(out)


class Probe:
    """A fixed amount of work (the same IK solve, 100 times) timed at points of a run: the
    machine's own drift, which moves every number of the run with it."""

    def __init__(self):
        from pydrake.math import RigidTransform, RollPitchYaw
        from pydrake.multibody.inverse_kinematics import InverseKinematics
        from pydrake.solvers import SnoptSolver

        from drake_grasp.robots import get_robot
        from drake_grasp.station import StationSetup, build_station

        st = build_station(StationSetup(get_robot("humanoid_right")))
        hand = st.frame(st.robot.hand_frame)
        X = RigidTransform(RollPitchYaw(0.0, np.pi / 2, 0.0), [0.35, -0.1, 0.15])
        self._ik = InverseKinematics(st.plant, st.plant_context, with_joint_limits=True)
        self._ik.AddPositionConstraint(
            hand, np.zeros(3), st.plant.world_frame(), X.translation(), X.translation()
        )
        self._q0 = st.q_full(st.home_q)
        self._solver = SnoptSolver()
        for _ in range(50):  # first solves pay one-time set-up
            self._solver.Solve(self._ik.prog(), self._q0, None)
        self.readings = []

    def read(self, label: str) -> int:
        """Time the probe now; returns the reading's index (the next reading is its "after")."""
        times = []
        for _ in range(100):
            t = time.perf_counter()
            self._solver.Solve(self._ik.prog(), self._q0, None)
            times.append(time.perf_counter() - t)
        self.readings.append({"at": label, "probe_ms": float(np.median(times) * 1000)})
        return len(self.readings) - 1


class SolveCount:
    """SNOPT solves (``SnoptSolver.Solve`` calls) made in this process inside ``counting()``:
    the grasp IK's work, a count that does not move with the machine's load."""

    def __init__(self):
        self.solves = 0

    @contextmanager
    def counting(self):
        from pydrake.solvers import SnoptSolver

        original = SnoptSolver.Solve
        self.solves = 0

        def solve(solver, *args, **kwargs):
            self.solves += 1
            return original(solver, *args, **kwargs)

        SnoptSolver.Solve = solve
        try:
            yield self
        finally:
            SnoptSolver.Solve = original


def update_readme(name: str, text: str, readme: Path | None = None) -> Path:
    """Replace the README's ``<!-- NAME:begin -->`` ... ``<!-- NAME:end -->`` block with ``text``."""

    readme = readme or Path(__file__).resolve().parents[1] / "README.md"
    begin, end = f"<!-- {name}:begin -->", f"<!-- {name}:end -->"
    body = readme.read_text()
    if begin not in body or end not in body:
        raise SystemExit(f"{readme} has no {begin} ... {end} section to update")
    body = re.sub(
        re.escape(begin) + ".*?" + re.escape(end), lambda _: f"{begin}\n{text}\n{end}", body, flags=re.S
    )
    readme.write_text(body)
    return readme
