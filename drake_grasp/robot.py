"""The arm: its description, and the Drake plant and scene graph the planner works on."""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh
from pydrake.common import MemoryFile
from pydrake.geometry import (
    Box,
    CollisionFilterDeclaration,
    Convex,
    Cylinder,
    GeometrySet,
    InMemoryMesh,
    ProximityProperties,
    Role,
    Sphere,
)
from pydrake.math import RigidTransform
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.multibody.tree import JointIndex
from pydrake.systems.framework import DiagramBuilder

from .errors import ModelError, UnknownFrameError

PACKAGE_ROOT = Path(__file__).resolve().parent
REPO_ROOT = PACKAGE_ROOT.parent
MODELS_DIR = REPO_ROOT / "models"


@dataclass(frozen=True)
class TableSpec:
    """The table: a box whose top face is the plane z = 0 of the world. By default its near
    edge is at x = 0.05 m, just in front of the shoulder, as for a seated person."""

    size: tuple = (1.2, 1.4, 0.04)  # [m]
    center_xy: tuple = (0.65, 0.0)  # [m]


@dataclass(frozen=True)
class RobotSpec:
    """What the planner needs to know about an arm and its fixed two-finger hand.

    Frames are named as in the model file. The hand frame H declares the pinch point
    ``p_HP`` (midway between the fingertip pads), the closing axis (pad to pad) and the
    approach axis (along the fingers, into the object).
    """

    name: str
    model_file: Path
    joint_names: tuple
    shoulder_frame: str
    elbow_frame: str
    wrist_frame: str
    hand_frame: str
    pinch_frame: str
    body_frame: str  # x lateral (to the right), y forward, z up, at the shoulder
    p_HP: tuple  # pinch point in H [m]
    closing_axis_H: tuple
    approach_axis_H: tuple
    opening_min: float  # [m]
    opening_max: float  # [m] gap between the pads
    pad_geometries: tuple  # collision geometry names (substring match) allowed on the object
    wrist_joint: str  # theta_6
    home_q: tuple  # [rad]
    side: str = "right"
    workspace_xy: tuple = (0.36, 0.0)  # default spot of an object on the table [m]
    package_xml: Path | None = None
    table: TableSpec = field(default_factory=TableSpec)
    base_link: str | None = None  # welded at base_pose when the model does not weld itself
    base_pose: tuple | None = None  # 4x4 X_WB, rows
    source: Path | None = None  # the robot file it came from
    packages: tuple = ()  # ((name, folder), ...): where package://NAME/ URIs point
    source_model: str | None = None  # the model as the robot file names it (model_file is its prepared form)
    fixed_joints: tuple = ()  # ((joint, value [rad or m]), ...) frozen in the prepared model
    disabled_pairs: tuple = ()  # ((link, link), ...) whose collisions are not checked (an SRDF's)
    srdf: Path | None = None
    gripper: tuple | None = None  # (hand model file, arm link, X_PG 4x4 rows) welded on the arm
    derived: tuple = ()  # what was derived from the model rather than given in the robot file

    def __post_init__(self):
        if self.side not in ("right", "left"):
            raise ModelError(f"side must be 'right' or 'left', got {self.side!r}")


def _obj_text(mesh: trimesh.Trimesh) -> str:
    v = "\n".join(f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in mesh.vertices)
    f = "\n".join(f"f {a + 1} {b + 1} {c + 1}" for a, b, c in mesh.faces)
    return v + "\n" + f + "\n"


