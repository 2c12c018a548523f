"""The world a plan happens in: the target object, the obstacles, the table and the robot,
as typed values, and scene files (YAML) read into them.

A scene file (paths relative to the file)::

    robot: {name: humanoid_right, home: [0.35, 0.25, 0.15, 1.6, 0.0, 0.0]}
    human: soechting-dark
    table: {size: [1.2, 1.4, 0.04], center_xy: [0.35, 0.0]}
    target: {mesh: ../objects/bottle.obj, scale: 1.0, xyz: [0.36, 0.0, 0.0], rpy_deg: [0, 0, 0]}
    obstacles:
      - {name: crate, box: [0.08, 0.30, 0.16], xyz: [0.22, 0.0, 0.08]}
      - {name: can, cylinder: {radius: 0.03, length: 0.12}, xyz: [0.3, 0.15, 0.06]}
      - {name: orange, sphere: {radius: 0.04}, xyz: [0.4, -0.2, 0.04]}
      - {name: lamp, mesh: lamp.stl, scale: 0.001, xyz: [0.5, 0.3, 0.0]}
    margins: {collision: 0.01, table: 0.003, object: 0.002}

``margins`` (each optional, metres) replace the plan options' collision, table and object
margins for this scene; the command line's flags replace the file's. An obstacle's frame K
is at the centre of a box, cylinder (along its z) or sphere, or at a mesh's own origin.
``target.xyz`` defaults to resting on the table at the robot's spot.
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh
import yaml
from pydrake.geometry import Box, Cylinder, Mesh, Shape, Sphere
from pydrake.math import RigidTransform, RollPitchYaw

from .errors import InputError
from .paths import relative_to_repo, resolve_path
from .settings import MARGIN_MAX
from .yamlio import Reader

SHAPES = ("box", "cylinder", "sphere", "mesh")


class SceneError(InputError):
    """A scene that cannot be used: the message names the file, line and key."""


@dataclass(frozen=True)
class Table:
    """The table the object rests on: a box whose top face is the plane z = 0 of W. By
    default its near edge is at x = 0.05 m, just in front of the shoulder, as for a seated
    person."""

    size: tuple = (1.2, 1.4, 0.04)  # [m]
    center_xy: tuple = (0.65, 0.0)  # [m]

    def __post_init__(self):
        object.__setattr__(self, "size", _numbers(self.size, 3, "Table.size", positive=True))
        object.__setattr__(self, "center_xy", _numbers(self.center_xy, 2, "Table.center_xy"))

    def X_WT_box(self, lowered: float = 0.0) -> RigidTransform:
        """Pose of the table box's centre, its top ``lowered`` [m] below z = 0."""
        return RigidTransform([self.center_xy[0], self.center_xy[1], -self.size[2] / 2 - lowered])

    def to_dict(self) -> dict:
        return {"size": list(self.size), "center_xy": list(self.center_xy)}


