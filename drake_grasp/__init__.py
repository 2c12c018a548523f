"""drake-grasp: human-like pinch grasp postures for a robot arm from the object's shape.

The stages, in the order data flows: :mod:`~drake_grasp.shape` (mesh, voxels, COM),
:mod:`~drake_grasp.contacts` (rays), :mod:`~drake_grasp.couples` (perpendicular couples),
:mod:`~drake_grasp.hand` and :mod:`~drake_grasp.ik` (postures), :mod:`~drake_grasp.elbow` and
:mod:`~drake_grasp.human` (elevations), :mod:`~drake_grasp.ranking`, and
:mod:`~drake_grasp.planner`, which runs them all.
"""

from .contacts import ContactSet, sample_contacts
from .couples import Couple, CoupleSearch, find_couples
from .elbow import ElbowElevation, elbow_elevation
from .errors import (
    DegenerateArmError,
    GraspPlanningError,
    InputError,
    InvalidPoseError,
    MeshLoadError,
    ModelError,
    ObjectOutOfReachError,
    ObjectTooWideError,
    OptionsError,
    UnknownFrameError,
)
from .human import ElbowDown, HumanReference, ResponseSurface, SoechtingFlanders
from .ik import IKOptions
from .planner import Candidate, GraspPlan, PlanOptions, load_plan, object_pose, plan_grasp, plan_scene
from .ranking import RankingOptions
from .robot import RobotSpec
from .robots import RobotFileError, check_robot, get_robot, humanoid_arm, load_robot_file, shipped_robots
from .scene import Obstacle, Scene, SceneError, Target, load_scene
from .shape import ObjectShape, analyze_object, load_mesh
from .trajectory import Motion, MotionOptions, MotionPlanningError

__version__ = "0.1.0"

__all__ = [
    "Candidate",
    "ContactSet",
    "Couple",
    "CoupleSearch",
    "DegenerateArmError",
    "ElbowDown",
    "ElbowElevation",
    "GraspPlan",
    "GraspPlanningError",
    "HumanReference",
    "IKOptions",
    "InputError",
    "InvalidPoseError",
    "MeshLoadError",
    "ModelError",
    "Motion",
    "MotionOptions",
    "MotionPlanningError",
    "ObjectOutOfReachError",
    "ObjectShape",
    "ObjectTooWideError",
    "Obstacle",
    "OptionsError",
    "PlanOptions",
    "RankingOptions",
    "ResponseSurface",
    "RobotFileError",
    "RobotSpec",
    "Scene",
    "SceneError",
    "SoechtingFlanders",
    "Target",
    "UnknownFrameError",
    "analyze_object",
    "check_robot",
    "elbow_elevation",
    "find_couples",
    "get_robot",
    "humanoid_arm",
    "load_mesh",
    "load_plan",
    "load_robot_file",
    "load_scene",
    "object_pose",
    "plan_grasp",
    "plan_scene",
    "sample_contacts",
    "shipped_robots",
]
