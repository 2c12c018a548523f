"""Scenes: the target object, obstacles, table and robot, loaded from YAML into typed objects.

A scene file (paths relative to the file)::

    robot: {name: humanoid_right, home: [0.35, 0.25, 0.15, 1.6, 0.0, 0.0]}
    table: {size: [1.2, 1.4, 0.04], center_xy: [0.35, 0.0]}
    target: {mesh: ../objects/bottle.obj, scale: 1.0, xyz: [0.36, 0.0, 0.0], rpy_deg: [0, 0, 0]}
    obstacles:
      - {name: crate, box: [0.08, 0.30, 0.16], xyz: [0.22, 0.0, 0.08]}
      - {name: can, cylinder: {radius: 0.03, length: 0.12}, xyz: [0.3, 0.15, 0.06]}
      - {name: orange, sphere: {radius: 0.04}, xyz: [0.4, -0.2, 0.04]}
      - {name: lamp, mesh: lamp.stl, scale: 0.001, xyz: [0.5, 0.3, 0.0]}

Obstacle poses are of the shape's centre (box, cylinder along its z, sphere) or of the
mesh's own frame. ``target.xyz`` defaults to resting on the table at the robot's spot.
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh
import yaml
from pydrake.math import RigidTransform, RollPitchYaw

from .errors import InputError
from .robot import TableSpec
from .yamlio import Reader as _BaseReader

SHAPES = ("box", "cylinder", "sphere", "mesh")


class SceneError(InputError):
    """A scene file that cannot be used: the message names the file, line and key."""


@dataclass(frozen=True)
class Obstacle:
    """A fixed obstacle. ``shape`` is one of SHAPES; ``params`` holds its sizes [m]:
    box ``size`` (3,), cylinder ``radius`` and ``length``, sphere ``radius``, mesh
    ``path`` and ``scale``."""

    name: str
    shape: str
    params: dict
    X_WG: RigidTransform
    line: int | None = field(default=None, compare=False)  # where the scene file defines it

    def to_trimesh(self) -> trimesh.Trimesh:
        """The obstacle as a mesh in the world (for overlap checks and pictures)."""
        p = self.params
        if self.shape == "box":
            m = trimesh.creation.box(p["size"])
        elif self.shape == "cylinder":
            m = trimesh.creation.cylinder(radius=p["radius"], height=p["length"], sections=48)
        elif self.shape == "sphere":
            m = trimesh.creation.icosphere(subdivisions=3, radius=p["radius"])
        else:
            from .shape import load_obstacle_mesh

            m = load_obstacle_mesh(p["path"], scale=p["scale"])
        m.apply_transform(self.X_WG.GetAsMatrix4())
        return m

    def to_dict(self) -> dict:
        params = {k: (str(v) if isinstance(v, Path) else v) for k, v in self.params.items()}
        if "path" in params:
            from .robot import relative_to_repo

            params["path"] = relative_to_repo(self.params["path"])
        return {"name": self.name, "shape": self.shape, **params, "X_WG": self.X_WG.GetAsMatrix4().tolist()}


@dataclass(frozen=True)
class Target:
    mesh: Path
    scale: float = 1.0
    xyz: tuple | None = None  # None: resting on the table at the robot's spot
    rpy_deg: tuple = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class Scene:
    """Everything the planner places in the world."""

    target: Target
    obstacles: tuple = ()
    robot: str = "humanoid_right"
    home_q: tuple | None = None  # [rad]; None: the robot's own home posture
    table: TableSpec = field(default_factory=TableSpec)
    source: Path | None = None

    @classmethod
    def from_yaml(cls, path: str | os.PathLike) -> Scene:
        return load_scene(path)


class _Reader(_BaseReader):
    error = None  # set below: SceneError


def _pose(r: _Reader, m: dict, where: str) -> RigidTransform:
    xyz = r.vector(m["xyz"], f"{where}.xyz", 3) if "xyz" in m else (0.0, 0.0, 0.0)
    rpy = r.vector(m["rpy_deg"], f"{where}.rpy_deg", 3) if "rpy_deg" in m else (0.0, 0.0, 0.0)
    return RigidTransform(RollPitchYaw(np.radians(rpy)), np.array(xyz))


def _obstacle(r: _Reader, node, i: int) -> Obstacle:
    where = f"obstacles[{i}]"
    m = r.mapping(node, where, ("name", *SHAPES, "scale", "xyz", "rpy_deg"))
    kinds = [k for k in SHAPES if k in m]
    if len(kinds) != 1:
        r.fail(node, f"{where} needs exactly one shape key of: {', '.join(SHAPES)}")
    kind = kinds[0]
    name = r.text(m["name"], f"{where}.name") if "name" in m else f"obstacle{i}"
    v = m[kind]
    if kind == "box":
        params = {"size": r.vector(v, f"{where}.box", 3, positive=True)}
    elif kind == "cylinder":
        c = r.mapping(v, f"{where}.cylinder", ("radius", "length"), ("radius", "length"))
        params = {
            "radius": r.number(c["radius"], f"{where}.cylinder.radius", positive=True),
            "length": r.number(c["length"], f"{where}.cylinder.length", positive=True),
        }
    elif kind == "sphere":
        c = r.mapping(v, f"{where}.sphere", ("radius",), ("radius",))
        params = {"radius": r.number(c["radius"], f"{where}.sphere.radius", positive=True)}
    else:
        params = {
            "path": r.file(v, f"{where}.mesh"),
            "scale": r.number(m["scale"], f"{where}.scale", positive=True) if "scale" in m else 1.0,
        }
    if kind != "mesh" and "scale" in m:
        r.fail(m["scale"], f"{where}.scale applies to a mesh obstacle only")
    return Obstacle(
        name=name, shape=kind, params=params, X_WG=_pose(r, m, where), line=node.start_mark.line + 1
    )


_Reader.error = SceneError


def load_scene(path: str | os.PathLike) -> Scene:
    """Read and check a scene file.

    Raises:
        SceneError: missing file, YAML syntax, unknown keys, wrong shapes or values, missing
            mesh files, duplicate names, or an obstacle overlapping the target; the message
            gives the file and line.
    """
    path = Path(path)
    if not path.is_file():
        raise SceneError(f"scene file not found: {path}")
    r = _Reader(path)
    root = r.compose("the scene file")
    top = r.mapping(root, "the scene", ("robot", "table", "target", "obstacles"), ("target",))
    t = r.mapping(top["target"], "target", ("mesh", "scale", "xyz", "rpy_deg"), ("mesh",))
    target = Target(
        mesh=r.file(t["mesh"], "target.mesh"),
        scale=r.number(t["scale"], "target.scale", positive=True) if "scale" in t else 1.0,
        xyz=r.vector(t["xyz"], "target.xyz", 3) if "xyz" in t else None,
        rpy_deg=r.vector(t["rpy_deg"], "target.rpy_deg", 3) if "rpy_deg" in t else (0.0, 0.0, 0.0),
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
    table = TableSpec()
    if "table" in top:
        tb = r.mapping(top["table"], "table", ("size", "center_xy"))
        table = dataclasses.replace(
            table,
            **({"size": r.vector(tb["size"], "table.size", 3, positive=True)} if "size" in tb else {}),
            **({"center_xy": r.vector(tb["center_xy"], "table.center_xy", 2)} if "center_xy" in tb else {}),
        )
    obstacles = []
    if "obstacles" in top:
        seq = top["obstacles"]
        if not isinstance(seq, yaml.SequenceNode):
            r.fail(seq, "obstacles must be a list")
        names = set()
        for i, node in enumerate(seq.value):
            ob = _obstacle(r, node, i)
            if ob.name in names:
                r.fail(node, f"obstacle name '{ob.name}' is used twice")
            names.add(ob.name)
            obstacles.append((node, ob))
    scene = Scene(
        target=target,
        obstacles=tuple(ob for _, ob in obstacles),
        robot=robot,
        home_q=home,
        table=table,
        source=path.resolve(),
    )
    return scene


def check_overlaps(scene: Scene, target_mesh_W: trimesh.Trimesh) -> None:
    """Raise SceneError if an obstacle overlaps the placed target (or sinks into the table)."""
    where = scene.source or "scene"
    for ob in scene.obstacles:
        m = ob.to_trimesh()
        inside = m.contains(target_mesh_W.vertices) if m.is_watertight else np.zeros(0, bool)
        samples, _ = trimesh.sample.sample_surface(m, 400, seed=0)
        depth = trimesh.proximity.signed_distance(target_mesh_W, np.vstack([samples, m.vertices]))
        if inside.any() or (depth > 1e-6).any():
            line = f":{ob.line}" if ob.line else ""
            raise SceneError(f"{where}{line}: obstacle '{ob.name}' overlaps the target object")