@dataclass(frozen=True)
class Obstacle:
    """A fixed obstacle: a Drake ``Box``, ``Cylinder``, ``Sphere`` or ``Mesh`` at X_WK."""

    name: str
    shape: Shape
    X_WK: RigidTransform
    line: int | None = field(default=None, compare=False)  # where the scene file defines it

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name:
            raise SceneError(f"an obstacle's name must be a non-empty string, got {self.name!r}")
        if not isinstance(self.shape, Box | Cylinder | Sphere | Mesh):
            raise SceneError(
                f"obstacle '{self.name}': shape must be a pydrake Box, Cylinder, Sphere or Mesh, "
                f"got {type(self.shape).__name__}"
            )
        if not isinstance(self.X_WK, RigidTransform):
            raise SceneError(
                f"obstacle '{self.name}': X_WK must be a RigidTransform, got {type(self.X_WK).__name__}"
            )
        if not np.all(np.isfinite(self.X_WK.GetAsMatrix4())):
            raise SceneError(f"obstacle '{self.name}': X_WK has NaN or infinite entries")

    @property
    def kind(self) -> str:
        return {Box: "box", Cylinder: "cylinder", Sphere: "sphere", Mesh: "mesh"}[type(self.shape)]

    def mesh(self) -> trimesh.Trimesh:
        """The obstacle as a mesh in its own frame K (a mesh obstacle's repaired mesh)."""
        s = self.shape
        if isinstance(s, Box):
            return trimesh.creation.box((s.width(), s.depth(), s.height()))
        if isinstance(s, Cylinder):
            return trimesh.creation.cylinder(radius=s.radius(), height=s.length(), sections=48)
        if isinstance(s, Sphere):
            return trimesh.creation.icosphere(subdivisions=3, radius=s.radius())
        from .shape import load_obstacle_mesh

        return load_obstacle_mesh(s.source().path(), scale=float(s.scale3()[0]))

    def mesh_W(self) -> trimesh.Trimesh:
        m = self.mesh()
        m.apply_transform(self.X_WK.GetAsMatrix4())
        return m

    def bounds_W(self) -> np.ndarray:
        """(2, 3) corners of the obstacle's axis-aligned bounding box in W [m]: in closed form
        for a box, cylinder or sphere, from the vertices for a mesh."""
        s, R, p = self.shape, self.X_WK.rotation().matrix(), self.X_WK.translation()
        if isinstance(s, Box):
            half = np.abs(R) @ (0.5 * np.array([s.width(), s.depth(), s.height()]))
        elif isinstance(s, Cylinder):
            a = np.abs(R[:, 2])
            half = a * s.length() / 2 + s.radius() * np.sqrt(np.clip(1.0 - a**2, 0.0, 1.0))
        elif isinstance(s, Sphere):
            half = np.full(3, s.radius())
        else:
            return np.asarray(self.mesh_W().bounds)
        return np.array([p - half, p + half])

    def to_dict(self) -> dict:
        """The plan file's form; the pose keeps the key ``X_WG`` (Drake's geometry frame)."""
        s = self.shape
        sizes = {
            "box": lambda: {"size": [s.width(), s.depth(), s.height()]},
            "cylinder": lambda: {"radius": s.radius(), "length": s.length()},
            "sphere": lambda: {"radius": s.radius()},
            "mesh": lambda: {"path": relative_to_repo(s.source().path()), "scale": float(s.scale3()[0])},
        }[self.kind]()
        return {"name": self.name, "shape": self.kind, **sizes, "X_WG": self.X_WK.GetAsMatrix4().tolist()}

    @classmethod
    def from_dict(cls, d: dict) -> Obstacle:
        kind = d["shape"]
        shape = {
            "box": lambda: Box(*d["size"]),
            "cylinder": lambda: Cylinder(d["radius"], d["length"]),
            "sphere": lambda: Sphere(d["radius"]),
            "mesh": lambda: Mesh(str(resolve_path(d["path"])), float(d.get("scale", 1.0))),
        }[kind]()
        return cls(name=d["name"], shape=shape, X_WK=RigidTransform(np.asarray(d["X_WG"], float)))


@dataclass(frozen=True)
class Target:
    """The object to grasp: a mesh file, its scale, which body of it, and its pose.

    ``X_WO`` None: the object rests on the table at the robot's workspace spot (lowest point
    on z = 0, bounding-box centre over the spot), turned by ``rpy_deg``.
    """

    mesh: Path
    scale: float = 1.0
    X_WO: RigidTransform | None = None
    rpy_deg: tuple = (0.0, 0.0, 0.0)
    body: int | None = None

    def __post_init__(self):
        from .errors import MeshLoadError, OptionsError

        if not isinstance(self.mesh, str | os.PathLike):
            raise MeshLoadError(
                f"give a file path (str or os.PathLike), got {type(self.mesh).__name__}: {self.mesh!r:.80}"
            )
        object.__setattr__(self, "mesh", Path(self.mesh))
        if self.body is not None and (
            isinstance(self.body, bool) or not isinstance(self.body, int | np.integer) or self.body < 0
        ):
            raise OptionsError(
                f"body must be a whole number >= 0 (which body of the file), got {self.body!r}"
            )
        if self.X_WO is not None and not isinstance(self.X_WO, RigidTransform):
            raise SceneError(f"Target.X_WO must be a RigidTransform or None, got {type(self.X_WO).__name__}")
        object.__setattr__(self, "rpy_deg", _numbers(self.rpy_deg, 3, "Target.rpy_deg"))