def convex_pieces(mesh_O: trimesh.Trimesh) -> list:
    """Convex pieces that cover a mesh: its convex hull if it is (nearly) convex, else an
    approximate convex decomposition (CoACD) when available, else the hull.

    Decompositions are cached on disk by the mesh's content (see :func:`_cache_dir`).

    Drake measures distance to a ``Mesh`` on its convex hull, which for a mug or a bracket
    would fill the handle's hole or the bracket's inside corner.
    """
    hull = mesh_O.convex_hull
    if not mesh_O.is_watertight or mesh_O.volume >= 0.97 * hull.volume:
        return [hull]
    try:
        import coacd
    except ImportError:
        return [hull]
    key = hashlib.sha256(
        np.ascontiguousarray(mesh_O.vertices, float).tobytes()
        + np.ascontiguousarray(mesh_O.faces, np.int64).tobytes()
        + COACD_SETTINGS.encode()
    ).hexdigest()[:32]
    cache = _cache_dir() / f"coacd-{key}.npz"
    if cache.is_file():
        with np.load(cache) as data:
            return [trimesh.Trimesh(data[f"v{k}"], data[f"f{k}"]) for k in range(int(data["n"]))]
    coacd.set_log_level("error")
    parts = coacd.run_coacd(
        coacd.Mesh(mesh_O.vertices, mesh_O.faces), threshold=0.04, seed=1, max_convex_hull=24
    )
    pieces = [trimesh.Trimesh(v, f).convex_hull for v, f in parts]
    arrays = {f"v{k}": p.vertices for k, p in enumerate(pieces)}
    arrays.update({f"f{k}": p.faces for k, p in enumerate(pieces)})
    try:
        cache.parent.mkdir(parents=True, exist_ok=True)
        tmp = cache.with_suffix(f".{os.getpid()}.tmp.npz")
        np.savez(tmp, n=len(pieces), **arrays)
        tmp.replace(cache)
    except OSError:
        pass  # a read-only home: decompose again next time
    return pieces


COACD_SETTINGS = "threshold=0.04 seed=1 max_convex_hull=24"


