"""A bound of the space the robot can sweep, for the broad phase: an obstacle outside it is
left out of the collision geometry (docs/method.md, "Station", broad phase)."""

from __future__ import annotations

import functools
import itertools
from dataclasses import dataclass

import numpy as np
from pydrake.geometry import Role

from .collision import shape_radius
from .robot import RobotSpec
from .station import StationSetup, build_station


@dataclass(frozen=True)
class RobotBound:
    """Balls that hold every collision geometry of the robot in every posture: one about the
    first joint's axis point for everything the joints move, one per fixed geometry."""

    centres_W: np.ndarray  # (n, 3) [m]
    radii: np.ndarray  # (n,) [m]

    def near(self, box_W: np.ndarray, slack: float = 0.0) -> bool:
        """Whether an axis-aligned box (2, 3) comes within ``slack`` of any ball."""
        lo, hi = np.asarray(box_W)
        gap = np.linalg.norm(np.maximum(0.0, np.maximum(lo - self.centres_W, self.centres_W - hi)), axis=1)
        return bool(np.any(gap <= self.radii + slack))


@functools.lru_cache(maxsize=16)
def robot_bound(robot: RobotSpec) -> RobotBound:
    """The robot's :class:`RobotBound`, from its own station at home.

    A revolute joint's axis point is fixed in both bodies it joins, so the distance from
    one joint's axis point to the next is the same in every posture; a geometry on a body
    moved by joints 1..k is within the sum of those distances, plus its own distance from
    joint k's point and its radius, of joint 1's point. Joints that slide add their travel.
    """
    st = build_station(StationSetup(robot))
    plant, inspector = st.plant, st.scene_graph.model_inspector()
    st.set_q(st.q_full(st.home_q))
    joints = [plant.GetJointByName(n) for n in robot.joint_names]
    origins = [j.frame_on_child().CalcPoseInWorld(st.plant_context).translation() for j in joints]
    links = [np.linalg.norm(b - a) for a, b in itertools.pairwise(origins)]
    chain = np.concatenate([[0.0], np.cumsum(links)])
    for k, j in enumerate(joints):
        if j.type_name() == "prismatic":
            chain[k + 1 :] += float(np.ptp([j.position_lower_limits()[0], j.position_upper_limits()[0]]))
    moved = [set(plant.GetBodiesKinematicallyAffectedBy([j.index()])) for j in joints]
    query = st.scene_graph.get_query_output_port().Eval(st.scene_graph.GetMyContextFromRoot(st.context))
    reach, centres, radii = 0.0, [], []
    for gid in inspector.GetAllGeometryIds(Role.kProximity):
        body = plant.GetBodyFromFrameId(inspector.GetFrameId(gid))
        if body is None or body.index() == plant.world_body().index():
            continue  # the table
        c, r = query.GetPoseInWorld(gid).translation(), shape_radius(inspector.GetShape(gid))
        last = max((k for k, m in enumerate(moved) if body.index() in m), default=None)
        if last is None:
            centres.append(c)
            radii.append(r)
        else:
            reach = max(reach, chain[last] + float(np.linalg.norm(c - origins[last])) + r)
    centres.append(origins[0])
    radii.append(reach)
    return RobotBound(np.array(centres), np.array(radii))