def _numbers(v, n: int, name: str, *, positive: bool = False) -> tuple:
    """n finite numbers (positive if asked), or SceneError naming them."""
    ok = not isinstance(v, str | bytes)
    try:
        a = np.asarray(v, dtype=float) if ok else None
    except (TypeError, ValueError):
        a = None
    if a is None or a.shape != (n,) or not np.all(np.isfinite(a)) or (positive and not np.all(a > 0)):
        kind = "positive finite numbers" if positive else "finite numbers"
        raise SceneError(f"{name} must be {n} {kind}, got {v!r:.80}")
    return tuple(float(x) for x in a)


@dataclass(frozen=True)
class Scene:
    """Everything the planner places in the world, and the robot and human model it uses."""

    target: Target
    obstacles: tuple = ()
    table: Table = field(default_factory=Table)
    robot: object = "humanoid_right"  # a shipped robot's name, a robot file, or a RobotSpec
    home_q: tuple | None = None  # [rad]; None: the robot's own home posture
    human: str | None = None  # a human model's name or fitted file; None: the plan options'
    source: Path | None = None
    # Margins the scene sets [m], by option name (collision_margin, table_margin,
    # object_margin; docs/method.md, "Margins"): they replace the plan options' own.
    margins: dict = field(default_factory=dict)

    def __post_init__(self):
        if not isinstance(self.target, Target):
            raise SceneError(f"Scene.target must be a Target, got {type(self.target).__name__}")
        if isinstance(self.obstacles, str | bytes | Obstacle) or not hasattr(self.obstacles, "__iter__"):
            raise SceneError(f"obstacles must be a sequence of Obstacle, got {type(self.obstacles).__name__}")
        obstacles = tuple(self.obstacles)
        for k, ob in enumerate(obstacles):
            if not isinstance(ob, Obstacle):
                raise SceneError(f"obstacles[{k}] must be an Obstacle, got {type(ob).__name__}: {ob!r:.60}")
        names = [ob.name for ob in obstacles]
        if len(set(names)) != len(names):
            raise SceneError(
                f"obstacle names must differ; given twice: {sorted({n for n in names if names.count(n) > 1})}"
            )
        object.__setattr__(self, "obstacles", obstacles)
        if not isinstance(self.table, Table):
            raise SceneError(f"table must be a Table, got {type(self.table).__name__}")
        from .options import MARGINS

        if not isinstance(self.margins, dict) or set(self.margins) - set(MARGINS):
            raise SceneError(
                f"margins must be a dict with keys of {', '.join(MARGINS)}, got {self.margins!r:.80}"
            )
        if self.human is not None and not isinstance(self.human, str):
            raise SceneError(
                f"human must be a model's name or a fitted file, got {type(self.human).__name__}"
            )

    def with_robot(self, robot) -> Scene:
        """The same scene for another robot (and that robot's own home posture)."""
        return dataclasses.replace(self, robot=robot, home_q=None)

    def files(self) -> tuple:
        """The files this scene reads (those that exist): the scene file, the target's mesh,
        the mesh obstacles', a fitted human model's, and the robot's (a RobotSpec's, or a
        robot file named by path)."""
        from .robot import RobotSpec

        named = [self.source, self.target.mesh]
        named += [ob.shape.source().path() for ob in self.obstacles if ob.kind == "mesh"]
        if self.human:
            named.append(self.human)
        if isinstance(self.robot, RobotSpec):
            named += self.robot.files()
        elif str(self.robot).endswith((".yaml", ".yml")):
            named.append(self.robot)
        return tuple(Path(f) for f in named if f and Path(f).is_file())

    def to_dict(self) -> dict:
        return {
            "source": relative_to_repo(self.source) if self.source else None,
            "table": self.table.to_dict(),
            "obstacles": [ob.to_dict() for ob in self.obstacles],
            "margins": dict(self.margins),
        }


