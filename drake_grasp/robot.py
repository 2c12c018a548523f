"""The arm and its hand as the planner knows them: names in the model, the hand's geometry."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from .errors import ModelError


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

    def files(self) -> tuple:
        """The files this robot is read from: the robot file, the model (and its prepared
        copy), the package.xml, the SRDF and the gripper's model (those that exist)."""
        named = [self.source, self.model_file, self.package_xml, self.srdf]
        if self.source_model and "://" not in self.source_model:
            base = Path(self.source).parent if self.source else Path.cwd()
            named.append(base / self.source_model)
        if self.gripper is not None:
            named.append(self.gripper[0])
        return tuple(Path(f) for f in named if f and Path(f).is_file())

    def __post_init__(self):
        if self.side not in ("right", "left"):
            raise ModelError(f"side must be 'right' or 'left', got {self.side!r}")
