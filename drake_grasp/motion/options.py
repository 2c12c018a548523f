"""Settings of the reaching motion: every number the motion uses."""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import OptionsError
from ..settings import check_types


@dataclass(frozen=True)
class MotionOptions:
    """Settings of the reaching motion (lengths [m], angles [deg] where named)."""

    # The straight stretch.
    pregrasp_distance: float = 0.10  # back-off along the approach axis
    min_pregrasp_distance: float = 0.03  # a shorter back-off is accepted down to this
    approach_step: float = 0.005  # IK waypoint spacing on the straight stretch
    approach_halvings: int = 2  # a failed waypoint is tried again this many times at half the step
    line_position_bound: float = 0.0002  # pinch point box half-size of each waypoint's IK
    line_angle_bound_deg: float = 0.2  # hand orientation tolerance of each waypoint's IK
    # Home to the pre-grasp.
    num_control_points: int = 10
    retry_control_points: tuple = (16, 6)  # tried in turn when the optimizer finds no path
    initial_duration: float = 2.0  # [s] of the B-spline before it is optimized
    min_duration: float = 0.2  # [s]
    max_duration: float = 20.0  # [s]
    collision_samples: int = 30  # path points where the optimizer enforces the margin
    collision_refinements: tuple = (1, 2, 4)  # collision_samples times these, until dense check passes
    major_iterations_limit: int = 150  # of the collision-constrained solve (a failure stops there)
    feasibility_tol: float = 1e-6  # a solve that stops short of optimal is kept if this feasible
    influence_distance: float = 0.01  # of the distance constraint, beyond its bound
    path_samples: int = 100  # of the optimized B-spline, the waypoints timed
    # The elbow along the motion (near the human model's elevation for the current wrist).
    human_follow: bool = True  # re-solve the transfer with the elbow toward the human elevation
    human_waypoints: int = 30  # postures re-solved along the transfer's wrist path
    human_blend: float = 0.25  # fraction of the transfer over which the target leaves the home's
    # elevation and joins the pre-grasp's (fixed postures)
    human_wrist_bound: float = 0.001  # [m] the wrist centre's box about its point of the path
    human_joint_weight: float = 0.1  # [1/rad^2] of the joints' pull toward the path's posture
    human_hand_scale_deg: float = 30.0  # hand turned this far from the path's costs 1 (0: free)
    human_bisections: int = 5  # halvings of the elevation where the margin holds the elbow off
    human_extra_clearance: float = 0.005  # [m] re-solved postures keep margin + this (where the
    # path's own posture does), so that the spline between them keeps the margin
    human_home: bool = False  # start from the home with its elbow turned to the human elevation
    human_home_tol_deg: float = 1.0  # a home this near the human elevation is kept as it is
    human_home_clearance: float = 0.02  # [m] the human home keeps this from everything
    human_goal_deg: float = 5.0  # an RMS difference above this is explained in the plan
    # Margins.
    # Kept by the optimizer and the straight stretch in the station's measure, where the object's
    # pairs count the IK's collision margin less its object margin farther: set by
    # PlanOptions.with_margins equal to the IK's collision margin; set lower by hand, it lowers
    # the object's by as much (never below touching).
    margin: float = 0.01
    margin_slack: float = 0.001  # a waypoint or the pre-grasp this far inside the margin still passes
    end_slack: float = 0.0005  # the transfer's bound stays this far below the end postures' clearance
    check_clearance: float = 0.0  # the dense check requires at least this distance
    query_distance: float = 0.05  # distance queries look this far
    # Timing.
    velocity_scale: float = 0.5  # fraction of the model's joint velocity limits
    default_velocity: float = 1.0  # [rad/s] for joints the model gives no limit
    max_acceleration: float = 3.0  # [rad/s^2] per joint
    toppra_max_error: float = 1e-3
    toppra_max_iterations: int = 100
    toppra_max_segment: float = 0.02
    toppra_min_points: int = 50
    max_timed_duration: float = 60.0  # [s] a stretch timed longer than this is refused
    # Dense sampling.
    sample_period: float = 0.02  # [s] before refinement
    max_joint_step_deg: float = 1.0
    max_point_step: float = 0.005  # no point of the arm moves more between samples

    def __post_init__(self):
        check_types(self)
        checks = {
            "pregrasp_distance": self.pregrasp_distance > 0,
            "approach_step": 0 < self.approach_step <= self.pregrasp_distance,
            "min_pregrasp_distance": 0 < self.min_pregrasp_distance <= self.pregrasp_distance,
            "feasibility_tol": self.feasibility_tol > 0,
            "approach_halvings": self.approach_halvings >= 0,
            "retry_control_points": all(int(n) >= 4 for n in self.retry_control_points),
            "velocity_scale": 0 < self.velocity_scale <= 1,
            "max_acceleration": self.max_acceleration > 0,
            "num_control_points": self.num_control_points >= 4,
            "collision_samples": self.collision_samples >= 2,
            "collision_refinements": len(self.collision_refinements) >= 1
            and all(int(k) >= 1 for k in self.collision_refinements),
            "margin": self.margin >= 0,
            "max_joint_step_deg": self.max_joint_step_deg > 0,
            "max_point_step": self.max_point_step > 0,
            "min_duration": 0 < self.min_duration < self.max_duration,
            "path_samples": self.path_samples >= 2,
            "sample_period": self.sample_period > 0,
            "max_timed_duration": self.max_timed_duration > 0,
            "human_waypoints": self.human_waypoints >= 2,
            "human_blend": 0 < self.human_blend <= 0.5,
            "human_wrist_bound": self.human_wrist_bound > 0,
            "human_bisections": self.human_bisections >= 0,
            "human_extra_clearance": self.human_extra_clearance >= 0,
            "human_joint_weight": self.human_joint_weight > 0,
            "human_hand_scale_deg": self.human_hand_scale_deg >= 0,
            "human_home_tol_deg": self.human_home_tol_deg >= 0,
            "human_home_clearance": self.human_home_clearance >= 0,
            "human_goal_deg": self.human_goal_deg > 0,
        }
        bad = [k for k, ok in checks.items() if not ok]
        if bad:
            raise OptionsError(
                "motion options out of range: " + ", ".join(f"{k}={getattr(self, k)!r}" for k in bad)
            )