def pose_from(xyz=(0.0, 0.0, 0.0), rpy_deg=(0.0, 0.0, 0.0)) -> RigidTransform:
    """X from a position [m] and roll, pitch, yaw [deg]."""
    return RigidTransform(RollPitchYaw(np.radians(np.asarray(rpy_deg, float))), np.asarray(xyz, float))


class _Reader(Reader):
    error = SceneError

    def obstacle(self, node, i: int) -> Obstacle:
        where = f"obstacles[{i}]"
        m = self.mapping(node, where, ("name", *SHAPES, "scale", "xyz", "rpy_deg"))
        kinds = [k for k in SHAPES if k in m]
        if len(kinds) != 1:
            self.fail(node, f"{where} needs exactly one shape key of: {', '.join(SHAPES)}")
        kind = kinds[0]
        name = self.text(m["name"], f"{where}.name") if "name" in m else f"obstacle{i}"
        if name == "table":
            self.fail(m.get("name", node), f"{where}.name 'table' is the table's own name; choose another")
        v = m[kind]
        if kind == "box":
            shape = Box(*self.vector(v, f"{where}.box", 3, positive=True))
        elif kind == "cylinder":
            c = self.mapping(v, f"{where}.cylinder", ("radius", "length"), ("radius", "length"))
            shape = Cylinder(
                self.number(c["radius"], f"{where}.cylinder.radius", positive=True),
                self.number(c["length"], f"{where}.cylinder.length", positive=True),
            )
        elif kind == "sphere":
            c = self.mapping(v, f"{where}.sphere", ("radius",), ("radius",))
            shape = Sphere(self.number(c["radius"], f"{where}.sphere.radius", positive=True))
        else:
            scale = self.number(m["scale"], f"{where}.scale", positive=True) if "scale" in m else 1.0
            shape = Mesh(str(self.file(v, f"{where}.mesh")), scale)
        if kind != "mesh" and "scale" in m:
            self.fail(m["scale"], f"{where}.scale applies to a mesh obstacle only")
        return Obstacle(name=name, shape=shape, X_WK=self.pose(m, where), line=node.start_mark.line + 1)


