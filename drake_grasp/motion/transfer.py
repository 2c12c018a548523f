"""Home to the pre-grasp: Drake's KinematicTrajectoryOptimization (a B-spline with duration
and path-length costs, position and velocity bounds), solved once free of collisions, then
with a distance constraint at sampled path points from that first answer. A solve that stops
short of optimal with every constraint met is kept: the path is checked densely after."""

from __future__ import annotations

import numpy as np
from pydrake.planning import KinematicTrajectoryOptimization
from pydrake.solvers import SnoptSolver, Solve, SolverOptions
from pydrake.trajectories import BsplineTrajectory

from .errors import MotionPlanningError


def transfer_path(station, q_home, q_pre, v_max, o, samples: int) -> np.ndarray:
    """A collision-free path from home to the pre-grasp as ``path_samples`` waypoints, with
    the margin enforced at ``samples`` path points. When the optimizer finds none with
    ``num_control_points``, each of ``retry_control_points`` is tried in turn: a local solver
    that stalls with one spline often does not with another."""
    for n in (o.num_control_points, *o.retry_control_points):
        path = _solve(station, q_home, q_pre, v_max, o, samples, int(n))
        if path is not None:
            return path
    tried = ", ".join(str(n) for n in (o.num_control_points, *o.retry_control_points))
    raise MotionPlanningError(
        f"the trajectory optimizer found no collision-free path from home to the pre-grasp "
        f"(B-splines of {tried} control points)",
        MotionPlanningError.OPTIMIZER,
        stretch=MotionPlanningError.TRANSFER,
    )


def _solve(st, q_home, q_pre, v_max, o, samples: int, n: int) -> np.ndarray | None:
    """One solve with an ``n``-point B-spline from the straight line; None when it fails."""
    plant = st.plant
    nq = plant.num_positions()
    trajopt = KinematicTrajectoryOptimization(nq, n, spline_order=4, duration=o.initial_duration)
    prog = trajopt.get_mutable_prog()
    trajopt.AddDurationCost(1.0)
    trajopt.AddPathLengthCost(1.0)
    trajopt.AddPositionBounds(st.q_lower, st.q_upper)
    trajopt.AddVelocityBounds(-v_max, v_max)
    trajopt.AddDurationConstraint(o.min_duration, o.max_duration)
    trajopt.AddPathPositionConstraint(q_home, q_home, 0)
    trajopt.AddPathPositionConstraint(q_pre, q_pre, 1)
    trajopt.AddPathVelocityConstraint(np.zeros(nq), np.zeros(nq), 0)
    trajopt.AddPathVelocityConstraint(np.zeros(nq), np.zeros(nq), 1)
    guess = np.linspace(q_home, q_pre, n).T
    trajopt.SetInitialGuess(BsplineTrajectory(trajopt.basis(), guess))
    result = Solve(prog)
    if result.is_success():  # else start the collision-constrained solve from the line
        trajopt.SetInitialGuess(trajopt.ReconstructTrajectory(result))
    # The end points must satisfy the bound themselves: the grasp side may sit just inside
    # the margin (the IK verification allows a slack).
    ends = min(
        st.min_distance(q_home, max_distance=o.query_distance)[0],
        st.min_distance(q_pre, max_distance=o.query_distance)[0],
    )
    bound = max(0.0, min(o.margin, ends - o.end_slack))
    for collision in st.distance_constraints(bound, o.influence_distance):
        for s in np.linspace(0, 1, samples):
            trajopt.AddPathPositionConstraint(collision, s)
    options = SolverOptions()
    options.SetOption(SnoptSolver.id(), "Major iterations limit", o.major_iterations_limit)
    result = Solve(prog, solver_options=options)
    # SNOPT may stop at a point it cannot improve (info 41) that satisfies every constraint:
    # a feasible path is all that is needed here (the timed path is checked densely after).
    if not result.is_success() and result.GetInfeasibleConstraintNames(prog, tol=o.feasibility_tol):
        return None
    traj = trajopt.ReconstructTrajectory(result)
    s = np.linspace(traj.start_time(), traj.end_time(), o.path_samples)
    return np.array([traj.value(t).ravel() for t in s])
