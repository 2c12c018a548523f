"""The plan file's schema (JSON Schema, draft 7) and its check on load.

A plan is validated before any of it is used, so that a hand-edited, truncated or foreign
file fails with the key that is wrong (``candidates[3].q: 'x' is not of type 'array'``)
rather than deep in a view or a plot. Beyond what a JSON Schema can say, :func:`validate_plan`
checks that the parts agree: the best index names a feasible candidate, every posture has one
angle per joint, and the trajectory's arrays have one entry per sample.
"""

from __future__ import annotations

import functools

from .candidates import Code
from .errors import OptionsError


class PlanFileError(OptionsError):
    """A plan file that is not JSON, not a drake-grasp plan, or does not follow the schema."""


NUM = {"type": "number"}
NUM_OR_NULL = {"type": ["number", "null"]}
POSITIVE = {"type": "number", "exclusiveMinimum": 0}
INDEX = {"type": "integer", "minimum": 0}
TEXT_OR_NULL = {"type": ["string", "null"]}
NUMBERS = {"type": "array", "items": NUM}
NUMBERS_OR_NULLS = {"type": "array", "items": NUM_OR_NULL}


def _vector(n: int, item=NUM) -> dict:
    return {"type": "array", "items": item, "minItems": n, "maxItems": n}


VEC3 = _vector(3)
MAT4 = _vector(4, _vector(4))
ROW_OR_NULL = {"type": ["array", "null"], "items": NUM}

CANDIDATE_REQUIRED = {
    "index": INDEX,
    "section": INDEX,
    "ray": INDEX,
    "alpha_deg": NUM,
    "beta_deg": NUM,
    "contacts": _vector(2, VEC3),
    "grasp_center": VEC3,
    "closing_axis": VEC3,
    "width": NUM,
    "friction_cone_deg": _vector(2, NUM_OR_NULL),
    "feasible": {"type": "boolean"},
    "reason": {"type": "string"},
}
CANDIDATE_OPTIONAL = {
    "code": {"enum": list(Code.ALL)},
    "offset": NUM,
    "gravity_torque": NUM,
    "group": {"type": ["integer", "null"], "minimum": 0},
    "criteria": {"type": "object", "additionalProperties": NUM_OR_NULL},
    "q": ROW_OR_NULL,
    "wrist_joint_angle_deg": NUM_OR_NULL,
    "elbow_elevation_deg": NUM_OR_NULL,
    "elbow_elevation_signed_deg": NUM_OR_NULL,
    "human_elbow_elevation_deg": NUM_OR_NULL,
    "human_elbow_elevation_signed_deg": NUM_OR_NULL,
    "elevation_difference_deg": NUM_OR_NULL,
    "score": NUM_OR_NULL,
    "pareto": {"type": "boolean"},
    "min_distance": NUM_OR_NULL,
    "pinch_error": NUM_OR_NULL,
    "pad_point": {"type": ["array", "null"], "items": NUM, "minItems": 2, "maxItems": 2},
    "search": {"enum": [None, "fast", "reference"]},
    "axis_error_deg": NUM_OR_NULL,
    "friction_cone_max_deg": NUM_OR_NULL,
}
FEASIBLE_NUMBERS = (
    "wrist_joint_angle_deg",
    "elbow_elevation_deg",
    "elbow_elevation_signed_deg",
    "human_elbow_elevation_deg",
    "elevation_difference_deg",
    "score",
)

CANDIDATE = {
    "type": "object",
    "required": list(CANDIDATE_REQUIRED),
    "properties": {**CANDIDATE_REQUIRED, **CANDIDATE_OPTIONAL},
    "additionalProperties": False,
    # A feasible candidate carries its posture and the numbers it was ranked by.
    "if": {"properties": {"feasible": {"const": True}}},
    "then": {
        "required": ["q", "criteria", *FEASIBLE_NUMBERS],
        "properties": {
            "q": NUMBERS,
            "criteria": {"additionalProperties": NUM},
            **dict.fromkeys(FEASIBLE_NUMBERS, NUM),
        },
    },
}