def load_scene(path: str | os.PathLike) -> Scene:
    """Read and check a scene file.

    Raises:
        SceneError: missing file, YAML syntax, unknown keys, wrong shapes or values, missing
            mesh files or duplicate names; the message gives the file and line.
    """
    if not isinstance(path, str | os.PathLike):
        raise SceneError(
            f"give a scene file path (str or os.PathLike), got {type(path).__name__}: {path!r:.80}"
        )
    path = Path(path)
    if path.is_dir():
        raise SceneError(f"{path} is a folder, not a scene file")
    if not path.is_file():
        raise SceneError(f"scene file not found: {path}")
    r = _Reader(path)
    root = r.compose("the scene file")
    top = r.mapping(
        root, "the scene", ("robot", "human", "table", "target", "obstacles", "margins"), ("target",)
    )
    t = r.mapping(top["target"], "target", ("mesh", "scale", "body", "xyz", "rpy_deg"), ("mesh",))
    rpy = r.vector(t["rpy_deg"], "target.rpy_deg", 3) if "rpy_deg" in t else (0.0, 0.0, 0.0)
    target = Target(
        mesh=r.file(t["mesh"], "target.mesh"),
        scale=r.number(t["scale"], "target.scale", positive=True) if "scale" in t else 1.0,
        X_WO=pose_from(r.vector(t["xyz"], "target.xyz", 3), rpy) if "xyz" in t else None,
        rpy_deg=rpy,
        body=r.whole(t["body"], "target.body") if "body" in t else None,
    )
    robot, home = "humanoid_right", None
    if "robot" in top:
        rb = r.mapping(top["robot"], "robot", ("name", "home"))
        if "name" in rb:
            robot = r.text(rb["name"], "robot.name")
            if robot.endswith((".yaml", ".yml")):
                robot = str(r.file(rb["name"], "robot.name"))
        if "home" in rb:
            hn = rb["home"]
            if not isinstance(hn, yaml.SequenceNode):
                r.fail(hn, "robot.home must be a list of joint angles [rad]")
            home = tuple(r.number(v, f"robot.home[{i}]") for i, v in enumerate(hn.value))
    human = None
    if "human" in top:
        human = r.text(top["human"], "human")
        if human.endswith((".json", ".yaml", ".yml")):
            human = str(r.file(top["human"], "human"))
    table = Table()
    if "table" in top:
        tb = r.mapping(top["table"], "table", ("size", "center_xy"))
        table = dataclasses.replace(
            table,
            **({"size": r.vector(tb["size"], "table.size", 3, positive=True)} if "size" in tb else {}),
            **({"center_xy": r.vector(tb["center_xy"], "table.center_xy", 2)} if "center_xy" in tb else {}),
        )
    margins = {}
    if "margins" in top:
        mg = r.mapping(top["margins"], "margins", ("collision", "table", "object"))
        for k, v in mg.items():
            margins[f"{k}_margin"] = r.number(v, f"margins.{k}")
            if not 0 <= margins[f"{k}_margin"] < MARGIN_MAX:
                r.fail(v, f"margins.{k} must be at least 0 and below {MARGIN_MAX:g} m, got {v.value}")
    obstacles = []
    if "obstacles" in top:
        seq = top["obstacles"]
        if not isinstance(seq, yaml.SequenceNode):
            r.fail(seq, "obstacles must be a list")
        names = set()
        for i, node in enumerate(seq.value):
            ob = r.obstacle(node, i)
            if ob.name in names:
                r.fail(node, f"obstacle name '{ob.name}' is used twice")
            names.add(ob.name)
            obstacles.append(ob)
    return Scene(
        target=target,
        obstacles=tuple(obstacles),
        table=table,
        robot=robot,
        home_q=home,
        human=human,
        source=path.resolve(),
        margins=margins,
    )


def check_obstacles(scene: Scene, target_mesh_W: trimesh.Trimesh) -> None:
    """Raise SceneError if an obstacle overlaps the placed target, sinks into the table, or
    its mesh cannot be used.

    Bounding boxes first (in closed form for boxes, cylinders and spheres): an obstacle whose
    box is apart from the target's is not tested further, so that a scene of many obstacles
    stays quick; the others by containment and signed distance of surface samples."""
    from .errors import MeshLoadError

    where = scene.source or "scene"
    lo, hi = target_mesh_W.bounds
    for ob in scene.obstacles:
        line = f":{ob.line}" if ob.line else ""
        try:
            box = ob.bounds_W()
        except MeshLoadError as exc:
            raise SceneError(f"{where}{line}: obstacle '{ob.name}': {exc}") from None
        if box[0][2] < -0.001:
            raise SceneError(
                f"{where}{line}: obstacle '{ob.name}' sinks {-box[0][2] * 1000:.1f} mm into the table "
                "(its lowest point must be at z >= 0)"
            )
        if np.any(box[0] > hi) or np.any(box[1] < lo):
            continue
        m = ob.mesh_W()
        inside = m.contains(target_mesh_W.vertices) if m.is_watertight else np.zeros(0, bool)
        samples, _ = trimesh.sample.sample_surface(m, 400, seed=0)
        depth = trimesh.proximity.signed_distance(target_mesh_W, np.vstack([samples, m.vertices]))
        if inside.any() or (depth > 1e-6).any():
            raise SceneError(f"{where}{line}: obstacle '{ob.name}' overlaps the target object")
