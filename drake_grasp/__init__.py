"""drake-grasp: human-like pinch grasp postures for a robot arm from the object's shape.

The stages, in the order data flows (docs/method.md): :mod:`~drake_grasp.shape` (mesh,
repair, voxels, COM), :mod:`~drake_grasp.contacts` (rays and lines), :mod:`~drake_grasp.couples`
and :mod:`~drake_grasp.candidates` (couples that fit the hand), :mod:`~drake_grasp.station`
(the plant), :mod:`~drake_grasp.hand` and :mod:`~drake_grasp.ik` (postures, solved by
:mod:`~drake_grasp.evaluate`), :mod:`~drake_grasp.elbow` and :mod:`~drake_grasp.humans`
(elevations), :mod:`~drake_grasp.criteria` and :mod:`~drake_grasp.ranking` (the choice),
:mod:`~drake_grasp.motion` (the reaching motion); :mod:`~drake_grasp.planner` runs them all
and returns a :class:`~drake_grasp.plan.GraspPlan`.
"""

import time as _time

IMPORT_STARTED = _time.perf_counter()  # the command line counts its imports in the plan's "load"

from .candidates import Candidate, Code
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
    ResourceLimitError,
    UnknownFrameError,
)
from .humans import HumanReference, human_model
from .humans.elbow_down import ElbowDown
from .humans.response_surface import ResponseSurface
from .humans.soechting import SoechtingFlanders
from .ik import IKOptions
from .motion import Motion, MotionOptions, MotionPlanningError
from .options import PlanOptions
from .plan import GraspPlan, load_plan
from .planner import plan_grasp, plan_scene
from .poses import object_pose
from .ranking import RankingOptions
from .robot import RobotSpec
from .robots import RobotFileError, check_robot, get_robot, humanoid_arm, load_robot_file, shipped_robots
from .scene import Obstacle, Scene, SceneError, Table, Target, load_scene
from .shape import ObjectShape, analyze_object, load_mesh

__version__ = "0.1.0"

__all__ = [
    "Candidate",
    "Code",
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
    "ResourceLimitError",
    "ResponseSurface",
    "RobotFileError",
    "RobotSpec",
    "Scene",
    "SceneError",
    "SoechtingFlanders",
    "Table",
    "Target",
    "UnknownFrameError",
    "analyze_object",
    "check_robot",
    "elbow_elevation",
    "find_couples",
    "get_robot",
    "human_model",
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
