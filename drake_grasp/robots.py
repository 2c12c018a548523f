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
from pydrake.math import RigidTransform, RollPitchYaw

from .errors import ModelError
from .robot import MODELS_DIR, RobotSpec, Station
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


def load_robot_file(path: str | os.PathLike) -> RobotSpec:
    """Read a robot file into a RobotSpec (the model itself is checked by :func:`check_robot`)."""
    path = Path(path)
    r = _Reader(path)
    root = r.compose("robot file")
    top = r.mapping(
        root,
        "the robot file",
        ("name", "model", "package_xml", "base_link", "base_pose", "joints", "wrist_joint", "frames", "hand",
         "home", "side", "workspace_xy"),
        ("model", "joints", "wrist_joint", "frames", "hand", "home"),
    )  # fmt: skip
    model = r.file(top["model"], "model")
    if model.suffix.lower() not in (".urdf", ".sdf", ".xml"):
        r.fail(top["model"], f"model must be a URDF or SDF file, got {model.name}")
    package_xml = r.file(top["package_xml"], "package_xml") if "package_xml" in top else None
    joints = _names(r, top["joints"], "joints")
    frames_node = r.mapping(top["frames"], "frames", FRAME_KEYS, FRAME_KEYS)
    frames = {k: r.text(frames_node[k], f"frames.{k}") for k in FRAME_KEYS}
    hand = r.mapping(
        top["hand"],
        "hand",
        ("pinch_point", "closing_axis", "approach_axis", "opening", "pads"),
        ("pinch_point", "closing_axis", "approach_axis", "opening", "pads"),
    )
    p_HP = r.vector(hand["pinch_point"], "hand.pinch_point", 3)
    closing = r.vector(hand["closing_axis"], "hand.closing_axis", 3)
    approach = r.vector(hand["approach_axis"], "hand.approach_axis", 3)
    for key, v in (("closing_axis", closing), ("approach_axis", approach)):
        n = float(np.linalg.norm(v))
        if abs(n - 1.0) > 1e-6:
            r.fail(hand[key], f"hand.{key} must be a unit vector, got {list(v)} (norm {n:.4g})")
    angle = float(np.degrees(np.arccos(np.clip(np.dot(closing, approach), -1, 1))))
    if abs(angle - 90.0) > 1e-4:
        r.fail(
            hand["approach_axis"],
            f"hand.closing_axis and hand.approach_axis must be perpendicular, are {angle:.2f} deg apart",
        )
    opening = r.mapping(hand["opening"], "hand.opening", ("min", "max"), ("min", "max"))
    o_min = r.number(opening["min"], "hand.opening.min")
    o_max = r.number(opening["max"], "hand.opening.max", positive=True)
    if not 0 <= o_min < o_max:
        r.fail(hand["opening"], f"hand.opening needs 0 <= min < max, got min {o_min}, max {o_max}")
    pads = _names(r, hand["pads"], "hand.pads")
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
        bp = r.mapping(top["base_pose"], "base_pose", ("xyz", "rpy_deg"))
        xyz = r.vector(bp["xyz"], "base_pose.xyz", 3) if "xyz" in bp else (0.0, 0.0, 0.0)
        rpy = r.vector(bp["rpy_deg"], "base_pose.rpy_deg", 3) if "rpy_deg" in bp else (0.0, 0.0, 0.0)
        X_WB = RigidTransform(RollPitchYaw(np.radians(rpy)), np.array(xyz)).GetAsMatrix4()
    elif base_link is not None:
        X_WB = np.eye(4)
    workspace = r.vector(top["workspace_xy"], "workspace_xy", 2) if "workspace_xy" in top else (0.36, 0.0)
    return RobotSpec(
        name=r.text(top["name"], "name") if "name" in top else path.stem,
        model_file=model,
        joint_names=joints,
        shoulder_frame=frames["shoulder"],
        elbow_frame=frames["elbow"],
        wrist_frame=frames["wrist"],
        hand_frame=frames["hand"],
        pinch_frame=frames["pinch"],
        body_frame=frames["body"],
        p_HP=p_HP,
        closing_axis_H=closing,
        approach_axis_H=approach,
        opening_min=o_min,
        opening_max=o_max,
        pad_geometries=pads,
        wrist_joint=r.text(top["wrist_joint"], "wrist_joint"),
        home_q=home,
        side=side,
        workspace_xy=workspace,
        package_xml=package_xml,
        base_link=base_link,
        base_pose=None if X_WB is None else tuple(map(tuple, X_WB)),
        source=path.resolve(),
    )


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
        out.append(f"arm      upper arm {self.arm_length[0]:.3f} m, forearm {self.arm_length[1]:.3f} m")
        pair = f" ({self.home_pair[0]} and {self.home_pair[1]})" if self.home_pair else ""
        clear = (
            f"{self.home_clearance * 1000:.1f} mm{pair}" if np.isfinite(self.home_clearance) else "> 50 mm"
        )
        out.append(f"home     {[round(v, 4) for v in s.home_q]} rad, clearance {clear}")
        return out


def check_robot(robot) -> RobotReport:
    """Load a robot (name, file or spec) into a station and check it against its model.

    Raises:
        ModelError (RobotFileError, UnknownFrameError): with what is wrong and what is valid.
    """
    spec = get_robot(robot)
    station = Station(spec)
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
    d, pair = st.min_distance(st.q_full(st.home_q), max_distance=0.05)
    return RobotReport(
        spec=spec,
        chain=tuple(chain),
        frames=frames,
        pad_gap=station.pad_gap,
        home_clearance=d,
        home_pair=pair,
        arm_length=station.arm_length(),
    )


def get_robot(name_or_spec=None) -> RobotSpec:
    """A RobotSpec from a shipped robot's name, a robot file's path, or a spec (returned as
    is); None: the right humanoid arm."""
    if isinstance(name_or_spec, RobotSpec):
        return name_or_spec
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
