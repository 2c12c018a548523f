"""Models as vendors ship them, and the one function that adds a robot to a plant.

A vendor's URDF names its meshes by ``package://`` URIs, in formats Drake does not take for
collision (STL, DAE), has finger joints that a fixed hand must hold still, and leaves its
collision geometries unnamed. :func:`prepare_urdf` writes a copy that Drake loads as it is:
URIs resolved through the robot file's package map, meshes converted to OBJ (cached by
content), frozen joints made fixed at their value, every geometry named. :func:`compose`
writes Drake model directives that place the arm (welded at its base), a gripper welded to
it and the derived frames; :func:`add_robot` loads the result into a plant. The planner, the
hand sweep, the views and any independent checker all load that same file.
"""

from __future__ import annotations

import hashlib
import logging
import re
import xml.etree.ElementTree as ET
from collections import Counter
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

from .errors import ModelError
from .outputs import atomic_write
from .paths import cache_dir

COLLISION_FORMATS = (".obj", ".gltf", ".vtk")  # what Drake 1.51 takes for proximity
VISUAL_FORMATS = (".obj", ".gltf", ".dae")  # what Drake's meshcat draws
PREPARE_VERSION = "1"  # bump when the prepared output changes
DIRECTIVES_SUFFIX = ".dmd.yaml"


# -- package URIs -------------------------------------------------------------------------------
def resolve_uri(uri: str, base: Path, packages: dict) -> Path | None:
    """A file named in a model: ``package://NAME/...`` through ``packages`` (None when NAME is
    not in it: Drake's own package map resolves it), ``file://`` or a path relative to
    ``base``."""
    if uri.startswith("package://"):
        name, _, rest = uri[len("package://") :].partition("/")
        if name not in packages:
            return None
        return Path(packages[name]) / rest
    if uri.startswith("file://"):
        return Path(uri[len("file://") :])
    p = Path(uri)
    return p if p.is_absolute() else (base / p)


def is_directives(path: Path) -> bool:
    return str(path).endswith(DIRECTIVES_SUFFIX)


# -- meshes -----------------------------------------------------------------------------------------
def converted_mesh(path: Path) -> Path:
    """An OBJ copy of a mesh file (STL, DAE, PLY, ...) that Drake and meshcat read, cached
    under the cache folder by the file's content."""
    import trimesh

    data = path.read_bytes()
    key = hashlib.sha256(data + path.suffix.lower().encode()).hexdigest()[:32]
    out = cache_dir() / "meshes" / f"{key}.obj"
    if out.is_file():
        return out
    try:
        mesh = trimesh.load(str(path), force="mesh")
    except Exception as exc:  # trimesh raises many kinds
        raise ModelError(f"cannot convert the mesh {path}: {type(exc).__name__}: {exc}") from exc
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise ModelError(f"cannot convert the mesh {path}: no triangles in it")
    text = trimesh.exchange.obj.export_obj(
        mesh, include_normals=False, include_color=False, include_texture=False
    )
    return atomic_write(out, lambda tmp: tmp.write_text(text))


# -- URDF preparation ---------------------------------------------------------------------------
def _origin(el) -> RigidTransform:
    o = el.find("origin")
    xyz = [float(v) for v in (o.get("xyz", "0 0 0") if o is not None else "0 0 0").split()]
    rpy = [float(v) for v in (o.get("rpy", "0 0 0") if o is not None else "0 0 0").split()]
    return RigidTransform(RollPitchYaw(rpy), xyz)


def _set_origin(el, X: RigidTransform) -> None:
    o = el.find("origin")
    if o is None:
        o = ET.SubElement(el, "origin")
    rpy = RollPitchYaw(X.rotation()).vector()
    o.set("xyz", " ".join(f"{v:.12g}" for v in X.translation()))
    o.set("rpy", " ".join(f"{v:.12g}" for v in rpy))


