"""Timing helpers and the machine description printed with every report."""

from __future__ import annotations

import os
import platform
import time
from contextlib import contextmanager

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
