"""Inverse kinematics of a full frame pose (position and orientation) of one arm.

Three solvers, every answer checked by Drake's forward kinematics and the joint limits
before it is returned:

1. The closed form of the arm, when its joint axes have one (:mod:`~drake_grasp.analytic_ik`):
   every branch at once; the one nearest the reference posture that passes the check wins.
2. Newton steps (damped least squares) on Drake's Jacobian, bounded and clamped to the
   joint limits, from the library postures whose frame pose is nearest the target, then the
   reference posture, then seeded random postures; a seed that stalls is abandoned for the
   next. For a 7-joint arm, whose closed form needs its free angle (the swivel angle, or a
   given joint's) searched on grids of growing density, these go first and the grids second.
3. SNOPT on one InverseKinematics program built once per solver: three points of the
   frame held in boxes about their targets, whose bounds are updated per target.

``solve`` returns a :class:`PoseSolution` with the counts of the work done (forward
kinematics evaluations, SNOPT solves), which do not move with the machine's load.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.solvers import SnoptSolver

from .analytic_ik import AnalyticIK, Chain, ClosedForm
from .station import Station

# Swivel grids searched in turn for a 7-joint arm [deg]: 92 %, 99.5 % and all of 1000
# random reachable targets of the shipped arm had a branch within the limits on them.
SWIVEL_GRIDS_DEG = (
    np.arange(-165.0, 180.0, 30.0),
    np.arange(-177.0, 180.0, 6.0),
    np.arange(-180.0, 180.0, 1.0),
)
POINT_ARM = 0.2  # [m] the frame's points at this distance along its x and y hold its orientation
NEWTON_TOL = 1e-5  # [m] and [rad]: a Newton step this close to the target has converged
MAX_STEP = 1.0  # [rad] largest joint change of one Newton step (a longer one is scaled down)
STALL_STEPS = 4  # a seed whose squared error has not halved in this many steps is abandoned
LIBRARY_SEEDS = 2  # nearest library postures tried first


@dataclass(frozen=True)
class PoseSolution:
    """A posture that puts the frame at the target, or why there is none."""

    ok: bool
    q: np.ndarray | None  # plant positions [rad]; the last attempt's when not ok
    method: str  # "analytic", "newton", "snopt", or "" when nothing was found
    fk_evaluations: int  # Drake forward kinematics (with or without the Jacobian)
    snopt_solves: int
    closed_form_batches: int  # calls of the closed form (swivel grids for a 7-joint arm)


class PoseIK:
    """Pose IK of ``frame`` on a station; ``solve(X_WT)`` returns a :class:`PoseSolution`.

    ``analytic=False`` and ``newton=False`` switch those solvers off (SNOPT alone remains).
    """

    def __init__(
        self,
        station: Station,
        frame: str,
        *,
        analytic: bool = True,
        newton: bool = True,
        position_tol: float = 0.001,  # [m] verified
        angle_tol_deg: float = 1.0,  # verified
        newton_budget: int = 1000,  # Newton iterations per target, over all seeds
        newton_seed_iterations: int = 30,  # per seed
        snopt_restarts: int = 4,
        seed: int = 0,
        library_size: int = 512,  # postures whose poses seed the Newton steps
        reference=None,  # the posture analytic branches are ranked by (default: home)
    ):
        self.station = station
        self.frame = station.frame(frame)
        self.position_tol = float(position_tol)
        self.angle_tol = float(np.radians(angle_tol_deg))
        self.newton = bool(newton)
        self.newton_budget = int(newton_budget)
        self.newton_seed_iterations = int(newton_seed_iterations)
        self.snopt_restarts = int(snopt_restarts)
        self.seed = seed
        self.library_size = int(library_size)
        self._lib = None
        st = station
        self.lower, self.upper = st.q_lower.copy(), st.q_upper.copy()
        self._lo, self._hi = self.lower - 1e-9, self.upper + 1e-9
        self._cos_tol = float(np.cos(self.angle_tol))
        home = st.q_full(st.home_q)
        self.reference = home if reference is None else np.asarray(reference, float)
        self.analytic = None
        if analytic:
            chain = Chain.from_station(st, frame)
            if chain is not None:
                idx = st.q_index
                ik = AnalyticIK(chain, self.lower[idx], self.upper[idx], reference=self.reference[idx])
                self.analytic = ik if ik.form is not None else None
        self._world = st.plant.world_frame()
        self._J_args = (JacobianWrtVariable.kQDot, self.frame, np.zeros(3), self._world, self._world)
        self._program = None
        self.solver = SnoptSolver()

    @property
    def form(self) -> ClosedForm | None:
        """The closed form used, or None (numeric only)."""
        return None if self.analytic is None else self.analytic.form

    @property
    def free(self) -> bool:
        """Whether the closed form has a free angle to search (7-joint arms)."""
        return self.form is not None and self.form.free

    # -- checks ----------------------------------------------------------------------------
    def check(self, q_full: np.ndarray, X_WT: RigidTransform) -> bool:
        """Within the joint limits, and the frame within the tolerances of X_WT by Drake's
        forward kinematics."""
        return self._check(np.asarray(q_full, float), X_WT.GetAsMatrix4())

    def _check(self, q_full: np.ndarray, T: np.ndarray) -> bool:
        if (q_full < self._lo).any() or (q_full > self._hi).any():
            return False
        st = self.station
        st.plant.SetPositions(st.plant_context, q_full)
        X = self.frame.CalcPoseInWorld(st.plant_context)
        d = X.translation() - T[:3, 3]
        if d @ d > self.position_tol**2:
            return False
        # cos of the rotation angle between the two: (trace(R^T R_T) - 1) / 2
        return (np.vdot(X.rotation().matrix(), T[:3, :3]) - 1.0) / 2.0 >= self._cos_tol

    # -- closed form -----------------------------------------------------------------------
    def branches(self, X_WT: RigidTransform, *, swivel=None) -> list:
        """Every closed-form posture (plant positions) within the limits that passes the
        check, nearest the reference first. ``swivel`` [rad]: a 7-joint arm's free angles (its
        elbow's swivel angle, or its given joint's; default every 10 deg)."""
        if self.analytic is None:
            return []
        if swivel is None and self.free:
            swivel = np.radians(np.arange(-180.0, 180.0, 10.0))
        b = self.analytic.solve(X_WT.GetAsMatrix4(), swivel=swivel)
        T = X_WT.GetAsMatrix4()
        return [q for q in self._ranked(b.q[0][b.valid[0]]) if self._check(q, T)]

    def _ranked(self, q_named: np.ndarray) -> list:
        st = self.station
        full = np.zeros((len(q_named), len(self.lower)))
        full[:, st.q_index] = q_named
        if len(full) == 1:
            return [full[0]]
        order = np.argsort(np.abs(full - self.reference).max(axis=1), kind="stable")
        return [full[i] for i in order]

    def _closed_form(self, T) -> tuple:
        """(q or None, fk evaluations, batches)."""
        grids = SWIVEL_GRIDS_DEG if self.free else (None,)
        fk = 0
        for k, grid in enumerate(grids, start=1):
            b = self.analytic.solve(T, swivel=None if grid is None else np.radians(grid))
            valid = b.valid[0]
            if not valid.any():
                continue
            for q in self._ranked(b.q[0][valid])[:4]:
                fk += 1
                if self._check(q, T):
                    return q, fk, k
        return None, fk, len(grids)

    # -- Newton ----------------------------------------------------------------------------
    def _library(self):
        """Postures spread over the joint space (seeded) and where they put the frame."""
        if self._lib is None:
            st = self.station
            rng = np.random.default_rng(self.seed + 7919)
            qs = rng.uniform(self.lower, self.upper, (self.library_size, len(self.lower)))
            poses = []
            for q in qs:
                st.set_q(q)
                poses.append(self.frame.CalcPoseInWorld(st.plant_context).GetAsMatrix4())
            self._lib = (qs, np.array(poses))
        return self._lib

    def nearest_seeds(self, T: np.ndarray, count: int = 2) -> list:
        """Library postures whose frame pose is nearest the target T (4x4; position in m plus
        rotation in rad times 0.1 m)."""
        if self.library_size == 0:
            return []
        qs, L = self._library()
        dp = np.linalg.norm(L[:, :3, 3] - T[:3, 3], axis=1)
        cos = (np.einsum("nij,ij->n", L[:, :3, :3], T[:3, :3]) - 1.0) / 2.0
        score = dp + 0.1 * np.arccos(np.clip(cos, -1.0, 1.0))
        return [qs[i] for i in np.argsort(score)[:count]]

    def _seeds(self, T, index):
        yield from self.nearest_seeds(T, LIBRARY_SEEDS)
        yield self.reference
        rng = np.random.default_rng([self.seed, index])
        while True:
            yield rng.uniform(self.lower, self.upper)

    def follow(self, X_WT: RigidTransform, q0: np.ndarray) -> np.ndarray | None:
        """The posture Newton steps reach from ``q0`` alone (no other seed), or None: the
        continuation of a posture to a nearby target, as a straight hand motion needs."""
        q, _, _ = self._newton(X_WT.GetAsMatrix4(), 0, seeds=(q0,))
        return q

    def _newton(self, T, index, seeds=None) -> tuple:
        """Damped least squares from seeds in turn (default :meth:`_seeds`). Returns
        (q or None, best q, iterations)."""
        st = self.station
        plant, ctx, frame = st.plant, st.plant_context, self.frame
        R_T = RotationMatrix(T[:3, :3])
        p_T = T[:3, 3]
        lo, hi = self.lower, self.upper
        eye = 1e-6 * np.eye(6)
        e = np.empty(6)
        used = 0
        best, best_err = None, np.inf
        for q in self._seeds(T, index) if seeds is None else seeds:
            if used >= self.newton_budget:
                break
            q = np.array(q, float)
            history = []
            for _ in range(min(self.newton_seed_iterations, self.newton_budget - used)):
                used += 1
                plant.SetPositions(ctx, q)
                X = frame.CalcPoseInWorld(ctx)
                aa = R_T.multiply(X.rotation().inverse()).ToAngleAxis()
                e[:3] = aa.axis() * aa.angle()
                e[3:] = p_T - X.translation()
                err = float(e @ e)
                if err < best_err:
                    best, best_err = q.copy(), err
                if err < NEWTON_TOL**2:
                    if self._check(q, T):
                        return q, q, used
                    break
                history.append(err)
                if len(history) > STALL_STEPS and err > 0.5 * history[-1 - STALL_STEPS]:
                    break  # stalled: the next seed
                J = plant.CalcJacobianSpatialVelocity(ctx, *self._J_args)
                dq = J.T @ np.linalg.solve(J @ J.T + eye, e)
                # A joint at its limit that the step pushes further out is held, and the
                # step taken by the others (a clamped step would stall there).
                held = ((q <= lo) & (dq < 0)) | ((q >= hi) & (dq > 0))
                if held.any():
                    J[:, held] = 0.0
                    dq = J.T @ np.linalg.solve(J @ J.T + eye, e)
                m = np.abs(dq).max()
                if m > MAX_STEP:
                    dq *= MAX_STEP / m
                q = np.minimum(np.maximum(q + dq, lo), hi)
        return None, best, used

    # -- SNOPT -----------------------------------------------------------------------------
    def _snopt_program(self):
        """One program for every target: three points of the frame in boxes (bounds updated)."""
        if self._program is None:
            st = self.station
            ik = InverseKinematics(st.plant, st.plant_context, with_joint_limits=True)
            points = (np.zeros(3), np.array([POINT_ARM, 0.0, 0.0]), np.array([0.0, POINT_ARM, 0.0]))
            bindings = [
                ik.AddPositionConstraint(self.frame, p, self._world, -np.ones(3), np.ones(3)) for p in points
            ]
            self._program = (ik, points, bindings)
        return self._program

    def _snopt(self, T, seeds) -> tuple:
        ik, points, bindings = self._snopt_program()
        b = 0.25 * self.position_tol  # the solver lands on the bound: constrain tighter than checked
        for p_F, binding in zip(points, bindings, strict=True):
            p_W = T[:3, :3] @ p_F + T[:3, 3]
            binding.evaluator().set_bounds(p_W - b, p_W + b)
        q = None
        for k, q0 in enumerate(seeds, start=1):
            result = self.solver.Solve(ik.prog(), q0, None)
            q = result.GetSolution(ik.q())
            if result.is_success() and self._check(q, T):
                return q, k, True
        return q, len(seeds), False

    # -- all together ----------------------------------------------------------------------
    def solve(self, X_WT: RigidTransform, *, index: int = 0) -> PoseSolution:
        """A posture putting the frame at X_WT. ``index`` seeds the random restarts.

        The closed form goes first where it gives the posture outright; for a 7-joint arm,
        whose free angle (swivel or given joint's) must be searched, Newton steps go first
        (fewer numpy calls) and the grids follow them.
        """
        T = X_WT.GetAsMatrix4()
        fk = snopt = batches = 0
        best = None
        newton_first = self.free
        for stage in ("newton", "analytic") if newton_first else ("analytic", "newton"):
            if stage == "analytic" and self.analytic is not None:
                q, n, batches = self._closed_form(T)
                fk += n
            elif stage == "newton" and self.newton:
                q, best, n = self._newton(T, index)
                fk += n + (q is not None)
            else:
                continue
            if q is not None:
                return PoseSolution(True, q, stage, fk, 0, batches)
        seeds = [best] if best is not None else []
        rng = np.random.default_rng([self.seed, index, 1])
        seeds += [*self.nearest_seeds(T), self.reference]
        seeds += [rng.uniform(self.lower, self.upper) for _ in range(self.snopt_restarts)]
        q, snopt, ok = self._snopt(T, seeds[: self.snopt_restarts + 1])
        fk += snopt
        return PoseSolution(ok, q, "snopt" if ok else "", fk, snopt, batches)