def _cache_dir() -> Path:
    """Where convex decompositions are kept between runs ($DRAKE_GRASP_CACHE or XDG)."""
    if os.environ.get("DRAKE_GRASP_CACHE"):
        return Path(os.environ["DRAKE_GRASP_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "drake-grasp"


def _convex(piece: trimesh.Trimesh, name: str) -> Convex:
    return Convex(InMemoryMesh(mesh_file=MemoryFile(_obj_text(piece), ".obj", name)))


def obstacle_shapes(obstacle) -> list:
    """(name, X_WG, shape) of one scene obstacle; a mesh becomes its convex pieces."""
    p = obstacle.params
    if obstacle.shape == "box":
        return [(obstacle.name, obstacle.X_WG, Box(*p["size"]))]
    if obstacle.shape == "cylinder":
        return [(obstacle.name, obstacle.X_WG, Cylinder(p["radius"], p["length"]))]
    if obstacle.shape == "sphere":
        return [(obstacle.name, obstacle.X_WG, Sphere(p["radius"]))]
    from .shape import load_obstacle_mesh

    pieces = convex_pieces(load_obstacle_mesh(p["path"], scale=p["scale"]))
    return [
        (f"{obstacle.name}_piece{k}", obstacle.X_WG, _convex(piece, f"{obstacle.name}_piece{k}"))
        for k, piece in enumerate(pieces)
    ]


def environment_shapes(table: TableSpec, obj, obstacles=(), *, support_offset: float = 0.0) -> list:
    """(name, X_WG, shape, is_object) of the fixed collision geometry: table, object and
    obstacles. The table's collision box is lowered by ``support_offset`` [m] (see
    :class:`Station`)."""
    X_WT = RigidTransform([table.center_xy[0], table.center_xy[1], -table.size[2] / 2 - support_offset])
    out = [("table", X_WT, Box(*table.size), False)]
    if obj is not None:
        for k, piece in enumerate(obj.pieces_O):
            name = f"{obj.name}_piece{k}"
            out.append((name, obj.X_WO, _convex(piece, name), True))
    for ob in obstacles:
        out.extend((name, X, shape, False) for name, X, shape in obstacle_shapes(ob))
    return out


@dataclass(frozen=True)
class ObjectPlacement:
    """The target object in the world: convex pieces of its mesh at X_WO."""

    name: str
    pieces_O: tuple  # of trimesh.Trimesh
    X_WO: RigidTransform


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
    """A MultibodyPlant/SceneGraph diagram with the arm, the table and the object.

    The finger pads are filtered against the object (they may touch it); every other pair
    of the hand and arm against the object and the table is checked.

    One margin serves the obstacles and a smaller one the table the object rests on: the
    table's collision box sits ``support_offset`` (collision margin minus table margin) below
    the real table top, so that keeping the collision margin from it keeps the table margin
    from the real top. :meth:`min_distance` reports distances to that box unless asked for
    the real ones.
    """

    def __init__(
        self,
        robot: RobotSpec,
        *,
        obj: ObjectPlacement | None = None,
        obstacles=(),
        support_offset: float = 0.0,
    ):
        self.robot = robot
        self.support_offset = float(support_offset)
        builder = DiagramBuilder()
        plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
        from .assembly import add_robot, disable_pairs, summarize_warnings

        added = add_robot(plant, robot)
        self.model_instances = added.instances
        self.model_instance = added.instances[0]
        self.parser_warnings = summarize_warnings(added.warnings)
        self.environment = environment_shapes(robot.table, obj, obstacles, support_offset=support_offset)
        self.object_geometry_names = [n for n, _, _, is_obj in self.environment if is_obj]
        for name, X_WG, shape, _ in self.environment:
            plant.RegisterCollisionGeometry(plant.world_body(), X_WG, shape, name, ProximityProperties())
        plant.Finalize()
        self.plant = plant
        self.scene_graph = scene_graph
        disable_pairs(plant, scene_graph, robot.disabled_pairs)
        self._filter_pads()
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
        """Smallest signed distance among the checked geometry pairs at q, and that pair.

        Returns ``(distance [m], (name_a, name_b))``; ``(inf, None)`` if no pair is within
        ``max_distance``. Distances to the table are to its lowered collision box, unless
        ``real``: then to the real table top (the box's distance less ``support_offset``).
        """
        self.set_q(q_full)
        query = self.scene_graph.get_query_output_port().Eval(
            self.scene_graph.GetMyContextFromRoot(self.context)
        )
        inspector = query.inspector()
        best, pair = np.inf, None
        for d in query.ComputeSignedDistancePairwiseClosestPoints(
            max_distance + max(0.0, self.support_offset)
        ):
            names = (self._geometry_label(inspector, d.id_A), self._geometry_label(inspector, d.id_B))
            dist = d.distance - (self.support_offset if real and "table" in names else 0.0)
            if dist < best and dist <= max_distance:
                best, pair = dist, names
        return best, pair

    def _geometry_label(self, inspector, gid) -> str:
        frame = inspector.GetFrameId(gid)
        body = self.plant.GetBodyFromFrameId(frame)
        name = inspector.GetName(gid).split("::")[-1]
        if body is None or body.index() == self.plant.world_body().index():
            return name
        return f"{body.name()}/{name}"

    def arm_length(self) -> tuple:
        """Upper-arm and forearm lengths |SE| and |EW| [m] (constant for a rigid arm)."""
        p_S, p_E, p_W = self.arm_points(self.q_full(self.home_q))
        return float(np.linalg.norm(p_E - p_S)), float(np.linalg.norm(p_W - p_E))


def resolve_path(path: str | os.PathLike) -> Path:
    """A path from a plan: relative ones are relative to the repository root."""
    p = Path(path)
    return p if p.is_absolute() else REPO_ROOT / p


def relative_to_repo(path: str | os.PathLike) -> str:
    """The path relative to the repository root when it lies inside it, else absolute."""
    p = Path(path).resolve()
    try:
        return p.relative_to(REPO_ROOT).as_posix()
    except ValueError:
        return str(p)