def _freeze(joint, value: float, where: str) -> None:
    """Make a revolute, continuous or prismatic joint fixed at ``value`` (rad or m)."""
    kind = joint.get("type")
    name = joint.get("name")
    if kind not in ("revolute", "continuous", "prismatic"):
        raise ModelError(
            f"{where}: joint {name!r} is {kind}; only revolute and prismatic joints can be frozen"
        )
    limit = joint.find("limit")
    if limit is not None and kind != "continuous":
        lo, hi = float(limit.get("lower", "-inf")), float(limit.get("upper", "inf"))
        if not lo - 1e-9 <= value <= hi + 1e-9:
            raise ModelError(f"{where}: {name} = {value:g} is outside its limits [{lo:g}, {hi:g}]")
    axis_el = joint.find("axis")
    axis = np.array([float(v) for v in (axis_el.get("xyz") if axis_el is not None else "1 0 0").split()])
    axis = axis / np.linalg.norm(axis)
    if kind == "prismatic":
        motion = RigidTransform(axis * value)
    else:
        from pydrake.common.eigen_geometry import AngleAxis

        motion = RigidTransform(RotationMatrix(AngleAxis(value, axis)), np.zeros(3))
    X = _origin(joint).multiply(motion)
    for child in list(joint):
        if child.tag not in ("origin", "parent", "child"):
            joint.remove(child)
    joint.set("type", "fixed")
    _set_origin(joint, X)


def urdf_root_link(path: Path) -> str:
    """The link of a URDF that is no joint's child."""
    root = ET.parse(path).getroot()
    children = {j.find("child").get("link") for j in root.iter("joint") if j.find("child") is not None}
    links = [link.get("name") for link in root.findall("link") if link.get("name") not in children]
    links = [n for n in links if n != "world"] or links
    if not links:
        raise ModelError(f"{path}: every link is some joint's child; no root link")
    return links[0]


def prepare_urdf(
    path: Path,
    packages: dict,
    fixed_joints: dict,
    *,
    base_link: str | None = None,
    where: str = "fixed_joints",
) -> Path:
    """A copy of a URDF that Drake loads as it is, or the file itself when none is needed.

    Package URIs whose package is in ``packages`` become absolute paths; meshes Drake cannot
    use for their role become cached OBJ copies; ``fixed_joints`` ({name: value}) become fixed
    joints at that value; unnamed collision and visual geometries are named
    ``<link>_collision_<k>`` and ``<link>_visual_<k>``. With ``base_link``, a weld of that
    link to ``world`` in the file is dropped: the robot file's base_pose places it instead.
    """
    text = path.read_text()
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise ModelError(f"Drake cannot parse {path}: not valid XML: {exc}") from exc
    changed = False
    for link in root.iter("link"):
        for role in ("collision", "visual"):
            for k, el in enumerate(link.findall(role)):
                if not el.get("name"):
                    el.set("name", f"{link.get('name')}_{role}_{k}")
                    changed = True
                mesh = el.find("geometry/mesh")
                if mesh is None or not mesh.get("filename"):
                    continue
                uri = mesh.get("filename")
                local = resolve_uri(uri, path.parent, packages)
                if local is None:
                    continue  # a package Drake's own map resolves
                if not local.is_file():
                    raise ModelError(f"{path}: mesh {uri} not found (looked for {local})")
                ok = COLLISION_FORMATS if role == "collision" else VISUAL_FORMATS
                new = local if local.suffix.lower() in ok else converted_mesh(local)
                mesh.set("filename", str(new.resolve()))
                changed = True
    joints = {j.get("name"): j for j in root.findall("joint")}
    unknown = sorted(set(fixed_joints) - set(joints))
    if unknown:
        movable = sorted(n for n, j in joints.items() if j.get("type") != "fixed")
        raise ModelError(
            f"{where} names joints {path.name} does not have: {', '.join(unknown)}; "
            f"its joints are: {', '.join(movable)}"
        )
    for name, value in fixed_joints.items():
        _freeze(joints[name], float(value), where)
        changed = True
    if base_link is not None:
        for j in list(root.findall("joint")):
            parent, child = j.find("parent"), j.find("child")
            if parent is not None and parent.get("link") == "world" and child.get("link") == base_link:
                root.remove(j)
                for link in root.findall("link"):
                    if link.get("name") == "world":
                        root.remove(link)
                changed = True
    frozen = set(fixed_joints)
    for tr in list(root.findall("transmission")):
        if any(j.get("name") in frozen for j in tr.iter("joint")):
            root.remove(tr)
    if not changed:
        return path
    # Relative file names (textures, meshes of unknown packages left alone) must keep working
    # from the cache folder.
    for el in root.iter():
        f = el.get("filename")
        if f and not f.startswith(("package://", "file://", "/")):
            el.set("filename", str((path.parent / f).resolve()))
    ET.register_namespace("drake", "http://drake.mit.edu")
    body = ET.tostring(root, encoding="unicode")
    key = hashlib.sha256(
        "\0".join(
            [
                PREPARE_VERSION,
                text,
                repr(sorted(packages.items())),
                repr(sorted(fixed_joints.items())),
                str(base_link),
            ]
        ).encode()
    ).hexdigest()[:24]
    return _cached(
        key, path.name, f"<?xml version='1.0'?>\n<!-- prepared by drake-grasp from {path} -->\n{body}\n"
    )


