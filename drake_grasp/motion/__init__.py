"""The reaching motion: home -> pre-grasp -> grasp (docs/method.md, "Reaching motion"; the
paper's Fig. 5 and 6).

1. The last stretch is straight (:mod:`.approach`): the hand backs off along its approach
   axis by ``pregrasp_distance`` (less, down to ``min_pregrasp_distance``, when the line is
   blocked); IK at waypoints every few millimetres on that line, orientation fixed.
2. Home to pre-grasp (:mod:`.transfer`): Drake's ``KinematicTrajectoryOptimization``, solved
   once free of collisions and then with ``MinimumDistanceLowerBoundConstraint`` at sampled
   path points, from that first answer.
3. Each stretch is timed by Drake's TOPPRA (:mod:`.timing`) under the joint velocity and
   acceleration limits, starting and ending at rest.
4. The timed motion is sampled until no joint moves more than ``max_joint_step_deg`` and no
   point of the arm more than ``max_point_step`` between samples, and every sample is checked
   by a SceneGraph distance query (:mod:`.checks`).
5. For every sample: time, q, the robot's elbow elevation and the human model's elevation
   for the current wrist position (the data of the paper's Fig. 6).
"""

from .errors import MotionPlanningError
from .options import MotionOptions
from .planner import MotionPlanner
from .result import Motion

__all__ = ["Motion", "MotionOptions", "MotionPlanner", "MotionPlanningError"]