OBSTACLE = {
    "type": "object",
    "required": ["name", "shape", "X_WG"],
    "properties": {
        "name": {"type": "string"},
        "shape": {"enum": ["box", "cylinder", "sphere", "mesh"]},
        "X_WG": MAT4,
        "size": _vector(3, POSITIVE),
        "radius": POSITIVE,
        "length": POSITIVE,
        "path": {"type": "string", "minLength": 1},
        "scale": POSITIVE,
    },
    "allOf": [
        {"if": {"properties": {"shape": {"const": kind}}}, "then": {"required": need}}
        for kind, need in (
            ("box", ["size"]),
            ("cylinder", ["radius", "length"]),
            ("sphere", ["radius"]),
            ("mesh", ["path"]),
        )
    ],
}

STRETCH = {
    "type": "object",
    "required": ["rms_deg", "worst_deg"],
    "properties": {"rms_deg": NUM_OR_NULL, "worst_deg": NUM_OR_NULL},
}
LIKENESS = {
    "type": ["object", "null"],
    "required": ["rms_deg", "worst_deg", "worst_index", "worst_time_s", "samples", "excluded_samples",
                 "transfer", "approach", "followed"],
    "properties": {
        "rms_deg": NUM_OR_NULL,
        "worst_deg": NUM_OR_NULL,
        "worst_index": {"type": "integer"},
        "worst_time_s": NUM_OR_NULL,
        "samples": INDEX,
        "excluded_samples": INDEX,
        "transfer": STRETCH,
        "approach": STRETCH,
        "followed": {"type": "boolean"},
        "reasons": {"type": "array", "items": {"type": "string"}},
    },
}  # fmt: skip

TRAJECTORY = {
    "type": "object",
    "required": [
        "t",
        "q",
        "elbow_elevation_deg",
        "elbow_elevation_signed_deg",
        "human_elbow_elevation_deg",
        "pregrasp_index",
        "q_pregrasp",
        "checks",
        "velocity_limit",
        "acceleration_limit",
    ],
    "properties": {
        "t": {**NUMBERS, "minItems": 2},
        "q": {"type": "array", "items": NUMBERS, "minItems": 2},
        "elbow_elevation_deg": NUMBERS_OR_NULLS,
        "elbow_elevation_signed_deg": NUMBERS_OR_NULLS,
        "human_elbow_elevation_deg": NUMBERS_OR_NULLS,
        "pregrasp_index": INDEX,
        "q_pregrasp": NUMBERS,
        "duration_s": NUM,
        "checks": {
            "type": "object",
            "required": [
                "max_joint_step_deg",
                "max_point_step",
                "min_clearance",
                "closest_pair",
                "approach_deviation",
            ],
            "properties": {
                "max_joint_step_deg": NUM,
                "max_point_step": NUM,
                "min_clearance": NUM,
                "closest_pair": {"type": ["array", "null"], "items": {"type": "string"}},
                "approach_deviation": NUM,
            },
        },
        "velocity_limit": NUMBERS,
        "acceleration_limit": NUMBERS,
        "pregrasp_distance": NUM,
        "shortened_because": TEXT_OR_NULL,
        "human_elbow_elevation_signed_deg": {**NUMBERS_OR_NULLS, "type": ["array", "null"]},
        "human_likeness": LIKENESS,
        "start": {"type": "string"},
        "start_why": TEXT_OR_NULL,
    },
}

ELEVATION_RANGE = {
    "type": ["object", "null"],
    "required": ["lo_deg", "hi_deg", "signed_lo_deg", "signed_hi_deg", "best_difference_deg", "chosen_deg",
                 "chosen_difference_deg", "postures", "hand_poses", "method", "psi_step_deg"],
    "properties": {
        **dict.fromkeys(("lo_deg", "hi_deg", "signed_lo_deg", "signed_hi_deg", "best_difference_deg",
                         "chosen_deg", "chosen_difference_deg"), NUM),
        "postures": INDEX,
        "hand_poses": INDEX,
        "method": {"type": "string"},
        "psi_step_deg": POSITIVE,
    },
}  # fmt: skip