def prepare_model(path: Path, packages: dict, fixed_joints: dict, *, base_link: str | None = None) -> Path:
    """A model Drake loads as it is: a URDF prepared by :func:`prepare_urdf`, an SDF as it is
    (its package URIs go through the parser's package map), directives with each model they
    add prepared."""
    if path.suffix.lower() == ".urdf":
        return prepare_urdf(path, packages, fixed_joints, base_link=base_link)
    if is_directives(path):
        return path
    if fixed_joints:
        raise ModelError(f"fixed_joints apply to URDF models; {path.name} is not one")
    return path


# -- composition ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class Weld:
    """A weld of ``child`` (a link of the model added as ``child_model``) to ``parent``."""

    parent: str  # scoped frame name, or "world"
    child: str  # scoped frame name
    X_PC: RigidTransform


class _Rpy(dict):
    """A rotation written as Drake's ``!Rpy {deg: [r, p, y]}``."""


class _Dumper(yaml.SafeDumper):
    pass


_Dumper.add_representer(_Rpy, lambda d, v: d.represent_mapping("!Rpy", dict(v)))


def _X(X: RigidTransform) -> dict:
    rpy = np.degrees(RollPitchYaw(X.rotation()).vector())
    return {"translation": [float(v) for v in X.translation()], "rotation": _Rpy(deg=[float(v) for v in rpy])}


def _rpy_tags(node):
    """The ``{deg: ...}`` rotations of a user's directives, tagged again."""
    if isinstance(node, dict):
        out = {k: _rpy_tags(v) for k, v in node.items()}
        rot = out.get("rotation")
        if isinstance(rot, dict) and set(rot) <= {"deg", "rad"}:
            out["rotation"] = _Rpy(rot)
        return out
    if isinstance(node, list):
        return [_rpy_tags(v) for v in node]
    return node


def _dump(directives: list) -> str:
    return yaml.dump(
        {"directives": _rpy_tags(directives)}, Dumper=_Dumper, sort_keys=False, default_flow_style=None
    )


