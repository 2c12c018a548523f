"""The IK stage: candidates solved on a station (docs/method.md, "IK"), and an
:class:`Evaluator` that keeps stations and worker processes between plans.

A plan's IK is built from a :class:`PlanSetup`: the station's setup, the IK options and the
human model. Its key is a digest of all of them, so a loop of plans of the same setup builds
its plant, scene graph, contexts and IK programs once; a plan in another thread meanwhile
builds its own, and a file the models were read from that changed forces a rebuild.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import hashlib
import os
import pickle
import threading
from dataclasses import dataclass

import numpy as np

from . import criteria
from .candidates import Candidate, Code
from .elbow import elbow_elevation
from .errors import DegenerateArmError
from .humans import HumanReference, human_model
from .ik import GraspIK, IKOptions
from .lifetime import die_with_parent
from .station import StationSetup, build_station


@dataclass(frozen=True, eq=False)
class PlanSetup:
    """What a plan's station and its IK are built from."""

    station: StationSetup
    ik: IKOptions
    human: str  # a human model's name or fitted file
    human_upper_arm: float = 0.30  # [m]
    human_forearm: float = 0.30  # [m]

    @functools.cached_property
    def key(self) -> bytes:
        rest = pickle.dumps((self.ik, self.human, self.human_upper_arm, self.human_forearm))
        return hashlib.sha256(self.station.key + rest).digest()

    def files(self) -> set:
        files = self.station.files()
        if os.path.isfile(self.human):
            files.add(str(self.human))
        return files


def human_reference(station, name: str, upper_arm: float, forearm: float) -> HumanReference:
    """The human model for a station's arm (mirrored for a left arm), at human size."""
    model = human_model(name, side=station.robot.side, upper_arm=upper_arm, forearm=forearm)
    return HumanReference(model, sum(station.arm_length()), upper_arm + forearm)


def build(setup: PlanSetup) -> tuple:
    """A new station and its grasp IK (each process builds its own: they are not shared)."""
    station = build_station(setup.station)
    human = human_reference(station, setup.human, setup.human_upper_arm, setup.human_forearm)
    return station, GraspIK(station, human, setup.ik)


# -- solving ----------------------------------------------------------------------------------
def solve_block(station, solver: GraspIK, block) -> list:
    """IK of a block of axis groups (lists of ``(index, base fields)``), each warm-started
    from the block's previous answer.

    Each group's couples are tried in order until the hand can be placed at one (its sweep
    finds a free rotation); that one is solved and the group's later couples are not. Warm
    starts never cross a block boundary, so the answers do not depend on how the blocks are
    shared among processes. Returns the Candidates of every couple of the block.
    """
    out = []
    warm = None
    for group in block:
        for n, (idx, base) in enumerate(group):
            g, y = base["grasp_center"], base["closing_axis"]
            sweep = solver.sweep(g, y)
            if not sweep.arcs:
                why = "the hand meets the scene at every rotation about the closing axis: " + "; ".join(
                    sweep.blocked_by
                )
                out.append(Candidate(feasible=False, reason=why, code=Code.HAND_BLOCKED, **base))
                continue
            cand = solve_one(station, solver, base, sweep.arcs, warm)
            out.append(cand)
            if cand.feasible:
                warm = station.q_full(cand.q)
            for _, later_base in group[n + 1 :]:
                why = f"not planned: #{idx} of its axis group was"
                out.append(Candidate(feasible=False, reason=why, code=Code.NOT_PLANNED, **later_base))
            break
    return out


def solve_one(station, solver: GraspIK, base: dict, arcs, warm) -> Candidate:
    """One couple's IK, and the numbers of its posture."""
    g = base["grasp_center"]
    sol = solver.solve(g, base["closing_axis"], index=base["index"], arcs=arcs, warm=warm)
    if not sol.feasible:
        code = Code.NO_POSTURE if sol.verification is None else Code.UNVERIFIED
        return Candidate(feasible=False, reason=sol.reason, code=code, **base)
    q_full = station.q_full(sol.q)
    p_WS, p_WE, p_WR = station.arm_points(q_full)
    try:
        phi = elbow_elevation(p_WS, p_WE, p_WR)
        gamma = solver.human_elevation(p_WR)
    except DegenerateArmError as exc:
        why = f"elbow elevation undefined: {exc}"
        return Candidate(feasible=False, reason=why, code=Code.ELBOW_UNDEFINED, **base)
    v = sol.verification
    gamma_deg = float(np.degrees(gamma))
    station.set_q(q_full)
    pad = solver.pad_point(solver.hand.CalcPoseInWorld(station.plant_context), g)
    cand = Candidate(
        feasible=True,
        reason="",
        code=Code.FEASIBLE,
        q=sol.q,
        wrist_joint_angle_deg=float(np.degrees(q_full[station.wrist_index])),
        elbow_elevation_deg=phi.unsigned_deg,
        elbow_elevation_signed_deg=phi.signed_deg,
        human_elbow_elevation_deg=abs(gamma_deg),
        human_elbow_elevation_signed_deg=gamma_deg,
        elevation_difference_deg=abs(gamma_deg) - phi.unsigned_deg,
        min_distance=v.min_distance,
        pinch_error=v.position_error,
        pad_point=(float(pad[1]), float(pad[2])),
        axis_error_deg=v.angle_error_deg,
        **base,
    )
    values = criteria.evaluate(criteria.Posture(cand, q_full, station))
    return dataclasses.replace(cand, criteria=values)


