"""Timing a joint path: Drake's TOPPRA under the joint velocity and acceleration limits,
at rest at both ends."""

from __future__ import annotations

import numpy as np
from pydrake.multibody.optimization import CalcGridPointsOptions, Toppra
from pydrake.trajectories import PiecewisePolynomial

from .errors import MotionPlanningError


def time_scale(plant, waypoints: np.ndarray, v_max, a_max, o) -> tuple:
    """``(path, s_of_t, duration)``: a shape-preserving cubic through the waypoints by arc
    length, and its time-optimal parametrisation."""
    d = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(waypoints, axis=0), axis=1))]
    keep = np.r_[True, np.diff(d) > 1e-9]
    d, wp = d[keep], waypoints[keep]
    if len(d) < 2:
        # Nothing to move: a constant path, and s(t) = 0.
        return PiecewisePolynomial(wp[0]), PiecewisePolynomial(np.zeros(1)), 0.0
    # Shape-preserving (PCHIP): between two waypoints each joint stays within their values, so
    # a path through waypoints within the joint limits stays within them (a spline with
    # continuous second derivatives overshoots, 37 deg past a Panda's limit). Its end slopes
    # are not forced to zero: a path whose derivative vanishes at an end can leave TOPPRA
    # crawling over its last grid interval for days; the motion is at rest at both ends by
    # its timing.
    path = PiecewisePolynomial.CubicShapePreserving(d, wp.T, False)
    grid_options = CalcGridPointsOptions()
    grid_options.max_err = o.toppra_max_error
    grid_options.max_iter = o.toppra_max_iterations
    grid_options.max_seg_length = o.toppra_max_segment
    grid_options.min_points = o.toppra_min_points
    grid = Toppra.CalcGridPoints(path, grid_options)
    toppra = Toppra(path, plant, grid)
    toppra.AddJointVelocityLimit(-v_max, v_max)
    toppra.AddJointAccelerationLimit(-a_max, a_max)
    s_of_t = toppra.SolvePathParameterization()
    if s_of_t is None:
        raise MotionPlanningError(
            "TOPPRA found no timing within the joint velocity and acceleration limits",
            MotionPlanningError.TIMING,
        )
    duration = float(s_of_t.end_time())
    if not duration <= o.max_timed_duration:
        raise MotionPlanningError(
            f"TOPPRA's timing takes {duration:.3g} s, more than {o.max_timed_duration:g} s",
            MotionPlanningError.TIMING,
        )
    return path, s_of_t, duration