FRAMES = ("shoulder", "elbow", "wrist", "hand", "pinch", "body")
ROBOT = {
    "type": "object",
    "required": [
        "name",
        "model_file",
        "joint_names",
        "frames",
        "pinch_point",
        "closing_axis_in_hand",
        "approach_axis_in_hand",
        "opening_min",
        "opening_max",
        "pads",
        "wrist_joint",
        "side",
        "base_pose",
    ],
    "properties": {
        "name": {"type": "string"},
        "model_file": {"type": "string", "minLength": 1},
        "joint_names": {"type": "array", "items": {"type": "string"}, "minItems": 1},
        "frames": {
            "type": "object",
            "required": list(FRAMES),
            "properties": {key: {"type": "string"} for key in FRAMES},
        },
        "pinch_point": VEC3,
        "closing_axis_in_hand": VEC3,
        "approach_axis_in_hand": VEC3,
        "opening_min": NUM,
        "opening_max": POSITIVE,
        "pads": {"type": "array", "items": {"type": "string"}},
        "wrist_joint": {"type": "string"},
        "side": {"enum": ["right", "left"]},
        "base_pose": MAT4,
        "base_link": TEXT_OR_NULL,
        "robot_file": TEXT_OR_NULL,
        "package_xml": TEXT_OR_NULL,
        "srdf": TEXT_OR_NULL,
        "packages": {"type": ["object", "null"], "additionalProperties": {"type": "string"}},
        "fixed_joints": {"type": ["object", "null"], "additionalProperties": NUM},
        "disabled_collision_pairs": {
            "type": ["array", "null"],
            "items": {"type": "array", "items": {"type": "string"}, "minItems": 2, "maxItems": 2},
        },
        "gripper": {
            "type": ["object", "null"],
            "required": ["model_file", "parent", "X_PG"],
            "properties": {"model_file": {"type": "string"}, "parent": {"type": "string"}, "X_PG": MAT4},
        },
        "derived": {"type": ["array", "null"], "items": {"type": "string"}},
        "elevation": {
            "type": "object",
            "required": ["fixed"],
            "properties": {
                "fixed": {"type": "boolean"},
                "plane_joint": {"type": "string"},
                "moving_joints": {"type": "array", "items": {"type": "string"}},
                "values_deg": {"type": ["array", "null"], "items": NUM},
                "why": {"type": "string"},
            },
        },
    },
}

PLAN = {
    "$schema": "http://json-schema.org/draft-07/schema#",
    "title": "drake-grasp plan",
    "type": "object",
    "required": [
        "schema_version",
        "generator",
        "options",
        "object",
        "robot",
        "counts",
        "timings_s",
        "best_index",
        "candidates",
    ],
    "properties": {
        "schema_version": {"type": "integer"},
        "generator": {"const": "drake-grasp"},
        "options": {
            "type": "object",
            "required": [
                "voxel_pitch",
                "alpha_step_deg",
                "beta_step_deg",
                "refine_contacts",
                "perpendicular_tol_deg",
            ],
            "properties": {
                "voxel_pitch": POSITIVE,
                "alpha_step_deg": POSITIVE,
                "beta_step_deg": POSITIVE,
                "refine_contacts": {"type": "boolean"},
                "perpendicular_tol_deg": NUM,
                "plan_motion": {"type": "boolean"},
            },
        },
        "object": {
            "type": "object",
            "required": ["path", "scale", "X_WO", "voxel_pitch", "voxels"],
            "properties": {
                "path": TEXT_OR_NULL,
                "scale": POSITIVE,
                "X_WO": MAT4,
                "voxel_pitch": POSITIVE,
                "com_W": VEC3,
                "watertight": {"type": "boolean"},
                "voxels": INDEX,
                "body": {"type": ["integer", "null"], "minimum": 0},
            },
        },
        "robot": ROBOT,
        "criteria": {
            "type": "array",
            "items": {
                "type": "object",
                "required": ["name", "unit", "scale", "weight"],
                "properties": {
                    "name": {"type": "string"},
                    "unit": {"type": "string"},
                    "scale": POSITIVE,
                    "weight": NUM,
                },
            },
        },
        "counts": {
            "type": "object",
            "required": [
                "rays",
                "rays_hit",
                "perpendicular_rays",
                "couples",
                "duplicates",
                "too_wide",
                "too_narrow",
                "oblique",
                "fitting",
                "feasible",
            ],
            "additionalProperties": INDEX,
        },
        "timings_s": {"type": "object", "required": ["total"], "additionalProperties": NUM},
        "notes": {"type": "array", "items": {"type": "string"}},
        "best_index": {"type": ["integer", "null"], "minimum": 0},
        "candidates": {"type": "array", "items": CANDIDATE},
        "scene": {
            "type": "object",
            "properties": {
                "source": TEXT_OR_NULL,
                "table": {
                    "type": "object",
                    "properties": {"size": _vector(3, POSITIVE), "center_xy": _vector(2)},
                },
                "obstacles": {"type": "array", "items": OBSTACLE},
                "home_q": ROW_OR_NULL,
            },
        },
        "search": {
            "type": ["object", "null"],
            "required": ["incumbent", "bound", "gap", "expanded", "pruned", "stop"],
            "properties": {
                "stop": {"enum": ["gap", "exhausted", "budget"]},
                "expanded": {"type": "object", "additionalProperties": INDEX},
            },
        },
        "trajectory": {**TRAJECTORY, "type": ["object", "null"]},
        "motion_error": TEXT_OR_NULL,
        "elevation_range": ELEVATION_RANGE,
    },
}