def user_directives(path: Path, packages: dict, fixed_joints: dict) -> tuple:
    """The directives of a user's ``.dmd.yaml``, each added model prepared (URDFs through
    :func:`prepare_urdf`, with the frozen joints that belong to it), and the instance names.

    Its ``!Rpy`` rotations are read as plain ``{deg: ...}`` mappings and written back tagged
    by :func:`_dump`."""
    try:
        doc = yaml.safe_load(re.sub(r"!Rpy\b", "", path.read_text()))
    except yaml.YAMLError as exc:
        raise ModelError(f"Drake cannot parse {path}: not valid YAML: {exc}") from exc
    if not isinstance(doc, dict) or not isinstance(doc.get("directives"), list):
        raise ModelError(f"{path}: model directives need a top-level 'directives' list")
    out, names, left = [], [], dict(fixed_joints)
    for d in doc["directives"]:
        if not isinstance(d, dict) or len(d) != 1:
            raise ModelError(f"{path}: each directive is a mapping of one key, got {d!r}")
        ((kind, body),) = d.items()
        if kind == "add_directives":
            raise ModelError(f"{path}: add_directives is not supported; list the models in one file")
        if kind == "add_model":
            local = resolve_uri(str(body["file"]), path.parent, packages)
            if local is not None:
                if not local.is_file():
                    raise ModelError(f"{path}: model {body['file']} not found (looked for {local})")
                mine = {}
                if local.suffix.lower() == ".urdf":
                    text = local.read_text()
                    mine = {n: v for n, v in left.items() if f'name="{n}"' in text}
                    for n in mine:
                        left.pop(n)
                    local = prepare_urdf(local, packages, mine)
                body = {**body, "file": f"file://{local.resolve()}"}
            names.append(body["name"])
        out.append({kind: body})
    if left:
        raise ModelError(f"fixed_joints names joints no model of {path.name} has: {', '.join(sorted(left))}")
    return out, names


def compose(
    path: Path,
    *,
    name: str,
    arm: list | None,
    welds: tuple = (),
    models: tuple = (),
    frames: tuple = (),
) -> Path:
    """Write model directives: the arm (``arm`` directives, or the one model file ``path``
    added as ``name``), then ``models`` ((name, file) added), ``welds`` and ``frames``
    ((scoped name, scoped base frame, X_PF)); cached by content."""
    directives = list(arm) if arm is not None else [{"add_model": {"name": name, "file": f"file://{path}"}}]
    for model_name, file in models:
        directives.append({"add_model": {"name": model_name, "file": f"file://{Path(file).resolve()}"}})
    for w in welds:
        directives.append({"add_weld": {"parent": w.parent, "child": w.child, "X_PC": _X(w.X_PC)}})
    for frame_name, base, X in frames:
        directives.append({"add_frame": {"name": frame_name, "X_PF": {"base_frame": base, **_X(X)}}})
    text = _dump(directives)
    key = hashlib.sha256((PREPARE_VERSION + text).encode()).hexdigest()[:24]
    return _cached(key, f"{name}{DIRECTIVES_SUFFIX}", f"# drake-grasp: robot {name}\n{text}")


def _cached(key: str, name: str, text: str) -> Path:
    """A prepared model file in the cache, under its content's key, written once (atomically:
    two processes may prepare it at once)."""
    out = cache_dir() / "models" / key / name
    if not out.is_file():
        atomic_write(out, lambda tmp: tmp.write_text(text))
    return out


# -- SRDF -------------------------------------------------------------------------------------------
def srdf_pairs(path: Path) -> tuple:
    """The ``disable_collisions`` link pairs of an SRDF file."""
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise ModelError(f"cannot read the SRDF {path}: {exc}") from exc
    return tuple((d.get("link1"), d.get("link2")) for d in root.iter("disable_collisions"))


# -- Drake's parser warnings ---------------------------------------------------------------------
@contextmanager
def parser_warnings(out: list):
    """Collect what Drake's parser logs (its warnings) into ``out`` instead of printing it."""

    class _Collect(logging.Handler):
        def emit(self, record):
            out.append(record.getMessage())

    logger = logging.getLogger("drake")
    handler = _Collect(logging.WARNING)
    saved = logger.handlers[:], logger.propagate
    for h in saved[0]:
        logger.removeHandler(h)
    logger.addHandler(handler)
    logger.propagate = False
    try:
        yield out
    finally:
        logger.removeHandler(handler)
        for h in saved[0]:
            logger.addHandler(h)
        logger.propagate = saved[1]


