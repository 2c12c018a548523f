"""The station: one MultibodyPlant and SceneGraph with the robot, the table, the object and
the obstacles, built by :func:`build_station` from a :class:`StationSetup` (docs/method.md,
"Station"). Every plant of a plan comes from here: the planner's, the worker processes',
and the views' (with a meshcat visualizer)."""

from __future__ import annotations

import functools
import hashlib
import pickle
from dataclasses import dataclass, field

import numpy as np
import trimesh
from pydrake.geometry import CollisionFilterDeclaration, GeometrySet, Role
from pydrake.math import RigidTransform
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.multibody.tree import JointIndex
from pydrake.systems.framework import DiagramBuilder

from .collision import (
    CollisionPieces,
    convex_pieces,
    environment_shapes,
    hull_pieces,
    mesh_digest,
    register_environment,
    shape_radius,
)
from .errors import ModelError, UnknownFrameError
from .robot import RobotSpec
from .scene import Table


@dataclass(frozen=True, eq=False)
class ObjectPlacement:
    """The target object in the world: its mesh (frame O) at X_WO, and the convex pieces that
    stand for it in distance queries (:func:`~drake_grasp.collision.convex_pieces`; its hull
    alone unless ``decompose``). The pieces are made when first asked for (decomposing is the
    slowest set-up)."""

    name: str
    mesh_O: trimesh.Trimesh
    X_WO: RigidTransform
    decompose: bool = True

    @functools.cached_property
    def collision(self) -> CollisionPieces:
        return convex_pieces(self.mesh_O) if self.decompose else hull_pieces(self.mesh_O)

    @property
    def pieces_O(self) -> tuple:
        return self.collision.pieces


@dataclass(frozen=True, eq=False)
class StationSetup:
    """What a station is built from: the robot, the table, the object and the obstacles, and
    the offsets that let one margin stand for three (see :class:`Station`): how far the
    table's collision box is lowered (``support_offset``) and how much farther than measured
    the object counts (``object_offset``)."""

    robot: RobotSpec
    table: Table = field(default_factory=Table)
    object: ObjectPlacement | None = None
    obstacles: tuple = ()
    support_offset: float = 0.0  # [m] the collision margin less the table margin
    object_offset: float = 0.0  # [m] the collision margin less the object margin

    @functools.cached_property
    def key(self) -> bytes:
        """A digest of everything the station is built from (equal setups, equal keys)."""
        obj = self.object
        parts = (
            self.robot,
            self.table,
            None if obj is None else (obj.name, mesh_digest(obj.mesh_O), obj.X_WO.GetAsMatrix4().tobytes(),
                                      obj.decompose),
            tuple(repr(ob.to_dict()) for ob in self.obstacles),
            self.support_offset,
            self.object_offset,
        )  # fmt: skip
        return hashlib.sha256(pickle.dumps(parts)).digest()

    def files(self) -> set:
        """The files the station reads: robot model, package.xml, mesh obstacles."""
        r = self.robot
        files = {r.model_file, r.package_xml, r.source}
        files |= {ob.shape.source().path() for ob in self.obstacles if ob.kind == "mesh"}
        return {str(f) for f in files if f}


REACH_SLACK = 0.10  # [m] kept beyond the robot's bound: more than any margin or distance query


def build_station(setup: StationSetup, *, meshcat=None) -> Station:
    """The one way a plant is made: the robot (arm, gripper, base weld, frozen joints), the
    fixed geometry, the pad filter; with ``meshcat``, a visualizer of the robot's
    illustration geometry too (the views)."""
    return Station(setup, meshcat=meshcat)


def find_frame(plant, instances, name: str):
    """The frame of that name; an unknown one lists the frames of the robot's models."""
    if not plant.HasFrameNamed(name):
        frames = sorted({plant.get_frame(i).name() for m in instances for i in plant.GetFrameIndices(m)})
        raise UnknownFrameError(f"unknown frame {name!r}; frames are: {', '.join(frames)}")
    return plant.GetFrameByName(name)


