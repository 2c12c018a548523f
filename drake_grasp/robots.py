"""Robot files: one YAML file describes an arm and its fixed two-finger hand to the planner.

A robot file (paths relative to the file)::

    name: ur5e
    model: ../ur5e/ur5e_pinch.urdf     # URDF or SDF; package:// URIs through package_xml
    package_xml: ../package.xml        # optional
    base_link: base                    # optional: weld this link at base_pose (for a model
    base_pose: {xyz: [0, 0, 0], rpy_deg: [0, 0, 0]}   # that is not welded in its own file)
    joints: [shoulder_pan, shoulder_lift, elbow, wrist_1, wrist_2, wrist_3]
    wrist_joint: wrist_3               # its angle is theta_6
    frames:                            # shoulder, elbow, wrist centres; hand; pinch point;
      shoulder: shoulder_center        # body: x lateral (to the right), y forward, z up
      elbow: elbow_center
      wrist: wrist_center
      hand: hand_frame
      pinch: pinch_frame
      body: body_frame
    hand:
      pinch_point: [0, 0, 0.135]       # in the hand frame [m]
      closing_axis: [0, 1, 0]          # pad to pad, in the hand frame
      approach_axis: [0, 0, 1]         # along the fingers, into the object
      opening: {min: 0.005, max: 0.080}   # [m]
      pads: [pad_a, pad_b]             # collision geometries allowed to touch the object
    home: [3.1416, -1.5708, 1.5708, -1.5708, -1.5708, 0.0]   # [rad], in the order of joints
    side: right                        # or left: the human model mirrors a left arm
    workspace_xy: [0.45, 0.0]          # where an object rests by default [m]
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml
from pydrake.math import RigidTransform

from .errors import ModelError
from .paths import MODELS_DIR
from .robot import RobotSpec
from .station import StationSetup, build_station
from .yamlio import Reader

ROBOTS_DIR = MODELS_DIR / "robots"
FRAME_KEYS = ("shoulder", "elbow", "wrist", "hand", "pinch", "body")


class RobotFileError(ModelError):
    """A robot file that cannot be used: the message names the file, line and key."""


class _Reader(Reader):
    error = RobotFileError


def shipped_robots() -> dict:
    """Shipped robot names and their files (``models/robots/*.yaml``)."""
    return {p.stem: p for p in sorted(ROBOTS_DIR.glob("*.yaml"))}


TOP_KEYS = ("name", "model", "packages", "package_xml", "base_link", "base_pose", "joints", "wrist_joint",
            "fixed_joints", "srdf", "frames", "hand", "gripper", "home", "side", "workspace_xy")  # fmt: skip
HAND_KEYS = ("pinch_point", "closing_axis", "approach_axis", "opening", "pads")
HANDS_DIR = MODELS_DIR / "hands"
DERIVED_FRAME = "drake_grasp_{}"  # names of the frames added for derived centres


def shipped_hands() -> dict:
    """Shipped hand names and their files (``models/hands/*.yaml``), for a ``gripper`` key."""
    return {p.stem: p for p in sorted(HANDS_DIR.glob("*.yaml"))}


def _packages(r: Reader, node) -> dict:
    """``packages: {NAME: folder}`` (relative to the file) or ``{NAME: {distribution: D, path:
    P}}``: the folder P inside the installed Python distribution D."""
    if node is None:
        return {}
    out = {}
    for k, v in (
        node.value if isinstance(node, yaml.MappingNode) else r.fail(node, "packages must be a mapping")
    ):
        name = r.text(k, "packages key")
        if isinstance(v, yaml.MappingNode):
            spec = r.mapping(v, f"packages.{name}", ("distribution", "path"), ("distribution",))
            dist = r.text(spec["distribution"], f"packages.{name}.distribution")
            rel = r.text(spec["path"], f"packages.{name}.path") if "path" in spec else "."
            from importlib import metadata

            try:
                folder = Path(metadata.distribution(dist).locate_file(rel))
            except metadata.PackageNotFoundError:
                r.fail(
                    v,
                    f"package {name!r} comes from the Python distribution {dist!r}, which is not "
                    f"installed (pip install {dist})",
                )
        else:
            folder = Path(r.text(v, f"packages.{name}"))
            folder = folder if folder.is_absolute() else r.path.parent / folder
        if not folder.is_dir():
            r.fail(v, f"packages.{name}: folder not found: {folder}")
        out[name] = folder.resolve()
    return out


def _model_file(r: Reader, node, packages: dict, where: str) -> Path:
    """A file named by a path relative to the file or a package:// URI."""
    from .assembly import resolve_uri

    text = r.text(node, where)
    if text.startswith("package://"):
        p = resolve_uri(text, r.path.parent, packages)
        if p is None:
            r.fail(
                node,
                f"{where}: package {text.split('/')[2]!r} is not in packages "
                f"({', '.join(packages) or 'none'})",
            )
        if not p.is_file():
            r.fail(node, f"{where}: file not found: {p}")
        return p.resolve()
    return r.file(node, where)


def _pose(r: Reader, node, where: str) -> RigidTransform:
    return r.pose(r.mapping(node, where, ("xyz", "rpy_deg")), where)


def _hand_block(r: Reader, node) -> dict:
    """The hand keys given (each optional here): parsed, unit vectors checked."""
    if node is None:
        return {}
    hand = r.mapping(node, "hand", HAND_KEYS)
    out = {}
    if "pinch_point" in hand:
        out["pinch_point"] = r.vector(hand["pinch_point"], "hand.pinch_point", 3)
    for key in ("closing_axis", "approach_axis"):
        if key in hand:
            v = r.vector(hand[key], f"hand.{key}", 3)
            n = float(np.linalg.norm(v))
            if abs(n - 1.0) > 1e-6:
                r.fail(hand[key], f"hand.{key} must be a unit vector, got {list(v)} (norm {n:.4g})")
            out[key] = v
    if "closing_axis" in out and "approach_axis" in out:
        angle = float(
            np.degrees(np.arccos(np.clip(np.dot(out["closing_axis"], out["approach_axis"]), -1, 1)))
        )
        if abs(angle - 90.0) > 1e-4:
            r.fail(
                hand["approach_axis"],
                f"hand.closing_axis and hand.approach_axis must be perpendicular, are {angle:.2f} deg apart",
            )
    if "opening" in hand:
        opening = r.mapping(hand["opening"], "hand.opening", ("min", "max"), ("min", "max"))
        o_min = r.number(opening["min"], "hand.opening.min")
        o_max = r.number(opening["max"], "hand.opening.max", positive=True)
        if not 0 <= o_min < o_max:
            r.fail(hand["opening"], f"hand.opening needs 0 <= min < max, got min {o_min}, max {o_max}")
        out["opening"] = (o_min, o_max)
    if "pads" in hand:
        if isinstance(hand["pads"], yaml.MappingNode):
            links = r.mapping(hand["pads"], "hand.pads", ("left", "right"), ("left", "right"))
            out["pads"] = {k: r.text(v, f"hand.pads.{k}") for k, v in links.items()}
        else:
            pads = _names(r, hand["pads"], "hand.pads")
            if len(pads) != 2:
                r.fail(hand["pads"], f"hand.pads must name two pads, got {len(pads)}")
            out["pads"] = pads
    return out


def load_hand_file(path: str | os.PathLike) -> dict:
    """A hand file (``models/hands/*.yaml``): its model, root link, frames and hand keys."""
    r = _Reader(Path(path))
    top = r.mapping(
        r.compose("hand file"), "the hand file", ("name", "model", "root", "frames", "hand"), ("model",)
    )
    frames = {}
    if "frames" in top:
        node = r.mapping(top["frames"], "frames", ("hand", "pinch"))
        frames = {k: r.text(v, f"frames.{k}") for k, v in node.items()}
    return {
        "model": r.file(top["model"], "model"),
        "root": r.text(top["root"], "root") if "root" in top else None,
        "frames": frames,
        "hand": _hand_block(r, top.get("hand")),
    }


def load_robot_file(path: str | os.PathLike) -> RobotSpec:
    """Read a robot file into a RobotSpec: the vendor model prepared and composed with any
    gripper, and what the file leaves out derived from the model (see :mod:`.derive`)."""
    path = Path(path)
    r = _Reader(path)
    root = r.compose("robot file")
    top = r.mapping(root, "the robot file", TOP_KEYS, ("model", "joints", "home"))
    packages = _packages(r, top.get("packages"))
    model = _model_file(r, top["model"], packages, "model")
    if not (model.suffix.lower() in (".urdf", ".sdf", ".xml") or model.name.endswith(".dmd.yaml")):
        r.fail(
            top["model"],
            f"model must be a URDF or SDF file or Drake model directives (.dmd.yaml), got {model.name}",
        )
    package_xml = r.file(top["package_xml"], "package_xml") if "package_xml" in top else None
    joints = _names(r, top["joints"], "joints")
    frames = {}
    if "frames" in top:
        node = r.mapping(top["frames"], "frames", FRAME_KEYS)
        frames = {k: r.text(v, f"frames.{k}") for k, v in node.items()}
    hand = _hand_block(r, top.get("hand"))
    gripper = None
    if "gripper" in top:
        g = r.mapping(top["gripper"], "gripper", ("hand", "parent", "xyz", "rpy_deg"), ("hand", "parent"))
        name = r.text(g["hand"], "gripper.hand")
        hands = shipped_hands()
        if name.endswith((".yaml", ".yml")):
            hand_file = r.file(g["hand"], "gripper.hand")
        elif name in hands:
            hand_file = hands[name]
        else:
            r.fail(
                g["hand"],
                f"unknown hand {name!r}; shipped hands are: {', '.join(hands)} (or give a hand file)",
            )
        info = load_hand_file(hand_file)
        X_PG = r.pose(g, "gripper")
        gripper = {**info, "parent": r.text(g["parent"], "gripper.parent"), "X_PG": X_PG}
        frames = {**info["frames"], **frames}
        hand = {**info["hand"], **hand}
    if "pads" not in hand:
        r.fail(
            top.get("hand", root),
            "hand.pads must name the two finger pads (geometry names, or {left: link, right: link})",
        )
    fixed = {}
    if "fixed_joints" in top:
        node = top["fixed_joints"]
        if not isinstance(node, yaml.MappingNode):
            r.fail(node, "fixed_joints must map joint names to values [rad or m]")
        for k, v in node.value:
            fixed[r.text(k, "fixed_joints key")] = r.number(v, f"fixed_joints.{k.value}")
    srdf = _model_file(r, top["srdf"], packages, "srdf") if "srdf" in top else None
    home_node = top["home"]
    if not isinstance(home_node, yaml.SequenceNode) or len(home_node.value) != len(joints):
        r.fail(home_node, f"home must list {len(joints)} joint angles [rad], one per joint")
    home = tuple(r.number(v, f"home[{i}]") for i, v in enumerate(home_node.value))
    side = r.text(top["side"], "side") if "side" in top else "right"
    if side not in ("right", "left"):
        r.fail(top["side"], f"side must be 'right' or 'left', got '{side}'")
    base_link = r.text(top["base_link"], "base_link") if "base_link" in top else None
    X_WB = None
    if "base_pose" in top:
        if base_link is None:
            r.fail(top["base_pose"], "base_pose needs base_link: the link to weld at that pose")
        X_WB = _pose(r, top["base_pose"], "base_pose").GetAsMatrix4()
    elif base_link is not None:
        X_WB = np.eye(4)
    wrist_joint = r.text(top["wrist_joint"], "wrist_joint") if "wrist_joint" in top else joints[-1]
    from .assembly import srdf_pairs

    draft = RobotSpec(
        name=r.text(top["name"], "name") if "name" in top else path.stem,
        model_file=model,
        joint_names=joints,
        shoulder_frame=frames.get("shoulder", ""),
        elbow_frame=frames.get("elbow", ""),
        wrist_frame=frames.get("wrist", ""),
        hand_frame=frames.get("hand", ""),
        pinch_frame=frames.get("pinch", ""),
        body_frame=frames.get("body", ""),
        p_HP=hand.get("pinch_point"),
        closing_axis_H=hand.get("closing_axis"),
        approach_axis_H=hand.get("approach_axis"),
        opening_min=hand.get("opening", (0.005, None))[0],
        opening_max=hand.get("opening", (0.005, None))[1],
        pad_geometries=hand["pads"],
        wrist_joint=wrist_joint,
        home_q=home,
        side=side,
        workspace_xy=r.vector(top["workspace_xy"], "workspace_xy", 2) if "workspace_xy" in top else None,
        package_xml=package_xml,
        base_link=base_link,
        base_pose=None if X_WB is None else tuple(map(tuple, X_WB)),
        source=path.resolve(),
        packages=tuple(sorted(packages.items())),
        fixed_joints=tuple(fixed.items()),
        srdf=srdf,
        disabled_pairs=srdf_pairs(srdf) if srdf is not None else (),
    )
    from .completion import complete

    return complete(draft, gripper=gripper)


def _names(r: Reader, node, where: str) -> tuple:
    if not isinstance(node, yaml.SequenceNode) or not node.value:
        r.fail(node, f"{where} must be a non-empty list of names")
    names = tuple(r.text(v, f"{where}[{i}]") for i, v in enumerate(node.value))
    if len(set(names)) != len(names):
        r.fail(node, f"{where} names one twice")
    return names


@dataclass(frozen=True)
class RobotReport:
    """What :func:`check_robot` found: the chain, the frames and the hand, for printing."""

    spec: RobotSpec
    chain: tuple  # (joint, type, parent body, child body, lower, upper [rad], velocity [rad/s])
    frames: dict  # role -> (frame name, body name, position at home in W)
    pad_gap: float  # measured gap between the pads [m]
    home_clearance: float  # [m]
    home_pair: tuple | None
    arm_length: tuple  # |SE|, |EW| [m]
    palm: float = float("inf")  # [m] from the pinch point back along the approach axis to the hand
    palm_geometry: str | None = None  # what is met there
    largest_radius: float = 0.0  # [m] of an object at the pinch point, at the margin and clearance
    margin: float = 0.002  # [m] the object margin (palm to the grasped object) the radius assumes
    clearance: float = 0.005  # [m] kept free in the finger gap
    centre_offsets: tuple = ()  # (role, distance from its nearest joint axis [m], that joint)
    parser_warnings: str = ""
    elbow_plane: str | None = None  # why the geometry fixes the elbow's elevation (None: it does not)
    home_elevation: tuple | None = None  # (robot's, human model's) signed elevation at home [deg]

    def lines(self) -> list:
        s = self.spec
        out = [f"robot    {s.name}  ({s.side} arm)  model {s.model_file}"]
        out.append("chain    base -> hand")
        for name, kind, parent, child, lo, hi, v in self.chain:
            mark = "  theta_6" if name == s.wrist_joint else ""
            out.append(
                f"  {name:<22} {kind:<9} {parent} -> {child}   limits [{np.degrees(lo):7.1f}, "
                f"{np.degrees(hi):7.1f}] deg   velocity {v:.2f} rad/s{mark}"
            )
        out.append("frames")
        for role, (frame, body, p) in self.frames.items():
            out.append(
                f"  {role:<9} {frame:<18} on {body:<16} at ({p[0]: .3f}, {p[1]: .3f}, {p[2]: .3f}) m (home)"
            )
        out.append(
            f"hand     pinch point {list(s.p_HP)} m, closing axis {list(s.closing_axis_H)}, approach axis "
            f"{list(s.approach_axis_H)}; opening {s.opening_min * 1000:.0f} to {s.opening_max * 1000:.0f} mm "
            f"(pads {self.pad_gap * 1000:.1f} mm apart)"
        )
        palm = f"{self.palm * 1000:.1f} mm ({self.palm_geometry})" if np.isfinite(self.palm) else "no palm"
        out.append(
            f"         pinch point to palm {palm}; largest object radius at the pinch point "
            f"{self.largest_radius * 1000:.1f} mm (object margin {self.margin * 1000:g} mm, gap clearance "
            f"{self.clearance * 1000:g} mm)"
        )
        if s.derived:
            out.append(f"derived  {', '.join(s.derived)} (from the model; see the frames and hand lines)")
        for role, d, joint in self.centre_offsets:
            out.append(f"         {role} centre {d * 1000:.1f} mm from the axis of {joint}")
        out.append(f"arm      upper arm {self.arm_length[0]:.3f} m, forearm {self.arm_length[1]:.3f} m")
        pair = f" ({self.home_pair[0]} and {self.home_pair[1]})" if self.home_pair else ""
        clear = (
            f"{self.home_clearance * 1000:.1f} mm{pair}" if np.isfinite(self.home_clearance) else "> 50 mm"
        )
        out.append(f"home     {[round(v, 4) for v in s.home_q]} rad, clearance {clear}")
        if self.home_elevation is not None:
            robot_deg, human_deg = self.home_elevation
            out.append(
                f"         elbow elevation {robot_deg:.1f} deg at home, the human model's (soechting-dark) "
                f"{human_deg:.1f} deg for that wrist"
            )
        if self.elbow_plane is None:
            out.append("elbow    not fixed by the joint geometry: its elevation varies with the posture")
        else:
            out.append(f"elbow    fixed: {self.elbow_plane}; ranked by elbow-down instead of the human model")
        if self.parser_warnings:
            out.append(f"note     {self.parser_warnings}")
        return out


def check_robot(robot, *, margin: float = 0.002, clearance: float = 0.005) -> RobotReport:
    """Load a robot (name, file or spec) into a station and check it against its model: what
    a station checks (names, chain, pads, the pinch point between the pads and at the pinch
    frame, the approach axis, centres on the joint axes), and a home posture within the
    limits and free of collisions.

    Raises:
        ModelError (RobotFileError, UnknownFrameError): with what is wrong and what is valid.
    """
    from . import derive

    spec = get_robot(robot)
    station = build_station(StationSetup(spec))
    d, pair = station.check_home()
    plant = station.plant
    chain = []
    for n in spec.joint_names:
        j = plant.GetJointByName(n)
        chain.append(
            (
                n,
                j.type_name(),
                j.parent_body().name(),
                j.child_body().name(),
                float(j.position_lower_limits()[0]),
                float(j.position_upper_limits()[0]),
                float(j.velocity_upper_limits()[0]),
            )
        )
    st = station
    st.set_q(st.q_full(st.home_q))
    frames = {}
    for role in FRAME_KEYS:
        name = getattr(spec, f"{role}_frame")
        f = st.frame(name)
        frames[role] = (name, f.body().name(), f.CalcPoseInWorld(st.plant_context).translation().copy())
    palm, palm_geometry = derive.pinch_to_palm(station.hand, spec.p_HP)
    plane = station.elbow_plane
    home_elevation = _home_elevation(station)
    radius = min((station.pad_gap - clearance) / 2, palm - margin)
    return RobotReport(
        spec=spec,
        chain=tuple(chain),
        frames=frames,
        pad_gap=station.pad_gap,
        home_clearance=d,
        home_pair=pair,
        arm_length=station.arm_length(),
        palm=palm,
        palm_geometry=palm_geometry,
        largest_radius=max(radius, 0.0),
        margin=margin,
        clearance=clearance,
        centre_offsets=tuple((k, d, j) for k, (d, j) in station.centre_offsets.items()),
        parser_warnings=station.parser_warnings,
        elbow_plane=None if plane is None else plane.describe(),
        home_elevation=home_elevation,
    )


def _home_elevation(station) -> tuple | None:
    """The robot's and the default human model's signed elevation [deg] at home (None where
    either is undefined)."""
    from .elbow import elbow_elevation
    from .errors import DegenerateArmError
    from .evaluate import human_reference

    human = human_reference(station, "soechting-dark", 0.30, 0.30)
    p_S, p_E, p_R = station.arm_points(station.q_full(station.home_q))
    X_BW = station.pose(station.robot.body_frame).inverse()
    try:
        phi = elbow_elevation(p_S, p_E, p_R).signed_deg
        gamma = float(np.degrees(human.elevation(X_BW.multiply(p_R))))
    except DegenerateArmError:
        return None
    return phi, gamma


def get_robot(name_or_spec=None) -> RobotSpec:
    """A RobotSpec from a shipped robot's name, a robot file's path, or a spec (returned as
    is); None: the right humanoid arm."""
    if isinstance(name_or_spec, RobotSpec):
        return name_or_spec
    if name_or_spec is not None and not isinstance(name_or_spec, str | os.PathLike):
        raise ModelError(
            f"a robot is a shipped robot's name, a robot file (ROBOT.yaml) or a RobotSpec, got "
            f"{type(name_or_spec).__name__}: {name_or_spec!r:.80}"
        )
    name = name_or_spec or "humanoid_right"
    name = {"humanoid": "humanoid_right"}.get(name, name)
    if str(name).endswith((".yaml", ".yml")):
        return load_robot_file(name)
    shipped = shipped_robots()
    if name not in shipped:
        raise ModelError(
            f"unknown robot {name_or_spec!r}; shipped robots are: {', '.join(shipped)} "
            "(or give a robot file, ROBOT.yaml)"
        )
    return load_robot_file(shipped[name])


def humanoid_arm(side: str = "right") -> RobotSpec:
    """The shipped anthropomorphic 6-DOF arm, right or left."""
    if side not in ("right", "left"):
        raise ModelError(f"side must be 'right' or 'left', got {side!r}")
    return get_robot(f"humanoid_{side}")
