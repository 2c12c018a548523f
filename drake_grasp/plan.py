"""The plan: what :func:`~drake_grasp.planner.plan_grasp` returns, and its JSON file.

The file is checkable without this code: poses are 4x4 matrices, angles are in degrees where
the key ends in ``_deg``, everything else is SI, and paths are relative to the repository
root when inside it.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.math import RigidTransform

from .candidates import Candidate
from .errors import OptionsError
from .motion import Motion
from .outputs import GENERATOR
from .paths import relative_to_repo, resolve_path
from .reach import ElevationRange

SCHEMA_VERSION = 2


@dataclass(frozen=True)
class GraspPlan:
    """Every candidate with its numbers, and the best."""

    object: dict  # path, scale, X_WO (4x4), voxel pitch, COM, watertight, voxel count, repairs
    robot: dict  # model file, joint names, frames, pinch point, axes, opening, pads, package map
    options: dict
    candidates: tuple  # of Candidate
    best_index: int | None
    counts: dict  # rays, perpendicular rays, couples by status, feasible
    timings_s: dict  # seconds per stage
    schema_version: int = SCHEMA_VERSION
    notes: tuple = ()
    scene: dict = field(default_factory=dict)  # table, obstacles, home posture, source file
    motion: Motion | None = None  # the reaching motion to the best grasp
    motion_error: str | None = None  # why there is none, when the best had to be given up
    criteria: tuple = ()  # the ranking's criteria: name, unit, scale, weight, tie
    elevation_range: ElevationRange | None = None  # the elevations the arm reaches at the best grasp
    # The search's certificate (drake_grasp.search.Certificate): the best score, the least
    # bound of what was left open, the gap, the nodes expanded and pruned, why it stopped.
    search: dict | None = None

    @property
    def best(self) -> Candidate | None:
        return None if self.best_index is None else self.candidates[self.best_index]

    @property
    def feasible(self) -> tuple:
        return tuple(c for c in self.candidates if c.feasible)

    @property
    def pareto(self) -> tuple:
        return tuple(c for c in self.candidates if c.pareto)

    @property
    def X_WO(self) -> RigidTransform:
        return RigidTransform(np.asarray(self.object["X_WO"], float))

    def reanalyze(self) -> tuple:
        """The object's shape and contacts again, with the plan's own settings (for views)."""
        from .contacts import sample_contacts
        from .shape import analyze_object

        o, obj = self.options, self.object
        shape = analyze_object(
            resolve_path(obj["path"]), scale=obj["scale"], pitch=o["voxel_pitch"], body=obj.get("body")
        )
        contacts = sample_contacts(
            shape,
            alpha_step_deg=o["alpha_step_deg"],
            beta_step_deg=o["beta_step_deg"],
            refine=o["refine_contacts"],
        )
        return shape, contacts

    def to_dict(self) -> dict:
        return {
            "schema_version": self.schema_version,
            "generator": GENERATOR,
            "options": self.options,
            "object": self.object,
            "robot": self.robot,
            "criteria": [dict(c) for c in self.criteria],
            "counts": self.counts,
            "timings_s": self.timings_s,
            "notes": list(self.notes),
            "best_index": self.best_index,
            "candidates": [c.to_dict() for c in self.candidates],
            "scene": self.scene,
            "trajectory": None if self.motion is None else self.motion.to_dict(),
            "motion_error": self.motion_error,
            "elevation_range": None if self.elevation_range is None else self.elevation_range.to_dict(),
            "search": self.search,
        }

    def to_json(self, path: str | os.PathLike) -> Path:
        """Write the plan as JSON (poses as 4x4 lists, angles in deg where named _deg)."""
        from .outputs import write_text

        return write_text(path, _dumps(self.to_dict()))

    @classmethod
    def from_dict(cls, d: dict) -> GraspPlan:
        if d.get("schema_version") != SCHEMA_VERSION:
            raise OptionsError(
                f"plan schema version {d.get('schema_version')!r} is not {SCHEMA_VERSION}; "
                "re-plan with this version of drake-grasp"
            )
        return cls(
            object=d["object"],
            robot=d["robot"],
            options=d["options"],
            candidates=tuple(Candidate.from_dict(c) for c in d["candidates"]),
            best_index=d["best_index"],
            counts=d["counts"],
            timings_s=d["timings_s"],
            schema_version=d["schema_version"],
            notes=tuple(d.get("notes", ())),
            scene=d.get("scene", {}),
            motion=None if d.get("trajectory") is None else Motion.from_dict(d["trajectory"]),
            motion_error=d.get("motion_error"),
            criteria=tuple(d.get("criteria", ())),
            elevation_range=None
            if d.get("elevation_range") is None
            else ElevationRange.from_dict(d["elevation_range"]),
            search=d.get("search"),
        )


def _dumps(d: dict) -> str:
    """JSON with one top-level key, and one candidate, per line (json's C encoder writes
    each: an indented dump goes through the pure-Python one, seconds for a large plan)."""

    def value(k, v):
        if k == "candidates" and v:
            return "[\n  " + ",\n  ".join(json.dumps(c) for c in v) + "\n ]"
        return json.dumps(v)

    return "{\n " + ",\n ".join(f"{json.dumps(k)}: {value(k, v)}" for k, v in d.items()) + "\n}\n"


def load_plan(path: str | os.PathLike) -> GraspPlan:
    """Read a plan written by :meth:`GraspPlan.to_json`, checked against the plan schema.

    Raises:
        PlanFileError: the file is missing or unreadable, not JSON, not a drake-grasp plan,
            of another schema version, or has a wrong key (the message names it).
    """
    from .plan_schema import PlanFileError, validate_plan

    if not isinstance(path, str | os.PathLike):
        raise PlanFileError(
            f"give a plan file path (str or os.PathLike), got {type(path).__name__}: {path!r}"
        )
    path = Path(path)
    try:
        data = json.loads(path.read_bytes())
    except FileNotFoundError:
        raise PlanFileError(f"plan file not found: {path}") from None
    except IsADirectoryError:
        raise PlanFileError(f"{path} is a folder, not a plan file") from None
    except OSError as exc:
        raise PlanFileError(f"cannot read {path}: {exc.strerror or exc}") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise PlanFileError(f"{path} is not JSON: {exc}") from None
    except RecursionError:
        raise PlanFileError(f"{path} is not a plan: its JSON is nested too deeply") from None
    if not isinstance(data, dict) or data.get("generator") != GENERATOR:
        raise PlanFileError(f"{path} is not a drake-grasp plan")
    if data.get("schema_version") != SCHEMA_VERSION:
        raise PlanFileError(
            f"{path}: plan schema version {data.get('schema_version')!r} is not {SCHEMA_VERSION}; "
            "re-plan with this version of drake-grasp"
        )
    validate_plan(data, str(path))
    return GraspPlan.from_dict(data)


def robot_block(robot) -> dict:
    """The plan file's robot: everything a checker needs to load the same model."""
    return {
        "name": robot.name,
        "model_file": relative_to_repo(robot.model_file),
        "joint_names": list(robot.joint_names),
        "frames": {
            "shoulder": robot.shoulder_frame,
            "elbow": robot.elbow_frame,
            "wrist": robot.wrist_frame,
            "hand": robot.hand_frame,
            "pinch": robot.pinch_frame,
            "body": robot.body_frame,
        },
        "pinch_point": list(robot.p_HP),
        "closing_axis_in_hand": list(robot.closing_axis_H),
        "approach_axis_in_hand": list(robot.approach_axis_H),
        "opening_min": robot.opening_min,
        "opening_max": robot.opening_max,
        "wrist_joint": robot.wrist_joint,
        "side": robot.side,
        "base_pose": (np.array(robot.base_pose) if robot.base_pose is not None else np.eye(4)).tolist(),
        "base_link": robot.base_link,
        "robot_file": relative_to_repo(robot.source) if robot.source else None,
        "pads": list(robot.pad_geometries),
        "packages": {name: str(folder) for name, folder in robot.packages},
        "package_xml": relative_to_repo(robot.package_xml) if robot.package_xml else None,
        "source_model": robot.source_model,
        "fixed_joints": dict(robot.fixed_joints),
        "gripper": None
        if robot.gripper is None
        else {
            "model_file": relative_to_repo(robot.gripper[0]),
            "parent": robot.gripper[1],
            "X_PG": [list(r) for r in robot.gripper[2]],
        },
        "srdf": relative_to_repo(robot.srdf) if robot.srdf else None,
        "disabled_collision_pairs": [list(p) for p in robot.disabled_pairs],
        "derived": list(robot.derived),
    }