def joint_indices(plant, robot: RobotSpec) -> tuple:
    """Plant position indices of the robot's joints (in its order) and of its wrist joint;
    every position of the plant must belong to a listed joint."""
    joints = [plant.get_joint(JointIndex(i)) for i in range(plant.num_joints())]
    movable = {j.name(): j for j in joints if j.num_positions() == 1}
    for n in (*robot.joint_names, robot.wrist_joint):
        if n not in movable:
            raise ModelError(f"unknown joint {n!r}; joints are: {', '.join(sorted(movable))}")
    if plant.num_positions() != len(robot.joint_names):
        extra = sorted(set(movable) - set(robot.joint_names))
        raise ModelError(
            f"the model has {plant.num_positions()} positions but the robot lists "
            f"{len(robot.joint_names)} joints; not listed: {', '.join(extra) or 'none'} "
            "(list them under joints, or freeze them with fixed_joints: {name: value})"
        )
    q_index = np.array([movable[n].position_start() for n in robot.joint_names])
    return q_index, movable[robot.wrist_joint].position_start()


class Station:
    """A MultibodyPlant/SceneGraph diagram with the arm, the table, the object and the
    obstacles (made by :func:`build_station`).

    The finger pads are filtered against the object (they may touch it); every other pair
    of the hand and arm against the object and the table is checked.

    Three margins (docs/method.md, "Margins"), one measure: every distance the station
    reports is measured against the collision margin. The table's collision box sits
    ``support_offset`` (collision margin less table margin) below the real table top, and a
    pair with the object counts ``object_offset`` (collision margin less object margin)
    farther than it is, so that keeping the collision margin keeps the table margin from
    the real top and the object margin from the object. :meth:`min_distance` reports the
    real distances when asked; :meth:`distance_constraints` keeps the same measure in an
    optimization.
    """

    def __init__(self, setup: StationSetup, *, meshcat=None):
        from .assembly import add_robot, disable_pairs, summarize_warnings
        from .robot_bound import robot_bound

        robot = setup.robot
        self.setup = setup
        self.robot = robot
        self.support_offset = float(setup.support_offset)
        self.object_offset = float(setup.object_offset)
        self._constraint_contexts = None  # (scene, object) contexts of distance_constraints
        self._labels = {}  # geometry id -> label (a geometry's label never changes)
        builder = DiagramBuilder()
        plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
        added = add_robot(plant, robot)
        self.model_instances = added.instances
        self.model_instance = added.instances[0]
        self.parser_warnings = summarize_warnings(added.warnings)
        # Broad phase: an obstacle the robot cannot come near in any posture is left out of
        # the collision geometry (Drake's cost grows with the number of geometries).
        near = setup.obstacles
        if setup.obstacles:
            bound = robot_bound(robot)
            near = tuple(ob for ob in setup.obstacles if bound.near(ob.bounds_W(), REACH_SLACK))
        self.obstacles = near
        self.unreachable_obstacles = tuple(ob.name for ob in setup.obstacles if ob not in near)
        self.environment = environment_shapes(
            setup.table, setup.object, near, support_offset=setup.support_offset
        )
        self.object_geometry_names = [n for n, _, _, is_obj in self.environment if is_obj]
        register_environment(plant, self.environment)
        plant.Finalize()
        self.plant = plant
        self.scene_graph = scene_graph
        disable_pairs(plant, scene_graph, robot.disabled_pairs)
        self._filter_pads()
        self.visualizer = None
        if meshcat is not None:
            from pydrake.geometry import MeshcatVisualizer, MeshcatVisualizerParams

            params = MeshcatVisualizerParams()
            params.role = Role.kIllustration
            params.prefix = "robot"
            self.visualizer = MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat, params)
        self.diagram = builder.Build()
        self.context = self.diagram.CreateDefaultContext()
        self.plant_context = plant.GetMyMutableContextFromRoot(self.context)
        self._check_names()
        self._check_chain()
        self.q_lower = plant.GetPositionLowerLimits()
        self.q_upper = plant.GetPositionUpperLimits()
        home = np.asarray(robot.home_q, float)
        if home.shape != (plant.num_positions(),):
            raise ModelError(
                f"home posture has {home.size} values; the model has {plant.num_positions()} positions"
            )
        self.home_q = home
        self.pad_gap = self._check_pads()
        self._check_hand()

    # -- names -----------------------------------------------------------------------------
    def frame(self, name: str):
        return find_frame(self.plant, self.model_instances, name)

    def _check_names(self):
        r = self.robot
        for n in (r.shoulder_frame, r.elbow_frame, r.wrist_frame, r.hand_frame, r.pinch_frame, r.body_frame):
            self.frame(n)
        self.q_index, self.wrist_index = joint_indices(self.plant, r)

    def _check_chain(self):
        """Every listed joint must move the hand, and none the body frame (the chain runs from
        a fixed base to the hand)."""
        plant, r = self.plant, self.robot
        plant_bodies = plant.GetBodiesKinematicallyAffectedBy
        hand_body = self.frame(r.hand_frame).body().index()
        body_body = self.frame(r.body_frame).body().index()
        for n in r.joint_names:
            moved = plant_bodies([plant.GetJointByName(n).index()])
            if hand_body not in moved:
                raise ModelError(
                    f"joint {n!r} does not move the hand frame {r.hand_frame!r}: the joints must form the "
                    "chain from the base to the hand"
                )
            if body_body in moved:
                raise ModelError(
                    f"joint {n!r} moves the body frame {r.body_frame!r}; "
                    "the body frame must be fixed to the base"
                )

    def _check_pads(self) -> float:
        """The measured gap between the two pads; the declared opening must fit in it."""
        from . import derive

        r = self.robot
        self.set_q(self.q_full(self.home_q))
        ids = self.pad_geometry_ids
        names = tuple(self.scene_graph.model_inspector().GetName(g).split("::")[-1] for g in ids)
        self.hand = derive.hand_geometry(self, ids, names, r.hand_frame, r.closing_axis_H, r.approach_axis_H)
        gap = self.hand.gap
        if r.opening_max > gap + 1e-3:
            raise ModelError(
                f"hand opening max {r.opening_max * 1000:.1f} mm does not fit the fingers: "
                "the pads in the model "
                f"are {gap * 1000:.1f} mm apart"
            )
        return float(gap)

    def _check_hand(self) -> None:
        """The declared hand against the model: the pinch point between the pad faces and at
        the pinch frame, the approach axis from the palm toward the fingertips."""
        r, hand = self.robot, self.hand
        p_HP = np.asarray(r.p_HP, float)
        past, off_a, off_t = hand.offsets(p_HP)
        tol = 0.001
        if past > tol or abs(off_a) > tol or abs(off_t) > tol:
            where = []
            if past > tol:
                where.append(f"{past * 1000:.1f} mm outside the gap along the closing axis")
            if abs(off_a) > tol:
                side = (
                    "past the pads toward the fingertips" if off_a > 0 else "behind the pads toward the palm"
                )
                where.append(f"{abs(off_a) * 1000:.1f} mm {side}")
            if abs(off_t) > tol:
                where.append(f"{abs(off_t) * 1000:.1f} mm to the side of the pads")
            mid = ", ".join(f"{v:.4f}" for v in np.round(hand.p_mid_H, 6) + 0.0)
            raise ModelError(
                f"hand.pinch_point {list(r.p_HP)} does not lie between the pad faces ({'; '.join(where)}); "
                f"midway between the pads ({', '.join(hand.pad_names)}) is [{mid}] in {r.hand_frame!r} "
                "(leave pinch_point out to use it)"
            )
        X_HW = self.frame(r.hand_frame).CalcPoseInWorld(self.plant_context).inverse()
        if "pinch" not in r.derived:
            p_HPf = X_HW.multiply(self.frame(r.pinch_frame).CalcPoseInWorld(self.plant_context).translation())
            d = float(np.linalg.norm(p_HPf - p_HP))
            if d > tol:
                raise ModelError(
                    f"hand.pinch_point {list(r.p_HP)} is {d * 1000:.1f} mm from the pinch frame "
                    f"{r.pinch_frame!r}, which lies at [{', '.join(f'{v:.4f}' for v in p_HPf)}] in "
                    f"{r.hand_frame!r}: make them agree"
                )
        p_HW = X_HW.multiply(self.frame(r.wrist_frame).CalcPoseInWorld(self.plant_context).translation())
        a = np.asarray(r.approach_axis_H, float)
        along = float((p_HP - p_HW) @ a)
        if along <= 0:
            raise ModelError(
                f"hand.approach_axis {list(r.approach_axis_H)} points from the fingertips to the palm: the "
                f"pinch point lies {-along * 1000:.1f} mm behind the wrist centre along it; use "
                f"{[float(round(-v, 6)) + 0.0 for v in a]}"
            )
        from . import derive

        declared = {k: getattr(r, f"{k}_frame") for k in ("shoulder", "elbow", "wrist") if k not in r.derived}
        self.centre_offsets = derive.check_centres(self, r.joint_names, declared)

    def _filter_pads(self):
        from . import derive

        (a, b), _ = derive.find_pads(self, self.robot.pad_geometries)
        inspector = self.scene_graph.model_inspector()
        objects = [
            gid
            for gid in inspector.GetAllGeometryIds(Role.kProximity)
            if inspector.GetName(gid).split("::")[-1] in self.object_geometry_names
        ]
        self.pad_geometry_ids = (a, b)
        self.object_geometry_ids = tuple(objects)
        if objects:
            self.scene_graph.collision_filter_manager().Apply(
                CollisionFilterDeclaration().ExcludeBetween(GeometrySet([a, b]), GeometrySet(objects))
            )

    # -- kinematics ------------------------------------------------------------------------
    def q_full(self, q: np.ndarray) -> np.ndarray:
        """Plant positions from q in the order of ``robot.joint_names``."""
        full = np.zeros(self.plant.num_positions())
        full[self.q_index] = q
        return full

    def q_named(self, q_full: np.ndarray) -> np.ndarray:
        return np.asarray(q_full)[self.q_index].copy()

    def set_q(self, q_full: np.ndarray) -> None:
        self.plant.SetPositions(self.plant_context, q_full)

    def pose(self, frame_name: str) -> RigidTransform:
        return self.frame(frame_name).CalcPoseInWorld(self.plant_context)

    def arm_points(self, q_full: np.ndarray) -> tuple:
        """Shoulder, elbow and wrist centres in the world at posture q (plant order)."""
        self.set_q(q_full)
        r = self.robot
        return tuple(
            self.pose(n).translation().copy() for n in (r.shoulder_frame, r.elbow_frame, r.wrist_frame)
        )

    def min_distance(self, q_full: np.ndarray, *, max_distance: float = 0.05, real: bool = False) -> tuple:
        """Smallest distance among the checked geometry pairs at q, and that pair.

        Returns ``(distance [m], (name_a, name_b))``; ``(inf, None)`` if no pair is within
        ``max_distance``. The distance is measured against the collision margin (the table's
        lowered box, the object ``object_offset`` farther, see :class:`Station`), unless
        ``real``: then it is the real signed distance (negative: penetration).
        """
        self.set_q(q_full)
        query = self.scene_graph.get_query_output_port().Eval(
            self.scene_graph.GetMyContextFromRoot(self.context)
        )
        inspector = query.inspector()
        objects = self.object_geometry_ids
        best, pair = np.inf, None
        reach = max_distance + max(0.0, self.support_offset, -self.object_offset)
        for d in query.ComputeSignedDistancePairwiseClosestPoints(reach):
            names = (self._geometry_label(inspector, d.id_A), self._geometry_label(inspector, d.id_B))
            if real:
                dist = d.distance - (self.support_offset if "table" in names else 0.0)
            else:
                dist = d.distance + (self.object_offset if d.id_A in objects or d.id_B in objects else 0.0)
            if dist < best and dist <= max_distance:
                best, pair = dist, names
        return best, pair

    def real_distance(self, distance: float, pair) -> float:
        """The real distance [m] of a pair :meth:`min_distance` reported in its measure."""
        if pair is None:
            return distance
        if "table" in pair:
            return distance - self.support_offset
        if any(n.split("/")[-1] in self.object_geometry_names for n in pair):
            return distance - self.object_offset
        return distance

    def distance_constraints(self, bound: float, influence: float) -> list:
        """Drake ``MinimumDistanceLowerBoundConstraint`` s on the plant's positions that keep
        ``bound`` [m] in the measure of :meth:`min_distance`: one over every checked pair;
        with an object offset, one over every pair but the object's and one over the object's
        at ``bound - object_offset`` (never below zero: nothing but the pads enters the
        object). Each evaluates on a context of its own, which the station keeps."""
        from pydrake.multibody.inverse_kinematics import MinimumDistanceLowerBoundConstraint as MinDist

        if self.object_offset == 0.0 or not self.object_geometry_ids:
            return [MinDist(self.plant, bound, self.plant_context, None, influence)]
        scene, obj = self._contexts_by_margin()
        return [
            MinDist(self.plant, bound, scene, None, influence),
            MinDist(self.plant, max(0.0, bound - self.object_offset), obj, None, influence),
        ]

    def _contexts_by_margin(self) -> tuple:
        """Two plant contexts of the diagram: one checking every pair but the robot's with the
        object, one checking those alone (collision filters of their own contexts)."""
        if self._constraint_contexts is None:
            inspector = self.scene_graph.model_inspector()
            world = inspector.world_frame_id()
            ids = inspector.GetAllGeometryIds(Role.kProximity)
            robot = GeometrySet([g for g in ids if inspector.GetFrameId(g) != world])
            objects = GeometrySet(list(self.object_geometry_ids))
            rest = GeometrySet(
                [g for g in ids if inspector.GetFrameId(g) == world and g not in self.object_geometry_ids]
            )
            out = []
            for declaration in (
                CollisionFilterDeclaration().ExcludeBetween(robot, objects),
                CollisionFilterDeclaration().ExcludeWithin(robot).ExcludeBetween(robot, rest),
            ):
                root = self.diagram.CreateDefaultContext()
                self.scene_graph.collision_filter_manager(
                    self.scene_graph.GetMyMutableContextFromRoot(root)
                ).Apply(declaration)
                out.append((root, self.plant.GetMyMutableContextFromRoot(root)))
            self._constraint_contexts = tuple(out)
        return tuple(plant_context for _, plant_context in self._constraint_contexts)

    def _geometry_label(self, inspector, gid) -> str:
        labels = self._labels
        if gid not in labels:
            frame = inspector.GetFrameId(gid)
            body = self.plant.GetBodyFromFrameId(frame)
            name = inspector.GetName(gid).split("::")[-1]
            if body is None or body.index() == self.plant.world_body().index():
                labels[gid] = name
            else:
                labels[gid] = f"{body.name()}/{name}"
        return labels[gid]

    def check_home(self, error=ModelError) -> tuple:
        """Raise ``error`` unless the home posture is within the joint limits and free of
        collisions (the real table, not its lowered box); returns its clearance and pair."""
        r = self.robot
        lo, hi = self.q_lower[self.q_index], self.q_upper[self.q_index]
        outside = [
            f"{n} = {q:.4f} not in [{a:.4f}, {b:.4f}]"
            for n, q, a, b in zip(r.joint_names, r.home_q, lo, hi, strict=True)
            if not a - 1e-9 <= q <= b + 1e-9
        ]
        if outside:
            raise error(f"the home posture is outside the joint limits: {'; '.join(outside)}")
        d, pair = self.min_distance(self.q_full(self.home_q), real=True)
        if d < 0:
            raise error(
                f"the home posture is in collision: {pair[0]} and {pair[1]} at {d * 1000:.1f} mm; "
                "choose another home, or disable that pair (an SRDF's disable_collisions, srdf: FILE)"
            )
        return d, pair

    def check_placement(self, *, home: bool = True) -> None:
        """Raise InvalidPoseError if the object, or SceneError if an obstacle, overlaps the
        robot's own geometry: a link no joint moves (a torso, a pedestal), in any posture; and
        the object a moving link at the home posture, when ``home`` (an obstacle there is the
        home check's collision). Drake filters the pairs of geometry
        that cannot move against each other, so these are measured pair by pair, after a
        test of bounding balls."""
        from pydrake.geometry import Role

        from .errors import InvalidPoseError
        from .scene import SceneError

        plant, inspector = self.plant, self.scene_graph.model_inspector()
        self.set_q(self.q_full(self.home_q))
        query = self.scene_graph.get_query_output_port().Eval(
            self.scene_graph.GetMyContextFromRoot(self.context)
        )
        moved = set()
        for n in self.robot.joint_names:
            moved |= set(plant.GetBodiesKinematicallyAffectedBy([plant.GetJointByName(n).index()]))
        robot, scene = [], []
        for gid in inspector.GetAllGeometryIds(Role.kProximity):
            body = plant.GetBodyFromFrameId(inspector.GetFrameId(gid))
            name = inspector.GetName(gid).split("::")[-1]
            ball = (query.GetPoseInWorld(gid).translation(), shape_radius(inspector.GetShape(gid)))
            if body.index() != plant.world_body().index():
                robot.append((gid, body, body.index() in moved, ball))
            elif name != "table":
                scene.append((gid, name, ball))
        for gid_s, name, (c_s, r_s) in scene:
            is_object = gid_s in self.object_geometry_ids
            for gid_r, body, moving, (c_r, r_r) in robot:
                if (moving and not (home and is_object)) or np.linalg.norm(c_s - c_r) > r_s + r_r:
                    continue
                d = query.ComputeSignedDistancePairClosestPoints(gid_s, gid_r).distance
                if d < 0:
                    when = " at the home posture" if moving else ""
                    what = f"overlaps the robot's link {body.name()!r}{when} by {-d * 1000:.1f} mm"
                    if is_object:
                        raise InvalidPoseError(f"the object {what}: place it elsewhere")
                    obstacle = name.rsplit("_piece", 1)[0] if name not in self.obstacle_names else name
                    raise SceneError(f"obstacle '{obstacle}' {what}: move it")

    @functools.cached_property
    def obstacle_names(self) -> set:
        return {ob.name for ob in self.obstacles}

    @functools.cached_property
    def elbow_plane(self):
        """A :class:`~drake_grasp.derive.ElbowPlane` when the arm's geometry keeps its
        shoulder, elbow and wrist in a plane through its first joint's axis (the elbow
        elevation is then fixed: 0 or 180 deg for a vertical first axis), else None. Read at
        the home posture and three seeded random postures; the home posture is set after."""
        from . import derive

        r = self.robot
        rng = np.random.default_rng(0)
        postures = [
            self.q_full(self.home_q),
            *rng.uniform(self.q_lower, self.q_upper, (3, len(self.q_lower))),
        ]
        centres = {k: getattr(r, f"{k}_frame") for k in ("shoulder", "elbow", "wrist")}
        try:
            return derive.elbow_plane(self, r.joint_names, centres, postures)
        except ModelError:
            return None  # a joint that is not revolute: no plane is read
        finally:
            self.set_q(postures[0])

    @functools.cached_property
    def reach(self) -> float:
        """How far from the shoulder centre the pinch point can be [m]: the upper arm and
        forearm, and the largest wrist-to-pinch distance over the home and 64 seeded random
        postures (constant for a hand on the wrist's body; posture-dependent when joints lie
        between the wrist centre and the hand)."""
        r = self.robot
        rng = np.random.default_rng(0)
        postures = [
            self.q_full(self.home_q),
            *rng.uniform(self.q_lower, self.q_upper, (64, len(self.q_lower))),
        ]
        far = 0.0
        for q in postures:
            self.set_q(q)
            p_WR = self.pose(r.wrist_frame).translation()
            p_WP = self.pose(r.hand_frame).multiply(np.asarray(r.p_HP, float))
            far = max(far, float(np.linalg.norm(p_WP - p_WR)))
        return sum(self.arm_length()) + far

    def arm_length(self) -> tuple:
        """Upper-arm and forearm lengths |SE| and |EW| [m] (constant for a rigid arm)."""
        p_S, p_E, p_W = self.arm_points(self.q_full(self.home_q))
        return float(np.linalg.norm(p_E - p_S)), float(np.linalg.norm(p_W - p_E))