def summarize_warnings(messages) -> str:
    """One line for Drake's parser warnings: their count and kinds, most frequent first."""
    if not messages:
        return ""
    kinds = Counter()
    for m in messages:
        text = m.split("warning: ", 1)[-1]
        tag = re.search(r"tag '([^']+)'", text) or re.search(r"element '?<?([\w:]+)", text)
        kinds[f"<{tag.group(1)}> ignored" if tag else text[:60]] += 1
    parts = ", ".join(f"{k} ({n})" if n > 1 else k for k, n in kinds.most_common(4))
    more = f", {len(kinds) - 4} more kinds" if len(kinds) > 4 else ""
    return f"Drake's parser: {len(messages)} warning{'s' if len(messages) > 1 else ''}: {parts}{more}"


# -- the one function ---------------------------------------------------------------------------
@dataclass(frozen=True)
class AddedRobot:
    instances: tuple  # ModelInstanceIndex of the arm (first) and of any gripper
    warnings: tuple  # Drake's parser messages


def add_robot(plant, robot, *, parser=None) -> AddedRobot:
    """Add a robot (a :class:`~drake_grasp.robot.RobotSpec`) to a plant before Finalize: its
    model file (composed directives or one URDF/SDF), with its package map, the base weld
    when the model does not weld itself, and nothing else. Every plant of the robot (the
    planner's station, the views) is made by this function."""
    from pydrake.multibody.parsing import Parser

    parser = parser or Parser(plant)
    if robot.package_xml is not None:
        parser.package_map().AddPackageXml(str(robot.package_xml))
    for name, folder in robot.packages:
        if not parser.package_map().Contains(name):
            parser.package_map().Add(name, str(folder))
    model_file = Path(robot.model_file)
    if not model_file.is_file():
        raise ModelError(f"robot model file not found: {model_file}")
    messages: list = []
    try:
        with parser_warnings(messages):
            instances = parser.AddModels(str(model_file))
    except (RuntimeError, ValueError) as exc:
        raise ModelError(f"Drake cannot parse {robot.source_model or model_file}: {exc}") from exc
    if not instances:
        raise ModelError(f"{model_file} holds no model")
    if not is_directives(model_file) and len(instances) != 1:
        raise ModelError(f"{model_file} holds {len(instances)} models; a robot file needs exactly one")
    if robot.base_link is not None and not is_directives(model_file):
        arm = instances[0]
        if not plant.HasBodyNamed(robot.base_link, arm):
            bodies = sorted(plant.get_body(b).name() for b in plant.GetBodyIndices(arm))
            raise ModelError(f"unknown base_link {robot.base_link!r}; links are: {', '.join(bodies)}")
        base = plant.GetBodyByName(robot.base_link, arm)
        try:
            plant.WeldFrames(
                plant.world_frame(), base.body_frame(), RigidTransform(np.array(robot.base_pose))
            )
        except RuntimeError as exc:
            raise ModelError(
                f"cannot weld {robot.base_link!r} at base_pose: {exc}; a model that welds its base "
                "to the world in its own file takes no base_link/base_pose"
            ) from exc
    return AddedRobot(tuple(instances), tuple(messages))


def disable_pairs(plant, scene_graph, pairs, *, context=None) -> int:
    """Exclude collisions between the geometries of each (link, link) pair (an SRDF's
    disabled pairs); returns how many pairs were applied. Unknown links are an error."""
    from pydrake.geometry import CollisionFilterDeclaration
    from pydrake.multibody.tree import BodyIndex

    names = {}
    for i in range(plant.num_bodies()):
        body = plant.get_body(BodyIndex(i))
        names.setdefault(body.name(), body)
    missing = sorted({n for pair in pairs for n in pair if n not in names})
    if missing:
        raise ModelError(f"the SRDF names links the model does not have: {', '.join(missing)}")
    manager = (
        scene_graph.collision_filter_manager()
        if context is None
        else scene_graph.collision_filter_manager(context)
    )
    declaration = CollisionFilterDeclaration()
    for a, b in pairs:
        declaration.ExcludeBetween(
            plant.CollectRegisteredGeometries([names[a]]), plant.CollectRegisteredGeometries([names[b]])
        )
    manager.Apply(declaration)
    return len(pairs)