def robot_from_block(block: dict, *, home_q=None):
    """The RobotSpec a plan was made with, from its robot block (the inverse of
    :func:`robot_block`); when the model file it names is gone (a cleared cache), the robot
    file is read and completed again."""
    from .robot import RobotSpec
    from .robots import get_robot

    model = resolve_path(block["model_file"])
    if not model.is_file() and block.get("robot_file"):
        return get_robot(str(resolve_path(block["robot_file"])))
    f = block["frames"]
    gripper = block.get("gripper")
    return RobotSpec(
        name=block["name"],
        model_file=model,
        joint_names=tuple(block["joint_names"]),
        shoulder_frame=f["shoulder"],
        elbow_frame=f["elbow"],
        wrist_frame=f["wrist"],
        hand_frame=f["hand"],
        pinch_frame=f["pinch"],
        body_frame=f["body"],
        p_HP=tuple(block["pinch_point"]),
        closing_axis_H=tuple(block["closing_axis_in_hand"]),
        approach_axis_H=tuple(block["approach_axis_in_hand"]),
        opening_min=block["opening_min"],
        opening_max=block["opening_max"],
        pad_geometries=tuple(block["pads"]),
        wrist_joint=block["wrist_joint"],
        home_q=tuple(home_q) if home_q is not None else tuple(0.0 for _ in block["joint_names"]),
        side=block["side"],
        package_xml=resolve_path(block["package_xml"]) if block.get("package_xml") else None,
        base_link=block.get("base_link"),
        base_pose=tuple(map(tuple, block["base_pose"])) if block.get("base_link") else None,
        source=resolve_path(block["robot_file"]) if block.get("robot_file") else None,
        packages=tuple((k, v) for k, v in (block.get("packages") or {}).items()),
        source_model=block.get("source_model"),
        fixed_joints=tuple((block.get("fixed_joints") or {}).items()),
        disabled_pairs=tuple(tuple(p) for p in block.get("disabled_collision_pairs") or ()),
        srdf=resolve_path(block["srdf"]) if block.get("srdf") else None,
        gripper=None
        if gripper is None
        else (resolve_path(gripper["model_file"]), gripper["parent"], tuple(map(tuple, gripper["X_PG"]))),
        derived=tuple(block.get("derived") or ()),
    )


def object_block(target, shape, X_WO: RigidTransform, options, collision) -> dict:
    """The plan file's object: the mesh as read, and what the plan made of it."""
    return {
        "path": relative_to_repo(target.mesh) if target is not None else None,
        "scale": shape.scale,
        "X_WO": X_WO.GetAsMatrix4().tolist(),
        "voxel_pitch": shape.pitch,
        "com_W": X_WO.multiply(shape.p_OC).tolist(),
        "watertight": shape.watertight,
        "voxels": shape.voxels.count,
        "volume": shape.volume,
        "mass": options.density * shape.volume,
        "collision_pieces": len(collision.pieces),
        "collision": collision.to_dict(),
        "body": shape.body,
        "repairs": shape.repairs.to_dict(),
        "simplification": None if shape.simplification is None else shape.simplification.to_dict(),
    }