@functools.cache
def _validator():
    """The schema compiled to Python (fastjsonschema: a large plan is checked in milliseconds)."""
    import fastjsonschema

    return fastjsonschema.compile(PLAN)


def validate_plan(data, source: str = "the plan") -> None:
    """Raise PlanFileError naming the first wrong key of a plan's JSON data."""
    from fastjsonschema import JsonSchemaValueException

    try:
        _validator()(data)
    except JsonSchemaValueException as exc:
        where = exc.name.removeprefix("data").removeprefix(".") or "the top level"
        what = exc.message.removeprefix(exc.name).strip()
        raise PlanFileError(f"{source}: {where}: {what}") from None
    _check_agreement(data, source)


def _check_agreement(d: dict, source: str) -> None:
    """What the schema cannot say: the parts of the plan agree with each other."""

    def fail(where, what):
        raise PlanFileError(f"{source}: {where}: {what}")

    cands = d["candidates"]
    dof = len(d["robot"]["joint_names"])
    names = {c["name"] for c in d.get("criteria") or ()}
    for k, c in enumerate(cands):
        if c["index"] != k:
            fail(f"candidates[{k}].index", f"is {c['index']}, not its place in the list ({k})")
        if c.get("q") is not None and len(c["q"]) != dof:
            fail(f"candidates[{k}].q", f"has {len(c['q'])} angles, the robot {dof} joints")
        missing = names - set(c.get("criteria") or ()) if c["feasible"] else set()
        if missing:
            fail(f"candidates[{k}].criteria", f"lacks {', '.join(sorted(missing))}")
    b = d["best_index"]
    if b is not None and (b >= len(cands) or not cands[b]["feasible"]):
        fail("best_index", f"{b} is not a feasible candidate (there are {len(cands)} candidates)")
    home = (d.get("scene") or {}).get("home_q")
    if home is not None and len(home) != dof:
        fail("scene.home_q", f"has {len(home)} angles, the robot {dof} joints")
    m = d.get("trajectory")
    if m is None:
        return
    n = len(m["t"])
    for key in ("q", "elbow_elevation_deg", "elbow_elevation_signed_deg", "human_elbow_elevation_deg",
                "human_elbow_elevation_signed_deg"):  # fmt: skip
        if m.get(key) is not None and len(m[key]) != n:
            fail(f"trajectory.{key}", f"has {len(m[key])} entries for {n} samples")
    for i, row in enumerate(m["q"]):
        if len(row) != dof:
            fail(f"trajectory.q[{i}]", f"has {len(row)} angles, the robot {dof} joints")
    if m["pregrasp_index"] >= n:
        fail("trajectory.pregrasp_index", f"{m['pregrasp_index']} is past the last of {n} samples")
    if b is None:
        fail("trajectory", "a plan with no best candidate has no reaching motion")
