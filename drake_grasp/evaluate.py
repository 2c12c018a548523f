"""The IK stage: candidates solved on a station (docs/method.md, "IK"), and an
:class:`Evaluator` that keeps stations between plans.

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
    """The human model for a station's arm (mirrored for a left arm), at human size: a fitted
    model's own arm length (its recorded person's) in place of ``upper_arm + forearm``."""
    model = human_model(name, side=station.robot.side, upper_arm=upper_arm, forearm=forearm)
    length = getattr(model, "arm_length", None) or upper_arm + forearm
    return HumanReference(model, sum(station.arm_length()), length)


def build(setup: PlanSetup) -> tuple:
    """A new station and its grasp IK (each process builds its own: they are not shared)."""
    station = build_station(setup.station)
    _ = station.elbow_plane  # the joints' geometry, read once before any IK (it sets postures)
    human = human_reference(station, setup.human, setup.human_upper_arm, setup.human_forearm)
    return station, GraspIK(station, human, setup.ik)


# -- solving ----------------------------------------------------------------------------------
def solve_block(station, solver: GraspIK, block, keep_going: bool = False, ceiling: float = np.inf) -> list:
    """IK of a block of axis groups (lists of ``(index, base fields)``), each warm-started
    from the block's previous answer.

    Each group's couples are tried in order until the hand can be placed at one (its sweep
    finds a free rotation); that one is solved and the group's later couples are not, unless
    ``keep_going``: then they are, until one is feasible. Warm starts never cross a block
    boundary, so the answers do not depend on how the blocks are shared among processes.
    Returns the Candidates of every couple of the block.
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
                out.append(
                    Candidate(feasible=False, reason=why, code=Code.HAND_BLOCKED, search="fast", **base)
                )
                continue
            cand = solve_one(station, solver, base, sweep.arcs, warm, ceiling)
            out.append(cand)
            if cand.feasible:
                warm = station.q_full(cand.q)
            elif keep_going:
                continue
            for _, later_base in group[n + 1 :]:
                why = f"not planned: #{idx} of its axis group was"
                out.append(Candidate(feasible=False, reason=why, code=Code.NOT_PLANNED, **later_base))
            break
    return out


def solve_one(station, solver: GraspIK, base: dict, arcs, warm, ceiling: float = np.inf) -> Candidate:
    """One couple's IK, and the numbers of its posture (``ceiling``: :meth:`GraspIK.solve`'s)."""
    g, y = base["grasp_center"], base["closing_axis"]
    sol = solver.solve(g, y, index=base["index"], arcs=arcs, warm=warm, ceiling=ceiling)
    return candidate_of(station, solver, base, sol)


def candidate_of(station, solver: GraspIK, base: dict, sol, search: str = "fast") -> Candidate:
    """The Candidate of a couple's IK answer (an IKSolution), with the numbers of its posture;
    ``search``: the grid that gave it ("fast", or "reference": the fine grid)."""
    g = base["grasp_center"]
    if not sol.feasible:
        code = Code.NO_POSTURE if sol.verification is None else Code.UNVERIFIED
        return Candidate(feasible=False, reason=sol.reason, code=code, search=search, **base)
    q_full = station.q_full(sol.q)
    p_WS, p_WE, p_WR = station.arm_points(q_full)
    try:
        phi = elbow_elevation(p_WS, p_WE, p_WR)
        gamma = solver.human_elevation(p_WR)
    except DegenerateArmError as exc:
        why = f"elbow elevation undefined: {exc}"
        return Candidate(feasible=False, reason=why, code=Code.ELBOW_UNDEFINED, search=search, **base)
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
        search=search,
        **base,
    )
    values = criteria.evaluate(criteria.Posture(cand, q_full, station))
    return dataclasses.replace(cand, criteria=values)


# -- the evaluator --------------------------------------------------------------------------
class Evaluator:
    """Solves the IK stage of plans, keeping between plans of the same setup the station and
    its IK (at most one idle, checked out for the length of a plan, so threads never share
    one). Parallel planning is over plans, not within one (``drake-grasp batch``)."""

    def __init__(self):
        self._idle = None  # (key, stamps, station, solver)
        self._idle_lock = threading.Lock()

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


EVALUATOR = Evaluator()  # the one plan_grasp uses by default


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