# -- the evaluator --------------------------------------------------------------------------
class Evaluator:
    """Solves the IK stage of plans, keeping between plans of the same setup the station and
    its IK (at most one idle, checked out for the length of a plan, so threads never share
    one) and the worker processes (``workers > 1``: forked, each with its own plant, since
    Drake's programs are not shareable)."""

    def __init__(self):
        self._idle = None  # (key, stamps, station, solver)
        self._idle_lock = threading.Lock()
        self._pool = None
        self._pool_lock = threading.Lock()

    @contextlib.contextmanager
    def checkout(self, setup: PlanSetup):
        """``(station, solver)`` of a setup: the kept ones if the setup and its files are
        unchanged, else new ones; kept again afterwards."""
        built = None
        with self._idle_lock:
            if self._idle is not None and self._idle[0] == setup.key:
                _, stamps, station, solver = self._idle
                self._idle = None
                if _stamps(p for p, _, _ in stamps) == stamps:
                    built = station, solver
        if built is None:
            built = build(setup)
        try:
            yield built
        finally:
            with self._idle_lock:
                self._idle = (setup.key, _stamps(_model_files(setup, built[0])), *built)

    def solve(self, setup: PlanSetup, station, solver, blocks, *, workers: int, take) -> None:
        """Solve every block, handing each block's Candidates to ``take`` as they come."""
        if workers <= 1 or len(blocks) <= 1:
            for block in blocks:
                take(solve_block(station, solver, block))
            return
        with self._pool_lock:  # one plan at a time uses the worker pool and its counter
            pool = self._pool_for(setup, workers)
            try:
                with pool.counter.get_lock():
                    pool.counter.value = 0
                futures = [pool.executor.submit(_worker_run, blocks) for _ in range(pool.workers - 1)]
                from threadpoolctl import threadpool_limits

                with threadpool_limits(1):
                    for k in _claim(pool.counter, len(blocks)):
                        take(solve_block(station, solver, blocks[k]))
                for f in futures:
                    for results in f.result():
                        take(results)
            except BaseException:
                # Interrupted (Ctrl-C, a signal) or failed: the workers stop now, not after
                # their blocks; the next plan starts new ones.
                self._pool = None
                pool.kill()
                raise

    def _pool_for(self, setup: PlanSetup, workers: int):
        import atexit

        key = setup.key + str(workers).encode()
        if self._pool is not None and self._pool.key == key:
            return self._pool
        if self._pool is not None:
            self._pool.close()
        else:
            atexit.register(self.close)
        self._pool = _Pool(key, setup, workers)
        return self._pool

    def close(self) -> None:
        if self._pool is not None:
            self._pool.close()
            self._pool = None


EVALUATOR = Evaluator()  # the one plan_grasp uses by default


class _Pool:
    """Worker processes kept between plans of the same setup; this process works too, and
    every process takes the next unsolved block from a shared counter."""

    def __init__(self, key: bytes, setup: PlanSetup, workers: int):
        import concurrent.futures as cf
        import multiprocessing

        ctx = multiprocessing.get_context("fork")
        self.key = key
        self.counter = ctx.Value("i", 0)
        self.workers = workers
        self.executor = cf.ProcessPoolExecutor(
            workers - 1, mp_context=ctx, initializer=_worker_init, initargs=(setup, self.counter, os.getpid())
        )

    def close(self) -> None:
        self.executor.shutdown(wait=True, cancel_futures=True)

    def kill(self) -> None:
        """End the worker processes at once."""
        processes = list(getattr(self.executor, "_processes", {}).values())
        for proc in processes:
            with contextlib.suppress(Exception):
                proc.kill()
        self.executor.shutdown(wait=False, cancel_futures=True)
        for proc in processes:
            with contextlib.suppress(Exception):
                proc.join(timeout=5)


_WORKER: dict = {}


def _worker_init(setup: PlanSetup, counter, parent: int) -> None:
    """Each worker process builds its own plant, scene graph and IK, and keeps numpy's BLAS
    to one thread: two workers with two threads each on two cores ran 25 % slower than one
    thread each."""
    die_with_parent(parent)
    from threadpoolctl import threadpool_limits

    _WORKER["limits"] = threadpool_limits(1)
    station, solver = build(setup)
    _WORKER.update(station=station, solver=solver, counter=counter)


def _worker_run(blocks) -> list:
    w = _WORKER
    return [solve_block(w["station"], w["solver"], blocks[k]) for k in _claim(w["counter"], len(blocks))]


def _claim(counter, n: int):
    """Indices of blocks, each claimed by exactly one process."""
    while True:
        with counter.get_lock():
            k = counter.value
            counter.value += 1
        if k >= n:
            return
        yield k


def _model_files(setup: PlanSetup, station) -> set:
    """The files a station was built from: its setup's, and every mesh the scene graph read."""
    from pydrake.geometry import Convex, Mesh

    files = setup.files()
    inspector = station.scene_graph.model_inspector()
    for gid in inspector.GetAllGeometryIds():
        shape = inspector.GetShape(gid)
        if isinstance(shape, Mesh | Convex) and shape.source().is_path():
            files.add(str(shape.source().path()))
    return files


def _stamps(paths) -> tuple:
    """(path, modification time, size) of each file, sorted; a missing file stamps as -1."""
    out = []
    for path in sorted(paths):
        try:
            st = os.stat(path)
            out.append((path, st.st_mtime_ns, st.st_size))
        except OSError:
            out.append((path, -1, -1))
    return tuple(out)
